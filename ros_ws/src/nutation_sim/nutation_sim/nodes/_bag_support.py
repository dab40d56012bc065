"""What the recorder and the player share: message types, raw subscriptions, QoS
between rclpy and the bag layer, and the run info a DecayPrediction carries.

Policy names are rclpy's own short keys (``QoSPolicyEnum.short_key`` /
``get_from_short_key``: ``keep_last``, ``best_effort``, ``transient_local``...),
which are also the names rosbag2 writes in metadata version 9 and the bag layer's
:class:`~nutation_sim.bag.Qos` uses.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSPolicyEnum,
    QoSProfile,
    ReliabilityPolicy,
)

from nutation_sim.bag import Qos
from nutation_sim.bag.errors import UnknownTypeError
from nutation_sim.bag.qos import DURATION_INFINITE
from nutation_sim.core.params import MOUNT_NAMES
from nutation_sim.errors import ParameterError
from nutation_sim.nodes._common import MODEL_NAMES, all_finite

_RMW_DURATION_INFINITE = 9223372036854775807
_Policy = TypeVar("_Policy", bound=QoSPolicyEnum)


# --- message types -----------------------------------------------------------


def get_message(type_name: str) -> Any:
    """The Python class of an installed message type ``pkg/msg/Type`` (or ``pkg/Type``).

    Raises UnknownTypeError with the reason when the package or the type is missing.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownTypeError(
            f"{type_name!r} is not a message type name (pkg/msg/Type)", type_name=type_name
        )
    package, kind, name = parts
    try:
        module = importlib.import_module(f"{package}.{kind}")
    except ImportError as exc:
        raise UnknownTypeError(
            f"message type {type_name} is not installed (cannot import {package}.{kind}: {exc})",
            type_name=type_name,
        ) from None
    cls = getattr(module, name, None)
    if cls is None or not hasattr(cls, "get_fields_and_field_types"):
        raise UnknownTypeError(
            f"message type {type_name} is not installed ({package}.{kind} has no {name})",
            type_name=type_name,
        )
    return cls


def take_queued(
    subscription: Any, limit: int, deadline: float | None = None
) -> Iterator[tuple[bytes, Any]]:
    """The (data, info) of messages still queued in a raw subscription, taken one at a
    time: at most ``limit``, and none once ``deadline`` (time.monotonic() [s]) is past.

    Raises AttributeError for an rclpy without ``Subscription.handle.take_message``.
    """
    for _ in range(limit):
        if deadline is not None and time.monotonic() >= deadline:
            return
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, True)
        if taken is None:
            return
        yield taken


# --- QoS conversions ------------------------------------------------------------


def policy_name(policy: Any) -> str:
    """rclpy's short key of a policy (``reliable``, ``transient_local``...)."""
    try:
        return str(policy.short_key)
    except AttributeError:  # not a QoSPolicyEnum member, or a value it does not name
        return "unknown"


def _policy(enum: type[_Policy], name: str, allowed: Sequence[_Policy]) -> _Policy | None:
    """The member of ``enum`` whose short key is ``name``, if it is one of ``allowed``."""
    try:
        member = enum(enum.get_from_short_key(name))
    except (KeyError, ValueError):
        return None
    return member if member in allowed else None


def _policy_or(enum: type[_Policy], name: str, allowed: Sequence[_Policy], default: _Policy) -> Any:
    member = _policy(enum, name, allowed)
    return default if member is None else member


def _duration_pair(value: Duration) -> tuple[int, int]:
    ns = value.nanoseconds
    if ns >= _RMW_DURATION_INFINITE:
        return DURATION_INFINITE
    sec, nsec = divmod(ns, 1_000_000_000)
    return (int(sec), int(nsec))


def _pair_duration(value: tuple[int, int]) -> Duration:
    if tuple(value) == DURATION_INFINITE:
        return Duration(nanoseconds=_RMW_DURATION_INFINITE)
    return Duration(seconds=value[0], nanoseconds=value[1])


