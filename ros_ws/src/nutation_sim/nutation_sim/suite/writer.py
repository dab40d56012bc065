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
schemas always agrees with the writer. DamperState, Imu and DecayEstimate's
prediction check are filled by :mod:`nutation_sim.suite.msgfill`, the functions the nodes
call, so the bag holds exactly what the nodes publish.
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
from nutation_sim.core.gyro import GyroSpec, ImuStream, origin_acceleration
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import MODEL_IDS, DamperParameters
from nutation_sim.core.serialise import finite_or_none
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.suite.msgfill import (
    fill_damper_state,
    fill_imu,
    fill_prediction_check,
    init_damper_state,
    init_imu,
)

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
_DTYPES: dict[str, type[np.generic]] = {
    "float64": np.float64,
    "float32": np.float32,
    "int8": np.int8,
    "int16": np.int16,
    "int32": np.int32,
    "int64": np.int64,
    "uint8": np.uint8,
    "uint16": np.uint16,
    "uint32": np.uint32,
    "uint64": np.uint64,
    "byte": np.uint8,
    "char": np.uint8,
    "octet": np.uint8,
}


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
        # One message object per type, filled in place for every sample.
        self._state_msg = self.zeroed(DAMPER_STATE)
        self._imu_msg = init_imu(self.zeroed(IMU), frame_id="body")

    def serialize(self, msg: Any, type_name: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, type_name))

    def header(self, ns: int, frame_id: str) -> Any:
        sec, nanosec = divmod(ns, 1_000_000_000)
        return self._header(stamp=self._time(sec=int(sec), nanosec=int(nanosec)), frame_id=frame_id)

    def vector(self, v: Sequence[float]) -> Any:
        return self._vec(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def zeroed(self, type_name: str) -> Any:
        """A message of ``type_name`` with every field zero, empty or False."""
        _, fields = self.store.fielddefs[type_name]
        cls = self.store.types[type_name]
        return cls(**{name: self._zero(desc) for name, desc in fields})

    def _zero(self, desc: tuple[Any, Any]) -> Any:
        from rosbags.interfaces import Nodetype

        kind, detail = desc
        if kind == Nodetype.NAME:
            return self.zeroed(detail)
        if kind == Nodetype.BASE:
            base = detail[0]
            if base == "string":
                return ""
            return False if base == "bool" else 0.0 if base.startswith("float") else 0
        (inner_kind, inner), length = detail if kind == Nodetype.ARRAY else (detail[0], 0)
        if inner_kind == Nodetype.BASE and inner[0] in _DTYPES:
            return np.zeros(length, dtype=_DTYPES[inner[0]])
        return [self._zero((inner_kind, inner)) for _ in range(length)]

    def stamp(self, ns: int) -> Any:
        """builtin_interfaces/Time of ``ns`` nanoseconds."""
        sec, nanosec = divmod(ns, 1_000_000_000)
        return self._time(sec=int(sec), nanosec=int(nanosec))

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
        """One DamperState, CDR, filled by :func:`nutation_sim.suite.msgfill.fill_damper_state`
        as the dynamics node fills it."""
        msg = init_damper_state(self._state_msg, model_id=MODEL_IDS[model], frame_id=frame_id)
        fill_damper_state(
            msg,
            self.stamp(ns),
            rates=rates,
            y=y,
            y_dot=y_dot,
            quaternion=quaternion,
            spin_axis=spin_axis,
            nutation_angle=nutation_angle,
            spin_axis_offset=spin_axis_offset,
            energy=energy,
            angular_momentum=angular_momentum,
            angular_momentum_body=angular_momentum_body,
            external_torque=external_torque,
            contact=contact,
            contact_count=contact_count,
            status=status,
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
        linear_acceleration: Sequence[float] | None = None,
    ) -> bytes:
        """One Imu, CDR: true attitude, the given (noisy) rates, covariances as the node
        (:func:`nutation_sim.suite.msgfill.fill_imu`)."""
        msg = self._imu_msg
        if msg.header.frame_id != frame_id:
            init_imu(msg, frame_id=frame_id)
        fill_imu(
            msg,
            self.stamp(ns),
            quaternion=quaternion,
            angular_velocity=angular_velocity,
            sigma=sigma,
            linear_acceleration=linear_acceleration,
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
            t_hat=float(f.get("t_hat", 0.0)),
            t_hat_lower=float(f.get("t_hat_lower", 0.0)),
            t_hat_upper=float(f.get("t_hat_upper", 0.0)),
            t_hat_upper_bounded=bool(f.get("t_hat_upper_bounded", False)),
            samples=int(f.get("samples", 0)),
            converged=bool(f.get("converged", False)),
            has_bias=bool(f.get("has_bias", False)),
            bias_q=float(f.get("bias_q", 0.0)),
            bias_r=float(f.get("bias_r", 0.0)),
            bias_q_std=float(f.get("bias_q_std", 0.0)),
            bias_r_std=float(f.get("bias_r_std", 0.0)),
            has_prediction=False,
            t_hat_predicted=0.0,
            relative_error=0.0,
        )
        fill_prediction_check(msg, t_hat_predicted)
        return self.serialize(msg, DECAY_ESTIMATE)


def _origin_accelerations(
    traj: Telemetry, body_rates: np.ndarray, rate_dot: np.ndarray, needed: bool
) -> np.ndarray:
    """The body origin's acceleration [m/s^2] at each sample (zeros on a pivot, without
    parameters, or when no accelerometer is written); y'' by central differences."""
    params = traj.parameters
    out = np.zeros((traj.samples, 3))
    if not needed or params is None or params.mount != "free" or traj.samples < 2:
        return out
    y, y_dot = traj.need("y"), traj.need("y_dot")
    y_ddot = np.gradient(y_dot, traj.t)
    for i in range(traj.samples):
        x = (*body_rates[i], y[i], y_dot[i])
        dx = (*rate_dot[i], y_dot[i], y_ddot[i])
        out[i] = origin_acceleration(x, dx, params)
    return out


#: Telemetry columns written into DamperState under their own names.
_STATE_COLUMNS = (
    "y",
    "y_dot",
    "spin_axis",
    "nutation_angle",
    "spin_axis_offset",
    "energy",
    "angular_momentum",
    "angular_momentum_body",
)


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
            prediction=finite_or_none(prediction.to_dict()),
        )
        self._write("decay_prediction", self.messages.prediction(0, prediction, self.frame_id), 0)

    def write_trajectory(
        self,
        traj: Telemetry,
        *,
        gyro_noise_density: float = 0.0,
        rate: float | None = None,
        seed: int = 0,
        gyro_bias: Sequence[float] = (0.0, 0.0, 0.0),
        gyro: GyroSpec | None = None,
        imu_position: Sequence[float] | None = None,
    ) -> None:
        """Every sample of ``traj`` (a simulation's telemetry: every column but
        ``external_torque``, which defaults to zero) as DamperState, stamped with its
        time, and the gyro's samples as Imu.

        The gyro is the dynamics node's (:class:`nutation_sim.core.gyro.ImuStream`):
        ``gyro`` or, without it, white noise of ``gyro_noise_density`` plus the
        constant ``gyro_bias`` from ``seed``. With ``imu_position`` [m] the Imu also
        carries the specific force there (rate derivatives by central differences;
        free-floating, the body origin's acceleration from them and ``traj.parameters``).
        """
        if rate is None:
            rate = 1.0 / float(traj.t[1] - traj.t[0]) if traj.t.size > 1 else 1.0
        spec = gyro or GyroSpec(
            angle_random_walk=gyro_noise_density,
            turn_on_bias=(float(gyro_bias[0]), float(gyro_bias[1]), float(gyro_bias[2])),
            seed=seed,
        )
        t0 = float(traj.t[0]) if traj.samples else 0.0
        stream = ImuStream(spec, rate, t0=t0, position=imu_position or (0.0, 0.0, 0.0))
        sigma = math.sqrt(spec.rate_variance(stream.gyro.rate))
        body_rates = np.stack([traj.need("p"), traj.q, traj.r], axis=1)
        rate_dot = np.gradient(body_rates, traj.t, axis=0) if traj.samples > 1 else 0.0 * body_rates
        origin = _origin_accelerations(traj, body_rates, rate_dot, imu_position is not None)
        msgs = self.messages
        columns = {
            name: traj.need(name).tolist()
            for name in (*_STATE_COLUMNS, "p", "quaternion", "contact", "contact_count", "status")
        }
        torque = (
            traj.external_torque.tolist()
            if traj.external_torque is not None
            else [(0.0, 0.0, 0.0)] * traj.samples
        )
        for i, t in enumerate(traj.t.tolist()):
            ns = stamp_ns(t)
            rates = (columns["p"][i], float(traj.q[i]), float(traj.r[i]))
            quat = columns["quaternion"][i]
            state = msgs.damper_state(
                ns,
                model=traj.model,
                rates=rates,
                quaternion=quat,
                external_torque=torque[i],
                contact=columns["contact"][i],
                contact_count=columns["contact_count"][i],
                status=columns["status"][i],
                frame_id=self.frame_id,
                **{name: columns[name][i] for name in _STATE_COLUMNS},
            )
            self._write("damper_state", state, ns)
            for sample in stream.step(t, rates, rate_dot[i], origin[i]):
                ns_imu = stamp_ns(sample.t)
                imu = msgs.imu(
                    ns_imu,
                    quaternion=quat,
                    angular_velocity=sample.gyro,
                    sigma=sigma,
                    frame_id=self.frame_id,
                    linear_acceleration=None if imu_position is None else sample.specific_force,
                )
                self._write("imu", imu, ns_imu)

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


def write_trajectory_bag(
    path: Path | str,
    traj: Telemetry,
    prediction: Prediction,
    initial: InitialState,
    *,
    overwrite: bool = False,
    namespace: str = "",
    gyro_noise_density: float = 0.0,
    rate: float | None = None,
    seed: int = 0,
    custom_data: Mapping[str, str] | None = None,
    gyro: GyroSpec | None = None,
    imu_position: Sequence[float] | None = None,
) -> SuiteBagWriter:
    """Write a whole simulated run as a suite bag; returns the (finished) writer."""
    params = traj.parameters if traj.parameters is not None else prediction.parameters
    with SuiteBagWriter(path, overwrite=overwrite, namespace=namespace) as bag:
        bag.write_run(params, traj.model, initial, prediction)
        for key, value in (custom_data or {}).items():
            bag.set_custom_data(key, value)
        bag.write_trajectory(
            traj,
            gyro_noise_density=gyro_noise_density,
            rate=rate,
            seed=seed,
            gyro=gyro,
            imu_position=imu_position,
        )
    return bag
