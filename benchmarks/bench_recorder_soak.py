"""Recorder soak: the suite recorded for minutes with a burst in the middle, zero loss.

The ``dynamics`` node at 1 kHz (real time: ``damper_state`` and ``imu``), the
``estimator`` (``decay_estimate``) and the ``recorder`` run as processes in one
namespace; the dynamics holds its time until the estimator and the recorder have
matched it, so the bag holds the run from its first state. In the middle of the run
a burst publisher sends pre-serialised nutation_msgs/DamperState at 20 kHz for 5 s
on a third recorded topic (reliable, keep-last 1000: the dynamics node's state QoS),
so the recorder takes the burst while the suite goes on.

The run is clean when, for every topic, the bag holds what its publisher says it
published (the dynamics process prints its per-topic counts when it exits, the
burst publisher its own), the recorder's counted losses equal the real ones (zero),
and the bag is complete. The dynamics node is stopped first (SIGINT), so that its
last states reach the recorder before the recorder closes. The recorder's
diagnostics (/diagnostics) are watched during the run: the largest queue depth and
write latency it reported, and the worst level.

    python benchmarks/bench_recorder_soak.py [--minutes 10] [--quick] [--out DIR]

``--quick`` is a 0.5 min run with a 1 s burst. Writes DIR/recorder_soak.json; exit
code 1 when anything was lost or miscounted. Needs the sourced workspace
(``source scripts/env.sh``).
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
NAMESPACE = "/soak"
BURST_TOPIC = f"{NAMESPACE}/burst"
BURST_DEPTH = 1000  # the dynamics node's damper_state depth (STATE_QOS)
RATE = 1000.0  # the dynamics node's publish rate [Hz]
RECORDED = ("damper_state", "imu", "decay_prediction", "decay_estimate", "burst")
ACK_TIMEOUT = 10.0  # the burst publisher waits at most this long for acknowledgements [s]
START_LIMIT = 60.0  # discovery and start-up deadline [s]


# --- the roles run as their own processes -------------------------------------------


def role_dynamics() -> int:
    """The dynamics node as its executable runs it (:mod:`nutation_sim.nodes._entry`:
    stop signals caught from the start, the bounded end; its ROS arguments from the
    command line), counting what it publishes: the counts are printed as JSON when it
    exits."""
    from nutation_sim.nodes import _entry

    _entry.catch_stop_signals()
    faulthandler.register(_entry.STACKS_SIGNAL, file=sys.stderr, all_threads=True)
    _entry.BOUNDED = True
    from nutation_sim.nodes import _common
    from nutation_sim.nodes._teardown import end_process
    from nutation_sim.nodes.dynamics import DynamicsNode

    counts: Counter[str] = Counter()
    publish = _common.TolerantPublish.__call__

    def counting(self: _common.TolerantPublish, publisher: Any, msg: Any) -> None:
        failures = self.failures
        publish(self, publisher, msg)
        if self.failures == failures:
            counts[publisher.topic_name] += 1

    _common.TolerantPublish.__call__ = counting
    code = int(_common.run_node(DynamicsNode))
    print(json.dumps({"published": dict(counts)}), flush=True)
    end_process(code)
    return code  # not reached


def role_burst(rate: float, seconds: float) -> int:
    """Publish ``rate * seconds`` DamperState on the burst topic, paced, once the
    recorder listens; wait for the acknowledgements; print the counts as JSON."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import rclpy
    from bench_recorder import _payloads
    from nutation_msgs.msg import DamperState
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    count = int(rate * seconds)
    payloads = _payloads(count)
    rclpy.init()
    node = rclpy.create_node("soak_burst")
    pub = node.create_publisher(DamperState, BURST_TOPIC, QoSProfile(depth=BURST_DEPTH))
    deadline = time.monotonic() + START_LIMIT
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise SystemExit("the recorder did not subscribe to the burst topic")
        time.sleep(0.01)
    start = time.monotonic()
    for i, data in enumerate(payloads):
        delay = start + i / rate - time.monotonic()
        if delay > 0.0005:
            time.sleep(delay)
        pub.publish(data)
    elapsed = time.monotonic() - start
    acked = pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
    node.destroy_node()
    rclpy.try_shutdown()
    result = {"published": count, "seconds": elapsed, "acked": bool(acked)}
    print(json.dumps(result), flush=True)
    return 0


# --- the driver ----------------------------------------------------------------------


def _last_json(path: Path) -> dict[str, Any]:
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"no result in {path}: {path.read_text(errors='replace')[-2000:]}")
    result: dict[str, Any] = json.loads(lines[-1])
    return result


