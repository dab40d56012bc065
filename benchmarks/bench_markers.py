"""Benchmark: what the ``visualization`` markers cost the dynamics node.

The node runs as fast as it can (``time_scale 0``), publishing DamperState and Imu
every output step to a subscriber of every topic in another process, with the
markers at their default rate (``visualization.rate`` 20 Hz of the wall clock, a
5 s trace) and without (rate 0), alternating, in the same run; at the node's
default publish rate (100 Hz: 501 trace points per message) and at 1 kHz (the
trace thinned to 1000 points).

The figures are output steps per CPU second of the node's process (its DDS
threads included), which other processes on a loaded machine disturb far less
than steps per wall second (kept in the JSON): the ratio on / off, the median over
the pairs, with the markers actually sent per second (a starved timer sends fewer
than 20). As a cross-check free of that noise, one MarkerArray's CPU time is also
timed directly (200 calls of the output's timer callback on a full trace) and
turned into the ratio at exactly 20 Hz, 1 - 20 Hz x that time. Target: the
measured ratio above 0.9 (markers cost under 10 %).

    python benchmarks/bench_markers.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from nutation_sim.nodes.dynamics import DynamicsNode

ROOT = Path(__file__).resolve().parent.parent
TARGET = 0.9  # markers on / off, steps per CPU second
RATE = 20.0  # visualization.rate, the default [Hz]

# A subscriber in its own process takes every topic the node publishes.
SUBSCRIBER = textwrap.dedent(
    """
    import sys, time, rclpy
    from nutation_msgs.msg import DamperState
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    from visualization_msgs.msg import MarkerArray
    rclpy.init()
    node = rclpy.create_node("bench_markers_subscriber")
    counts = {"damper_state": 0, "imu": 0, "visualization": 0}
    def counter(name):
        def count(_msg):
            counts[name] += 1
        return count
    node.create_subscription(DamperState, "damper_state", counter("damper_state"), 1000)
    node.create_subscription(Imu, "imu", counter("imu"), qos_profile_sensor_data)
    node.create_subscription(MarkerArray, "visualization", counter("visualization"), 10)
    print("ready", flush=True)
    while sys.stdin.readline().strip() != "stop":
        pass
    """
)


@dataclass(frozen=True)
class Run:
    """One run of the node: output steps, wall and CPU time of this process [s],
    MarkerArray messages sent."""

    steps: int
    wall: float
    cpu: float
    markers: int

    @property
    def per_cpu_second(self) -> float:
        return self.steps / self.cpu


def node_run(rate: float, publish_rate: float, wall_seconds: float) -> Run:
    """The node at ``time_scale`` 0 for ``wall_seconds``, markers at ``rate`` [Hz]."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = DynamicsNode(
        context=context,
        parameter_overrides=[
            Parameter("publish_rate", value=publish_rate),
            Parameter("time_scale", value=0.0),
            Parameter("initial.r", value=0.3),
            Parameter("visualization.rate", value=rate),
        ],
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 20.0
    publisher = node._markers.publisher
    while node._state_pub.get_subscription_count() == 0 or (
        publisher is not None and publisher.get_subscription_count() == 0
    ):
        if time.monotonic() > deadline:
            raise RuntimeError("the subscriber did not match")
        executor.spin_once(timeout_sec=0.01)
    node._do_reset()
    start, cpu0, steps0 = time.monotonic(), time.process_time(), node._step
    sent0 = node._markers.published
    while time.monotonic() - start < wall_seconds:
        executor.spin_once(timeout_sec=0.001)
    run = Run(
        node._step - steps0,
        time.monotonic() - start,
        time.process_time() - cpu0,
        node._markers.published - sent0,
    )
    executor.remove_node(node)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    if rate > 0 and run.markers == 0:
        raise RuntimeError(f"markers on, but none sent in {run.wall:.1f} s")
    return run


def direct_cost(publish_rate: float, messages: int) -> float:
    """CPU time [s] of one MarkerArray (scene, fill and publish), timed over
    ``messages`` calls of the output's timer callback once the trace is full."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = DynamicsNode(
        context=context,
        parameter_overrides=[
            Parameter("publish_rate", value=publish_rate),
            Parameter("time_scale", value=0.0),
            Parameter("initial.r", value=0.3),
        ],
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    while node._run.now < 6.0:  # more than the 5 s exposure
        executor.spin_once(timeout_sec=0.001)
    markers = node._markers
    markers._on_timer()
    cpu0 = time.process_time()
    for _ in range(messages):
        markers._on_timer()
    per_message = (time.process_time() - cpu0) / messages
    executor.remove_node(node)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return per_message


def cost(off: list[Run], on: list[Run]) -> dict[str, float]:
    """Medians of the paired runs: steps per CPU and per wall second, the markers
    actually sent per wall second [Hz], and the ratio on / off of steps per CPU
    second (per pair, then the median)."""
    return {
        "steps_per_cpu_s_off": statistics.median(r.per_cpu_second for r in off),
        "steps_per_cpu_s_on": statistics.median(r.per_cpu_second for r in on),
        "steps_per_wall_s_off": statistics.median(r.steps / r.wall for r in off),
        "steps_per_wall_s_on": statistics.median(r.steps / r.wall for r in on),
        "markers_per_s": statistics.median(r.markers / r.wall for r in on),
        "ratio_measured": statistics.median(
            a.per_cpu_second / b.per_cpu_second for a, b in zip(on, off, strict=True)
        ),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "benchmarks")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(51 + os.getpid() % 50))
    wall = 1.5 if args.quick else 3.0
    rounds = 2 if args.quick else 6
    subscriber = subprocess.Popen(
        [sys.executable, "-c", SUBSCRIBER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert subscriber.stdin is not None and subscriber.stdout is not None
    subscriber.stdout.readline()  # "ready"
    results: dict[str, object] = {"target_ratio": TARGET, "rates": {}}
    print(
        f"{'publish Hz':>10s} {'off steps/cpu-s':>15s} {'on steps/cpu-s':>14s} "
        f"{'markers/s':>9s} {'on/off':>7s} {'ms/marker direct':>16s} {'at 20 Hz direct':>15s}"
    )
    ok = True
    try:
        node_run(20.0, 100.0, 0.5 * wall)  # warm-up: imports, discovery
        for publish_rate in (100.0, 1000.0):
            off: list[Run] = []
            on: list[Run] = []
            for _ in range(rounds):  # alternating, so drifts in machine load hit both
                off.append(node_run(0.0, publish_rate, wall))
                on.append(node_run(RATE, publish_rate, wall))
            c = cost(off, on)
            c["cpu_per_marker_direct_s"] = direct_cost(publish_rate, 200)
            c["ratio_at_rate_direct"] = 1.0 - RATE * c["cpu_per_marker_direct_s"]
            results["rates"][str(publish_rate)] = c  # type: ignore[index]
            ok = ok and c["ratio_measured"] >= TARGET
            print(
                f"{publish_rate:10.0f} {c['steps_per_cpu_s_off']:15.0f} "
                f"{c['steps_per_cpu_s_on']:14.0f} {c['markers_per_s']:9.1f} "
                f"{c['ratio_measured']:7.3f} {1e3 * c['cpu_per_marker_direct_s']:16.3f} "
                f"{c['ratio_at_rate_direct']:15.3f}"
            )
    finally:
        subscriber.stdin.write("stop\n")
        subscriber.stdin.close()
        subscriber.wait(timeout=30)
    print(f"\nmarkers at 20 Hz cost {'under' if ok else 'MORE than'} 10 % of the node's steps/s")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "markers.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
