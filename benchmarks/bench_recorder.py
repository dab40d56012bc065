"""Recorder node throughput: the highest message rate it keeps with zero loss, against a
bare rclpy raw subscriber measured in the same run, and bytes per message on disk.

For each rate, a publisher process sends a fixed number of pre-serialised, changing
nutation_msgs/DamperState messages (reliable, keep-last 100: the dynamics node's QoS),
paced against an absolute schedule, once it sees its subscriber. The subscriber is
another process, in turn

* ``bare``: an rclpy node with a raw subscription that only counts (the ceiling of
  any Python subscriber on the machine that runs it),
* ``recorder``: the ``recorder`` node (:class:`nutation_sim.nodes.recorder.RecorderNode`,
  spun like the executable) writing a bag with the default chunking and zstd.

A rate is kept when every message published arrives (bare) or is in the bag after
close (recorder). The subscriber's queue depth is the recorder's default (1000). The
publisher waits until its subscriber has acknowledged every message before it ends
(``wait_for_all_acked``): a reliable publisher that ends sooner takes its last
unacknowledged messages with it, which no subscriber can see or count. The
subscriber stops once it has every message, or once the publisher has ended and its
queue is empty (a subscriber that stopped on a quiet spell alone could close while
the last messages are still being repaired, and they would be lost uncounted).

In every recorder trial the bench's own count of lost messages (published minus in
the bag) must equal the recorder's count (its summary's ``lost``, from the
publication sequence numbers); a mismatch fails the benchmark (exit code 1).
``--runs N`` repeats the whole set of rates N times; the zero-loss rate reported is
the minimum over the runs.

    python benchmarks/bench_recorder.py [--quick] [--runs N] [--out DIR]   # DIR/recorder.json

Needs the sourced workspace (``source scripts/env.sh``): rclpy and nutation_msgs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from nutation_sim.nodes.recorder import PARAMETERS

REPO = Path(__file__).resolve().parent.parent
TOPIC = "/bench/damper_state"
PUBLISHER_DEPTH = 100
QUEUE_DEPTH = next(int(p.default) for p in PARAMETERS if p.name == "queue_depth")
IDLE_END = 0.2  # with the publisher ended, a subscriber stops this long after the last [s]
LISTEN_LIMIT = 300.0  # a subscriber stops this long after it started at the latest [s]
DONE_SUFFIX = ".publisher_done"  # beside the bag: the driver's sign that the publisher ended
ACK_TIMEOUT = 10.0  # the publisher waits at most this long for its acknowledgements [s]


# --- the roles, each run as its own process ------------------------------------------


def _payloads(n: int) -> list[bytes]:
    import math

    from nutation_msgs.msg import DamperState
    from rclpy.serialization import serialize_message

    out = []
    msg = DamperState()
    msg.header.frame_id = "body"
    msg.model = 1
    msg.p = 3.0
    msg.orientation.w = 1.0
    msg.spin_axis.x = 1.0
    msg.angular_momentum = 4.2
    for i in range(n):
        q, r = 0.01 * math.cos(0.1 * i), 0.01 * math.sin(0.1 * i)
        msg.header.stamp.sec, msg.header.stamp.nanosec = i // 100, (i % 100) * 10_000_000
        msg.q, msg.r = q, r
        msg.y, msg.y_dot = 1e-3 * math.sin(0.3 * i), 1e-3 * math.cos(0.3 * i)
        msg.nutation_angle = abs(q) + abs(r)
        msg.energy = 12.5 - 1e-6 * i
        msg.angular_momentum_body.x, msg.angular_momentum_body.y = 4.2, q
        msg.angular_momentum_body.z = r
        out.append(serialize_message(msg))
    return out


def role_publisher(rate: float, count: int) -> dict[str, Any]:
    import rclpy
    from nutation_msgs.msg import DamperState
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    payloads = _payloads(count)
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pub = node.create_publisher(DamperState, TOPIC, QoSProfile(depth=PUBLISHER_DEPTH))
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise SystemExit("no subscriber within 30 s")
        rclpy.spin_once(node, timeout_sec=0.01)
    time.sleep(0.3)  # let the subscriber's side of the match settle too
    start = time.monotonic()
    for i, data in enumerate(payloads):
        due = start + i / rate
        delay = due - time.monotonic()
        if delay > 0.0005:
            time.sleep(delay)
        pub.publish(data)
    elapsed = time.monotonic() - start
    ack_start = time.monotonic()
    acked = pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
    ack_seconds = time.monotonic() - ack_start
    node.destroy_node()
    rclpy.try_shutdown()
    return {
        "published": count,
        "seconds": elapsed,
        "achieved_rate": count / elapsed,
        "all_acked": bool(acked),
        "ack_seconds": ack_seconds,
    }


def _listen(executor: Any, count_of: Any, count: int, done: Path) -> None:
    """Spin until all ``count`` messages are in, or the publisher has ended (the file
    ``done`` exists: it ended after its messages were acknowledged, i.e. in this
    subscriber's queue) and nothing more came for IDLE_END; at most LISTEN_LIMIT."""
    limit = time.monotonic() + LISTEN_LIMIT
    seen, quiet_since = -1, time.monotonic()
    while count_of() < count and time.monotonic() < limit:
        executor.spin_once(timeout_sec=0.05)
        n = count_of()
        if n != seen:
            seen, quiet_since = n, time.monotonic()
        elif time.monotonic() - quiet_since > IDLE_END and done.exists():
            return


def role_subscriber(kind: str, count: int, bag: str, depth: int) -> dict[str, Any]:
    import rclpy
    from nutation_msgs.msg import DamperState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile

    from nutation_sim.nodes.recorder import RecorderNode

    rclpy.init()
    executor = SingleThreadedExecutor()
    received = [0]
    recorder: RecorderNode | None = None
    node: Node
    if kind == "bare":
        node = Node("bench_bare")

        def on_message(data: bytes) -> None:
            received[0] += 1

        node.create_subscription(DamperState, TOPIC, on_message, QoSProfile(depth=depth), raw=True)
    else:
        node = recorder = RecorderNode(
            parameter_overrides=[
                Parameter("output", value=bag),
                Parameter("topics", value=[TOPIC]),
                Parameter("queue_depth", value=depth),
            ]
        )

    def count_of() -> int:
        return recorder.received_count if recorder is not None else received[0]

    executor.add_node(node)
    print("ready", flush=True)
    _listen(executor, count_of, count, Path(bag + DONE_SUFFIX))
    result: dict[str, Any] = {"received": count_of()}
    if recorder is not None:
        recorder.close()
        stats = recorder.stats.get(TOPIC)
        result.update(
            written=recorder.written_count,
            recorder_counted_gaps=stats.gaps if stats else 0,
            recorder_counted_lost=stats.lost if stats else 0,
            recorder_counted_lost_at_start=stats.lost_at_start if stats else 0,
            recorder_middleware_lost=stats.middleware_lost if stats else 0,
            recorder_unchecked=recorder.unchecked_count,
            bag_bytes=sum(f.stat().st_size for f in Path(bag).iterdir() if f.is_file()),
            mcap_bytes=sum(f.stat().st_size for f in Path(bag).glob("*.mcap")),
        )
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return result


# --- the driver ----------------------------------------------------------------------


def _spawn(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, __file__, "--role", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _result(proc: subprocess.Popen[str], timeout: float) -> dict[str, Any]:
    out, err = proc.communicate(timeout=timeout)
    lines = [line for line in out.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"benchmark role failed ({proc.returncode}): {err.strip()[-2000:]}")
    result: dict[str, Any] = json.loads(lines[-1])
    return result


def trial(kind: str, rate: float, seconds: float, tmp: Path, depth: int) -> dict[str, Any]:
    count = max(100, int(rate * seconds))
    bag = tmp / f"{kind}_{int(rate)}"
    sub = _spawn("sub", kind, str(count), str(bag), str(depth))
    assert sub.stdout is not None
    sub.stdout.readline()  # "ready"
    pub = _spawn("pub", str(rate), str(count))
    published = _result(pub, timeout=seconds * 10 + 60)
    done = Path(str(bag) + DONE_SUFFIX)
    done.touch()  # the subscriber stops once its queue is empty
    received = _result(sub, timeout=60)
    done.unlink()
    kept = received.get("written", received["received"])
    out = {
        "kind": kind,
        "rate": rate,
        "published": published["published"],
        "achieved_rate": published["achieved_rate"],
        "all_acked": published["all_acked"],
        "ack_seconds": published["ack_seconds"],
        **received,
        "kept": kept,
        "lost": published["published"] - kept,
    }
    if kind == "recorder" and kept:
        out["disk_bytes_per_message"] = received["bag_bytes"] / kept
    shutil.rmtree(bag, ignore_errors=True)
    return out


def _run_trials(rates: list[float], seconds: float, run: int, depth: int) -> list[dict[str, Any]]:
    """A bare subscriber and the recorder at each rate, in turn."""
    trials: list[dict[str, Any]] = []
    tmp = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    try:
        for rate in rates:
            for kind in ("bare", "recorder"):
                trials.append({"run": run, **trial(kind, rate, seconds, tmp, depth)})
                t = trials[-1]
                counted = f"  counted {t['recorder_counted_lost']}" if kind == "recorder" else ""
                print(
                    f"  run {run} {kind:<9}{rate:>8.0f}/s  published {t['published']:>7}  "
                    f"kept {t['kept']:>7}  lost {t['lost']:>6}{counted}",
                    file=sys.stderr,
                    flush=True,
                )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return trials


def _zero_loss_rate(trials: list[dict[str, Any]], kind: str) -> float:
    """The highest rate up to which every tried rate of ``kind`` lost nothing."""
    kept = 0.0
    for t in sorted((t for t in trials if t["kind"] == kind), key=lambda t: t["rate"]):
        if t["lost"] != 0:
            break
        kept = t["rate"]
    return kept


def _summary(trials: list[dict[str, Any]], runs: int) -> dict[str, Any]:
    """Zero-loss rates (each run's and their minimum) and the count mismatches."""
    per_run = {
        kind: [_zero_loss_rate([t for t in trials if t["run"] == r], kind) for r in range(runs)]
        for kind in ("bare", "recorder")
    }
    bare, recorder = min(per_run["bare"]), min(per_run["recorder"])
    disk = [t["disk_bytes_per_message"] for t in trials if "disk_bytes_per_message" in t]
    mismatches = [
        {k: t[k] for k in ("run", "rate", "lost", "recorder_counted_lost")}
        for t in trials
        if t["kind"] == "recorder" and t["lost"] != t["recorder_counted_lost"]
    ]
    return {
        "runs": runs,
        "bare_zero_loss_rate": bare,
        "recorder_zero_loss_rate": recorder,
        "bare_zero_loss_rate_per_run": per_run["bare"],
        "recorder_zero_loss_rate_per_run": per_run["recorder"],
        "ratio_recorder_over_bare": recorder / bare if bare else None,
        "count_mismatches": mismatches,
        "disk_bytes_per_message": disk[-1] if disk else None,
        "cdr_bytes_per_message": len(_cdr_sample()),
    }


def _print_table(
    rates: list[float], trials: list[dict[str, Any]], summary: dict[str, Any], path: Path
) -> None:
    print(
        f"{'run':>4}{'rate/s':>8}{'achieved':>10}{'bare kept':>16}{'recorder kept':>16}"
        f"{'rec. counted':>14}{'disk B/msg':>12}"
    )
    for run in range(summary["runs"]):
        for rate in rates:
            b, r = (
                next(t for t in trials if (t["run"], t["rate"], t["kind"]) == (run, rate, kind))
                for kind in ("bare", "recorder")
            )
            per = r.get("disk_bytes_per_message")
            bare_kept = f"{b['kept']}/{b['published']}"
            recorder_kept = f"{r['kept']}/{r['published']}"
            print(
                f"{run:>4}{rate:>8.0f}{r['achieved_rate']:>10.0f}{bare_kept:>16}"
                f"{recorder_kept:>16}{r['recorder_counted_lost']:>14}"
                f"{per if per is None else f'{per:.1f}':>12}"
            )
    print(
        f"zero loss up to (minimum over {summary['runs']} runs): bare "
        f"{summary['bare_zero_loss_rate']:.0f}/s, recorder "
        f"{summary['recorder_zero_loss_rate']:.0f}/s; CDR {summary['cdr_bytes_per_message']} B, "
        f"on disk {summary['disk_bytes_per_message'] or 0:.1f} B per message (wrote {path})"
    )
    for m in summary["count_mismatches"]:
        print(
            f"MISMATCH run {m['run']} at {m['rate']:.0f}/s: {m['lost']} lost, the recorder "
            f"counted {m['recorder_counted_lost']}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rates, 1.5 s each")
    parser.add_argument("--seconds", type=float, default=4.0, help="publishing time per rate")
    parser.add_argument("--runs", type=int, default=1, help="repeat every rate this often")
    parser.add_argument(
        "--queue-depth",
        type=int,
        default=QUEUE_DEPTH,
        help="both subscribers' queue depth [messages] (default: the recorder's)",
    )
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks", help="DIR")
    parser.add_argument("--role", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role:
        role, *rest = args.role
        if role == "pub":
            res = role_publisher(float(rest[0]), int(rest[1]))
        else:
            res = role_subscriber(rest[0], int(rest[1]), rest[2], int(rest[3]))
        print(json.dumps(res), flush=True)
        return 0
    if args.runs < 1 or not args.seconds > 0 or args.queue_depth < 1:
        parser.error("--runs and --queue-depth must be >= 1 and --seconds > 0")

    os.environ.setdefault("ROS_DOMAIN_ID", str(51 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.quick:
        rates, seconds = [1000.0, 4000.0, 10000.0, 20000.0], 1.5
    else:
        rates = [500.0, 1000.0, 2000.0, 4000.0, 7000.0, 10000.0, 15000.0, 20000.0, 30000.0]
        seconds = args.seconds
    trials = [
        t for run in range(args.runs) for t in _run_trials(rates, seconds, run, args.queue_depth)
    ]
    summary = _summary(trials, args.runs)
    doc = {
        "benchmark": "recorder",
        "message": "nutation_msgs/msg/DamperState",
        "seconds_per_rate": seconds,
        "publisher_qos": f"reliable, keep_last {PUBLISHER_DEPTH}",
        "subscriber_queue_depth": args.queue_depth,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "rmw": os.environ.get("RMW_IMPLEMENTATION", ""),
        "summary": summary,
        "trials": trials,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "recorder.json"
    path.write_text(json.dumps(doc, indent=2) + "\n")
    _print_table(rates, trials, summary, path)
    # The recorder's own count must be the truth in every trial.
    return 1 if summary["count_mismatches"] else 0


def _cdr_sample() -> bytes:
    return _payloads(1)[0]


if __name__ == "__main__":
    sys.exit(main())
