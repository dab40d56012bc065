"""Telemetry of a recorded (or simulated) run, read back from a suite bag.

* :func:`read_telemetry` -> :class:`~nutation_sim.core.telemetry.Telemetry`, the
  suite's one columnar time series: every field of a DamperState topic
  (:func:`read_damper_states`), or the rates and attitude of an Imu topic
  (:func:`read_rates`);
* :func:`read_body_rates` -> ``(t, p, q, r)`` arrays from a DamperState or Imu topic;
* :func:`read_stored_run` / :func:`require_stored_run` -> :class:`StoredRun`, the
  parameters, model, initial state and prediction the bag was made with.

Topic choice (``topic=None``): the topic whose type is
``nutation_msgs/msg/DamperState`` (whatever its namespace), else the one whose type is
``sensor_msgs/msg/Imu``; two candidates of the same type are ambiguous and need an
explicit topic. A topic may be given without its leading slash.

Vehicles: a fleet's bag holds one vehicle per namespace (``/sc1/damper_state``,
``/sc2/damper_state``...; :func:`vehicle_namespaces` lists the namespaces that have
a DamperState or Imu topic). ``namespace="/sc2"`` picks one: the topic choice is made
among that namespace's topics, and a relative ``topic`` is resolved in it. Without a
namespace or an explicit topic, a bag of several vehicles is refused with the list
of its namespaces (:class:`VehicleChoiceError`) instead of a guess. The stored run of
a vehicle in such a bag is its own ``decay_prediction``'s first message: the bag's
run info holds whichever vehicle's prediction the recorder received first.

Samples are ordered by ``header.stamp`` (not by log time, which a recorder takes on
arrival); samples repeating an earlier stamp and samples with any non-finite value
are dropped and counted (``Telemetry.duplicates``, ``non_finite``).

Every failure is a :class:`~nutation_sim.errors.BagError` subclass with a one-line
message, one class per remedy (:mod:`nutation_sim.suite.errors`):
:class:`~nutation_sim.suite.errors.TelemetryTopicError` (no such topic, none of a
usable type, one of the wrong type, several candidates, no usable sample: name
another topic) and :class:`~nutation_sim.suite.errors.RunInfoError` (the stored run
is missing or invalid: give the parameters).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.bag.reader import BagReader, TopicInfo
from nutation_sim.bag.runinfo import read_run_info
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.errors import NutationSimError
from nutation_sim.suite.errors import RunInfoError, TelemetryTopicError

__all__ = [
    "DAMPER_STATE_TYPE",
    "DECAY_PREDICTION_TYPE",
    "IMU_TYPE",
    "SLIDER_STATE_TYPE",
    "SliderStates",
    "StoredRun",
    "VehicleChoiceError",
    "find_telemetry_topic",
    "normalise_namespace",
    "read_body_rates",
    "read_damper_states",
    "read_rates",
    "read_slider_states",
    "read_stored_run",
    "read_telemetry",
    "require_stored_run",
    "sibling_state_topic",
    "topic_namespace",
    "vehicle_namespaces",
    "with_slider_states",
]

DAMPER_STATE_TYPE = "nutation_msgs/msg/DamperState"
#: The co-simulated slider's state (the ``damper`` node's ``slider_state``).
SLIDER_STATE_TYPE = "nutation_msgs/msg/SliderState"
#: A slider state stamped up to this much after a rate sample still belongs to it
#: (stamps are rounded to whole nanoseconds on both sides) [ns].
_STAMP_TOLERANCE_NS = 1000
IMU_TYPE = "sensor_msgs/msg/Imu"
DECAY_PREDICTION_TYPE = "nutation_msgs/msg/DecayPrediction"
RATE_TYPES = (DAMPER_STATE_TYPE, IMU_TYPE)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# ---------------------------------------------------------------------------------
# Topic choice


class VehicleChoiceError(TelemetryTopicError):
    """The bag holds several vehicles (namespaces) and none was chosen, or not the one
    named: the message lists the bag's vehicle namespaces. Pick one (``--namespace``)."""


def _topic_list(topics: Iterable[TopicInfo]) -> str:
    listed = [f"{t.name} ({t.type})" for t in topics]
    return ", ".join(listed) if listed else "no topics"


