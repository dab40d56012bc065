"""The ``estimator`` node: the online decay estimate of the nutation as a ROS 2 part.

A thin shell around :class:`nutation_sim.estimation.OnlineDecayEstimator` (an EKF on
the elliptic nutation, alpha and Omega; on ``imu`` input also a constant gyro bias per
lateral axis, estimated and published with its standard deviation, has_bias true;
DamperState rates are the truth and get no bias states): it feeds the body rates of
one input topic to the core, stamped with the messages' header stamps, and publishes
the core's estimate at a fixed rate of the node clock (so it follows /clock with
use_sim_time). All names are relative, so namespaces and remaps work.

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
Samples with a NaN or infinite rate, and samples at or before the latest stamp
(within the tolerance), are dropped and counted. These rules are
:class:`nutation_sim.estimation.session.EstimationSession`'s.

has_prediction is true once a DecayPrediction with a damping time (has_t_hat) has
arrived; relative_error = (t_hat - t_hat_predicted) / t_hat_predicted when both exist.
Nothing published is ever NaN.

The physical parameters of a case file (``/**:`` section of config/*.yaml) are not
declared here and so are ignored: the inertia and prior come from DecayPrediction.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from nutation_msgs.msg import DamperState, DecayEstimate, DecayPrediction
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.timer import Timer
from sensor_msgs.msg import Imu

from nutation_sim.errors import NutationSimError
from nutation_sim.estimation import DecayFit, FitStatus
from nutation_sim.estimation.batch import load_solvers
from nutation_sim.estimation.session import (
    FILTER_KEYS,
    Drop,
    EstimationSession,
    PredictionPrior,
    batch_text,
    prediction_inertia,
)
from nutation_sim.nodes._common import LATCHED, STATE_QOS, run_node, time_msg, time_seconds
from nutation_sim.nodes._parameters import NodeParameters, Param
from nutation_sim.suite.msgfill import fill_prediction_check

INPUTS = ("damper_state", "imu")
# Best effort matches reliable and best-effort IMU publishers; the deeper queue than
# qos_profile_sensor_data's 5 rides out a busy executor (e.g. a batch fit).
IMU_QOS = QoSProfile(
    depth=200, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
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
        "can; false restarts the fit after such a gap (a RESET and a warning)",
    ),
    Param(
        "time_jump_tolerance",
        0.1,
        "A stamp this far before the latest one starts over [s]",
        range=(1e-6, 1e6),
    ),
)


def _prior_of(msg: DecayPrediction) -> PredictionPrior:
    """What the estimate takes from a DecayPrediction message."""
    par = msg.parameters
    return PredictionPrior(
        system=(msg.model, par),
        nutation_frequency=float(msg.nutation_frequency),
        t_hat=float(msg.t_hat) if msg.has_t_hat else None,
        inertia=prediction_inertia(
            par.inertia_spin, par.inertia_transverse, par.inertia_transverse_z
        ),
    )


class EstimatorNode(Node):
    """Estimates the nutation decay online from body rates and publishes it."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("estimator", **kwargs)
        self._config = NodeParameters(
            self, PARAMETERS, validate=self._check_parameters, apply=self._apply_parameters
        )
        self._values = self._config.values  # a live view: current values
        self._input: str = self._values["input"]
        self._frame_id = ""
        # Raises a ParameterError (exit code 2) for an inconsistent configuration.
        self._session = EstimationSession(
            self._values,
            gyro=self._input == "imu",
            publish_reset=self._publish_reset,
            log=self.get_logger(),
        )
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
        return self._session.received

    @property
    def rejected(self) -> int:
        """Samples dropped for a NaN or infinite rate since start."""
        return self._session.rejected

    @property
    def out_of_order(self) -> int:
        """Samples dropped for a stamp at or before the latest one since start."""
        return self._session.out_of_order

    @property
    def gap_restarts(self) -> int:
        """Times the online fit restarted after a gap longer than a nutation period."""
        return self._session.gap_restarts

    @property
    def restarts(self) -> int:
        """Times the estimate started over (status RESET) since start."""
        return self._session.restarts

    # --- configuration ----------------------------------------------------
    def _sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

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
                load_solvers()  # now, not in the executor at the first cross-check
                self._batch_timer = self.create_timer(period, self._on_batch_timer)
            self._session.collect_batch = self._batch_timer is not None

    def _check_parameters(
        self, candidate: Mapping[str, Any], changed: frozenset[str]
    ) -> str | None:
        """On-set validation: a new filter configuration must build."""
        return self._session.check(candidate, changed)

    def _apply_parameters(self, changed: frozenset[str]) -> None:
        """Post-set: a new filter configuration starts the estimate over; new periods
        restart their timers."""
        if changed & FILTER_KEYS:
            self._session.start_over("estimator parameters changed")
        self._make_timers(publish="publish_rate" in changed, batch="batch_check_period" in changed)

    # --- inputs -----------------------------------------------------------
    def _on_state(self, msg: DamperState) -> None:
        self._on_sample(msg.header, msg.p, msg.q, msg.r)

    def _on_imu(self, msg: Imu) -> None:
        w = msg.angular_velocity
        self._on_sample(msg.header, w.x, w.y, w.z)

    def _on_sample(self, header: Any, p: float, q: float, r: float) -> None:
        session = self._session
        if all(math.isfinite(v) for v in (p, q, r)):
            self._frame_id = header.frame_id  # first: a RESET this sample causes has it
        t = time_seconds(header.stamp)
        t_last = session.t_last
        drop = session.offer(t, p, q, r)
        # Two call sites on purpose: rclpy throttles each log call on its own.
        if drop is Drop.NON_FINITE:
            self.get_logger().warning(
                f"rejected a non-finite sample (p, q, r) = ({p}, {q}, {r}) "
                f"({session.rejected} so far)",
                throttle_duration_sec=2.0,
            )
        elif drop is Drop.OUT_OF_ORDER:
            self.get_logger().warning(
                f"dropped a sample out of order: {t:.9g} s after {t_last:.9g} s "
                f"({session.out_of_order} so far)",
                throttle_duration_sec=2.0,
            )

    def _on_prediction(self, msg: DecayPrediction) -> None:
        self._session.on_prediction(_prior_of(msg))

    # --- outputs ----------------------------------------------------------
    def _publish_reset(self, stamp: float | None) -> None:
        # Published at once, so that a listener sees it whatever the rate.
        msg = self._message(self._session.estimator.estimate(), stamp=stamp)
        msg.status = DecayEstimate.STATUS_RESET
        self._pub.publish(msg)

    def _message(self, fit: DecayFit, *, stamp: float | None = None) -> DecayEstimate:
        msg = DecayEstimate()
        for name, value in fit.message_fields().items():
            setattr(msg, name, value)
        if fit.status is FitStatus.RESET:
            # The session says RESET once (a start over, or the estimator's restart
            # after a gap); until the fit has data again it is WAITING.
            msg.status = DecayEstimate.STATUS_WAITING
        if stamp is None:
            stamp = fit.time if self._session.t_last is not None else None
        if stamp is None or not math.isfinite(stamp):
            msg.header.stamp = self.get_clock().now().to_msg()
        else:
            msg.header.stamp = time_msg(max(stamp, 0.0))
        msg.header.frame_id = self._frame_id
        pred = self._session.prediction
        return fill_prediction_check(msg, pred.t_hat if pred is not None else None)

    def _on_timer(self) -> None:
        fit = self._session.estimator.estimate()
        self._pub.publish(self._message(fit))
        text = self._session.convergence(fit)
        if text is not None:
            self.get_logger().info(text)

    def _on_batch_timer(self) -> None:
        try:
            checked = self._session.batch_check()
        except NutationSimError as exc:
            self.get_logger().debug(f"batch cross-check skipped: {exc}")
            return
        if checked is not None:
            fit, online = checked
            self._batch_pub.publish(self._message(fit, stamp=fit.time))
            self.get_logger().info(batch_text(fit, online))

    def close(self) -> None:
        text = self._session.closing_text()
        if self.context.ok():
            self.get_logger().info(text)
        else:
            # After a signal the context is gone and /rosout with it: say it on stderr.
            print(f"[INFO] [{self.get_name()}]: {text}", file=sys.stderr)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
