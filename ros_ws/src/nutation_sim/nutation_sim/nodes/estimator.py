"""The ``estimator`` node: the online decay estimate of the nutation as a ROS 2 part.

A thin shell around :class:`nutation_sim.estimation.OnlineDecayEstimator` (an EKF on
the elliptic nutation, alpha and Omega; on ``imu`` input also a constant gyro bias per
lateral axis, estimated and published with its standard deviation, has_bias true;
DamperState rates are the truth and get no bias states): it feeds the body rates of
one input topic to the core,
stamped with the messages' header stamps, and publishes the core's estimate at a
fixed rate of the node clock (so it follows /clock with use_sim_time). All names are
relative, so namespaces and remaps work.

Subscribes
  damper_state      nutation_msgs/DamperState    when ``input`` is "damper_state"
  imu               sensor_msgs/Imu              when ``input`` is "imu" (angular_velocity
                    x, y, z = p, q, r; best effort)
  decay_prediction  nutation_msgs/DecayPrediction  transient-local: the analytic t_hat to
                    compare with, the prior nutation frequency and the inertia
Publishes
  decay_estimate        nutation_msgs/DecayEstimate  every 1 / publish_rate s (node clock),
                        and once with status RESET when the estimate starts over
  decay_estimate_batch  nutation_msgs/DecayEstimate  every batch_check_period s when the
                        batch cross-check (matrix pencil + least squares) is on

Starting over (status RESET, published once, then WAITING until the filter has data):
a sample stamped more than ``time_jump_tolerance`` before the latest one (the dynamics
was reset, a bag replay looped), a DecayPrediction with different parameters, or a
change of an estimator parameter (they configure the filter from its first sample).
A gap in the samples longer than a nutation period restarts the online fit too
(flagged: a RESET, a warning, counted in the closing line), unless ``bridge_gaps``.

has_prediction is true once a DecayPrediction with a damping time (has_t_hat) has
arrived; relative_error = (t_hat - t_hat_predicted) / t_hat_predicted when both exist.

Robustness: samples with a NaN or infinite rate are dropped and counted, never fed to
the filter; samples at or before the latest stamp (within the tolerance) are dropped
and counted as out of order. Nothing published is ever NaN.

The physical parameters of a case file (``/**:`` section of config/*.yaml) are not
declared here and so are ignored: the inertia and prior come from DecayPrediction.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from nutation_msgs.msg import DamperState, DecayEstimate, DecayPrediction
from rclpy.node import Node
from rclpy.qos import (
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.timer import Timer
from sensor_msgs.msg import Imu

from nutation_sim.errors import NutationSimError
from nutation_sim.estimation import (
    DecayFit,
    FitStatus,
    OnlineDecayEstimator,
    axis_ratio,
    damping_time_std,
    fit_decay,
)
from nutation_sim.nodes._common import (
    LATCHED,
    STATE_QOS,
    all_finite,
    run_node,
    time_msg,
    time_seconds,
)
from nutation_sim.nodes._parameters import NodeParameters, Param
from nutation_sim.suite.msgfill import fill_prediction_check

INPUTS = ("damper_state", "imu")
# Best effort matches reliable and best-effort IMU publishers; the deeper queue than
# qos_profile_sensor_data's 5 rides out a busy executor (e.g. a batch fit).
IMU_QOS = QoSProfile(
    depth=200, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
)
BATCH_MAX_SAMPLES = 4096  # the batch buffer is thinned by 2 when it reaches this
STARTUP_MAX_SAMPLES = 4096  # samples kept for a replay until the filter has started
# Changing one of these rebuilds the filter: the estimate starts over.
_ESTIMATOR_KEYS = frozenset(
    {
        "converge_rel_std",
        "skip_transient",
        "noise_std",
        "nutation_frequency",
        "bridge_gaps",
        "bias_drift_std",
        "bias_correlation_time",
    }
)


PARAMETERS = (
    Param("input", "damper_state", "Body-rate source topic.", choices=INPUTS, read_only=True),
    Param(
        "publish_rate",
        10.0,
        "decay_estimate rate on the node clock [Hz]",
        range=(1e-3, 1e4),
    ),
    Param(
        "converge_rel_std",
        0.1,
        "CONVERGED once alpha_std / |alpha| is below this [1]",
        range=(1e-6, 10.0),
    ),
    Param(
        "skip_transient",
        1.0,
        "Time after the first sample to ignore (slider transient) [s]",
        range=(0.0, 1e6),
    ),
    Param(
        "noise_std",
        0.0,
        "Per-axis gyro noise [rad/s]; 0 estimates it from the data",
        range=(0.0, 10.0),
    ),
    Param(
        "nutation_frequency",
        0.0,
        "Prior body-frame nutation frequency Omega [rad/s]; 0 takes the "
        "DecayPrediction's when one is received, else the data's",
        range=(-1e5, 1e5),
    ),
    Param(
        "batch_check_period",
        0.0,
        "Period of the batch cross-check (matrix pencil + least squares on the "
        "samples since the start) [s]; 0 is off",
        range=(0.0, 1e6),
    ),
    Param(
        "batch_modes",
        2,
        "Modes of the batch fit: 1 (nutation) or 2 (also the counter-rotating one) [1]",
        range=(1, 2),
    ),
    Param(
        "bias_drift_std",
        0.0,
        "imu input: stationary sigma of the gyro bias's Gauss-Markov drift per lateral "
        "axis, estimated as two more filter states (e.g. the gyro's bias instability); "
        "0 estimates a constant bias only [rad/s]",
        range=(0.0, 1.0),
    ),
    Param(
        "bias_correlation_time",
        100.0,
        "imu input: correlation time of that Gauss-Markov drift [s]",
        range=(1e-3, 1e7),
    ),
    Param(
        "bridge_gaps",
        False,
        "Carry the online filter across a gap longer than a nutation period when it "
        "can; false (the issue's rule) restarts the fit after such a gap, flagged",
    ),
    Param(
        "time_jump_tolerance",
        0.1,
        "A stamp this far before the latest one starts over [s]",
        range=(1e-6, 1e6),
    ),
)


def _inertia_from(prediction: DecayPrediction) -> tuple[float, float, float] | None:
    """(Ix, Iy, Iz) [kg m^2] of the prediction's parameters; None if unusable."""
    par = prediction.parameters
    iy = float(par.inertia_transverse)
    iz = float(par.inertia_transverse_z) or iy
    inertia = (float(par.inertia_spin), iy, iz)
    try:
        axis_ratio(inertia)
    except NutationSimError:
        return None
    return inertia


