"""The estimator node through ROS 2: end to end with the dynamics, inputs, resets,
rejection of bad samples and parameters, and the executable as a process."""

from __future__ import annotations

import math
import signal
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from nutation_msgs.msg import DamperState, DecayEstimate, DecayPrediction
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import WAIT_LIMIT, Collector, RosHarness
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from nutation_sim.nodes._common import time_msg, time_seconds
from nutation_sim.nodes.dynamics import DynamicsNode
from nutation_sim.nodes.estimator import EstimatorNode

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
LN10 = math.log(10.0)
FLOAT_FIELDS = (
    "alpha",
    "alpha_std",
    "nutation_frequency",
    "nutation_frequency_std",
    "amplitude",
    "t_hat",
    "t_hat_lower",
    "t_hat_upper",
    "t_hat_predicted",
    "relative_error",
)
# A moderate pace: at time_scale 0 the dynamics node would flood the subscribers that
# share its executor. 5 x 100 Hz is 500 samples per wall second.
# 2.5x real time at 100 Hz: 250 states/s, which the one executor these in-process
# tests share (dynamics, estimator and probe) keeps up with on a loaded 2-core machine;
# at 5x it fell behind there and the estimator saw a fraction of the states.
FAST = {"time_scale": 2.5, "clock_mode": "publish", "publish_rate": 100.0}


def make_dynamics(ros: RosHarness, **overrides: object) -> DynamicsNode:
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return ros.add(DynamicsNode(context=ros.context, parameter_overrides=params))


def make_estimator(ros: RosHarness, **overrides: object) -> EstimatorNode:
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return ros.add(EstimatorNode(context=ros.context, parameter_overrides=params))


def all_finite(msg: DecayEstimate) -> bool:
    return all(math.isfinite(getattr(msg, name)) for name in FLOAT_FIELDS)


def sigma_t(msg: DecayEstimate) -> float:
    """Standard deviation of t_hat from the reported 95 % interval [s]."""
    assert msg.t_hat_upper_bounded
    return (msg.t_hat_upper - msg.t_hat_lower) / (2.0 * 1.959964)


def wait_estimate(
    ros: RosHarness, estimates: Collector, condition: Any, timeout: float, what: str
) -> DecayEstimate:
    ros.spin_until(lambda: any(condition(m) for m in estimates.messages), timeout, what)
    return next(m for m in estimates.messages if condition(m))


def test_end_to_end_with_dynamics_agrees_with_prediction(ros: RosHarness) -> None:
    make_dynamics(ros, **FAST, **{"initial.r": 0.3})
    make_estimator(ros, use_sim_time=True, publish_rate=20.0, batch_check_period=2.0)
    probe = ros.node("probe")
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
    batch = Collector(ros, probe, DecayEstimate, "decay_estimate_batch")
    prediction = Collector(ros, probe, DecayPrediction, "decay_prediction", LATCHED).wait_for(1)[0]
    ros.wait_matched(estimates.sub)
    # Eight seconds of simulation: about two damping times.
    last = wait_estimate(
        ros,
        estimates,
        lambda m: time_seconds(m.header.stamp) >= 8.0,
        timeout=20.0,
        what="an estimate at t >= 8 s",
    )
    assert all(all_finite(m) for m in estimates.messages)
    assert {m.method for m in estimates.messages} == {"ekf"}
    assert last.status == DecayEstimate.STATUS_CONVERGED and last.converged
    assert last.has_t_hat and last.t_hat_upper_bounded
    assert last.has_prediction
    assert last.t_hat_predicted == pytest.approx(prediction.t_hat)
    assert last.relative_error == pytest.approx((last.t_hat - prediction.t_hat) / prediction.t_hat)
    assert last.nutation_frequency == pytest.approx(prediction.nutation_frequency, rel=0.02)
    # Noise-free rates: the interval is set by the model mismatch, not by noise. The
    # paper model's nutation is elliptic (a counter-rotating component at -Omega with
    # the same decay) and the one-mode filter reads it about 3 % long, several of its
    # own sigma (see the report); the two-mode batch fit takes both components.
    assert abs(last.relative_error) < 0.08, last
    assert last.t_hat_lower < last.t_hat < last.t_hat_upper
    # The periodic cross-check ran and reports its own method.
    checks = batch.wait_for(1)
    assert checks[-1].method == "matrix_pencil+nls"
    assert all(all_finite(m) for m in checks)
    good = [m for m in checks if m.has_t_hat and m.samples >= 300]
    assert good, [(m.status, m.samples) for m in checks]
    assert abs(good[-1].relative_error) < 0.02, good[-1]


