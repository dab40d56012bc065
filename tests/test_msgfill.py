"""One filler for DamperState, Imu and DecayEstimate: rclpy messages (as the nodes
publish them) and the offline bag writer's messages carry the same values.

(Compared after decoding the offline CDR with rclpy: byte equality does not hold
because Fast CDR leaves its alignment padding uninitialised.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nutation_sim.suite.msgfill import (
    LINEAR_ACCELERATION_COVARIANCE,
    ORIENTATION_COVARIANCE,
    fill_damper_state,
    fill_imu,
    fill_prediction_check,
    gyro_covariance,
    init_damper_state,
    init_imu,
    relative_error,
)

STATE = {
    "rates": (18.85, -0.0123, 0.2999),
    "y": 0.0042,
    "y_dot": -0.031,
    "quaternion": (0.01, -0.02, 0.3, math.sqrt(1 - 0.01**2 - 0.02**2 - 0.3**2)),
    "spin_axis": (0.99, 0.1, -0.02),
    "nutation_angle": 0.0123,
    "spin_axis_offset": 0.0042,
    "energy": 71.1,
    "angular_momentum": 7.5,
    "angular_momentum_body": (7.49, 0.01, 0.12),
    "external_torque": (0.0, 0.0, 0.5),
    "contact": 2,
    "contact_count": 3,
    "status": 0x1FF,
}


class _Obj:
    """Any object with the message's attributes."""

    def __init__(self, **fields: object) -> None:
        self.__dict__.update(fields)


def _plain_imu() -> _Obj:
    vec = _Obj(x=0.0, y=0.0, z=0.0)
    return _Obj(
        header=_Obj(stamp=None, frame_id=""),
        orientation=_Obj(x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=_Obj(x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vec,
        linear_acceleration_covariance=np.zeros(9),
    )


def test_imu_constants_follow_rep_145() -> None:
    msg = init_imu(_plain_imu(), frame_id="body")
    assert msg.header.frame_id == "body"
    assert list(msg.orientation_covariance) == list(ORIENTATION_COVARIANCE)
    assert msg.linear_acceleration_covariance[0] == -1.0
    assert list(msg.linear_acceleration_covariance) == list(LINEAR_ACCELERATION_COVARIANCE)
    fill_imu(msg, "T", quaternion=(0, 0, 0, 1), angular_velocity=(1.0, 2.0, 3.0), sigma=0.01)
    assert msg.header.stamp == "T" and msg.angular_velocity.z == 3.0
    assert np.allclose(msg.angular_velocity_covariance, np.diag([1e-4] * 3).ravel())
    assert gyro_covariance(0.0)[0] == 1e-12  # "known", never 0 ("unknown")


def test_prediction_check() -> None:
    msg = _Obj(t_hat=4.5, has_t_hat=True)
    fill_prediction_check(msg, 4.0)
    assert msg.has_prediction and msg.t_hat_predicted == 4.0
    assert msg.relative_error == pytest.approx(0.125) == relative_error(4.5, 4.0)
    for bad in (None, math.nan, math.inf, 0.0, -1.0):
        fill_prediction_check(msg, bad)
        assert not msg.has_prediction and msg.t_hat_predicted == 0.0 and msg.relative_error == 0
    msg = _Obj(t_hat=0.0, has_t_hat=False)
    fill_prediction_check(msg, 4.0)
    assert msg.has_prediction and msg.relative_error == 0.0


def test_rclpy_and_offline_messages_serialise_identically() -> None:
    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (`make setup`)")
    from builtin_interfaces.msg import Time
    from nutation_msgs.msg import DamperState, DecayEstimate
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    from nutation_sim.suite.writer import SuiteMessages

    ns = 12_345_678_901
    offline = SuiteMessages()
    stamp = Time(sec=12, nanosec=345_678_901)
    node_state = init_damper_state(DamperState(), model_id=1, frame_id="sc1/body")
    fill_damper_state(node_state, stamp, **STATE)  # type: ignore[arg-type]
    assert node_state.status == 0xFF
    rates = STATE.pop("rates")
    bag_state = offline.damper_state(ns, model="coupled", rates=rates, frame_id="sc1/body", **STATE)  # type: ignore[arg-type]
    assert deserialize_message(bag_state, DamperState) == node_state
    node_imu = init_imu(Imu(), frame_id="sc1/body")
    gyro = (18.86, -0.01, 0.31)
    fill_imu(node_imu, stamp, quaternion=STATE["quaternion"], angular_velocity=gyro, sigma=2e-3)  # type: ignore[arg-type]
    bag_imu = offline.imu(
        ns,
        quaternion=STATE["quaternion"],
        angular_velocity=gyro,
        sigma=2e-3,
        frame_id="sc1/body",  # type: ignore[arg-type]
    )
    assert deserialize_message(bag_imu, Imu) == node_imu
    fields = {"method": "ekf", "status": 2, "alpha": -0.5, "has_t_hat": True, "t_hat": 4.6}
    fields |= {"has_bias": True, "bias_q": 0.011, "bias_r": -0.007, "bias_q_std": 2e-4}
    fields |= {"bias_r_std": 3e-4}
    node_est = DecayEstimate(**fields)
    node_est.header.stamp = stamp
    node_est.header.frame_id = "body"
    fill_prediction_check(node_est, 4.2)
    bag_est = offline.estimate(ns, fields, t_hat_predicted=4.2)
    assert deserialize_message(bag_est, DecayEstimate) == node_est
    assert node_est.has_prediction and node_est.relative_error == pytest.approx(0.4 / 4.2)
