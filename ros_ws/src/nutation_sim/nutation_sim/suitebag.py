"""The suite's messages as CDR without rclpy, and bags in the suite's recording format.

The recorder node and ``nutation-sim simulate`` write the same bag:

=====================  ================================  ==================================
topic                  type                              what
=====================  ================================  ==================================
``/damper_state``      ``nutation_msgs/msg/DamperState``  every output step, stamp = sim time
``/imu``               ``sensor_msgs/msg/Imu``            same stamps; attitude, gyro (+ noise)
``/decay_prediction``  ``nutation_msgs/msg/DecayPrediction``  one message at t = 0, latched QoS
``/decay_estimate``    ``nutation_msgs/msg/DecayEstimate``    optional
=====================  ================================  ==================================

``log_time = publish_time = header.stamp`` in nanoseconds, and the run info
(:func:`nutation_sim.bag.write_run_info`) holds ``DamperParameters.to_dict()`` plus
``model`` and ``initial.q`` ... ``initial.y_dot`` as parameters and
``Prediction.to_dict()`` as the prediction.

Messages are serialised by rosbags' typestore built from the very definitions the
bag's schemas are written from (the ament index, through
:class:`~nutation_sim.bag.SchemaStore`), so a reader decoding with the bag's own
schemas always agrees with the writer. Messages are filled field by field exactly as
the dynamics node fills them (``nodes/dynamics.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.bag import BagWriter, Qos, SchemaStore, write_run_info
from nutation_sim.core.analytic import Prediction
from nutation_sim.core.integrator import InitialState, Trajectory
from nutation_sim.core.params import MODEL_IDS, DamperParameters

__all__ = [
    "DAMPER_STATE",
    "DECAY_ESTIMATE",
    "DECAY_PREDICTION",
    "IMU",
    "MODEL_IDS",
    "SUITE_QOS",
    "SUITE_TOPICS",
    "SuiteBagWriter",
    "SuiteMessages",
    "imu_noise_sigma",
    "run_parameters",
    "stamp_ns",
    "write_trajectory_bag",
]

DAMPER_STATE = "nutation_msgs/msg/DamperState"
IMU = "sensor_msgs/msg/Imu"
DECAY_PREDICTION = "nutation_msgs/msg/DecayPrediction"
DECAY_ESTIMATE = "nutation_msgs/msg/DecayEstimate"

#: Relative topic name -> message type, as the nodes publish them.
SUITE_TOPICS: dict[str, str] = {
    "damper_state": DAMPER_STATE,
    "imu": IMU,
    "decay_prediction": DECAY_PREDICTION,
    "decay_estimate": DECAY_ESTIMATE,
}
#: The QoS the publishers offer (dynamics node: state depth 100, IMU sensor data,
#: prediction transient-local reliable depth 1).
SUITE_QOS: dict[str, Qos] = {
    "damper_state": Qos(depth=100),
    "imu": Qos.sensor_data(),
    "decay_prediction": Qos.latched(),
    "decay_estimate": Qos(depth=10),
}

FloatArray = NDArray[np.float64]


def stamp_ns(seconds: float) -> int:
    """Simulation time [s] -> integer nanoseconds (rounded), >= 0."""
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise ValueError(f"a stamp must be finite and >= 0 s, got {seconds!r}")
    return round(seconds * 1e9)


def imu_noise_sigma(density: float, rate: float) -> float:
    """Discrete white noise of density N [rad/s/sqrt(Hz)] sampled at f_s [Hz]: N sqrt(f_s)."""
    return density * math.sqrt(rate)


def run_parameters(
    params: DamperParameters, model: str, initial: InitialState
) -> dict[str, float | str]:
    """The run-info parameters: DamperParameters.to_dict(), ``model`` and ``initial.*``."""
    out: dict[str, float | str] = dict(params.to_dict())
    out["model"] = model
    out["initial.q"] = initial.q
    out["initial.r"] = initial.r
    out["initial.y"] = initial.y
    out["initial.y_dot"] = initial.y_dot
    return out


class SuiteMessages:
    """Builds and serialises the suite's messages with a rosbags typestore.

    Args:
        schemas: where the definitions come from (default: the ament index).
    """

    def __init__(self, schemas: SchemaStore | None = None) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.schemas = schemas if schemas is not None else SchemaStore()
        self.store: Any = get_typestore(Stores.EMPTY)
        for type_name in (DAMPER_STATE, IMU, DECAY_PREDICTION, DECAY_ESTIMATE):
            definition = self.schemas.get(type_name)
            self.store.register(get_types_from_msg(definition.text, type_name))
        t = self.store.types
        self._time = t["builtin_interfaces/msg/Time"]
        self._header = t["std_msgs/msg/Header"]
        self._vec = t["geometry_msgs/msg/Vector3"]
        self._quat = t["geometry_msgs/msg/Quaternion"]
        self._state = t[DAMPER_STATE]
        self._imu = t[IMU]
        self._prediction = t[DECAY_PREDICTION]
        self._estimate = t[DECAY_ESTIMATE]
        self._params = t["nutation_msgs/msg/DamperParameters"]

    def serialize(self, msg: Any, type_name: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, type_name))

    def header(self, ns: int, frame_id: str) -> Any:
        sec, nanosec = divmod(ns, 1_000_000_000)
        return self._header(stamp=self._time(sec=int(sec), nanosec=int(nanosec)), frame_id=frame_id)

    def vector(self, v: Sequence[float]) -> Any:
        return self._vec(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def damper_state(
        self,
        ns: int,
        *,
        model: str,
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
        external_torque: Sequence[float] = (0.0, 0.0, 0.0),
        contact: int = 0,
        contact_count: int = 0,
        status: int = 0,
        frame_id: str = "body",
    ) -> bytes:
        """One DamperState, CDR; the fields as nodes/dynamics.py fills them."""
        qx, qy, qz, qw = (float(v) for v in quaternion)
        msg = self._state(
            header=self.header(ns, frame_id),
            model=MODEL_IDS[model],
            p=float(rates[0]),
            q=float(rates[1]),
            r=float(rates[2]),
            y=float(y),
            y_dot=float(y_dot),
            orientation=self._quat(x=qx, y=qy, z=qz, w=qw),
            spin_axis=self.vector(spin_axis),
            nutation_angle=float(nutation_angle),
            spin_axis_offset=float(spin_axis_offset),
            energy=float(energy),
            angular_momentum=float(angular_momentum),
            angular_momentum_body=self.vector(angular_momentum_body),
            external_torque=self.vector(external_torque),
            contact=int(contact),
            contact_count=int(contact_count),
            status=int(status) & 0xFF,
        )
        return self.serialize(msg, DAMPER_STATE)

    def imu(
        self,
        ns: int,
        *,
        quaternion: Sequence[float],
        angular_velocity: Sequence[float],
        sigma: float,
        frame_id: str = "body",
    ) -> bytes:
        """One Imu, CDR: true attitude, the given (noisy) rates, covariances as the node."""
        qx, qy, qz, qw = (float(v) for v in quaternion)
        var = max(sigma * sigma, 1e-12)
        msg = self._imu(
            header=self.header(ns, frame_id),
            orientation=self._quat(x=qx, y=qy, z=qz, w=qw),
            # Simulated truth: tiny non-zero variance ("known", REP 145).
            orientation_covariance=np.array([1e-12, 0, 0, 0, 1e-12, 0, 0, 0, 1e-12], float),
            angular_velocity=self.vector(angular_velocity),
            angular_velocity_covariance=np.array([var, 0, 0, 0, var, 0, 0, 0, var], float),
            linear_acceleration=self.vector((0.0, 0.0, 0.0)),
            # No accelerometer: element 0 = -1 marks it absent (REP 145).
            linear_acceleration_covariance=np.array([-1.0, 0, 0, 0, 0, 0, 0, 0, 0], float),
        )
        return self.serialize(msg, IMU)

    def parameters_msg(self, params: DamperParameters) -> Any:
        return self._params(**params.to_message_fields())

    def prediction(self, ns: int, prediction: Prediction, frame_id: str = "body") -> bytes:
        """One DecayPrediction, CDR, as nodes/_common.prediction_to_msg fills it."""
        fields = prediction.to_message_fields()
        del fields["parameters"]
        fields["roots_real"] = np.array(fields["roots_real"], dtype=np.float64)
        fields["roots_imag"] = np.array(fields["roots_imag"], dtype=np.float64)
        msg = self._prediction(
            header=self.header(ns, frame_id),
            parameters=self.parameters_msg(prediction.parameters),
            **fields,
        )
        return self.serialize(msg, DECAY_PREDICTION)

    def estimate(
        self,
        ns: int,
        fields: Mapping[str, Any],
        *,
        t_hat_predicted: float | None = None,
        frame_id: str = "body",
    ) -> bytes:
        """One DecayEstimate, CDR, from ``DecayFit.message_fields()``."""
        f = dict(fields)
        has_prediction = t_hat_predicted is not None and math.isfinite(t_hat_predicted)
        t_hat = float(f.get("t_hat", 0.0))
        rel = (
            (t_hat - t_hat_predicted) / t_hat_predicted
            if t_hat_predicted is not None and has_prediction and f.get("has_t_hat")
            else 0.0
        )
        msg = self._estimate(
            header=self.header(ns, frame_id),
            method=str(f.get("method", "")),
            status=int(f.get("status", 0)),
            alpha=float(f.get("alpha", 0.0)),
            alpha_std=float(f.get("alpha_std", 0.0)),
            nutation_frequency=float(f.get("nutation_frequency", 0.0)),
            nutation_frequency_std=float(f.get("nutation_frequency_std", 0.0)),
            amplitude=float(f.get("amplitude", 0.0)),
            has_t_hat=bool(f.get("has_t_hat", False)),
            t_hat=t_hat,
            t_hat_lower=float(f.get("t_hat_lower", 0.0)),
            t_hat_upper=float(f.get("t_hat_upper", 0.0)),
            t_hat_upper_bounded=bool(f.get("t_hat_upper_bounded", False)),
            samples=int(f.get("samples", 0)),
            converged=bool(f.get("converged", False)),
            has_prediction=bool(has_prediction),
            t_hat_predicted=float(t_hat_predicted) if has_prediction else 0.0,  # type: ignore[arg-type]
            relative_error=float(rel),
        )
        return self.serialize(msg, DECAY_ESTIMATE)


def _topic(namespace: str, name: str) -> str:
    ns = namespace.strip("/")
    return f"/{ns}/{name}" if ns else f"/{name}"


@dataclass
class _Counts:
    damper_state: int = 0
    imu: int = 0
    decay_prediction: int = 0
    decay_estimate: int = 0


class SuiteBagWriter:
    """A :class:`~nutation_sim.bag.BagWriter` that knows the suite's topics.

    ``with SuiteBagWriter(path) as bag: bag.write_run(...); bag.write_state(...)``.
    Topics are declared on first use, under ``namespace`` (``/ns/damper_state``).
    """

    def __init__(
        self,
        path: Path | str,
        *,
        overwrite: bool = False,
        namespace: str = "",
        frame_id: str = "body",
        schemas: SchemaStore | None = None,
        **writer_options: Any,
    ) -> None:
        self.messages = SuiteMessages(schemas)
        self.writer = BagWriter(
            path, overwrite=overwrite, schemas=self.messages.schemas, **writer_options
        )
        self.namespace = namespace
        self.frame_id = frame_id
        self.counts = _Counts()
        self._declared: set[str] = set()

    def __enter__(self) -> SuiteBagWriter:
        self.writer.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.writer.__exit__(exc_type, exc, tb)

    @property
    def path(self) -> Path:
        return self.writer.path

    def topic(self, name: str) -> str:
        """The full topic name of a suite topic (``damper_state`` -> ``/ns/damper_state``)."""
        full = _topic(self.namespace, name)
        if name not in self._declared:
            self.writer.add_topic(full, SUITE_TOPICS[name], qos=SUITE_QOS[name])
            self._declared.add(name)
        return full

    def _write(self, name: str, data: bytes, ns: int) -> None:
        self.writer.write(self.topic(name), data, ns, ns)
        setattr(self.counts, name, getattr(self.counts, name) + 1)

    def write_run(
        self,
        params: DamperParameters,
        model: str,
        initial: InitialState,
        prediction: Prediction,
    ) -> None:
        """Run info (parameters + prediction) and the latched prediction at t = 0."""
        write_run_info(
            self.writer,
            parameters=run_parameters(params, model, initial),
            prediction=_json_safe(prediction.to_dict()),
        )
        self._write("decay_prediction", self.messages.prediction(0, prediction, self.frame_id), 0)

    def write_trajectory(
        self,
        traj: Trajectory,
        *,
        gyro_noise_density: float = 0.0,
        rate: float | None = None,
        seed: int = 0,
        gyro_bias: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Every sample of ``traj`` as DamperState + Imu, stamped with its time.

        The gyro noise is drawn as the dynamics node draws it: one
        ``standard_normal(3) * sigma`` per sample from ``default_rng(seed)``, sigma =
        density sqrt(rate).
        """
        if rate is None:
            rate = 1.0 / float(traj.t[1] - traj.t[0]) if traj.t.size > 1 else 1.0
        sigma = imu_noise_sigma(gyro_noise_density, rate)
        rng = np.random.default_rng(seed)
        model = traj.model
        msgs = self.messages
        bias = [float(b) for b in gyro_bias]
        for i in range(traj.t.size):
            ns = stamp_ns(float(traj.t[i]))
            rates = (float(traj.p[i]), float(traj.q[i]), float(traj.r[i]))
            quat = traj.quaternion[i]
            state = msgs.damper_state(
                ns,
                model=model,
                rates=rates,
                y=float(traj.y[i]),
                y_dot=float(traj.y_dot[i]),
                quaternion=quat,
                spin_axis=traj.spin_axis[i],
                nutation_angle=float(traj.nutation_angle[i]),
                spin_axis_offset=float(traj.spin_axis_offset[i]),
                energy=float(traj.energy[i]),
                angular_momentum=float(traj.angular_momentum[i]),
                angular_momentum_body=traj.angular_momentum_body[i],
                contact=int(traj.contact[i]),
                contact_count=int(traj.contact_count[i]),
                status=int(traj.status[i]),
                frame_id=self.frame_id,
            )
            self._write("damper_state", state, ns)
            noise = rng.standard_normal(3) * sigma if sigma > 0 else np.zeros(3)
            gyro = [rates[k] + bias[k] + float(noise[k]) for k in range(3)]
            imu = msgs.imu(
                ns, quaternion=quat, angular_velocity=gyro, sigma=sigma, frame_id=self.frame_id
            )
            self._write("imu", imu, ns)

    def write_estimate(
        self, t: float, fields: Mapping[str, Any], *, t_hat_predicted: float | None = None
    ) -> None:
        ns = stamp_ns(t)
        data = self.messages.estimate(
            ns, fields, t_hat_predicted=t_hat_predicted, frame_id=self.frame_id
        )
        self._write("decay_estimate", data, ns)

    def set_custom_data(self, key: str, value: str) -> None:
        self.writer.set_custom_data(key, value)


def _json_safe(value: Any) -> Any:
    """NaN and infinities -> None (run info refuses them), recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def write_trajectory_bag(
    path: Path | str,
    traj: Trajectory,
    prediction: Prediction,
    initial: InitialState,
    *,
    overwrite: bool = False,
    namespace: str = "",
    gyro_noise_density: float = 0.0,
    rate: float | None = None,
    seed: int = 0,
    custom_data: Mapping[str, str] | None = None,
) -> SuiteBagWriter:
    """Write a whole simulated run as a suite bag; returns the (finished) writer."""
    params = traj.parameters if traj.parameters is not None else prediction.parameters
    with SuiteBagWriter(path, overwrite=overwrite, namespace=namespace) as bag:
        bag.write_run(params, traj.model, initial, prediction)
        for key, value in (custom_data or {}).items():
            bag.set_custom_data(key, value)
        bag.write_trajectory(traj, gyro_noise_density=gyro_noise_density, rate=rate, seed=seed)
    return bag
