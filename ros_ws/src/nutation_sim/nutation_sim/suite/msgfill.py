"""The one place the suite's outgoing DamperState, Imu and DecayEstimate fields are set.

The dynamics node fills rclpy messages and publishes them; ``nutation-sim simulate``
(:mod:`nutation_sim.suite.writer`) fills rosbags message objects and serialises them
into a bag. Both call these functions, so a field added to a message is filled here
once. Nothing here imports rclpy or rosbags: a message is any object with the
message's attributes (nested messages as attributes too), filled in place, so the
node can keep reusing one message object per topic.

Constant fields (frame id, model id, REP 145 covariances that never change) are set
by the ``init_*`` functions once per message object; the ``fill_*`` functions set
what changes with every sample. Units as in the .msg files (SI, REP 103).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "LINEAR_ACCELERATION_COVARIANCE",
    "ORIENTATION_COVARIANCE",
    "fill_damper_state",
    "fill_imu",
    "fill_prediction_check",
    "gyro_covariance",
    "init_damper_state",
    "init_imu",
    "relative_error",
]

FloatArray = NDArray[np.float64]

#: The orientation is the simulated truth: a tiny, non-zero variance [rad^2] says
#: "known" (all zeros would mean "unknown" under REP 145).
ORIENTATION_COVARIANCE: tuple[float, ...] = (1e-12, 0.0, 0.0, 0.0, 1e-12, 0.0, 0.0, 0.0, 1e-12)
#: No accelerometer is modelled: element 0 = -1 marks the field absent (REP 145).
LINEAR_ACCELERATION_COVARIANCE: tuple[float, ...] = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
#: The smallest gyro variance published [(rad/s)^2]: a noise-free gyro is "known".
_MIN_GYRO_VARIANCE = 1e-12


def _array(values: Sequence[float]) -> FloatArray:
    return np.array(values, dtype=np.float64)


def gyro_covariance(sigma: float) -> FloatArray:
    """Diagonal angular-velocity covariance [(rad/s)^2] of a gyro with per-axis white
    noise ``sigma`` [rad/s], floored at 1e-12 (REP 145: 0 would mean unknown)."""
    var = max(sigma * sigma, _MIN_GYRO_VARIANCE)
    return _array((var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var))


def _set_vector(target: Any, values: Sequence[float]) -> None:
    target.x, target.y, target.z = (float(v) for v in values)


def _set_quaternion(target: Any, values: Sequence[float]) -> None:
    target.x, target.y, target.z, target.w = (float(v) for v in values)


# ---------------------------------------------------------------------------------
# nutation_msgs/DamperState


def init_damper_state(msg: Any, *, model_id: int, frame_id: str) -> Any:
    """Set DamperState's constant fields (``model``, ``header.frame_id``); returns it."""
    msg.model = int(model_id)
    msg.header.frame_id = frame_id
    return msg


def fill_damper_state(
    msg: Any,
    stamp: Any,
    *,
    rates: Sequence[float],
    y: float,
    y_dot: float,
    quaternion: Sequence[float],
    spin_axis: Sequence[float],
    nutation_angle: float,
    spin_axis_offset: float,
    energy: float,
    angular_momentum: float,
    angular_momentum_body: Sequence[float],
    external_torque: Sequence[float],
    contact: int,
    contact_count: int,
    status: int,
) -> Any:
    """Set every per-sample DamperState field in place; returns ``msg``.

    ``stamp`` is a builtin_interfaces/Time of the message's own kind; rates (p, q,
    r) [rad/s], y [m], y_dot [m/s], quaternion body->inertial (x, y, z, w),
    spin_axis [1], angles [rad], energy [J], momentum [N m s], torque [N m];
    ``status`` is cut to the message's 8 bits.
    """
    msg.header.stamp = stamp
    msg.p, msg.q, msg.r = (float(v) for v in rates)
    msg.y = float(y)
    msg.y_dot = float(y_dot)
    _set_quaternion(msg.orientation, quaternion)
    _set_vector(msg.spin_axis, spin_axis)
    msg.nutation_angle = float(nutation_angle)
    msg.spin_axis_offset = float(spin_axis_offset)
    msg.energy = float(energy)
    msg.angular_momentum = float(angular_momentum)
    _set_vector(msg.angular_momentum_body, angular_momentum_body)
    _set_vector(msg.external_torque, external_torque)
    msg.contact = int(contact)
    msg.contact_count = int(contact_count)
    msg.status = int(status) & 0xFF
    return msg


# ---------------------------------------------------------------------------------
# sensor_msgs/Imu


def init_imu(msg: Any, *, frame_id: str) -> Any:
    """Set Imu's constant fields: frame, the REP 145 orientation and (absent)
    accelerometer covariances, a zero linear acceleration; returns ``msg``."""
    msg.header.frame_id = frame_id
    msg.orientation_covariance = _array(ORIENTATION_COVARIANCE)
    msg.linear_acceleration_covariance = _array(LINEAR_ACCELERATION_COVARIANCE)
    _set_vector(msg.linear_acceleration, (0.0, 0.0, 0.0))
    # Not a valid covariance: replaced by the first fill_imu.
    msg.angular_velocity_covariance = _array((-2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    return msg


def fill_imu(
    msg: Any,
    stamp: Any,
    *,
    quaternion: Sequence[float],
    angular_velocity: Sequence[float],
    sigma: float,
    linear_acceleration: Sequence[float] | None = None,
) -> Any:
    """Set the per-sample Imu fields: true attitude (x, y, z, w), the gyro's rates
    [rad/s] (noise and bias included by the caller) and their covariance for white
    noise ``sigma`` [rad/s] (rewritten only when it changes); returns ``msg``.

    ``linear_acceleration``: the accelerometer's specific force [m/s^2] (exact, so
    its covariance is the "known" 1e-12 [m^2/s^4]); None leaves the field absent."""
    msg.header.stamp = stamp
    _set_quaternion(msg.orientation, quaternion)
    _set_vector(msg.angular_velocity, angular_velocity)
    var = max(sigma * sigma, _MIN_GYRO_VARIANCE)
    if float(msg.angular_velocity_covariance[0]) != var:
        msg.angular_velocity_covariance = gyro_covariance(sigma)
    if linear_acceleration is not None:
        _set_vector(msg.linear_acceleration, linear_acceleration)
        if float(msg.linear_acceleration_covariance[0]) != _MIN_GYRO_VARIANCE:
            msg.linear_acceleration_covariance = gyro_covariance(0.0)
    return msg


# ---------------------------------------------------------------------------------
# nutation_msgs/DecayEstimate


def relative_error(t_hat: float, t_hat_predicted: float) -> float:
    """(measured - predicted) / predicted damping time [1]."""
    return (t_hat - t_hat_predicted) / t_hat_predicted


def fill_prediction_check(msg: Any, t_hat_predicted: float | None) -> Any:
    """Set DecayEstimate's ``has_prediction``, ``t_hat_predicted`` [s] and
    ``relative_error`` [1] from the analytic t_hat (None, non-finite or <= 0: no
    prediction); the relative error needs ``msg.has_t_hat``. Returns ``msg``."""
    usable = t_hat_predicted is not None and math.isfinite(t_hat_predicted) and t_hat_predicted > 0
    msg.has_prediction = bool(usable)
    msg.t_hat_predicted = float(t_hat_predicted) if usable and t_hat_predicted else 0.0
    msg.relative_error = (
        relative_error(float(msg.t_hat), msg.t_hat_predicted) if usable and msg.has_t_hat else 0.0
    )
    return msg