def topic_namespace(name: str) -> str:
    """The namespace of a topic name: ``/sc2/imu`` -> ``/sc2``, ``/imu`` -> ``/``."""
    head = "/" + name.strip("/")
    head = head.rsplit("/", 1)[0]
    return head or "/"


def normalise_namespace(namespace: str) -> str:
    """``sc2``, ``/sc2/`` -> ``/sc2``; ``""`` and ``/`` -> ``/`` (the root)."""
    inner = namespace.strip().strip("/")
    return "/" + inner


def _natural(name: str) -> list[Any]:
    """Sort key that puts /sc2 before /sc10."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def vehicle_namespaces(topics: Iterable[TopicInfo]) -> list[str]:
    """The namespaces that hold a vehicle's telemetry (a DamperState or Imu topic),
    in natural order (``/sc2`` before ``/sc10``)."""
    found = {topic_namespace(t.name) for t in topics if t.type in RATE_TYPES}
    return sorted(found, key=_natural)


def _vehicles_text(namespaces: list[str]) -> str:
    return f"{len(namespaces)} vehicles ({', '.join(namespaces)})"


def _in_namespace(reader: BagReader, topics: list[TopicInfo], namespace: str) -> list[TopicInfo]:
    """``topics`` in ``namespace``; VehicleChoiceError when the bag has none there."""
    inside = [t for t in topics if topic_namespace(t.name) == namespace]
    if not inside:
        vehicles = vehicle_namespaces(topics)
        raise VehicleChoiceError(
            f"bag {reader.path} has no topic in namespace {namespace}; it holds "
            + (_vehicles_text(vehicles) if vehicles else _topic_list(topics))
        )
    return inside


def _named_topic(
    reader: BagReader, topic: str, types: tuple[str, ...], namespace: str | None
) -> TopicInfo:
    topics = reader.topics
    if namespace is not None and not topic.startswith("/"):
        topic = namespace.rstrip("/") + "/" + topic
    by_name = {t.name: t for t in topics}
    info = by_name.get(topic) or by_name.get("/" + topic.lstrip("/"))
    if info is None:
        vehicles = vehicle_namespaces(topics)
        holds = (
            f"it holds {_vehicles_text(vehicles)}: pick one with --namespace"
            if namespace is None and len(vehicles) > 1
            else f"it has {_topic_list(topics)}"
        )
        raise TelemetryTopicError(f"bag {reader.path} has no topic {topic!r}; {holds}")
    if namespace is not None and topic_namespace(info.name) != namespace:
        raise VehicleChoiceError(f"topic {info.name} is not in namespace {namespace}")
    if info.type not in types:
        raise TelemetryTopicError(
            f"topic {info.name} of bag {reader.path} is {info.type or 'of unknown type'}; "
            f"expected {' or '.join(types)}"
        )
    return info


def find_telemetry_topic(
    reader: BagReader,
    topic: str | None = None,
    types: tuple[str, ...] = RATE_TYPES,
    namespace: str | None = None,
) -> TopicInfo:
    """The telemetry topic of ``reader``: ``topic`` if given (checked; a relative name
    is resolved in ``namespace``), else the first of ``types`` (in that order of
    preference) that exactly one topic of ``namespace`` (None: of the bag, which
    must then hold one vehicle) has."""
    ns = None if namespace is None else normalise_namespace(namespace)
    if topic is not None:
        return _named_topic(reader, topic, types, ns)
    topics = reader.topics
    if ns is not None:
        topics = _in_namespace(reader, topics, ns)
    else:
        vehicles = vehicle_namespaces(topics)
        if len(vehicles) > 1:
            raise VehicleChoiceError(
                f"bag {reader.path} holds {_vehicles_text(vehicles)}: pick one with --namespace"
            )
    for wanted in types:
        found = [t for t in topics if t.type == wanted]
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise TelemetryTopicError(
                f"bag {reader.path} has {len(found)} {wanted} topics "
                f"({', '.join(t.name for t in found)}): say which with --topic"
            )
    where = "" if ns is None else f" in namespace {ns}"
    raise TelemetryTopicError(
        f"bag {reader.path} has no {' or '.join(types)} topic{where}; it has {_topic_list(topics)}"
    )


# ---------------------------------------------------------------------------------
# Decoding


def _stamp_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _vec(v: Any) -> tuple[float, float, float]:
    return (float(v.x), float(v.y), float(v.z))


def _quat(q: Any) -> tuple[float, float, float, float]:
    return (float(q.x), float(q.y), float(q.z), float(q.w))


_STATE_SCALARS = (
    "p",
    "q",
    "r",
    "y",
    "y_dot",
    "nutation_angle",
    "spin_axis_offset",
    "energy",
    "angular_momentum",
)
_STATE_INTS = ("model", "contact", "contact_count", "status")
# scalars, orientation (4), spin_axis, H body, external torque (3 each), integers
_STATE_WIDTH = len(_STATE_SCALARS) + 4 + 3 * 3 + len(_STATE_INTS)


def _state_row(msg: Any) -> list[float]:
    row = [float(getattr(msg, name)) for name in _STATE_SCALARS]
    row += _quat(msg.orientation)
    row += _vec(msg.spin_axis)
    row += _vec(msg.angular_momentum_body)
    row += _vec(msg.external_torque)
    row += [float(getattr(msg, name)) for name in _STATE_INTS]
    return row


def _imu_row(msg: Any) -> list[float]:
    w = msg.angular_velocity
    return [float(w.x), float(w.y), float(w.z), *_quat(msg.orientation)]


def _state_rates_row(msg: Any) -> list[float]:
    return [float(msg.p), float(msg.q), float(msg.r), *_quat(msg.orientation)]


@dataclass(frozen=True)
class _Decoded:
    info: TopicInfo
    t: FloatArray
    rows: FloatArray
    total: int
    duplicates: int
    non_finite: int


def _decode(
    path: Path | str,
    topic: str | None,
    types: tuple[str, ...],
    width: int,
    kind: str,
    namespace: str | None = None,
) -> _Decoded:
    with BagReader(path) as reader:
        info = find_telemetry_topic(reader, topic, types, namespace)
        row_of: Callable[[Any], list[float]]
        if info.type == DAMPER_STATE_TYPE:
            row_of = _state_row if kind == "states" else _state_rates_row
        else:
            row_of = _imu_row
        stamps: list[int] = []
        rows: list[list[float]] = []
        for message in reader.messages([info.name], raw=False):
            stamps.append(_stamp_ns(message.data))
            rows.append(row_of(message.data))
    total = len(rows)
    if total == 0:
        raise TelemetryTopicError(f"topic {info.name} of bag {path} holds no message")
    data = np.asarray(rows, dtype=np.float64).reshape(total, width)
    ns = np.asarray(stamps, dtype=np.int64)
    finite = np.all(np.isfinite(data), axis=1)
    non_finite = int(np.count_nonzero(~finite))
    data, ns = data[finite], ns[finite]
    order = np.argsort(ns, kind="stable")
    data, ns = data[order], ns[order]
    keep = np.ones(ns.size, dtype=bool)
    keep[1:] = ns[1:] != ns[:-1]
    duplicates = int(np.count_nonzero(~keep))
    data, ns = data[keep], ns[keep]
    if ns.size == 0:
        raise TelemetryTopicError(
            f"topic {info.name} of bag {path}: none of its {total} messages has finite values"
        )
    t: FloatArray = ns.astype(np.float64) * 1e-9
    return _Decoded(info, t, data, total, duplicates, non_finite)


_MODELS = {0: "paper", 1: "coupled"}


def _model_name(ids: FloatArray) -> str:
    """The model name of a DamperState topic's model ids ('' when mixed or unknown)."""
    found = {int(v) for v in ids}
    return _MODELS.get(found.pop(), "") if len(found) == 1 else ""