class EstimatorNode(Node):
    """Estimates the nutation decay online from body rates and publishes it."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("estimator", **kwargs)
        self._config = NodeParameters(
            self, PARAMETERS, validate=self._check_parameters, apply=self._apply_parameters
        )
        self._values = self._config.values  # a live view: current values
        self._input: str = self._values["input"]

        self._prediction: DecayPrediction | None = None
        self._inertia: tuple[float, float, float] | None = None
        # Raises a ParameterError (exit code 2) for an inconsistent configuration.
        self._estimator = self._new_estimator(self._values)
        self._startup: list[tuple[float, float, float]] | None = []
        self._batch: list[tuple[float, float, float]] = []
        self._batch_stride = 1
        self._batch_skip = 0
        self._t_last: float | None = None
        self._frame_id = ""
        self._announced_convergence = False
        self._received = 0  # samples received since start
        self._rejected = 0  # non-finite samples dropped since start
        self._out_of_order = 0  # samples at or before the latest stamp
        self._resets = 0
        self._gap_restarts = 0  # online fits restarted after a gap

        self._pub = self.create_publisher(DecayEstimate, "decay_estimate", 10)
        self._batch_pub = self.create_publisher(DecayEstimate, "decay_estimate_batch", 10)
        if self._input == "imu":
            self.create_subscription(Imu, "imu", self._on_imu, IMU_QOS)
        else:
            self.create_subscription(DamperState, "damper_state", self._on_state, STATE_QOS)
        self.create_subscription(DecayPrediction, "decay_prediction", self._on_prediction, LATCHED)
        self._timer: Timer | None = None
        self._batch_timer: Timer | None = None
        self._make_timers(publish=True, batch=True)
        period = self._values["batch_check_period"]
        self.get_logger().info(
            f"input {self._input}, {self._values['publish_rate']:g} Hz on the "
            f"{'simulation' if self._sim_time() else 'system'} clock, batch cross-check "
            + (f"every {period:g} s" if period > 0 else "off")
        )

    @property
    def received(self) -> int:
        """Samples received since start, dropped ones included."""
        return self._received

    @property
    def rejected(self) -> int:
        """Samples dropped for a NaN or infinite rate since start."""
        return self._rejected

    @property
    def out_of_order(self) -> int:
        """Samples dropped for a stamp at or before the latest one since start."""
        return self._out_of_order

    @property
    def gap_restarts(self) -> int:
        """Times the online fit restarted after a gap longer than a nutation period."""
        return self._gap_restarts

    @property
    def restarts(self) -> int:
        """Times the estimate started over (status RESET) since start."""
        return self._resets

    # --- configuration ----------------------------------------------------
    def _sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    def _prior(self, values: Mapping[str, Any]) -> float | None:
        omega = float(values["nutation_frequency"])
        if omega != 0.0:
            return omega
        if self._prediction is not None and self._prediction.nutation_frequency != 0.0:
            return float(self._prediction.nutation_frequency)
        return None

    def _new_estimator(self, values: Mapping[str, Any]) -> OnlineDecayEstimator:
        noise = float(values["noise_std"])
        gyro = self._input == "imu"
        return OnlineDecayEstimator(
            nutation_frequency=self._prior(values),
            inertia=self._inertia,
            noise_std=noise if noise > 0.0 else None,
            converge_rel_std=float(values["converge_rel_std"]),
            skip_transient=float(values["skip_transient"]),
            bridge_gaps=bool(values["bridge_gaps"]),
            # A gyro (imu input) has a bias per lateral axis; DamperState rates are the truth.
            bias=gyro,
            bias_drift_std=float(values["bias_drift_std"]) if gyro else 0.0,
            bias_correlation_time=float(values["bias_correlation_time"]),
        )

    def _make_timers(self, *, publish: bool, batch: bool) -> None:
        if publish:
            if self._timer is not None:
                self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self._values["publish_rate"], self._on_timer)
        if batch:
            if self._batch_timer is not None:
                self.destroy_timer(self._batch_timer)
                self._batch_timer = None
            period = float(self._values["batch_check_period"])
            if period > 0.0:
                self._batch_timer = self.create_timer(period, self._on_batch_timer)

    def _check_parameters(
        self, candidate: Mapping[str, Any], changed: frozenset[str]
    ) -> str | None:
        """On-set validation: a new filter configuration must build."""
        if changed & _ESTIMATOR_KEYS:
            try:
                self._new_estimator(candidate)
            except NutationSimError as exc:
                return str(exc)
        return None

    def _apply_parameters(self, changed: frozenset[str]) -> None:
        """Post-set: a new filter configuration starts the estimate over; new periods
        restart their timers."""
        if changed & _ESTIMATOR_KEYS:
            self._start_over("estimator parameters changed")
        self._make_timers(publish="publish_rate" in changed, batch="batch_check_period" in changed)

    # --- inputs -----------------------------------------------------------
    def _on_state(self, msg: DamperState) -> None:
        self._on_sample(msg.header, msg.p, msg.q, msg.r)

    def _on_imu(self, msg: Imu) -> None:
        w = msg.angular_velocity
        self._on_sample(msg.header, w.x, w.y, w.z)

    def _on_sample(self, header: Any, p: float, q: float, r: float) -> None:
        self._received += 1
        if not all_finite(p, q, r):
            self._rejected += 1
            self.get_logger().warning(
                f"rejected a non-finite sample (p, q, r) = ({p}, {q}, {r}) "
                f"({self._rejected} so far)",
                throttle_duration_sec=2.0,
            )
            return
        t = time_seconds(header.stamp)
        self._frame_id = header.frame_id
        if self._t_last is not None and t <= self._t_last:
            if self._t_last - t > self._values["time_jump_tolerance"]:
                self._start_over(
                    f"time jumped back from {self._t_last:.6g} s to {t:.6g} s", stamp=t
                )
            else:
                self._out_of_order += 1
                self.get_logger().warning(
                    f"dropped a sample out of order: {t:.9g} s after {self._t_last:.9g} s "
                    f"({self._out_of_order} so far)",
                    throttle_duration_sec=2.0,
                )
                return
        self._t_last = t
        self._feed(t, float(q), float(r))

    def _feed(self, t: float, q: float, r: float, *, batch: bool = True) -> None:
        # The node drops samples at or before the latest one, so the core never sees a
        # jump back (its own backward_reset never fires).
        est = self._estimator
        gaps = est.gap_restarts
        est.update(t, q, r)
        if est.gap_restarts > gaps:
            self._gap_restarted(t)
        if self._startup is not None:
            # Kept until the filter starts, to replay them if a prior arrives first.
            if est.initialised:
                self._startup = None
            elif len(self._startup) < STARTUP_MAX_SAMPLES:
                self._startup.append((t, q, r))
            else:
                self._startup = None
        if batch and self._batch_timer is not None:
            # All samples since the start: fit_decay skips the transient itself.
            self._batch_skip += 1
            if self._batch_skip >= self._batch_stride:
                self._batch_skip = 0
                self._batch.append((t, q, r))
                if len(self._batch) >= BATCH_MAX_SAMPLES:
                    # Thin out rather than drop the start: the span is what fixes alpha.
                    self._batch = self._batch[::2]
                    self._batch_stride *= 2

    def _gap_restarted(self, t: float) -> None:
        """Flag a restart of the online fit after a gap: logged, and one RESET."""
        self._gap_restarts += 1
        self._announced_convergence = False
        self.get_logger().warning(
            f"no sample for more than a nutation period before {t:.6g} s: the online fit "
            f"starts over ({self._gap_restarts} such gaps so far)"
        )
        self._publish_reset(t)

    def _publish_reset(self, stamp: float | None) -> None:
        # Published at once, so that a listener sees it whatever the rate.
        msg = self._message(self._estimator.estimate(), stamp=stamp)
        msg.status = DecayEstimate.STATUS_RESET
        self._pub.publish(msg)

    def _on_prediction(self, msg: DecayPrediction) -> None:
        old = self._prediction
        changed = old is not None and (old.model != msg.model or old.parameters != msg.parameters)
        self._prediction = msg
        inertia = _inertia_from(msg)
        new_inertia = inertia != self._inertia
        self._inertia = inertia
        if changed:
            self._start_over("the dynamics' parameters changed")
            return
        if old is not None:
            return  # the same system republished (e.g. after a reset)
        # The first prediction: its prior and inertia configure the filter.
        if self._startup is not None:
            replay, self._startup = self._startup, []
            self._estimator = self._new_estimator(self._values)
            for t, q, r in replay:
                self._feed(t, q, r, batch=False)
        elif new_inertia and axis_ratio(inertia) != 1.0:
            self._start_over("the inertia arrived after the filter started")

    def _start_over(
        self,
        why: str,
        *,
        stamp: float | None = None,
        estimator: OnlineDecayEstimator | None = None,
    ) -> None:
        self._resets += 1
        self.get_logger().info(f"starting over: {why}")
        self._estimator = estimator if estimator is not None else self._new_estimator(self._values)
        self._startup = []
        self._batch = []
        self._batch_stride, self._batch_skip = 1, 0
        self._t_last = None
        self._announced_convergence = False
        self._publish_reset(stamp)

    # --- outputs ----------------------------------------------------------
    def _message(self, fit: DecayFit, *, stamp: float | None = None) -> DecayEstimate:
        msg = DecayEstimate()
        for name, value in fit.message_fields().items():
            setattr(msg, name, value)
        if fit.status is FitStatus.RESET:
            # The node says RESET once (in _start_over, or when the core restarted
            # after a gap); until the fit has data again it is WAITING.
            msg.status = DecayEstimate.STATUS_WAITING
        if stamp is None:
            stamp = fit.time if self._t_last is not None else None
        if stamp is None or not math.isfinite(stamp):
            msg.header.stamp = self.get_clock().now().to_msg()
        else:
            msg.header.stamp = time_msg(max(stamp, 0.0))
        msg.header.frame_id = self._frame_id
        pred = self._prediction
        return fill_prediction_check(
            msg, float(pred.t_hat) if pred is not None and pred.has_t_hat else None
        )

    def _on_timer(self) -> None:
        fit = self._estimator.estimate()
        self._pub.publish(self._message(fit))
        if fit.converged and not self._announced_convergence:
            self._announced_convergence = True
            lo, hi = fit.t_hat_interval or (0.0, None)
            upper = f"{hi:.4g}" if hi is not None else "inf"
            self.get_logger().info(
                f"converged after {fit.samples} samples: t_hat = {fit.t_hat or 0.0:.4g} s "
                f"[{lo:.4g}, {upper}] (95 %), Omega = {fit.nutation_frequency:.4g} rad/s"
            )

    def _on_batch_timer(self) -> None:
        if len(self._batch) < 16:
            return
        data = np.asarray(self._batch)
        ekf = self._estimator.estimate()
        hint = self._prior(self._values)
        if ekf.nutation_frequency != 0.0 and ekf.status is not FitStatus.WAITING:
            hint = ekf.nutation_frequency
        noise = float(self._values["noise_std"])
        try:
            fit = fit_decay(
                data[:, 0],
                data[:, 1],
                data[:, 2],
                inertia=self._inertia,
                skip_transient=float(self._values["skip_transient"]),
                modes=int(self._values["batch_modes"]),
                noise_std=noise if noise > 0.0 else None,
                nutation_frequency=hint,
                converge_rel_std=float(self._values["converge_rel_std"]),
                bias=self._input == "imu",
            )
        except NutationSimError as exc:
            self.get_logger().debug(f"batch cross-check skipped: {exc}")
            return
        # fit_decay's amplitude refers to the first fitted sample; carry it to the last
        # one, so that as on decay_estimate the stamp is the latest sample's time.
        t_end = float(data[-1, 0])
        growth = math.exp(min(fit.alpha * (t_end - fit.time), 700.0))
        fit = dataclasses.replace(fit, amplitude=fit.amplitude * growth, time=t_end)
        self._batch_pub.publish(self._message(fit, stamp=t_end))
        self.get_logger().info(
            f"batch cross-check ({fit.method}, {fit.samples} samples): "
            f"{_describe(fit)}; ekf: {_describe(ekf)}"
        )

    def close(self) -> None:
        text = (
            f"{self._rejected} non-finite and {self._out_of_order} out-of-order samples "
            f"dropped, {self._resets} restarts, {self._gap_restarts} after a gap"
        )
        if self.context.ok():
            self.get_logger().info(text)
        else:
            # After a signal the context is gone and /rosout with it: say it on stderr.
            print(f"[INFO] [{self.get_name()}]: {text}", file=sys.stderr)


def _describe(fit: DecayFit) -> str:
    if fit.t_hat is None:
        return fit.status.name
    std = damping_time_std(fit.alpha, fit.alpha_std) or 0.0
    return f"t_hat = {fit.t_hat:.4g} +- {std:.2g} s ({fit.status.name})"


def main(args: Sequence[str] | None = None) -> int:
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
