"""Benchmark of the two-process co-simulation against the monolithic dynamics node.

In one run, at the same output rate (1 kHz of simulation time, as fast as possible):

1. the ``dynamics`` node (coupled free-floating model, ``time_scale 0``) as a
   process, publishing to a counting subscriber in the benchmark's process: steps
   per wall second;
2. the ``host`` and ``damper`` nodes as two processes in lockstep (every step a
   body_motion out and a wrench back over DDS): lockstep ticks per wall second,
   and the ratio 2/1 (the cost of splitting the vehicle over ROS 2);
3. the tick latency, from the host's publish of body_motion to its receipt of the
   damper's wrench (measured by the host on its monotonic clock): percentiles.

    python benchmarks/bench_cosim.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from nutation_msgs.msg import DamperState
from sensor_msgs.msg import Imu

from nutation_sim.config.shipped import installed_paths
from nutation_sim.nodes._common import STATE_QOS
from nutation_sim.orchestration.processes import GraphSession

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "ros_ws" / "src" / "nutation_sim" / "config" / "spin_table.yaml"
LATENCY = re.compile(r"latency_ms p50=([0-9.]+) p90=([0-9.]+) p99=([0-9.]+) max=([0-9.]+)")


def _count(session: GraphSession, msg_type: Any, topic: str, qos: Any) -> list[float]:
    arrivals: list[float] = []
    session.node.create_subscription(
        msg_type, topic, lambda _m: arrivals.append(time.monotonic()), qos
    )
    return arrivals


def monolithic(log_dir: Path, wall: float) -> float:
    """dynamics steps per wall second at 1 kHz, time_scale 0."""
    _, lib = installed_paths()
    with GraphSession("bench_mono", log_dir) as session:
        arrivals = _count(session, DamperState, "damper_state", STATE_QOS)
        argv = [str(lib / "dynamics"), "--ros-args", "--params-file", str(CONFIG)]
        for name, value in (
            ("model", "coupled"), ("mount", "free"), ("body.mass", "20.0"),
            ("publish_rate", "1000.0"), ("time_scale", "0.0"), ("wait_for_subscribers", "1"),
        ):  # fmt: skip
            argv += ["-p", f"{name}:={value}"]
        session.start("dynamics", argv)
        session.spin_until("the first state", lambda: len(arrivals) > 10, 60.0)
        n0, t0 = len(arrivals), arrivals[-1]
        session.spin_until("the run", lambda: arrivals[-1] - t0 >= wall, 10.0 * wall + 60.0)
        rate = (len(arrivals) - n0) / (arrivals[-1] - t0)
        session.stop_all()
    return rate


def lockstep(log_dir: Path, duration: float) -> dict[str, float]:
    """host + damper: ticks per wall second and the host's latency percentiles [ms]."""
    _, lib = installed_paths()
    ros = ["--ros-args", "--params-file", str(CONFIG)]
    with GraphSession("bench_cosim", log_dir) as session:
        arrivals = _count(session, Imu, "imu", STATE_QOS)
        session.start("damper", [str(lib / "damper"), *ros])
        session.spin_until(
            "the damper", lambda: session.node.count_subscribers("body_motion") >= 1, 60.0
        )
        host = session.start(
            "host",
            [
                str(lib / "host"),
                *ros,
                "-p",
                f"duration:={duration!r}",
                "-p",
                "wait_for_subscribers:=1",
            ],
        )
        session.spin_until("the first tick", lambda: len(arrivals) > 10, 60.0)
        n0, t0 = len(arrivals), arrivals[-1]
        deadline = time.monotonic() + 200.0 * duration + 60.0
        while host.proc.poll() is None and time.monotonic() < deadline:
            session.executor.spin_once(timeout_sec=0.05)
        rate = (len(arrivals) - n0 - 1) / (arrivals[-2] - t0)  # the last imu is the end state
        codes = session.stop_all(order=("host", "damper"))
    if any(codes.values()):
        raise RuntimeError(f"nodes exited with {codes}; logs in {log_dir}")
    match = LATENCY.search(host.log_path.read_text(errors="replace"))
    if match is None:
        raise RuntimeError(f"no latency line in {host.log_path}")
    p50, p90, p99, worst = (float(g) for g in match.groups())
    return {"ticks_per_s": rate, "p50_ms": p50, "p90_ms": p90, "p99_ms": p99, "max_ms": worst}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "benchmarks")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    log_dir = args.out / "bench_cosim-logs"
    log_dir.mkdir(exist_ok=True)
    seconds = 2.0 if args.quick else 8.0
    mono = monolithic(log_dir, seconds)
    co = lockstep(log_dir, seconds)
    result = {
        "output_rate_hz": 1000.0,
        "monolithic_steps_per_s": mono,
        "cosim_ticks_per_s": co["ticks_per_s"],
        "ratio_cosim_to_monolithic": co["ticks_per_s"] / mono,
        "latency_ms": {k: co[k] for k in ("p50_ms", "p90_ms", "p99_ms", "max_ms")},
        "simulated_s": seconds,
    }
    print(f"{'monolithic dynamics node':32s} {mono:10.0f} steps/s")
    print(f"{'co-simulation (host + damper)':32s} {co['ticks_per_s']:10.0f} ticks/s")
    print(f"{'ratio co-simulation / monolithic':32s} {result['ratio_cosim_to_monolithic']:10.3f}")
    print(
        "tick latency (publish -> wrench) "
        f"p50 {co['p50_ms']:.3f} ms, p90 {co['p90_ms']:.3f} ms, p99 {co['p99_ms']:.3f} ms, "
        f"max {co['max_ms']:.3f} ms"
    )
    (args.out / "bench_cosim.json").write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
