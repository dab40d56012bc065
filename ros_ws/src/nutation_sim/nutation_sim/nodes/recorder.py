"""The ``recorder`` node: topics to a rosbag2 MCAP bag, from serialized messages.

Subscriptions are raw (``raw=True``): each message's CDR bytes go into the bag
untouched, whatever its type, as long as the type is installed (its Python class
for the subscription, its ``.msg`` for the bag's schema). Topics are found by
polling the ROS graph every ``discovery_period``; a topic is subscribed once it
has a publisher, with a QoS adapted to what its publishers offer (reliable only
if every publisher is reliable, transient-local only if every one is, so a
latched topic such as ``decay_prediction`` is recorded too). The offered
profiles are stored with the topic.

Times: the log time is the node's clock at reception (ROS time: with
``use_sim_time`` it follows /clock), the publish time the publisher's source
timestamp, as rosbag2 does.

Run info: the first nutation_msgs/DecayPrediction received is also decoded and
its parameters and prediction stored with :func:`nutation_sim.bag.write_run_info`
(keys are the dynamics node's parameter names: ``inertia.spin``, ``slider.mass``...).

Losses are counted per topic: gaps in the publishers' sequence numbers (messages
that never reached the recorder), messages the middleware reports lost, and
messages the writer could not write (disk full: the error is logged once, what
is already on disk is kept). ``close()`` (SIGINT, SIGTERM) finishes the bag and
logs the summary. After a SIGKILL, ``nutation-sim bag recover`` restores every
chunk but the one being filled, i.e. all but the last ``chunk_interval`` seconds.

Parameters (all read-only)
  output            bag directory (required)
  overwrite         replace an existing bag (otherwise: error, exit code 2)
  topics            names to record, relative ones resolved in the node's namespace;
                    unset: the suite's topics, unless ``regex`` or ``all`` is set
  regex             also record every topic whose name matches (re.search)
  all               record every topic (hidden ones excepted)
  exclude_regex     never record topics whose name matches
  discovery_period  graph polling period [s]
  queue_depth       subscription queue depth [messages]
  qos_overrides     YAML file {topic: {reliability, durability, history, depth}}
  max_bag_size      split files at this size [bytes], 0: no split
  max_bag_duration  split files after this span of log time [s], 0: no split
  chunk_size        chunk size [bytes]
  chunk_interval    a chunk is written at the latest this long after its first message [s]
  compression       chunk compression, zstd or none
  fsync             fsync every chunk (survives power loss, slower)
"""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_policy_name_from_kind,
)
from rclpy.serialization import deserialize_message

from nutation_sim.bag import BagWriter, Qos, SchemaStore, write_run_info
from nutation_sim.bag.errors import (
    BagError,
    BagExistsError,
    BagUsageError,
    BagWriteError,
    UnknownTypeError,
)
from nutation_sim.bag.qos import DURATION_INFINITE
from nutation_sim.core.params import MOUNT_NAMES
from nutation_sim.errors import ParameterError
from nutation_sim.nodes._common import (
    HUGE,
    MODEL_NAMES,
    all_finite,
    float_descriptor,
    int_descriptor,
    reject_non_finite,
    run_node,
    string_descriptor,
)

#: What the recorder records by default, relative to its namespace.
SUITE_TOPICS = ("damper_state", "imu", "decay_prediction", "decay_estimate", "external_torque")
PREDICTION_TYPE = "nutation_msgs/msg/DecayPrediction"
#: Queued messages a callback takes at most before returning to the executor.
DRAIN_BATCH = 256
_RMW_DURATION_INFINITE = 9223372036854775807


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


# --- QoS conversions ------------------------------------------------------------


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


def _policy_name(policy: Any) -> str:
    return str(getattr(policy, "name", "unknown")).lower()


