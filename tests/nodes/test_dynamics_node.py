"""The dynamics node through ROS 2: rates, clocks, namespaces, services, parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nutation_msgs.msg import DamperState, DecayPrediction
from nutation_msgs.srv import ApplyImpulse, PredictDecay
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from ros_harness import Collector, RosHarness
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from nutation_sim.core.analytic import damping_time
from nutation_sim.core.params import DamperParameters
from nutation_sim.nodes._common import time_msg, time_seconds
from nutation_sim.nodes.dynamics import DynamicsNode

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def make_dynamics(ros: RosHarness, namespace: str = "", **overrides: object) -> DynamicsNode:
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return ros.add(
        DynamicsNode(context=ros.context, namespace=namespace, parameter_overrides=params)
    )


def stamps(messages: list) -> np.ndarray:
    return np.array([time_seconds(m.header.stamp) for m in messages])


def test_publish_rate_is_exact_in_simulation_time(ros: RosHarness) -> None:
    # time_scale 4 (800 messages/s) lets the probe, on the same executor, take every one.
    make_dynamics(ros, publish_rate=200.0, time_scale=4.0, clock_mode="publish")
    probe = ros.node("probe")
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    imu = Collector(ros, probe, Imu, "imu", qos_profile_sensor_data)
    ros.wait_matched(states.sub)
    msgs = states.wait_for(400)
    t = stamps(msgs)
    steps = np.diff(t)
    # Stamps are simulation time: consecutive messages exactly 1/rate apart
    # (to the nanosecond rounding of builtin_interfaces/Time).
    assert np.allclose(steps, 1.0 / 200.0, atol=2e-9), steps[:10]
    imu.wait_for(10)
    i = imu.messages[-1]
    assert i.header.frame_id == "body"
    assert i.angular_velocity.x == pytest.approx(msgs[0].p, rel=1e-6)  # no noise configured
    assert i.angular_velocity_covariance[0] > 0.0  # REP 145: known
    assert i.orientation_covariance[0] > 0.0
    assert i.linear_acceleration_covariance[0] == -1.0  # REP 145: not provided
    m = msgs[-1]
    for v in (m.p, m.q, m.r, m.y, m.y_dot, m.energy, m.angular_momentum, m.nutation_angle):
        assert math.isfinite(v)


def test_wall_clock_pacing_follows_time_scale(ros: RosHarness) -> None:
    make_dynamics(ros, publish_rate=100.0, time_scale=2.0)
    probe = ros.node("probe")
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(states.sub)
    states.wait_for(5)
    first = (len(states.messages), time_seconds(states.messages[-1].header.stamp))
    import time as _time

    w0 = _time.monotonic()
    ros.spin_for(1.5)
    wall = _time.monotonic() - w0
    sim = time_seconds(states.messages[-1].header.stamp) - first[1]
    # 2 s of simulation per wall second, within the pacing tolerance of a loaded machine.
    assert 1.5 < sim / wall < 2.5, (sim, wall)
    assert len(states.messages) - first[0] == pytest.approx(sim * 100.0, abs=2)


def test_lockstep_with_external_clock(ros: RosHarness) -> None:
    make_dynamics(ros, clock_mode="external", publish_rate=50.0)
    probe = ros.node("clock_source")
    clock_pub = probe.create_publisher(Clock, "/clock", 100)
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(clock_pub)
    ros.wait_matched(states.sub)
    # Irregular ticks, as a simulator or a bag replay would send them.
    ticks = 1000.0 + np.cumsum([0.0, 0.01, 0.013, 0.002, 0.05, 0.0005, 0.1, 0.02])
    for k, tick in enumerate(ticks):
        clock_pub.publish(Clock(clock=time_msg(float(tick))))
        states.wait_for(k + 1)
    got = stamps(states.messages)
    assert got.shape == ticks.shape
    assert np.allclose(got, ticks, atol=1e-9)


def test_two_namespaced_instances_do_not_cross_talk(ros: RosHarness) -> None:
    make_dynamics(ros, "sc_a", time_scale=0.0, spin_rate=10.0)
    make_dynamics(ros, "sc_b", time_scale=0.0, spin_rate=20.0)
    probe = ros.node("probe")
    a = Collector(ros, probe, DamperState, "/sc_a/damper_state", 1000)
    b = Collector(ros, probe, DamperState, "/sc_b/damper_state", 1000)
    ros.wait_matched(a.sub)
    ros.wait_matched(b.sub)
    a.wait_for(50)
    b.wait_for(50)
    assert {round(m.p, 9) for m in a.messages} == {10.0}
    assert {round(m.p, 9) for m in b.messages} == {20.0}
    assert probe.count_publishers("/sc_a/damper_state") == 1
    assert probe.count_publishers("/damper_state") == 0


def test_impulse_changes_rates_and_reset_restores(ros: RosHarness) -> None:
    node = make_dynamics(ros, time_scale=5.0, clock_mode="publish")
    probe = ros.node("probe")
    impulse = probe.create_client(ApplyImpulse, "apply_impulse")
    reset = probe.create_client(Trigger, "reset")
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(states.sub)
    states.wait_for(10)
    iy = node.get_parameter("inertia.transverse").value
    req = ApplyImpulse.Request()
    req.impulse.z = 0.01  # [N m s]
    before = states.messages[-1]
    reply = ros.call(impulse, req)
    assert reply.success, reply.message
    # Just after the impulse, r has jumped by about impulse / Iy (the slider adds a
    # little inertia in the coupled model; the paper model is exact).
    assert reply.angular_velocity.z == pytest.approx(before.r + 0.01 / iy, abs=0.3 * 0.01 / iy)
    # The nutation the impulse started shows up in the published states.
    ros.spin_until(
        lambda: any(abs(m.r) > 0.5 * 0.01 / iy for m in states.messages),
        what="the impulse's nutation in damper_state",
    )

    bad = ApplyImpulse.Request()
    bad.impulse.x = math.nan
    reply = ros.call(impulse, bad)
    assert not reply.success and "finite" in reply.message

    reply = ros.call(reset, Trigger.Request())
    assert reply.success
    n = len(states.messages)

    def restarted() -> list:
        return [m for m in states.messages[n:] if time_seconds(m.header.stamp) < 0.05]

    ros.spin_until(lambda: len(restarted()) >= 3, what="states with a restarted clock")
    after = restarted()
    assert all(abs(m.r) < 1e-9 and abs(m.q) < 1e-9 for m in after)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("slider.mass", math.nan),
        ("slider.mass", math.inf),
        ("slider.mass", -1.0),
        ("slider.mass", "heavy"),
        ("slider.damping", -0.1),
        ("inertia.spin", math.nan),
        ("time_scale", -1.0),
        ("publish_rate", 10.0),  # read-only: needs a restart
        ("model", "coupled"),  # read-only
    ],
)
def test_bad_parameters_are_rejected_and_old_value_kept(
    ros: RosHarness, name: str, value: object
) -> None:
    node = make_dynamics(ros, time_scale=0.0)
    old = node.get_parameter(name).value
    results = node.set_parameters([Parameter(name, value=value)])
    assert not results[0].successful
    assert results[0].reason
    assert node.get_parameter(name).value == old
    probe = ros.node("probe")
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(states.sub)
    states.wait_for(5)  # still running


def test_inconsistent_parameters_rejected_with_reason(ros: RosHarness) -> None:
    node = make_dynamics(ros, time_scale=0.0)
    # Ix = 0.9 > Iy + Iz = 0.8 kg m^2: no rigid body has these inertias.
    results = node.set_parameters([Parameter("inertia.spin", value=0.9)])
    assert not results[0].successful
    assert "inertia" in results[0].reason.lower() or "sigma" in results[0].reason.lower()
    assert node.get_parameter("inertia.spin").value == pytest.approx(0.48)


def test_parameter_change_republishes_prediction(ros: RosHarness) -> None:
    node = make_dynamics(ros, time_scale=0.0)
    probe = ros.node("probe")
    preds = Collector(ros, probe, DecayPrediction, "decay_prediction", LATCHED)
    first = preds.wait_for(1)[0]
    assert first.stable and first.has_t_hat and first.t_hat > 0
    assert len(first.roots_real) == 4
    result = node.set_parameters([Parameter("slider.damping", value=0.3)])
    assert result[0].successful, result[0].reason
    preds.wait_for(2)
    latest = preds.messages[-1]
    assert latest.parameters.slider_damping == pytest.approx(0.3)
    # The republished t_hat is the core's prediction for the new parameters (the
    # old ones with only the damping changed), not merely a different number.
    before = DamperParameters.from_message_fields(
        {
            name: getattr(first.parameters, name)
            for name in first.parameters.get_fields_and_field_types()
        }
    )
    expected = damping_time(before.replace(slider_damping=0.3), "paper")
    assert expected is not None and expected != pytest.approx(first.t_hat, rel=1e-3)
    assert latest.t_hat == pytest.approx(expected, rel=1e-9)


def test_predict_service(ros: RosHarness) -> None:
    make_dynamics(ros, time_scale=0.0)
    probe = ros.node("probe")
    preds = Collector(ros, probe, DecayPrediction, "decay_prediction", LATCHED)
    latched = preds.wait_for(1)[0]
    client = probe.create_client(PredictDecay, "predict_decay")
    req = PredictDecay.Request(parameters=latched.parameters, model=0, initial_r=0.1)
    reply = ros.call(client, req)
    assert reply.success, reply.message
    assert reply.prediction.t_hat == pytest.approx(latched.t_hat, rel=1e-9)
    assert reply.prediction.y_max_approx > 0
    req.parameters.slider_mass = -1.0
    reply = ros.call(client, req)
    assert not reply.success and "slider_mass" in reply.message


def test_non_finite_torque_rejected_and_flagged(ros: RosHarness) -> None:
    # The flag rides on one message: a moderate rate lets the probe take them all.
    make_dynamics(ros, time_scale=4.0, clock_mode="publish")
    probe = ros.node("probe")
    torque = probe.create_publisher(WrenchStamped, "external_torque", 10)
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(torque)
    ros.wait_matched(states.sub)
    bad = WrenchStamped()
    bad.wrench.torque.y = math.inf
    torque.publish(bad)
    ros.spin_until(
        lambda: any(m.status & DamperState.STATUS_INPUT_REJECTED for m in states.messages),
        what="INPUT_REJECTED status",
    )
    good = WrenchStamped()
    good.wrench.torque.z = 0.05
    torque.publish(good)
    ros.spin_until(
        lambda: any(m.status & DamperState.STATUS_TORQUE_ACTIVE for m in states.messages),
        what="TORQUE_ACTIVE status",
    )
    active = [m for m in states.messages if m.status & DamperState.STATUS_TORQUE_ACTIVE]
    assert active[0].external_torque.z == pytest.approx(0.05)
    assert all(math.isfinite(m.r) for m in states.messages)


def test_node_defaults_equal_spin_table_config(ros: RosHarness, repo_root) -> None:
    from nutation_sim.config.paramfile import load_parameter_file

    config = load_parameter_file(
        repo_root / "ros_ws/src/nutation_sim/config/spin_table.yaml", "dynamics"
    )
    node = make_dynamics(ros, time_scale=0.0)
    for name, value in config.items():
        if node.has_parameter(name) and not name.startswith("initial."):
            assert node.get_parameter(name).value == pytest.approx(value), name


def test_scheduled_impulse_lands_exactly_at_its_time(ros: RosHarness) -> None:
    node = make_dynamics(ros, time_scale=4.0, clock_mode="publish", paused=True)
    probe = ros.node("probe")
    impulse = probe.create_client(ApplyImpulse, "apply_impulse")
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(states.sub)
    iy = node.get_parameter("inertia.transverse").value
    req = ApplyImpulse.Request(time=0.5)
    req.impulse.z = 0.02  # [N m s]
    reply = ros.call(impulse, req)
    assert reply.success and reply.time == pytest.approx(0.5), reply.message
    assert not states.messages, "a paused node published"
    assert node.set_parameters([Parameter("paused", value=False)])[0].successful
    ros.spin_until(
        lambda: any(time_seconds(m.header.stamp) > 0.6 for m in states.messages),
        what="states past t = 0.6 s",
    )
    before = [m for m in states.messages if time_seconds(m.header.stamp) < 0.5 - 1e-9]
    at = [m for m in states.messages if abs(time_seconds(m.header.stamp) - 0.5) < 1e-9]
    assert before and at
    assert all(m.r == 0.0 and m.q == 0.0 for m in before)
    # Applied at exactly t = 0.5 s: the state stamped 0.5 s carries the jump.
    assert at[0].r == pytest.approx(0.02 / iy, rel=1e-6)


def test_time_waits_for_subscribers_to_match(ros: RosHarness) -> None:
    node = make_dynamics(ros, time_scale=4.0, clock_mode="publish", wait_for_subscribers=2)
    step = 1.0 / node.get_parameter("publish_rate").value
    probe = ros.node("probe")
    first = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(first.sub)
    ros.spin_for(0.3)  # not waiting for anything: checking that nothing comes
    assert not first.messages, "time started with one subscriber of two"
    second = Collector(ros, probe, DamperState, "damper_state", 1000)
    first.wait_for(5)
    second.wait_for(5)
    # Nothing was published before both matched: both see the run from its first step.
    assert time_seconds(first.messages[0].header.stamp) == pytest.approx(step, abs=1e-9)
    assert time_seconds(second.messages[0].header.stamp) == pytest.approx(step, abs=1e-9)