def test_imu_input_with_gyro_noise_and_bias(ros: RosHarness) -> None:
    # 0.002 rad/s/sqrt(Hz) at 100 Hz: sigma = 0.02 rad/s per axis, 7 % of r0; a turn-on
    # bias of (10, -8) mrad/s on (q, r) and a Gauss-Markov bias of 0.1 mrad/s (100 s),
    # which the estimator's drift states model.
    bias, drift = (0.01, -0.008), 1e-4
    gyro = {"imu.gyro_noise_density": 0.002, "imu.gyro_bias.y": bias[0]}
    gyro |= {"imu.gyro_bias.z": bias[1], "imu.bias_instability": drift}
    make_dynamics(ros, **FAST, **{"initial.r": 0.3}, **gyro)
    make_estimator(ros, use_sim_time=True, input="imu", publish_rate=20.0, bias_drift_std=drift)
    probe = ros.node("probe")
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
    prediction = Collector(ros, probe, DecayPrediction, "decay_prediction", LATCHED).wait_for(1)[0]
    last = wait_estimate(
        ros,
        estimates,
        lambda m: time_seconds(m.header.stamp) >= 8.0,
        timeout=20.0,
        what="an estimate at t >= 8 s",
    )
    assert all(all_finite(m) for m in estimates.messages)
    assert last.converged and last.has_t_hat and last.has_prediction and last.has_bias
    # With noise and bias the interval is honest: the prediction lies within a few sigma.
    assert abs(last.t_hat - prediction.t_hat) < 3.0 * sigma_t(last), last
    assert abs(last.relative_error) < 0.1
    # The bias (turn-on plus drift) within a few of its standard deviations.
    assert abs(last.bias_q - bias[0]) < 4.0 * (last.bias_q_std + drift), last
    assert abs(last.bias_r - bias[1]) < 4.0 * (last.bias_r_std + drift), last
    # Converged within a few nutation periods of the skipped transient (1 s).
    first = next(m for m in estimates.messages if m.converged)
    assert time_seconds(first.header.stamp) < 5.0, first


def test_dynamics_reset_and_new_parameters_start_over(ros: RosHarness) -> None:
    dynamics = make_dynamics(ros, **FAST, **{"initial.r": 0.3})
    node = make_estimator(ros, use_sim_time=True, publish_rate=20.0)
    probe = ros.node("probe")
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
    reset = probe.create_client(Trigger, "reset")
    wait_estimate(ros, estimates, lambda m: m.converged, timeout=20.0, what="a converged estimate")
    assert not any(m.status == DecayEstimate.STATUS_RESET for m in estimates.messages)
    before = time_seconds(estimates.messages[-1].header.stamp)
    n = len(estimates.messages)
    assert ros.call(reset, Trigger.Request()).success
    wait_estimate(
        ros,
        estimates,
        lambda m: m.status == DecayEstimate.STATUS_RESET,
        timeout=10.0,
        what="status RESET",
    )
    # Started over: the estimate rebuilds from the new run's samples and converges again.
    after = estimates.messages[n:]
    i = next(k for k, m in enumerate(after) if m.status == DecayEstimate.STATUS_RESET)
    assert not after[i].converged and after[i].samples <= 1 and not after[i].has_t_hat
    wait_estimate(
        ros,
        estimates,
        lambda m: m in estimates.messages[n + i + 1 :] and m.converged,
        timeout=20.0,
        what="convergence after the reset",
    )
    again = estimates.messages[n + i + 1 :]
    assert all(time_seconds(m.header.stamp) < before for m in again[:3])
    assert sum(m.status == DecayEstimate.STATUS_RESET for m in estimates.messages) == 1
    assert node.restarts == 1

    # A prediction for other parameters (the dynamics changed) also starts over.
    n = len(estimates.messages)
    assert dynamics.set_parameters([Parameter("slider.damping", value=3.0)])[0].successful
    reset_msg = wait_estimate(
        ros,
        estimates,
        lambda m: m in estimates.messages[n:] and m.status == DecayEstimate.STATUS_RESET,
        timeout=10.0,
        what="RESET after a parameter change",
    )
    assert reset_msg.has_prediction
    first = estimates.messages[n - 1].t_hat_predicted
    assert reset_msg.t_hat_predicted != pytest.approx(first)
    assert node.restarts == 2


def _state(t: float, q: float, r: float) -> DamperState:
    msg = DamperState()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = "body"
    msg.p, msg.q, msg.r = 18.85, q, r
    return msg


