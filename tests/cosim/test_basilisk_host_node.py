"""The ``basilisk_host`` node in lockstep with the ``damper`` node over ROS 2."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")

# The node tests' harness lives in tests/nodes (not a package): put it on the path.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "nodes"))

from basilisk_support import require_basilisk
from nutation_msgs.msg import BodyMotion, SliderState
from rclpy.parameter import Parameter
from ros_harness import Collector, RosHarness
from sensor_msgs.msg import Imu

from nutation_sim.config.shipped import spin_table
from nutation_sim.core import InitialState
from nutation_sim.hosts.basilisk import cosimulate_basilisk
from nutation_sim.nodes._common import STATE_QOS, time_seconds

pytestmark = pytest.mark.ros


@pytest.fixture(autouse=True)
def _basilisk() -> None:
    require_basilisk()


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


def _params(values: dict[str, object]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def test_lockstep_over_ros_is_the_ros_free_loop(ros: RosHarness) -> None:
    from nutation_sim.nodes.basilisk_host import BasiliskHostNode
    from nutation_sim.nodes.damper import DamperNode

    params, _ = spin_table(body_mass=20.0)
    duration, r0, n = 1.0, 0.3, 1000
    host = ros.add(
        BasiliskHostNode(
            context=ros.context,
            parameter_overrides=_params({"duration": duration, "initial.r": r0, "body.mass": 20.0}),
        )
    )
    ros.add(DamperNode(context=ros.context))
    probe = ros.node("probe")
    motion = Collector(ros, probe, BodyMotion, "body_motion", STATE_QOS)
    imu = Collector(ros, probe, Imu, "imu", STATE_QOS)
    states = Collector(ros, probe, SliderState, "slider_state", STATE_QOS)
    for collector in (motion, imu, states):
        ros.wait_matched(collector.sub)
    ros.spin_until(lambda: host.lockstep.finished, timeout=300.0, what="the lockstep run")
    ros.spin_until(lambda: len(imu.messages) >= n + 1, timeout=10.0, what="every imu sample")
    counters = host.lockstep.counters
    assert counters.steps == n
    assert counters.held_steps == 0 and counters.rejected_wrenches == 0
    assert [m.sequence for m in motion.messages] == list(range(n))
    t = np.array([time_seconds(m.header.stamp) for m in imu.messages])
    w = np.array(
        [[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in imu.messages]
    )
    # Over ROS 2 the lockstep computes exactly what the ROS-free loop does.
    ref = cosimulate_basilisk(params, InitialState(r=r0), duration=duration, step=1e-3)
    np.testing.assert_allclose(t, ref.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(w[:, 0], ref.p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, 1], ref.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, 2], ref.r, rtol=0, atol=1e-12)
    y = np.array([m.position for m in states.messages])
    assert y.size >= n
    np.testing.assert_allclose(y[:n], ref.y[1 : n + 1], rtol=0, atol=1e-12)


def test_bad_parameters_end_the_node_with_a_one_line_error() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "nutation_sim.nodes.basilisk_host", "--ros-args", "-p", "step:=2.5"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "step" in proc.stderr
    assert "Traceback" not in proc.stderr
