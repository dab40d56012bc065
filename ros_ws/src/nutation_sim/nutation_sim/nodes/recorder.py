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

Losses are counted per topic from the publishers' sequence numbers
(:mod:`nutation_sim.bag.recording`): gaps, a start missed by a publisher that
appeared while recording, middleware reports and write failures (disk full: the
error is logged once, what is already on disk is kept); what cannot be checked is
named in the summary. While recording, the node publishes its health every
``diagnostics_period`` on /diagnostics (diagnostic_msgs/DiagnosticArray: messages
received, written, lost, queue depth, write latency), a warning when it lags or
loses messages. ``close()`` (SIGINT, SIGTERM) finishes the bag and logs the
summary. After a SIGKILL, ``nutation-sim bag recover`` restores every chunk but the
one being filled, i.e. all but the last ``chunk_interval`` seconds.

Parameters: :data:`PARAMETERS`, all read-only (they fix the bag and its
subscriptions); ``topics`` unset records the suite's topics unless ``regex`` or
``all`` is set.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ROSClock
from rclpy.clock_type import ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from nutation_sim.bag import BagWriter, SchemaStore
from nutation_sim.bag.errors import BagExistsError, BagUsageError, UnknownTypeError
from nutation_sim.bag.recording import Recording, TopicSelection, TopicStats
from nutation_sim.errors import ParameterError
from nutation_sim.nodes._bag_support import (
    adapt_to_offers,
    get_message,
    load_qos_overrides,
    policy_name,
    qos_to_bag,
    run_info_from_prediction,
)
from nutation_sim.nodes._common import run_node
from nutation_sim.nodes._parameters import HUGE, NodeParameters, Param
from nutation_sim.nodes._recording import DIAGNOSTICS_TOPIC, TopicSink, diagnostics_message

#: What the recorder records by default, relative to its namespace.
SUITE_TOPICS = ("damper_state", "imu", "decay_prediction", "decay_estimate", "external_torque")
PREDICTION_TYPE = "nutation_msgs/msg/DecayPrediction"
#: Longest time [s] the recorder spends taking queued messages when it closes.
DRAIN_TIME = 1.0


def _run_info(data: bytes) -> tuple[dict[str, Any], dict[str, Any]]:
    """The run info of a serialized DecayPrediction (see run_info_from_prediction)."""
    return run_info_from_prediction(deserialize_message(data, get_message(PREDICTION_TYPE)))


#: The recorder's parameters: all read-only (they fix the bag and its subscriptions).
PARAMETERS = tuple(
    dataclasses.replace(p, read_only=True)
    for p in (
        Param("output", "", "Bag directory to write (required)"),
        Param("overwrite", False, "Replace an existing bag"),
        Param(
            "topics",
            Parameter.Type.STRING_ARRAY,
            "Topics to record (relative names in the node's namespace); "
            f"unset: {', '.join(SUITE_TOPICS)} unless regex or all is set",
        ),
        Param("regex", "", "Also record topics whose name matches (Python re.search)"),
        Param("all", False, "Record every non-hidden topic"),
        Param("exclude_regex", "", "Never record topics whose name matches"),
        Param("discovery_period", 0.1, "Period of the topic discovery [s]", range=(0.005, 3600.0)),
        Param("queue_depth", 1000, "Subscription queue depth [messages]", range=(1, 1_000_000)),
        Param(
            "qos_overrides",
            "",
            "YAML file of per-topic QoS: {topic: {reliability, durability, history, depth}}",
        ),
        Param("max_bag_size", 0, "Split files at this size [bytes]; 0: no split", range=(0, 2**62)),
        Param(
            "max_bag_duration",
            0.0,
            "Split files after this span of log time [s]; 0: no split",
            range=(0.0, HUGE),
        ),
        Param("chunk_size", 1024 * 1024, "MCAP chunk size [bytes]", range=(1024, 2**31 - 1)),
        Param(
            "chunk_interval",
            1.0,
            "A chunk reaches the disk at most this long after its first message [s]",
            range=(0.0, 3600.0),
        ),
        Param("compression", "zstd", "Chunk compression.", choices=("zstd", "none")),
        Param("fsync", False, "fsync every chunk (survives power loss; slower)"),
        Param(
            "diagnostics_period",
            1.0,
            f"Period of the recorder's diagnostics on {DIAGNOSTICS_TOPIC} [s]; 0: none",
            range=(0.0, 3600.0),
        ),
    )
)