def test_non_finite_and_out_of_order_samples_are_dropped(ros: RosHarness) -> None:
    node = make_estimator(ros, publish_rate=50.0, skip_transient=0.0)
    probe = ros.node("probe")
    pub = probe.create_publisher(DamperState, "damper_state", 1000)
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate", 1000)
    ros.wait_matched(pub)
    ros.wait_matched(estimates.sub)
    # A damped complex exponential with known alpha = -0.5 1/s, Omega = 3.2 rad/s, in
    # white noise of 0.005 rad/s per axis, at 100 Hz for 6 s.
    alpha, omega, sigma = -0.5, 3.2, 0.005
    rng = np.random.default_rng(7)
    t = 1000.0 + np.arange(600) / 100.0
    z = 0.3 * np.exp((alpha + 1j * omega) * (t - t[0]))
    q = z.real + sigma * rng.standard_normal(t.size)
    r = z.imag + sigma * rng.standard_normal(t.size)
    bad = {50: (math.nan, 0.1), 51: (0.1, math.inf), 300: (-math.inf, math.nan)}
    sent = 0
    for k in range(t.size):
        qk, rk = bad.get(k, (q[k], r[k]))
        pub.publish(_state(float(t[k]), float(qk), float(rk)))
        sent += 1
        if k == 200:
            pub.publish(_state(float(t[k] - 0.005), 0.0, 0.0))  # late, within tolerance
            pub.publish(_state(float(t[k]), 0.0, 0.0))  # duplicate stamp
            sent += 2
        if k % 50 == 49:
            ros.spin_until(
                lambda n=sent: node.received >= n,
                what="the estimator to take the samples",
            )
    ros.spin_until(lambda: node.received >= sent, what="every sample")
    used = t.size - len(bad)
    last = wait_estimate(
        ros, estimates, lambda m: m.samples == used, timeout=10.0, what="all samples used"
    )
    assert node.rejected == 3
    assert node.out_of_order == 2
    assert node.restarts == 0
    assert all(all_finite(m) for m in estimates.messages)
    assert last.converged and last.has_t_hat
    assert not last.has_prediction and last.relative_error == 0.0
    assert last.header.frame_id == "body"
    # Exact model plus white noise: the truth is within the interval's few sigma.
    truth = LN10 / -alpha
    assert abs(last.t_hat - truth) < 3.0 * sigma_t(last), (last.t_hat, truth, sigma_t(last))
    assert last.nutation_frequency == pytest.approx(omega, abs=0.01)
    assert time_seconds(last.header.stamp) == pytest.approx(t[-1])


def _imu(t: float, q: float, r: float) -> Imu:
    msg = Imu()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = "body"
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = 18.85, q, r
    return msg


def test_imu_bias_is_estimated_and_a_gap_restarts_the_fit_flagged(ros: RosHarness) -> None:
    node = make_estimator(ros, input="imu", publish_rate=50.0, skip_transient=0.0)
    probe = ros.node("probe")
    pub = probe.create_publisher(Imu, "imu", 1000)
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate", 1000)
    ros.wait_matched(pub)
    ros.wait_matched(estimates.sub)
    # alpha = -0.2 1/s, Omega = 3.2 rad/s (period 2 s), 5 mrad/s white noise per axis,
    # and a gyro bias of (20, -15) mrad/s on (q, r): 100 Hz for 6 s, nothing for 3 s
    # (longer than the period), then 100 Hz again.
    alpha, omega, sigma, bias = -0.2, 3.2, 0.005, (0.02, -0.015)
    rng = np.random.default_rng(11)
    t = 50.0 + np.arange(1200) / 100.0
    t = t[(t < 56.0) | (t >= 59.0)]
    z = 0.3 * np.exp((alpha + 1j * omega) * (t - t[0]))
    q = z.real + bias[0] + sigma * rng.standard_normal(t.size)
    r = z.imag + bias[1] + sigma * rng.standard_normal(t.size)

    def send(ks: range) -> None:
        for k in ks:
            pub.publish(_imu(float(t[k]), float(q[k]), float(r[k])))
            if k % 50 == 49 or k == ks.stop - 1:
                ros.spin_until(lambda n=k + 1: node.received >= n, what="the samples")

    before = int(np.searchsorted(t, 56.0))
    send(range(before))
    last = wait_estimate(
        ros, estimates, lambda m: m.samples == before, timeout=WAIT_LIMIT, what="all samples used"
    )
    assert all(all_finite(m) for m in estimates.messages)
    assert last.converged and last.has_bias
    assert abs(last.bias_q - bias[0]) < 4.0 * last.bias_q_std, last
    assert abs(last.bias_r - bias[1]) < 4.0 * last.bias_r_std, last
    assert 0.0 < last.bias_q_std < sigma and 0.0 < last.bias_r_std < sigma
    assert abs(last.t_hat - LN10 / -alpha) < 3.0 * sigma_t(last), last
    # The first sample after the gap restarts the online fit, flagged by one RESET.
    n = len(estimates.messages)
    send(range(before, before + 1))
    reset = wait_estimate(
        ros,
        estimates,
        lambda m: m.status == DecayEstimate.STATUS_RESET,
        timeout=WAIT_LIMIT,
        what="RESET after the gap",
    )
    assert estimates.messages.index(reset) >= n
    assert node.gap_restarts == 1 and node.restarts == 0
    assert not reset.has_bias and not reset.has_t_hat and all_finite(reset)
    send(range(before + 1, t.size))
    again = wait_estimate(
        ros,
        estimates,
        lambda m: m.samples == t.size - before and m.has_bias,
        timeout=WAIT_LIMIT,
        what="the fit after the gap",
    )
    assert again.status in (DecayEstimate.STATUS_CONVERGING, DecayEstimate.STATUS_CONVERGED)
    # bridge_gaps (a parameter change: the estimate starts over) carries the filter
    # across the same gap instead.
    assert node.set_parameters([Parameter("bridge_gaps", value=True)])[0].successful
    assert node.restarts == 1
    t += 100.0
    start = node.received
    for k in range(t.size):
        pub.publish(_imu(float(t[k]), float(q[k]), float(r[k])))
        if k % 50 == 49 or k == t.size - 1:
            ros.spin_until(lambda n=start + k + 1: node.received >= n, what="the samples")
    bridged = wait_estimate(
        ros, estimates, lambda m: m.samples == t.size, timeout=WAIT_LIMIT, what="bridged"
    )
    assert node.gap_restarts == 1 and bridged.converged and bridged.has_bias
    assert abs(bridged.t_hat - LN10 / -alpha) < 3.0 * sigma_t(bridged), bridged


