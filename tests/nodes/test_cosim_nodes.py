"""The co-simulation over ROS 2: the built-in ``host`` and the ``damper`` in lockstep,
and the damper's and the host's answers to bad input."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nutation_msgs.msg import BodyMotion, SliderState
from nutation_msgs.srv import ApplyImpulse
from rclpy.parameter import Parameter
from ros_harness import Collector, RosHarness
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from nutation_sim.config.shipped import spin_table
from nutation_sim.core import simulate
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.nodes._common import STATE_QOS, time_msg, time_seconds
from nutation_sim.nodes.damper import DamperNode
from nutation_sim.nodes.host import HostNode
from nutation_sim.report.comparison import compare_telemetry

TABLE, TABLE_INITIAL = spin_table()  # config/spin_table.yaml, free, M = 20 kg


def _params(values: dict[str, object]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def _host(ros: RosHarness, **values: object) -> HostNode:
    return ros.add(HostNode(context=ros.context, parameter_overrides=_params(values)))


def _damper(ros: RosHarness, **values: object) -> DamperNode:
    return ros.add(DamperNode(context=ros.context, parameter_overrides=_params(values)))


def _telemetry(imu: list[Imu], states: list[SliderState]) -> Telemetry:
    t = np.array([time_seconds(m.header.stamp) for m in imu])
    w = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in imu])
    quat = np.array(
        [[m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w] for m in imu]
    )
    return Telemetry(t=t, p=w[:, 0], q=w[:, 1], r=w[:, 2], quaternion=quat)


def test_lockstep_with_the_builtin_host_matches_the_coupled_free_model(ros: RosHarness) -> None:
    duration = 4.0
    host = _host(ros, duration=duration, **{"initial.r": 0.3})
    _damper(ros)
    probe = ros.node("probe")
    imu = Collector(ros, probe, Imu, "imu", STATE_QOS)
    states = Collector(ros, probe, SliderState, "slider_state", STATE_QOS)
    ros.wait_matched(imu.sub)
    ros.wait_matched(states.sub)
    ros.spin_until(lambda: host.lockstep.finished, timeout=300.0, what="the lockstep run")
    ros.spin_until(lambda: len(imu.messages) >= 4001, timeout=10.0, what="every imu sample")
    counters = host.lockstep.counters
    assert counters.steps == 4000
    assert counters.held_steps == 0 and counters.rejected_wrenches == 0
    tel = _telemetry(imu.messages, states.messages)
    assert np.allclose(np.diff(tel.t), 1e-3, atol=2e-9)
    comparison = compare_telemetry(tel, TABLE, "coupled", impulse_times=[])
    ref = simulate(TABLE, "coupled", TABLE_INITIAL, duration=duration, rate=1000.0)
    ref_fit = compare_telemetry(ref, TABLE, "coupled", impulse_times=[])
    t_hat, t_ref = comparison.fit.t_hat, ref_fit.fit.t_hat
    assert t_hat is not None and t_ref is not None
    assert abs(t_hat - t_ref) / t_ref < 0.01
    assert comparison.analytic.t_hat is not None
    assert abs(t_hat - comparison.analytic.t_hat) / comparison.analytic.t_hat < 0.01
    # The rates match the monolithic run sample by sample (coupling error ~1e-5).
    assert np.max(np.abs(tel.r - ref.r)) < 1e-4
    # |H| about the system's centre of mass: drift bounded (measured ~3e-10).
    from nutation_sim.core.cosim import system_angular_momentum
    from nutation_sim.core.effector import SliderConfig

    cfg = SliderConfig.from_parameters(TABLE)
    last = states.messages[-1]
    h0 = np.linalg.norm(system_angular_momentum(TABLE, cfg, (TABLE.spin_rate, 0.0, 0.3), 0.0, 0.0))
    w = (tel.p[-1], tel.q[-1], tel.r[-1])
    h1 = np.linalg.norm(system_angular_momentum(TABLE, cfg, w, last.position, last.velocity))
    assert abs(h1 - h0) / h0 < 1e-7
    assert all(s.status == 0 for s in states.messages)


def _motion(t: float, k: int, w: tuple[float, float, float] = (18.85, 0.0, 0.3)) -> BodyMotion:
    msg = BodyMotion()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = "body"
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = w
    msg.orientation.w = 1.0
    msg.step = 1e-3
    msg.sequence = k
    return msg


@dataclass
class _FakeHost:
    """A probe node in the host's place: publishes body_motion, collects the answers."""

    node: Any
    motion: Any
    wrenches: Collector
    states: Collector