class RecorderNode(Node):
    """Records topics to a bag from serialized messages."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        self._config = NodeParameters(self, PARAMETERS)
        value = self._config
        # Raises a ParameterError (exit code 2) for an invalid selection.
        self._selection = TopicSelection(
            value["topics"],
            regex=value["regex"],
            exclude_regex=value["exclude_regex"],
            record_all=bool(value["all"]),
            resolve=self.resolve_topic_name,
            default=SUITE_TOPICS,
        )
        self._depth = int(value["queue_depth"])
        self._overrides = load_qos_overrides(str(value["qos_overrides"]), self.resolve_topic_name)
        self._subscriptions_by_topic: dict[str, Any] = {}
        self._sinks: list[TopicSink] = []
        self._schemas = SchemaStore()
        self._recording = Recording(self._open_bag(), self.get_logger())
        # Discovery and flushing run on the wall clock: with use_sim_time a paused
        # or not-yet-started /clock must not stop the recorder from subscribing.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        interval = float(value["chunk_interval"])
        self._log_clock = self.get_clock()
        self._sim_time = self._sim_time_active()
        self._flush_timer = self.create_timer(
            min(max(interval / 4.0, 0.01), 0.25), self._flush, clock=steady
        )
        self._discovery_timer = self.create_timer(
            float(value["discovery_period"]), self.discover, clock=steady
        )
        period = float(value["diagnostics_period"])
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        if period > 0.0:
            self.create_timer(period, self.publish_diagnostics, clock=steady)
        self.get_logger().info(f"recording {self._selection.describe()} to {self.bag_path}")
        self.discover()

    def _open_bag(self) -> BagWriter:
        """The started writer. ParameterError without an output; BagExistsError for an
        existing bag without overwrite (both exit code 2)."""
        value = self._config
        output = str(value["output"]).strip()
        if not output:
            raise ParameterError("output is required: the bag directory, e.g. -p output:=run1")
        writer = BagWriter(
            output,
            overwrite=bool(value["overwrite"]),
            chunk_size=int(value["chunk_size"]),
            chunk_interval=float(value["chunk_interval"]),
            compression=str(value["compression"]),
            max_file_size=int(value["max_bag_size"]),
            max_file_duration=float(value["max_bag_duration"]),
            schemas=self._schemas,
            fsync=bool(value["fsync"]),
        )
        try:
            writer.start()
        except BagUsageError as exc:
            raise ParameterError(f"output: {exc}") from None
        except BagExistsError as exc:
            exc.args = (f"{exc} (recorder parameter: -p overwrite:=true)",)
            raise
        return writer

    # ------------------------------------------------------------------ state
    @property
    def bag_path(self) -> Path:
        return self._recording.writer.path

    @property
    def stats(self) -> dict[str, TopicStats]:
        """Counts per recorded topic (a live view)."""
        return self._recording.stats

    @property
    def received_count(self) -> int:
        return self._recording.received

    @property
    def written_count(self) -> int:
        return self._recording.written

    @property
    def unchecked_count(self) -> int:
        """Received messages around which a loss cannot be known (see the summary)."""
        return self._recording.unchecked

    @property
    def flushed_message_count(self) -> int:
        """Messages in chunks already handed to the OS (what survives a SIGKILL)."""
        return self._recording.writer.flushed_message_count

    @property
    def recorded_topics(self) -> list[str]:
        return list(self._subscriptions_by_topic)

    # ------------------------------------------------------------------ discovery
    def discover(self) -> None:
        """Subscribe to every selected topic that has appeared (called by a timer)."""
        if self._recording.closed:
            return
        for name, stats in self.stats.items():  # see TopicStats.several_publishers
            if not stats.several_publishers and self.count_publishers(name) > 1:
                stats.several_publishers = True
        for name, types in self.get_topic_names_and_types():
            if name in self._subscriptions_by_topic or not self._selection.selected(name):
                continue
            if len(types) != 1:
                self._recording.skip(name, f"it has several types ({', '.join(types)})")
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
            self._recording.skip(name, str(exc))
            return
        profiles = [o.qos_profile for o in offers]
        qos = self._overrides.get(name) or adapt_to_offers(profiles, self._depth)
        qos_text = f"{policy_name(qos.reliability)}/{policy_name(qos.durability)}"
        stats = self._recording.add_topic(
            name,
            type_name,
            qos=[qos_to_bag(p) for p in profiles],
            schema=definition,
            offered_hashes=[str(o.topic_type_hash) for o in offers],
            qos_text=qos_text,
            publishers=[bytes(o.endpoint_gid) for o in offers],
        )
        if stats is None:
            return
        sink = TopicSink(
            self._recording,
            stats,
            self._log_time_ns,
            self.get_logger().warning,
            run_info=self._store_run_info if type_name == PREDICTION_TYPE else None,
        )
        self._sinks.append(sink)
        events = SubscriptionEventCallbacks(
            incompatible_qos=sink.on_incompatible_qos, message_lost=sink.on_message_lost
        )
        sink.subscription = self._subscriptions_by_topic[name] = self.create_subscription(
            msg_type, name, sink.on_message, qos, raw=True, event_callbacks=events
        )
        self.get_logger().info(f"recording {name} ({type_name}, {qos_text})")

    def _log_time_ns(self) -> int:
        """The log time [ns] of a message received now: the node's clock (ROS time,
        /clock with use_sim_time), read as the system time while no sim time is active
        (the same value, without a ROS clock call per message)."""
        return self._log_clock.now().nanoseconds if self._sim_time else time.time_ns()

    def _sim_time_active(self) -> bool:
        clock = self._log_clock
        return not isinstance(clock, ROSClock) or bool(clock.ros_time_is_active)

    def _flush(self) -> None:
        """The flush timer: chunks that are due go to disk; use_sim_time is re-read."""
        self._sim_time = self._sim_time_active()
        self._recording.flush()

    def _store_run_info(self, topic: str, data: bytes) -> None:
        self._recording.store_run_info(topic, lambda: _run_info(data))

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self) -> DiagnosticArray | None:
        """Publish the recording's health since the last call (a timer's callback):
        counts, queue depth and write latency; see Recording.status. Returns it."""
        if self._recording.closed:
            return None
        status = self._recording.status(self._depth)
        name = f"{self.get_fully_qualified_name()}: recording"
        msg = diagnostics_message(status, name, self.get_clock().now().to_msg())
        self._diagnostics.publish(msg)
        return msg

    # ------------------------------------------------------------------ close
    def summary(self) -> str:
        return self._recording.summary(self._selection.explicit)

    def close(self) -> None:
        """Finish the bag (idempotent) and log the summary."""
        if self._recording.closed:
            return
        self.get_logger().info(f"closing the bag {self.bag_path}")
        # Draining is bounded (1 s in all): launch sends SIGTERM 5 s after its SIGINT.
        deadline = time.monotonic() + DRAIN_TIME
        drained = sum(sink.drain(deadline) for sink in self._sinks)
        if drained:
            self.get_logger().info(f"recorded {drained} message(s) still queued at shutdown")
        self._recording.finish(self._selection.explicit)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["PARAMETERS", "PREDICTION_TYPE", "SUITE_TOPICS", "RecorderNode", "TopicStats"]