def test_late_prediction_keeps_the_samples_and_a_changed_one_starts_over(
    ros: RosHarness,
) -> None:
    node = make_estimator(ros, publish_rate=50.0, skip_transient=0.0)
    probe = ros.node("probe")
    pub = probe.create_publisher(DamperState, "damper_state", 1000)
    pred_pub = probe.create_publisher(DecayPrediction, "decay_prediction", LATCHED)
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate", 1000)
    ros.wait_matched(pub)
    ros.wait_matched(pred_pub)
    ros.wait_matched(estimates.sub)
    t = 5.0 + np.arange(120) / 100.0
    z = 0.3 * np.exp((-0.5 + 3.2j) * (t - t[0]))

    def send(ks: range) -> None:
        for k in ks:
            pub.publish(_state(float(t[k]), float(z[k].real), float(z[k].imag)))
        ros.spin_until(lambda: node.received >= ks.stop, what="the samples")

    send(range(20))  # fewer than the filter's start-up fit needs (32)
    # The prior and the inertia arrive after the first samples: the filter is rebuilt
    # with them from the samples it had, nothing is lost and nothing restarts.
    pred = DecayPrediction(has_t_hat=True, t_hat=LN10 / 0.5, nutation_frequency=3.2)
    pred.parameters.inertia_spin, pred.parameters.inertia_transverse = 0.48, 0.4
    pred.parameters.slider_damping = 4.0
    pred_pub.publish(pred)
    got = wait_estimate(
        ros, estimates, lambda m: m.has_prediction, timeout=10.0, what="has_prediction"
    )
    assert got.samples == 20 and got.status == DecayEstimate.STATUS_WAITING
    assert got.t_hat_predicted == pytest.approx(LN10 / 0.5)
    send(range(20, t.size))
    done = wait_estimate(
        ros, estimates, lambda m: m.samples == t.size, timeout=10.0, what="all samples used"
    )
    assert done.has_t_hat and done.t_hat == pytest.approx(LN10 / 0.5, rel=1e-6)
    assert done.relative_error == pytest.approx(0.0, abs=1e-6)
    assert node.restarts == 0
    # The same system again (e.g. republished after a dynamics reset): no restart.
    pred_pub.publish(pred)
    n = len(estimates.messages)
    estimates.wait_for(n + 2)
    assert node.restarts == 0
    # Other parameters: start over.
    pred.parameters.slider_damping = 2.0
    pred_pub.publish(pred)
    wait_estimate(
        ros,
        estimates,
        lambda m: m.status == DecayEstimate.STATUS_RESET,
        timeout=10.0,
        what="RESET",
    )
    assert node.restarts == 1