def _fake_host(ros: RosHarness) -> _FakeHost:
    probe = ros.node("probe")
    host = _FakeHost(
        node=probe,
        motion=probe.create_publisher(BodyMotion, "body_motion", STATE_QOS),
        wrenches=Collector(ros, probe, WrenchStamped, "damper_wrench", STATE_QOS),
        states=Collector(ros, probe, SliderState, "slider_state", STATE_QOS),
    )
    ros.wait_matched(host.motion)
    ros.wait_matched(host.wrenches.sub)
    ros.wait_matched(host.states.sub)
    return host


def test_damper_rejects_bad_input_bridges_gaps_and_resets(ros: RosHarness) -> None:
    damper = _damper(ros)
    fake = _fake_host(ros)
    pub, wrenches, states = fake.motion, fake.wrenches, fake.states
    for k in range(3):
        pub.publish(_motion(k * 1e-3, k))
    wrenches.wait_for(3)
    bad = _motion(3e-3, 3, (math.nan, 0.0, 0.3))
    pub.publish(bad)
    states.wait_for(4)
    s = states.messages[3]
    assert s.status & SliderState.STATUS_INPUT_REJECTED and s.rejected_count == 1
    w = wrenches.messages[3].wrench
    # Answered (so the host goes on) with the last good wrench, never NaN.
    assert time_seconds(wrenches.messages[3].header.stamp) == pytest.approx(3e-3)
    assert all(math.isfinite(v) for v in (w.force.x, w.force.y, w.force.z, w.torque.z))
    assert w.torque.z == wrenches.messages[2].wrench.torque.z
    pub.publish(_motion(6e-3, 6))  # steps 3 to 5 missing: bridged
    states.wait_for(5)
    s = states.messages[4]
    assert s.status & SliderState.STATUS_HOST_HELD and s.held_count == 1
    assert time_seconds(s.header.stamp) == pytest.approx(7e-3)
    pub.publish(_motion(0.0, 0))  # time jumps back: reset
    states.wait_for(6)
    s = states.messages[5]
    assert s.status & SliderState.STATUS_RESET and s.reset_count == 1
    assert damper.effector.t == pytest.approx(1e-3)
    for m in states.messages:
        assert math.isfinite(m.position) and math.isfinite(m.velocity)


def test_host_holds_the_wrench_when_the_damper_is_silent(ros: RosHarness) -> None:
    # A "damper" that is matched but never answers: every step times out, the host
    # holds the last wrench, counts it, and goes on.
    host = _host(ros, duration=0.005, wrench_timeout=0.05)
    silent = ros.node("silent")
    silent.create_publisher(WrenchStamped, "damper_wrench", STATE_QOS)
    motions = Collector(ros, silent, BodyMotion, "body_motion", STATE_QOS)
    ros.wait_matched(motions.sub)
    ros.spin_until(lambda: host.lockstep.finished, timeout=30.0, what="the host's end")
    assert host.lockstep.counters.held_steps == 5
    assert [m.sequence for m in motions.wait_for(5)][:5] == [0, 1, 2, 3, 4]