class _Diagnostics:
    """The recorder's diagnostics seen during the run: worst level, largest values."""

    def __init__(self) -> None:
        self.count = 0
        self.level = 0
        self.queue_max = 0
        self.latency_max = 0.0
        self.chunk_max = 0.0

    def __call__(self, msg: Any) -> None:
        for status in msg.status:
            if not status.name.endswith(": recording"):
                continue
            values = {v.key: v.value for v in status.values}
            self.count += 1
            self.level = max(self.level, int.from_bytes(status.level, "little"))
            self.queue_max = max(
                self.queue_max, int(values["queue backlog, largest in the period [messages]"])
            )
            self.latency_max = max(
                self.latency_max, float(values["write latency, largest in the period [s]"])
            )
            self.chunk_max = max(
                self.chunk_max, float(values["longest chunk write in the period [s]"])
            )


def _start(session: Any, tmp: Path, bag: Path) -> None:
    """Recorder and estimator, then the dynamics (held until both match it)."""
    from nutation_sim.config.shipped import installed_paths

    _, lib = installed_paths()
    ns = ["--ros-args", "-r", f"__ns:={NAMESPACE}"]
    topics = "[" + ", ".join(RECORDED) + "]"
    session.start(
        "recorder", [str(lib / "recorder"), *ns, "-p", f"output:={bag}", "-p", f"topics:={topics}"]
    )
    session.start("estimator", [str(lib / "estimator"), *ns])
    node = session.node
    session.spin_until(
        "the estimator to subscribe",
        lambda: node.count_subscribers(f"{NAMESPACE}/damper_state") >= 1,
        START_LIMIT,
    )
    dynamics = [sys.executable, __file__, "--role", "dynamics", *ns]
    dynamics += ["-p", f"publish_rate:={RATE}", "-p", "wait_for_subscribers:=2"]
    session.start("dynamics", dynamics)
    for topic, wanted in (("damper_state", 2), ("imu", 1)):
        session.spin_until(
            f"the recorder to subscribe to {topic}",
            lambda t=topic, n=wanted: node.count_subscribers(f"{NAMESPACE}/{t}") >= n,
            START_LIMIT,
        )


def _run(session: Any, tmp: Path, seconds: float, burst: tuple[float, float]) -> Any:
    """Let the suite run ``seconds`` [s] with the burst in the middle; the burst's
    process (not watched by the session: it ends on its own)."""
    from nutation_sim.orchestration.processes import NodeProcess

    rate, length = burst
    start = time.monotonic()
    middle = start + seconds / 2.0 - length / 2.0
    session.spin_until("the middle of the run", lambda: time.monotonic() >= middle, seconds)
    argv = [sys.executable, __file__, "--role", "burst", str(rate), str(length)]
    burster = NodeProcess("burst", argv, tmp)
    end = start + seconds
    session.spin_until("the end of the run", lambda: time.monotonic() >= end, seconds + 60.0)
    return burster


_TOPIC_LINE = re.compile(r"^\s+(\S+) \((\S+)\): received (\d+), written (\d+), lost (\d+)")


def _recorder_counts(log: Path) -> dict[str, dict[str, int]]:
    """Per topic, the recorder's summary: received, written, lost."""
    out: dict[str, dict[str, int]] = {}
    for line in log.read_text(errors="replace").splitlines():
        match = _TOPIC_LINE.match(line)
        if match:
            name, _, received, written, lost = match.groups()
            out[name] = {"received": int(received), "written": int(written), "lost": int(lost)}
    return out


def _check(
    published: dict[str, int], in_bag: dict[str, int], counted: dict[str, dict[str, int]]
) -> list[dict[str, Any]]:
    """One row per topic with a known published count: published, in the bag, counted."""
    rows = []
    for topic, sent in sorted(published.items()):
        kept = in_bag.get(topic, 0)
        rec = counted.get(topic, {"lost": 0})
        rows.append(
            {
                "topic": topic,
                "published": sent,
                "in_bag": kept,
                "lost": sent - kept,
                "recorder_counted_lost": rec["lost"],
            }
        )
    return rows


STOP_ORDER = ("burst", "dynamics", "estimator", "recorder")
STOP_LIMIT = 30.0  # a process not ended this long after its SIGINT is killed [s]


def _stop(processes: list[Any]) -> dict[str, int]:
    """SIGINT each process in STOP_ORDER, each once the one before has ended; one that
    does not end within STOP_LIMIT prints its stacks (SIGUSR1) and is killed."""
    codes: dict[str, int] = {}
    for process in sorted(processes, key=lambda p: STOP_ORDER.index(p.name)):
        proc = process.proc
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=STOP_LIMIT)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGUSR1)
                time.sleep(1.0)
        codes[process.name] = process.stop(timeout=1.0)
    return codes