def test_pure_spin_is_no_nutation(ros: RosHarness) -> None:
    make_dynamics(ros, **FAST)  # initial.r = 0, no impulse: q = r = 0
    make_estimator(ros, use_sim_time=True, publish_rate=20.0)
    probe = ros.node("probe")
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
    msg = wait_estimate(
        ros,
        estimates,
        lambda m: m.status == DecayEstimate.STATUS_NO_NUTATION and m.has_prediction,
        timeout=20.0,
        what="NO_NUTATION",
    )
    assert not msg.has_t_hat and msg.t_hat == 0.0 and not msg.converged
    assert msg.relative_error == 0.0 and msg.t_hat_predicted > 0.0
    assert all(all_finite(m) for m in estimates.messages)
    assert not any(m.has_t_hat for m in estimates.messages)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("converge_rel_std", math.nan),
        ("converge_rel_std", 0.0),
        ("publish_rate", math.inf),
        ("publish_rate", -1.0),
        ("skip_transient", -1.0),
        ("noise_std", "loud"),
        ("nutation_frequency", math.nan),
        ("batch_check_period", -2.0),
        ("batch_modes", 3),
        ("input", "imu"),  # read-only: needs a restart
    ],
)
def test_bad_parameters_are_rejected_and_old_value_kept(
    ros: RosHarness, name: str, value: object
) -> None:
    node = make_estimator(ros, publish_rate=50.0)
    old = node.get_parameter(name).value
    results = node.set_parameters([Parameter(name, value=value)])
    assert not results[0].successful
    assert results[0].reason
    assert node.get_parameter(name).value == old
    assert node.restarts == 0
    probe = ros.node("probe")
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
    estimates.wait_for(2)  # still publishing
    assert estimates.messages[-1].status == DecayEstimate.STATUS_WAITING


def test_parameter_changes_retime_and_start_over(ros: RosHarness) -> None:
    node = make_estimator(ros, publish_rate=2.0)
    probe = ros.node("probe")
    estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
    ros.wait_matched(estimates.sub)
    assert node.set_parameters([Parameter("publish_rate", value=100.0)])[0].successful
    # At 2 Hz this would take 10 s.
    estimates.wait_for(20, timeout=5.0)
    assert node.set_parameters([Parameter("converge_rel_std", value=0.05)])[0].successful
    assert node.restarts == 1
    # Published at once (messages of the old run may still be on their way).
    reset = wait_estimate(
        ros, estimates, lambda m: m.status == DecayEstimate.STATUS_RESET, 5.0, "RESET"
    )
    i = estimates.messages.index(reset)
    estimates.wait_for(i + 3)
    assert [m.status for m in estimates.messages[i + 1 : i + 3]] == [
        DecayEstimate.STATUS_WAITING
    ] * 2


def test_bad_input_choice_is_an_error(ros: RosHarness) -> None:
    from nutation_sim.errors import ParameterError

    with pytest.raises(ParameterError, match="input"):
        make_estimator(ros, input="gps")


def test_executable_takes_case_file_and_exits_cleanly(ros: RosHarness, repo_root: Path) -> None:
    exe = Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim" / "estimator"
    config = repo_root / "ros_ws/src/nutation_sim/config/spin_table.yaml"
    proc = subprocess.Popen(
        [str(exe), "--ros-args", "--params-file", str(config), "-p", "publish_rate:=20.0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        probe = ros.node("probe")
        estimates = Collector(ros, probe, DecayEstimate, "decay_estimate")
        ros.wait_matched(estimates.sub, timeout=20.0)
        estimates.wait_for(2, timeout=20.0)
        assert estimates.messages[-1].status == DecayEstimate.STATUS_WAITING
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_prior_from_an_asymmetric_prediction(ros: RosHarness) -> None:
    """The estimator's prior nutation frequency for an asymmetric body is
    the prediction's nutation root (DecayPrediction.nutation_frequency), not the
    paper's p (sigma - 1), and its inertia keeps Iz != Iy."""
    from nutation_sim.config.paramfile import load_parameters
    from nutation_sim.core import predict
    from nutation_sim.nodes._common import prediction_to_msg

    params = load_parameters(
        Path(__file__).parents[2] / "ros_ws/src/nutation_sim/config/spin_table.yaml"
    )[0]
    asym = params.replace(inertia_transverse_z=0.45)
    pred = predict(asym, "coupled", 0.3)
    node = make_estimator(ros)
    node._on_prediction(prediction_to_msg(pred, time_msg(0.0), "body"))
    assert pred.nutation_root is not None
    assert node._session.prior() == pytest.approx(pred.nutation_root.imag)
    assert node._session.inertia == pytest.approx((asym.inertia_spin, 0.4, 0.45))