def test_host_rejects_a_non_finite_wrench_and_resets(ros: RosHarness) -> None:
    host = _host(ros, wrench_timeout=0.2)
    fake = ros.node("fake")
    wrench_pub = fake.create_publisher(WrenchStamped, "damper_wrench", STATE_QOS)
    motions = Collector(ros, fake, BodyMotion, "body_motion", STATE_QOS)
    ros.wait_matched(motions.sub)
    first = motions.wait_for(1)[0]
    bad = WrenchStamped()
    bad.header.stamp = first.header.stamp
    bad.wrench.torque.z = math.inf
    wrench_pub.publish(bad)
    ros.spin_until(lambda: host.lockstep.counters.rejected_wrenches == 1, what="rejection")
    good = WrenchStamped()
    good.header.stamp = first.header.stamp
    wrench_pub.publish(good)
    motions.wait_for(2)
    assert motions.messages[1].sequence == 1
    # An angular impulse lands at the next step boundary (step 1 is out already).
    impulse = fake.create_client(ApplyImpulse, "apply_impulse")
    request = ApplyImpulse.Request()
    request.impulse.z = 0.04  # r jumps by 0.04 / Iy = 0.1 rad/s
    reply = ros.call(impulse, request)
    assert reply.success and reply.time == pytest.approx(2e-3)
    r_before = host.lockstep.plant.omega[2]
    answer = WrenchStamped()
    answer.header.stamp = motions.messages[1].header.stamp
    wrench_pub.publish(answer)
    motions.wait_for(3)
    assert host.lockstep.plant.omega[2] - r_before == pytest.approx(0.1, abs=1e-3)
    bad_request = ApplyImpulse.Request()
    bad_request.impulse.x = math.nan
    assert not ros.call(impulse, bad_request).success
    assert all(math.isfinite(host.lockstep.plant.omega[i]) for i in range(3))
    reset = fake.create_client(Trigger, "reset")
    assert ros.call(reset, Trigger.Request()).success
    ros.spin_until(lambda: any(m.sequence == 0 for m in motions.messages[3:]), what="step 0 again")


def test_damper_applies_a_slider_impulse_at_the_next_step_boundary(ros: RosHarness) -> None:
    from nutation_msgs.srv import ApplySliderImpulse

    from nutation_sim.core.effector import BodyMotionSample, RailEffector, SliderConfig

    _damper(ros, max_impulse=0.5)
    fake = _fake_host(ros)
    pub, wrenches, states = fake.motion, fake.wrenches, fake.states
    kick = fake.node.create_client(ApplySliderImpulse, "apply_slider_impulse")
    for k in range(2):
        pub.publish(_motion(k * 1e-3, k))
    states.wait_for(2)
    # Refused with the reason, nothing scheduled: non-finite, then over max_impulse.
    for impulse, why in ((math.nan, "finite"), (0.6, "max_impulse")):
        refused = ros.call(kick, ApplySliderImpulse.Request(impulse=impulse, time=0.0))
        assert not refused.success and why in refused.message
    # Due now (time 0): applied at the next boundary, t = 2 ms, where the slider is.
    reply = ros.call(kick, ApplySliderImpulse.Request(impulse=0.012, time=0.0))
    assert reply.success and reply.time == pytest.approx(2e-3)
    for k in range(2, 4):
        pub.publish(_motion(k * 1e-3, k))
    states.wait_for(4)
    wrenches.wait_for(4)
    # The same exchange in process: RailEffector.apply_impulse at t = 2 ms, its
    # reaction on the body spread over that step's answer.
    ref = RailEffector(SliderConfig.from_parameters(TABLE), "predictor")
    for k in range(4):
        m = _motion(k * 1e-3, k)
        w = m.angular_velocity
        sample = BodyMotionSample(k * 1e-3, (w.x, w.y, w.z), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1e-3)
        reaction = ref.apply_impulse(0.012) if k == 2 else None
        answer = ref.answer(sample)
        if reaction is not None:
            answer = answer.plus(reaction, 1e3)
            assert reaction.force[1] == pytest.approx(-0.012)  # -P e, e = +y
        got = wrenches.messages[k].wrench
        np.testing.assert_allclose(
            (got.force.x, got.force.y, got.force.z, got.torque.x, got.torque.y, got.torque.z),
            (*answer.force, *answer.torque),
            rtol=0,
            atol=1e-12,
        )
        assert states.messages[k].velocity == pytest.approx(ref.y_dot, abs=1e-15)
    # The kick shows: y' jumped by P / m = 0.05 m/s within step 2.
    assert states.messages[2].velocity - states.messages[1].velocity > 0.04