def read_rates(
    path: Path | str, topic: str | None = None, *, namespace: str | None = None
) -> Telemetry:
    """Body rates and attitude of ``topic`` (default: see the module docstring; of the
    vehicle in ``namespace``): :class:`~nutation_sim.core.telemetry.Telemetry` with
    ``t``, ``p``, ``q``, ``r`` and ``quaternion`` (the gyro's rates, noise included,
    for an Imu)."""
    d = _decode(path, topic, RATE_TYPES, 7, "rates", namespace)
    rows = d.rows
    return Telemetry(
        t=d.t,
        p=rows[:, 0].copy(),
        q=rows[:, 1].copy(),
        r=rows[:, 2].copy(),
        quaternion=rows[:, 3:7].copy(),
        topic=d.info.name,
        type=d.info.type,
        total=d.total,
        duplicates=d.duplicates,
        non_finite=d.non_finite,
    )


def read_body_rates(
    path: Path | str, topic: str | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(t [s], p, q, r [rad/s])`` from a DamperState or Imu topic, sorted by stamp,
    duplicated and non-finite samples dropped (see :func:`read_rates` for the counts)."""
    rates = read_rates(path, topic)
    p: FloatArray = rates.need("p")
    return rates.t, p, rates.q, rates.r


def read_damper_states(
    path: Path | str, topic: str | None = None, *, namespace: str | None = None
) -> Telemetry:
    """Every numeric field of the DamperState ``topic`` (default: the bag's, or the
    ``namespace`` vehicle's, DamperState topic) as
    :class:`~nutation_sim.core.telemetry.Telemetry` columns; ``model`` is the name of
    the messages' model id."""
    d = _decode(path, topic, (DAMPER_STATE_TYPE,), _STATE_WIDTH, "states", namespace)
    rows = d.rows
    scalars = {name: rows[:, i].copy() for i, name in enumerate(_STATE_SCALARS)}
    k = len(_STATE_SCALARS)
    ints = {name: rows[:, k + 13 + i].astype(np.int64) for i, name in enumerate(_STATE_INTS)}
    return Telemetry(
        t=d.t,
        quaternion=rows[:, k : k + 4].copy(),
        spin_axis=rows[:, k + 4 : k + 7].copy(),
        angular_momentum_body=rows[:, k + 7 : k + 10].copy(),
        external_torque=rows[:, k + 10 : k + 13].copy(),
        contact=ints["contact"],
        contact_count=ints["contact_count"],
        status=ints["status"],
        model=_model_name(rows[:, k + 13]),
        topic=d.info.name,
        type=d.info.type,
        total=d.total,
        duplicates=d.duplicates,
        non_finite=d.non_finite,
        **scalars,
    )


def read_telemetry(
    path: Path | str, topic: str | None = None, *, namespace: str | None = None
) -> Telemetry:
    """The telemetry of ``topic`` (default: see the module docstring; of the vehicle
    in ``namespace``): every DamperState column, or the rates and attitude of an Imu."""
    with BagReader(path) as reader:
        info = find_telemetry_topic(reader, topic, namespace=namespace)
    if info.type == DAMPER_STATE_TYPE:
        return read_damper_states(path, info.name)
    return read_rates(path, info.name)


# ---------------------------------------------------------------------------------
# The stored run


@dataclass(frozen=True)
class StoredRun:
    """What a bag says about the run that made it.

    Attributes:
        parameters: :class:`~nutation_sim.core.DamperParameters`.
        model: ``'paper'`` or ``'coupled'``.
        initial: :class:`~nutation_sim.core.InitialState` (t = 0).
        prediction: the stored ``Prediction.to_dict()`` (recomputed when the run
            came from a DecayPrediction message).
        raw_parameters: the stored parameter mapping as written.
        source: ``'mcap'`` or ``'custom_data'`` (run info), or
            ``'decay_prediction'`` (the latched topic).
    """

    parameters: Any
    model: str
    initial: Any
    prediction: dict[str, Any]
    raw_parameters: dict[str, Any]
    source: str


def _from_prediction_topic(reader: BagReader, namespace: str | None = None) -> StoredRun | None:
    """The run of the first DecayPrediction message (of ``namespace``'s topic, when
    given); None without one."""
    from nutation_sim.core.analytic import predict
    from nutation_sim.core.integrator import InitialState
    from nutation_sim.core.params import DamperParameters

    topics = [
        t
        for t in reader.topics
        if t.type == DECAY_PREDICTION_TYPE
        and t.message_count
        and (namespace is None or topic_namespace(t.name) == namespace)
    ]
    if not topics:
        return None
    message = next(iter(reader.messages([topics[0].name], raw=False)), None)
    if message is None:
        return None
    msg = message.data
    pm = msg.parameters
    model = _MODELS.get(int(msg.model))
    if model is None:
        raise RunInfoError(
            f"the DecayPrediction on {topics[0].name} has an unknown model {msg.model}"
        )
    try:
        params = DamperParameters.from_message_fields(
            {f.name: getattr(pm, f.name) for f in dataclasses.fields(pm)}
        )
        r0 = float(msg.initial_r)
        initial = InitialState(r=r0)
        prediction = predict(params, model, r0 if r0 != 0.0 else None).to_dict()
    except NutationSimError as exc:
        raise RunInfoError(
            f"the DecayPrediction on {topics[0].name} of {reader.path} holds invalid "
            f"parameters: {exc}"
        ) from None
    raw: dict[str, Any] = dict(params.to_dict())
    raw["model"] = model
    raw["initial.r"] = r0
    return StoredRun(params, model, initial, prediction, raw, "decay_prediction")


def _fleet_run(reader: BagReader, namespace: str | None, vehicles: list[str]) -> StoredRun | None:
    """The stored run of one vehicle of a bag of several (its own DecayPrediction)."""
    if namespace is None:
        raise VehicleChoiceError(
            f"bag {reader.path} holds {_vehicles_text(vehicles)}, each with its own "
            "parameters: pick one with --namespace"
        )
    if namespace not in vehicles:
        raise VehicleChoiceError(
            f"bag {reader.path} has no vehicle in namespace {namespace}; it holds "
            f"{_vehicles_text(vehicles)}"
        )
    run = _from_prediction_topic(reader, namespace)
    if run is None:
        raise RunInfoError(
            f"bag {reader.path}: vehicle {namespace} has no DecayPrediction message, and "
            "the bag's run info may be another vehicle's: give them with --params FILE"
        )
    return run


def read_stored_run(
    path: Path | str, *, use_prediction_topic: bool = True, namespace: str | None = None
) -> StoredRun | None:
    """The run a bag stores: its run info, else (``use_prediction_topic``) the first
    DecayPrediction message's parameters; None when it has neither.

    A bag of several vehicles (see the module docstring) needs ``namespace``: the
    run is then that vehicle's DecayPrediction's (VehicleChoiceError without a
    namespace, RunInfoError when the vehicle has no prediction)."""
    from nutation_sim.config.paramfile import parameters_from_mapping

    ns = None if namespace is None else normalise_namespace(namespace)
    with BagReader(path) as reader:
        vehicles = vehicle_namespaces(reader.topics)
        if len(vehicles) > 1:
            return _fleet_run(reader, ns, vehicles)
        info = read_run_info(reader)
        if info is None or not info.parameters:
            return _from_prediction_topic(reader) if use_prediction_topic else None
        try:
            params, model, initial = parameters_from_mapping(info.parameters)
        except NutationSimError as exc:
            raise RunInfoError(
                f"bag {path}: the stored run parameters are invalid: {exc}"
            ) from None
        return StoredRun(
            params, model, initial, dict(info.prediction), dict(info.parameters), info.source
        )


def require_stored_run(
    path: Path | str, *, use_prediction_topic: bool = True, namespace: str | None = None
) -> StoredRun:
    """:func:`read_stored_run`, raising :class:`RunInfoError` when there is none."""
    run = read_stored_run(path, use_prediction_topic=use_prediction_topic, namespace=namespace)
    if run is None:
        raise RunInfoError(
            f"bag {path} stores no run parameters (no nutation_sim run info"
            + (", no DecayPrediction message" if use_prediction_topic else "")
            + "): give them with --params FILE"
        )
    return run


@dataclass(frozen=True)
class SliderStates:
    """A bag's nutation_msgs/SliderState topic, sorted by stamp (repeated stamps and
    non-finite samples dropped), SI units.

    Attributes: topic; t: stamps, the end of each lockstep interval [s]; position y
    [m]; velocity y' [m/s]; contact (CONTACT_*); contact_count: end-stop impacts
    since start or reset [1]; status: SliderState's STATUS_* bits; rejected, held,
    resets: the damper's counters in the last message logged [1].
    """

    topic: str
    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    contact: IntArray
    contact_count: IntArray
    status: IntArray
    rejected: int
    held: int
    resets: int


def _slider_topic(reader: Any, beside: str | None) -> str | None:
    names = [t.name for t in reader.topics if t.type == SLIDER_STATE_TYPE]
    if beside is None:
        return names[0] if names else None
    namespace = beside.rsplit("/", 1)[0]
    found = [n for n in names if n.rsplit("/", 1)[0] == namespace]
    return found[0] if len(found) == 1 else None


def read_slider_states(path: Path | str, beside: str | None = None) -> SliderStates | None:
    """The SliderState topic of the bag at ``path``: the one in the namespace of
    topic ``beside`` (None unless exactly one is), or with ``beside`` None the
    first. None when there is no such topic or it holds no finite message."""
    from nutation_sim.bag.reader import BagReader

    with BagReader(path) as reader:
        topic = _slider_topic(reader, beside)
        if topic is None:
            return None
        rows = [
            (
                int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec),
                m.position, m.velocity, m.contact, m.contact_count, m.status,
                m.rejected_count, m.held_count, m.reset_count,
            )
            for m in (message.data for message in reader.messages([topic], raw=False))
        ]  # fmt: skip
    arr = np.array(rows, dtype=np.float64).reshape(-1, 9)
    ns = np.array([r[0] for r in rows], dtype=np.int64)
    finite = np.all(np.isfinite(arr[:, 1:3]), axis=1)
    if not np.any(finite):
        return None
    last = arr[-1]
    ns, arr = ns[finite], arr[finite]
    _, first = np.unique(ns, return_index=True)  # sorted by stamp, first of a repeat
    ns, arr = ns[first], arr[first]
    return SliderStates(
        topic=topic,
        t=ns.astype(np.float64) * 1e-9,
        position=arr[:, 1].copy(),
        velocity=arr[:, 2].copy(),
        contact=arr[:, 3].astype(np.int64),
        contact_count=arr[:, 4].astype(np.int64),
        status=arr[:, 5].astype(np.int64),
        rejected=int(last[6]),
        held=int(last[7]),
        resets=int(last[8]),
    )


def with_slider_states(
    tel: Telemetry, slider: SliderStates, initial: InitialState | None = None
) -> Telemetry:
    """``tel`` (rates of the same run, absolute stamps [s]) with the columns y [m],
    y_dot [m/s], contact and contact_count from ``slider``: each sample takes the
    latest slider state stamped at or before it (the damper stamps t_k + step, the
    host's imu t_k, so they meet at t_1, t_2, ...); samples before the first slider
    state take ``initial``'s slider state (y, y_dot; at rest when None), no contact."""
    ns_tel = np.round(tel.t * 1e9).astype(np.int64)
    ns_sl = np.round(slider.t * 1e9).astype(np.int64)
    i = np.searchsorted(ns_sl, ns_tel + _STAMP_TOLERANCE_NS, side="right") - 1
    before = i < 0
    j = np.maximum(i, 0)
    y0, yd0 = (0.0, 0.0) if initial is None else (initial.y, initial.y_dot)
    return dataclasses.replace(
        tel,
        y=np.where(before, y0, slider.position[j]),
        y_dot=np.where(before, yd0, slider.velocity[j]),
        contact=np.where(before, 0, slider.contact[j]),
        contact_count=np.where(before, 0, slider.contact_count[j]),
    )


def sibling_state_topic(path: Path | str, topic: str) -> str | None:
    """The DamperState topic in the same namespace as ``topic``, if there is one."""
    from nutation_sim.bag.reader import BagReader

    namespace = topic.rsplit("/", 1)[0]
    with BagReader(path) as reader:
        found = [
            t.name
            for t in reader.topics
            if t.type == DAMPER_STATE_TYPE and t.name.rsplit("/", 1)[0] == namespace
        ]
    return found[0] if len(found) == 1 else None