def qos_to_bag(profile: QoSProfile) -> Qos:
    """An rclpy profile (e.g. a publisher's offered QoS) as the bag layer's Qos."""
    return Qos(
        history=policy_name(profile.history),
        depth=int(profile.depth),
        reliability=policy_name(profile.reliability),
        durability=policy_name(profile.durability),
        deadline=_duration_pair(profile.deadline),
        lifespan=_duration_pair(profile.lifespan),
        liveliness=policy_name(profile.liveliness),
        liveliness_lease_duration=_duration_pair(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


_HISTORIES = (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL)
_RELIABILITIES = (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT)
_DURABILITIES = (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL)
_LIVELINESSES = (LivelinessPolicy.AUTOMATIC, LivelinessPolicy.MANUAL_BY_TOPIC)


def qos_from_bag(qos: Qos, *, depth: int | None = None) -> QoSProfile:
    """A bag Qos as an rclpy profile. Unknown or system-default policies become the
    rclpy defaults (keep_last, reliable, volatile); unspecified durations stay unset."""
    profile = QoSProfile(
        history=_policy_or(HistoryPolicy, qos.history, _HISTORIES, HistoryPolicy.KEEP_LAST),
        depth=max(1, depth if depth is not None else qos.depth),
        reliability=_policy_or(
            ReliabilityPolicy, qos.reliability, _RELIABILITIES, ReliabilityPolicy.RELIABLE
        ),
        durability=_policy_or(
            DurabilityPolicy, qos.durability, _DURABILITIES, DurabilityPolicy.VOLATILE
        ),
    )
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        value = getattr(qos, name)
        if tuple(value) not in ((0, 0), DURATION_INFINITE):
            setattr(profile, name, _pair_duration(value))
    liveliness = _policy(LivelinessPolicy, qos.liveliness, _LIVELINESSES)
    if liveliness is not None:
        profile.liveliness = liveliness
    return profile


#: Publisher depth of replayed volatile topics (a burst in the bag is not dropped on our side).
VOLATILE_DEPTH = 1000


def replay_qos(profiles: Sequence[Qos]) -> QoSProfile:
    """The publisher profile that reproduces what the recorded publishers offered:
    best-effort if any was, transient-local (with their depth) if all were."""
    if not profiles:
        return QoSProfile(depth=VOLATILE_DEPTH)
    best_effort = any(p.reliability == "best_effort" for p in profiles)
    latched = all(p.durability == "transient_local" for p in profiles)
    depth = max(1, max(p.depth for p in profiles)) if latched else VOLATILE_DEPTH
    profile = qos_from_bag(profiles[0], depth=depth)
    profile.history = HistoryPolicy.KEEP_LAST
    profile.reliability = (
        ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
    )
    profile.durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
    return profile


def adapt_to_offers(offers: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """The subscription profile that matches every offered one and loses nothing it
    can keep: reliable if all publishers are, transient-local if all are (rosbag2's rule)."""
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


#: The policies a qos_overrides entry may set, and the values each may take.
_OVERRIDABLE: dict[str, tuple[type[QoSPolicyEnum], tuple[QoSPolicyEnum, ...]]] = {
    "history": (HistoryPolicy, _HISTORIES),
    "reliability": (ReliabilityPolicy, _RELIABILITIES),
    "durability": (DurabilityPolicy, _DURABILITIES),
}
_OVERRIDE_KEYS = {*_OVERRIDABLE, "depth"}


def _override_profile(topic: str, item: Mapping[str, Any]) -> QoSProfile:
    """One qos_overrides entry as a profile; ParameterError if malformed."""
    unknown = set(item) - _OVERRIDE_KEYS
    if unknown:
        raise ParameterError(
            f"qos_overrides: {topic}: unknown keys {sorted(unknown)} "
            f"(supported: {sorted(_OVERRIDE_KEYS)})"
        )
    profile = QoSProfile(depth=10)
    for key, (enum, allowed) in _OVERRIDABLE.items():
        if key not in item:
            continue
        value = str(item[key]).lower()
        member = _policy(enum, value, allowed)
        if member is None:
            names = [policy_name(p) for p in allowed]
            raise ParameterError(
                f"qos_overrides: {topic}: {key} must be one of {names}, got {value!r}"
            )
        setattr(profile, key, member)
    if "depth" in item:
        depth = item["depth"]
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < 1:
            raise ParameterError(f"qos_overrides: {topic}: depth must be an integer >= 1")
        profile.depth = depth
    return profile


def load_qos_overrides(path: str, resolve: Callable[[str], str]) -> dict[str, QoSProfile]:
    """``{topic: profile}`` from a rosbag2-style YAML file (none for an empty path);
    ParameterError if malformed."""
    if not path:
        return {}
    try:
        text = Path(path).read_text(encoding="utf-8")
        data = yaml.safe_load(text)
    except OSError as exc:
        raise ParameterError(f"qos_overrides: cannot read {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"qos_overrides: {path} is not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ParameterError(f"qos_overrides: {path} must map topic names to QoS settings")
    out: dict[str, QoSProfile] = {}
    for topic, item in data.items():
        if not isinstance(topic, str) or not isinstance(item, Mapping):
            raise ParameterError(f"qos_overrides: entry {topic!r} in {path} is not a mapping")
        out[resolve(topic)] = _override_profile(topic, item)
    return out


# --- run info ---------------------------------------------------------------------


def run_info_from_prediction(msg: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """(parameters, prediction) of a nutation_msgs/DecayPrediction, as plain dicts.

    Parameters carry the dynamics node's ROS parameter names. Raises ParameterError
    if a value is not finite (message floats may be NaN; a bag's run info may not).
    """
    p = msg.parameters
    mount = MOUNT_NAMES.get(int(p.mount), f"unknown({p.mount})")
    parameters: dict[str, Any] = {
        "model": MODEL_NAMES.get(int(msg.model), f"unknown({msg.model})"),
        "mount": mount,
        "spin_rate": float(p.spin_rate),
        "inertia.spin": float(p.inertia_spin),
        "inertia.transverse": float(p.inertia_transverse),
        "inertia.transverse_z": float(p.inertia_transverse_z),
        "slider.mass": float(p.slider_mass),
        "slider.offset": float(p.slider_offset),
        "slider.stiffness": float(p.slider_stiffness),
        "slider.damping": float(p.slider_damping),
        "slider.travel": float(p.slider_travel),
        "body.mass": float(p.body_mass),
        "inertia_ratio": float(p.inertia_ratio),
        "mass_ratio": float(p.mass_ratio),
        "frequency_ratio": float(p.frequency_ratio),
        "damping_ratio": float(p.damping_ratio),
    }
    prediction: dict[str, Any] = {
        "model": parameters["model"],
        "stamp_ns": int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec),
        "roots_real": [float(v) for v in msg.roots_real],
        "roots_imag": [float(v) for v in msg.roots_imag],
        "nutation_alpha": float(msg.nutation_alpha),
        "nutation_frequency": float(msg.nutation_frequency),
        "stable": bool(msg.stable),
        "t_hat": float(msg.t_hat) if msg.has_t_hat else None,
        "t_hat_approx": float(msg.t_hat_approx),
        "initial_r": float(msg.initial_r),
        "y_max_approx": float(msg.y_max_approx),
        "omega_n_optimal": float(msg.omega_n_optimal),
        "spin_axis_offset": float(msg.spin_axis_offset),
    }
    floats = [v for v in parameters.values() if isinstance(v, float)]
    floats += [v for v in prediction.values() if isinstance(v, float)]
    floats += prediction["roots_real"] + prediction["roots_imag"]
    if not all_finite(*floats):
        raise ParameterError("the DecayPrediction holds NaN or infinite values")
    return parameters, prediction


__all__ = [
    "adapt_to_offers",
    "get_message",
    "load_qos_overrides",
    "policy_name",
    "qos_from_bag",
    "qos_to_bag",
    "replay_qos",
    "run_info_from_prediction",
    "take_queued",
]