def soak(minutes: float, burst: tuple[float, float], tmp: Path) -> dict[str, Any]:
    """Run the soak in ``tmp``; its results (counts per topic, diagnostics, codes)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from nutation_sim.bag import BagReader
    from nutation_sim.orchestration.processes import GraphSession

    bag = tmp / "bag"
    diagnostics = _Diagnostics()
    with GraphSession("soak_probe", tmp) as session:
        session.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics, 100)
        processes = session.processes
        start = time.monotonic()
        try:
            _start(session, tmp, bag)
            start = time.monotonic()
            processes = [*session.processes, _run(session, tmp, minutes * 60.0, burst)]
        finally:
            ran = time.monotonic() - start
            codes = _stop(processes)
    dynamics = _last_json(tmp / "dynamics.log")["published"]
    burst_result = _last_json(tmp / "burst.log")
    recorded = {f"{NAMESPACE}/{name}" for name in RECORDED}
    published = {t: n for t, n in dynamics.items() if t in recorded}  # not visualization
    published[BURST_TOPIC] = burst_result["published"]
    with BagReader(bag) as reader:
        in_bag = {t.name: t.message_count for t in reader.topics}
        state = reader.custom_data.get("nutation_sim.bag_state")
    rows = _check(published, in_bag, _recorder_counts(tmp / "recorder.log"))
    return {
        "seconds": ran,
        "exit_codes": codes,
        "bag_state": state,
        "bag_counts": in_bag,
        "topics": rows,
        "burst": burst_result,
        "diagnostics": vars(diagnostics),
        "clean": state == "complete"
        and all(r["lost"] == 0 == r["recorder_counted_lost"] for r in rows)
        and not any(codes.values()),
    }


def _print(result: dict[str, Any], path: Path) -> None:
    print(f"{'topic':<24}{'published':>11}{'in bag':>11}{'lost':>7}{'counted':>9}")
    for r in result["topics"]:
        print(
            f"{r['topic']:<24}{r['published']:>11}{r['in_bag']:>11}{r['lost']:>7}"
            f"{r['recorder_counted_lost']:>9}"
        )
    d = result["diagnostics"]
    print(
        f"{result['seconds']:.0f} s, bag {result['bag_state']}, exit codes {result['exit_codes']}; "
        f"diagnostics: {d['count']} reports, worst level {d['level']}, queue backlog max "
        f"{d['queue_max']}, write latency max {d['latency_max']:.3f} s, longest chunk write "
        f"{d['chunk_max'] * 1e3:.1f} ms; {'CLEAN' if result['clean'] else 'NOT CLEAN'} "
        f"(wrote {path})"
    )


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else argv
    if args_in[:2] == ["--role", "dynamics"]:
        return role_dynamics()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the run [min]")
    parser.add_argument("--burst-rate", type=float, default=20000.0, help="[messages/s]")
    parser.add_argument("--burst-seconds", type=float, default=5.0, help="[s]")
    parser.add_argument("--quick", action="store_true", help="0.5 min with a 1 s burst")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks", help="DIR")
    parser.add_argument("--role", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args(args_in)
    if args.role:
        return role_burst(float(args.role[1]), float(args.role[2]))
    if args.quick:
        args.minutes, args.burst_seconds = 0.5, 1.0
    if not (args.minutes > 0 and args.burst_rate > 0 and args.burst_seconds > 0):
        parser.error("--minutes, --burst-rate and --burst-seconds must be positive")
    if args.burst_seconds >= args.minutes * 60.0:
        parser.error("the burst must be shorter than the run")
    os.environ.setdefault("ROS_DOMAIN_ID", str(51 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    tmp = Path(tempfile.mkdtemp(prefix="bench_recorder_soak_"))
    try:
        result = soak(args.minutes, (args.burst_rate, args.burst_seconds), tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    doc = {
        "benchmark": "recorder_soak",
        "minutes": args.minutes,
        "dynamics_rate": RATE,
        "burst_rate": args.burst_rate,
        "burst_seconds": args.burst_seconds,
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "rmw": os.environ.get("RMW_IMPLEMENTATION", ""),
        **result,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "recorder_soak.json"
    path.write_text(json.dumps(doc, indent=2) + "\n")
    _print(result, path)
    return 0 if result["clean"] else 1


if __name__ == "__main__":
    sys.exit(main())