def qos_to_bag(profile: QoSProfile) -> Qos:
    """An rclpy profile (e.g. a publisher's offered QoS) as the bag layer's Qos."""
    return Qos(
        history=_policy_name(profile.history),
        depth=int(profile.depth),
        reliability=_policy_name(profile.reliability),
        durability=_policy_name(profile.durability),
        deadline=_duration_pair(profile.deadline),
        lifespan=_duration_pair(profile.lifespan),
        liveliness=_policy_name(profile.liveliness),
        liveliness_lease_duration=_duration_pair(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _enum(enum: Any, name: str, default: Any) -> Any:
    try:
        return enum[name.upper()]
    except KeyError:
        return default


def qos_from_bag(qos: Qos, *, depth: int | None = None) -> QoSProfile:
    """A bag Qos as an rclpy profile. Unknown or system-default policies become the
    rclpy defaults (keep_last, reliable, volatile); unspecified durations stay unset."""
    history = _enum(HistoryPolicy, qos.history, HistoryPolicy.KEEP_LAST)
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    reliability = _enum(ReliabilityPolicy, qos.reliability, ReliabilityPolicy.RELIABLE)
    if reliability not in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT):
        reliability = ReliabilityPolicy.RELIABLE
    durability = _enum(DurabilityPolicy, qos.durability, DurabilityPolicy.VOLATILE)
    if durability not in (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL):
        durability = DurabilityPolicy.VOLATILE
    profile = QoSProfile(
        history=history,
        depth=max(1, depth if depth is not None else qos.depth),
        reliability=reliability,
        durability=durability,
    )
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        value = getattr(qos, name)
        if tuple(value) not in ((0, 0), DURATION_INFINITE):
            setattr(profile, name, _pair_duration(value))
    liveliness = _enum(LivelinessPolicy, qos.liveliness, LivelinessPolicy.SYSTEM_DEFAULT)
    if liveliness in (LivelinessPolicy.AUTOMATIC, LivelinessPolicy.MANUAL_BY_TOPIC):
        profile.liveliness = liveliness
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


_OVERRIDE_KEYS = {"history", "depth", "reliability", "durability"}


def load_qos_overrides(path: str, resolve: Any) -> dict[str, QoSProfile]:
    """``{topic: profile}`` from a rosbag2-style YAML file; ParameterError if malformed."""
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
        unknown = set(item) - _OVERRIDE_KEYS
        if unknown:
            raise ParameterError(
                f"qos_overrides: {topic}: unknown keys {sorted(unknown)} "
                f"(supported: {sorted(_OVERRIDE_KEYS)})"
            )
        profile = QoSProfile(depth=10)
        for key, enum, allowed in (
            ("history", HistoryPolicy, ("keep_last", "keep_all")),
            ("reliability", ReliabilityPolicy, ("reliable", "best_effort")),
            ("durability", DurabilityPolicy, ("volatile", "transient_local")),
        ):
            if key in item:
                value = str(item[key]).lower()
                if value not in allowed:
                    raise ParameterError(
                        f"qos_overrides: {topic}: {key} must be one of {allowed}, got {value!r}"
                    )
                setattr(profile, key, enum[value.upper()])
        if "depth" in item:
            depth = item["depth"]
            if not isinstance(depth, int) or isinstance(depth, bool) or depth < 1:
                raise ParameterError(f"qos_overrides: {topic}: depth must be an integer >= 1")
            profile.depth = depth
        out[resolve(topic)] = profile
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


# --- the node -------------------------------------------------------------------


@dataclass
class TopicStats:
    """Counts of one recorded topic."""

    name: str
    type: str
    qos: str = ""
    received: int = 0
    written: int = 0
    write_failed: int = 0
    gaps: int = 0
    """Messages missing from the publishers' sequence numbers (never received)."""
    middleware_lost: int = 0
    """Messages the middleware reported lost (QoS message_lost events)."""
    incompatible_publishers: int = 0
    _last_seq: dict[bytes, int] = field(default_factory=dict, repr=False)

    @property
    def lost(self) -> int:
        """Messages published but not in the bag. Sequence gaps and middleware reports
        overlap (the middleware reports the same missing samples), so the larger counts."""
        return max(self.gaps, self.middleware_lost) + self.write_failed


class _TopicSink:
    """The raw subscription callback of one topic."""

    def __init__(self, node: RecorderNode, stats: TopicStats, run_info: bool) -> None:
        self.node = node
        self.stats = stats
        self.run_info = run_info
        self.subscription: Any = None
        self.clock = node.get_clock()

    def on_message(self, data: bytes, info: Mapping[str, Any]) -> None:
        """The executor's callback: this message, then whatever else is queued.

        rclpy's executor rebuilds its wait set for every message it delivers, which
        costs more than recording one; taking the queued messages here (bounded, so
        timers and services still run) more than doubles the rate kept without loss.
        """
        self.record(data, info)
        sub = self.subscription
        if sub is None:
            return
        try:
            for _ in range(DRAIN_BATCH):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    return
                self.record(taken[0], taken[1])
        except AttributeError:  # an rclpy without Subscription.handle.take_message
            self.subscription = None

    def drain(self) -> int:
        """Record every message still queued in the subscription (on close, so that
        what the middleware already delivered is not thrown away). Returns the count."""
        sub = self.subscription
        taken_count = 0
        if sub is None:
            return 0
        try:
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    return taken_count
                self.record(taken[0], taken[1])
                taken_count += 1
        except Exception:  # a destroyed handle or context: nothing left to take
            return taken_count

    def record(self, data: bytes, info: Mapping[str, Any]) -> None:
        node = self.node
        st = self.stats
        if node._closed:
            return
        st.received += 1
        seq = info.get("publication_sequence_number")
        gid = info.get("publisher_gid")
        if seq is not None and gid is not None:
            key = gid.get("data", b"")
            last = st._last_seq.get(key)
            if last is None or seq > last:
                if last is not None and seq > last + 1:
                    st.gaps += seq - last - 1
                st._last_seq[key] = seq
        log_time = self.clock.now().nanoseconds
        publish_time = info.get("source_timestamp") or log_time
        if node._failure is not None:
            st.write_failed += 1
            return
        try:
            node._writer.write(st.name, data, log_time, publish_time)
        except BagWriteError as exc:
            st.write_failed += 1
            node._on_write_error(exc)
            return
        st.written += 1
        if self.run_info and not node._run_info_written:
            node._store_run_info(st.name, data)

    def on_incompatible_qos(self, event: Any) -> None:
        self.stats.incompatible_publishers = int(event.total_count)
        policy = qos_policy_name_from_kind(event.last_policy_kind)
        self.node.get_logger().warning(
            f"{self.stats.name}: a publisher offers a QoS incompatible with the recording "
            f"subscription ({self.stats.qos}; policy {policy}); its messages are not recorded. "
            "Give the topic a qos_overrides entry to record it."
        )

    def on_message_lost(self, event: Any) -> None:
        self.stats.middleware_lost = int(event.total_count)


class RecorderNode(Node):
    """Records topics to a bag from serialized messages."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        f, i, s = float_descriptor, int_descriptor, string_descriptor
        self.declare_parameter("output", "", s("Bag directory to write (required)", read_only=True))
        self.declare_parameter(
            "overwrite",
            False,
            ParameterDescriptor(description="Replace an existing bag", read_only=True),
        )
        self.declare_parameter(
            "topics",
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY,
                description="Topics to record (relative names in the node's namespace); "
                f"unset: {', '.join(SUITE_TOPICS)} unless regex or all is set",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "regex",
            "",
            s("Also record topics whose name matches (Python re.search)", read_only=True),
        )
        self.declare_parameter(
            "all",
            False,
            ParameterDescriptor(description="Record every non-hidden topic", read_only=True),
        )
        self.declare_parameter(
            "exclude_regex", "", s("Never record topics whose name matches", read_only=True)
        )
        self.declare_parameter(
            "discovery_period",
            0.1,
            f("Period of the topic discovery [s]", 0.005, 3600.0, read_only=True),
        )
        self.declare_parameter(
            "queue_depth",
            1000,
            i("Subscription queue depth [messages]", 1, 1_000_000, read_only=True),
        )
        self.declare_parameter(
            "qos_overrides",
            "",
            s(
                "YAML file of per-topic QoS: {topic: {reliability, durability, depth}}",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "max_bag_size",
            0,
            i("Split files at this size [bytes]; 0: no split", 0, 2**62, read_only=True),
        )
        self.declare_parameter(
            "max_bag_duration",
            0.0,
            f(
                "Split files after this span of log time [s]; 0: no split",
                0.0,
                HUGE,
                read_only=True,
            ),
        )
        self.declare_parameter(
            "chunk_size", 1024 * 1024, i("MCAP chunk size [bytes]", 1024, 2**31 - 1, read_only=True)
        )
        self.declare_parameter(
            "chunk_interval",
            1.0,
            f(
                "A chunk reaches the disk at most this long after its first message [s]",
                0.0,
                3600.0,
                read_only=True,
            ),
        )
        self.declare_parameter(
            "compression", "zstd", s("Chunk compression.", ("zstd", "none"), read_only=True)
        )
        self.declare_parameter(
            "fsync",
            False,
            ParameterDescriptor(
                description="fsync every chunk (survives power loss; slower)", read_only=True
            ),
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)

        value = self._value
        output = str(value("output")).strip()
        if not output:
            raise ParameterError("output is required: the bag directory, e.g. -p output:=run1")
        topics = value("topics")
        self._regex = self._compile("regex", value("regex"))
        self._exclude = self._compile("exclude_regex", value("exclude_regex"))
        self._all = bool(value("all"))
        if topics is None and self._regex is None and not self._all:
            topics = list(SUITE_TOPICS)
        try:
            self._explicit = {self.resolve_topic_name(t) for t in (topics or []) if t}
        except Exception as exc:  # rclpy raises its own name validation errors
            raise ParameterError(f"topics: invalid topic name: {exc}") from None
        self._depth = int(value("queue_depth"))
        overrides = str(value("qos_overrides"))
        self._overrides = (
            load_qos_overrides(overrides, self.resolve_topic_name) if overrides else {}
        )
        compression = str(value("compression"))
        if compression not in ("zstd", "none"):
            raise ParameterError(f"compression must be zstd or none, got {compression!r}")

        self._closed = False
        self._failure: BagWriteError | None = None
        self._lost_buffered = 0
        self._run_info_written = False
        self._stats: dict[str, TopicStats] = {}
        self._subscriptions_by_topic: dict[str, Any] = {}
        self._sinks: list[_TopicSink] = []
        self._skipped: dict[str, str] = {}  # topic -> why, reported once
        self._schemas = SchemaStore()
        self._writer = BagWriter(
            output,
            overwrite=bool(value("overwrite")),
            chunk_size=int(value("chunk_size")),
            chunk_interval=float(value("chunk_interval")),
            compression=compression,
            max_file_size=int(value("max_bag_size")),
            max_file_duration=float(value("max_bag_duration")),
            schemas=self._schemas,
            fsync=bool(value("fsync")),
        )
        # An existing bag without overwrite: BagExistsError, exit code 2.
        try:
            self._writer.start()
        except BagUsageError as exc:
            raise ParameterError(f"output: {exc}") from None
        except BagExistsError as exc:
            exc.args = (f"{exc} (recorder parameter: -p overwrite:=true)",)
            raise

        interval = float(value("chunk_interval"))
        # Discovery and flushing run on the wall clock: with use_sim_time a paused
        # or not-yet-started /clock must not stop the recorder from subscribing.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(
            min(max(interval / 4.0, 0.01), 0.25), self._flush, clock=steady
        )
        self._discovery_timer = self.create_timer(
            float(value("discovery_period")), self.discover, clock=steady
        )
        what = []
        if self._explicit:
            what.append(", ".join(sorted(self._explicit)))
        if self._regex is not None:
            what.append(f"topics matching {self._regex.pattern!r}")
        if self._all:
            what.append("all topics")
        excluded = f", excluding {self._exclude.pattern!r}" if self._exclude else ""
        self.get_logger().info(f"recording {'; '.join(what)}{excluded} to {self._writer.path}")
        self.discover()

    # ------------------------------------------------------------------ parameters
    def _value(self, name: str) -> Any:
        # get_parameter_or: an unset string array (no default) reads as None
        return self.get_parameter_or(name).value

    @staticmethod
    def _compile(name: str, pattern: Any) -> re.Pattern[str] | None:
        if not pattern:
            return None
        try:
            return re.compile(str(pattern))
        except re.error as exc:
            raise ParameterError(f"{name}: invalid regular expression {pattern!r}: {exc}") from None

    def _on_set_parameters(self, params: list[Parameter[Any]]) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        rejected = reject_non_finite(params)
        return rejected if rejected is not None else SetParametersResult(successful=True)

    # ------------------------------------------------------------------ state
    @property
    def bag_path(self) -> Path:
        return self._writer.path

    @property
    def stats(self) -> dict[str, TopicStats]:
        """Counts per recorded topic (a live view)."""
        return self._stats

    @property
    def received_count(self) -> int:
        return sum(s.received for s in self._stats.values())

    @property
    def written_count(self) -> int:
        return sum(s.written for s in self._stats.values())

    @property
    def flushed_message_count(self) -> int:
        """Messages in chunks already handed to the OS (what survives a SIGKILL)."""
        return self._writer.flushed_message_count

    @property
    def recorded_topics(self) -> list[str]:
        return list(self._subscriptions_by_topic)

    # ------------------------------------------------------------------ discovery
    def _selected(self, name: str) -> bool:
        if self._exclude is not None and self._exclude.search(name):
            return False
        if name in self._explicit:
            return True
        hidden = any(part.startswith("_") for part in name.split("/"))
        if hidden:
            return False
        if self._all:
            return True
        return self._regex is not None and self._regex.search(name) is not None

    def _skip(self, name: str, why: str) -> None:
        if self._skipped.get(name) != why:
            self._skipped[name] = why
            self.get_logger().warning(f"not recording {name}: {why}")

    def discover(self) -> None:
        """Subscribe to every selected topic that has appeared (called by a timer)."""
        if self._closed:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._subscriptions_by_topic or not self._selected(name):
                continue
            if len(types) != 1:
                self._skip(name, f"it has several types ({', '.join(types)})")
                continue
            offers = self.get_publishers_info_by_topic(name)
            if not offers:
                continue  # subscribe when a publisher appears: its QoS decides ours
            self._subscribe(name, types[0], offers)

    def _subscribe(self, name: str, type_name: str, offers: Sequence[Any]) -> None:
        try:
            msg_type = get_message(type_name)
            definition = self._schemas.get(type_name)
        except UnknownTypeError as exc:
            self._skip(name, str(exc))
            return
        profiles = [o.qos_profile for o in offers]
        qos = self._overrides.get(name) or adapt_to_offers(profiles, self._depth)
        hashes = {str(o.topic_type_hash) for o in offers} - {"INVALID", ""}
        type_hash = hashes.pop() if len(hashes) == 1 else definition.type_hash
        try:
            self._writer.add_topic(
                name,
                type_name,
                qos=[qos_to_bag(p) for p in profiles],
                schema=definition,
                type_hash=type_hash,
            )
        except BagWriteError as exc:
            self._on_write_error(exc)
            return
        except BagError as exc:
            self._skip(name, str(exc))
            return
        qos_text = f"{_policy_name(qos.reliability)}/{_policy_name(qos.durability)}"
        stats = TopicStats(name=name, type=type_name, qos=qos_text)
        sink = _TopicSink(self, stats, run_info=type_name == PREDICTION_TYPE)
        self._sinks.append(sink)
        events = SubscriptionEventCallbacks(
            incompatible_qos=sink.on_incompatible_qos, message_lost=sink.on_message_lost
        )
        sink.subscription = self._subscriptions_by_topic[name] = self.create_subscription(
            msg_type, name, sink.on_message, qos, raw=True, event_callbacks=events
        )
        self._stats[name] = stats
        self._skipped.pop(name, None)
        self.get_logger().info(f"recording {name} ({type_name}, {qos_text})")

    # ------------------------------------------------------------------ writing
    def _flush(self) -> None:
        if self._closed or self._failure is not None:
            return
        try:
            self._writer.flush_if_due()
        except BagWriteError as exc:
            self._on_write_error(exc)

    def _on_write_error(self, exc: BagWriteError) -> None:
        if self._failure is not None:
            return
        self._failure = exc
        self._lost_buffered = max(
            0, self._writer.message_count - self._writer.flushed_message_count
        )
        self.get_logger().error(f"recording stopped: {exc}. Further messages are counted as lost.")

    def _store_run_info(self, topic: str, data: bytes) -> None:
        self._run_info_written = True  # once: later predictions are in the topic itself
        try:
            msg = deserialize_message(data, get_message(PREDICTION_TYPE))
            parameters, prediction = run_info_from_prediction(msg)
            write_run_info(self._writer, parameters, prediction)
        except BagWriteError as exc:
            self._on_write_error(exc)
        except (ParameterError, BagError) as exc:
            self.get_logger().warning(f"run info from {topic} not stored: {exc}")
        except Exception as exc:  # a message that does not deserialise
            self.get_logger().warning(f"run info from {topic} not stored: {exc}")
        else:
            self.get_logger().info(f"run info stored from {topic}")

    # ------------------------------------------------------------------ close
    def summary(self) -> str:
        received = self.received_count
        written = self.written_count
        lost = sum(s.lost for s in self._stats.values()) + self._lost_buffered
        lines = [
            f"bag {self._writer.path}: {written} of {received} received messages written, "
            f"{lost} lost, on {len(self._stats)} topics"
        ]
        for s in self._stats.values():
            lines.append(
                f"  {s.name} ({s.type}): received {s.received}, written {s.written}, "
                f"lost {s.lost} (sequence gaps {s.gaps}, middleware-reported "
                f"{s.middleware_lost}, write failures {s.write_failed})"
            )
        if self._lost_buffered:
            lines.append(
                f"  {self._lost_buffered} messages written before the write error were still "
                "buffered and are lost"
            )
        missing = sorted(self._explicit - set(self._stats))
        if missing:
            lines.append(f"  never seen: {', '.join(missing)}")
        return "\n".join(lines)

    def close(self) -> None:
        """Finish the bag (idempotent) and log the summary."""
        if self._closed:
            return
        drained = sum(sink.drain() for sink in self._sinks)
        self._closed = True
        if drained:
            self.get_logger().info(f"recorded {drained} message(s) still queued at shutdown")
        state = "complete"
        try:
            self._writer.finish()
        except BagError as exc:
            state = "incomplete"
            self.get_logger().error(f"closing the bag failed: {exc}")
        if self._failure is not None:
            state = "incomplete (write error; run `nutation-sim bag recover`)"
        text = self.summary()
        lost = sum(s.lost for s in self._stats.values()) + self._lost_buffered
        log = self.get_logger().warning if lost or self._failure else self.get_logger().info
        log(f"{text}\n  bag {state}")


def main(args: Sequence[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "PREDICTION_TYPE",
    "SUITE_TOPICS",
    "RecorderNode",
    "TopicStats",
    "adapt_to_offers",
    "get_message",
    "load_qos_overrides",
    "qos_from_bag",
    "qos_to_bag",
    "run_info_from_prediction",
]
