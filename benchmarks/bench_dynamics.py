"""Benchmark of the dynamics node against the bare core integrator, in one run.

1. Real-time factor (simulated seconds per wall second) at 1 kHz output:
   the bare ``Simulator.advance`` loop, and the node with ``time_scale 0``
   publishing DamperState and Imu to a subscriber in another process. The ratio
   node/core is the cost of being a ROS node.
2. The highest publish rate the node sustains in real time (time_scale 1) without
   falling behind: the largest rate at which the subscriber receives at least 99 %
   of the expected messages and the node's backlog stays within a few steps.

    python benchmarks/bench_dynamics.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import Simulator
from nutation_sim.nodes.dynamics import DynamicsNode

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "ros_ws" / "src" / "nutation_sim" / "config" / "spin_table.yaml"

# A subscriber in its own process counts DamperState messages and their stamps.
COUNTER = textwrap.dedent(
    """
    import sys, time, rclpy
    from nutation_msgs.msg import DamperState
    rclpy.init()
    node = rclpy.create_node("bench_counter")
    stamps = []
    node.create_subscription(DamperState, "damper_state",
        lambda m: stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec), 10000)
    print("ready", flush=True)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    print(len(stamps), (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0, flush=True)
    """
)


def core_rtf(model: str, rate: float, sim_seconds: float) -> float:
    params, _, initial = load_parameters(CONFIG)
    sim = Simulator(params, model=model, initial=initial)
    dt = 1.0 / rate
    n = int(sim_seconds * rate)
    start = time.perf_counter()
    for k in range(1, n + 1):
        sim.advance(k * dt)
        sim.derived()  # the node computes this for every message too
    return sim_seconds / (time.perf_counter() - start)


def node_run(
    model: str, rate: float, time_scale: float, wall_seconds: float
) -> tuple[float, int, float, int]:
    """Run the node for wall_seconds with a subscriber in another process.

    Returns (simulated seconds per wall second, messages received by the
    subscriber, simulated time they span [s], largest backlog in steps)."""
    counter = subprocess.Popen(
        [sys.executable, "-c", COUNTER, str(wall_seconds + 4.0)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert counter.stdout is not None
    counter.stdout.readline()  # "ready"
    context = rclpy.Context()
    rclpy.init(context=context)
    node = DynamicsNode(
        context=context,
        parameter_overrides=[
            Parameter("model", value=model),
            Parameter("publish_rate", value=rate),
            Parameter("time_scale", value=time_scale),
        ],
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    # Discovery: wait for the counter's subscription, not a fixed time.
    deadline = time.monotonic() + 20.0
    while node._state_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    node._do_reset()
    start = time.monotonic()
    while time.monotonic() - start < wall_seconds:
        executor.spin_once(timeout_sec=0.001)
    wall = time.monotonic() - start
    sim = node._run.now
    backlog = node._time.steps_behind_max
    executor.remove_node(node)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    out, _ = counter.communicate(timeout=30)
    received, span = out.split()[-2:]
    return sim / wall, int(received), float(span), backlog


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "benchmarks")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(51 + os.getpid() % 50))
    sim_seconds = 5.0 if args.quick else 20.0
    wall = 2.0 if args.quick else 5.0
    results: dict[str, object] = {"rtf": {}, "max_sustained_rate": {}}
    print(f"{'model':8s} {'core RTF':>10s} {'node RTF':>10s} {'node/core':>10s}")
    for model in ("paper", "coupled"):
        core = core_rtf(model, 1000.0, sim_seconds)
        node, received, span, _ = node_run(model, 1000.0, 0.0, wall)
        results["rtf"][model] = {  # type: ignore[index]
            "core": core,
            "node": node,
            "ratio": node / core,
            "received_per_sim_second": received / max(span, 1e-9),
        }
        print(f"{model:8s} {core:10.1f} {node:10.1f} {node / core:10.3f}")

    rates = (
        [100.0, 500.0, 1000.0, 2000.0]
        if args.quick
        else [100.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0]
    )
    print(
        f"\n{'rate Hz':>8s} {'received':>9s} {'expected':>9s} {'backlog':>8s} {'RTF':>6s} sustained"
    )
    best = 0.0
    table = []
    for rate in rates:
        rtf, received, span, backlog = node_run("paper", rate, 1.0, wall)
        expected = span * rate + 1
        # Kept up: the subscriber got >= 99 % of what the node should have sent,
        # simulation time kept pace with the wall clock, and no hiccup left the node
        # more than 50 ms of simulation time behind.
        ok = received >= 0.99 * expected and rtf > 0.98 and backlog <= max(1, 0.05 * rate)
        table.append({"rate": rate, "received": received, "rtf": rtf, "backlog": backlog, "ok": ok})
        print(f"{rate:8.0f} {received:9d} {expected:9.0f} {backlog:8d} {rtf:6.3f} {ok}")
        if ok:
            best = rate
        else:
            break
    results["max_sustained_rate"] = {"rate": best, "runs": table}
    print(f"\nhighest sustained publish rate: {best:g} Hz")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "dynamics.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
