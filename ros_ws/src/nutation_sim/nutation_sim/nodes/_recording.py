"""The recorder node's pieces around :class:`nutation_sim.bag.recording.Recording`:
the raw subscription callback of one topic and the recorder's diagnostics message.

Kept out of :mod:`nutation_sim.nodes.recorder` so that the node stays a thin shell.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import qos_policy_name_from_kind

from nutation_sim.bag.recording import Recording, RecordingStatus, TopicStats
from nutation_sim.nodes._bag_support import take_queued

#: Queued messages a callback takes at most before returning to the executor.
DRAIN_BATCH = 256
#: Where the recorder publishes its diagnostics (diagnostic_updater's topic).
DIAGNOSTICS_TOPIC = "/diagnostics"


class TopicSink:
    """The raw subscription callback of one topic, writing into ``recording``.

    ``now_ns`` is the log time [ns] of a message received now (the node's clock);
    ``run_info``, if given, is called with the topic and the first message written
    while the recording has no run info (a DecayPrediction); ``warn`` logs a warning.
    """

    def __init__(
        self,
        recording: Recording,
        stats: TopicStats,
        now_ns: Callable[[], int],
        warn: Callable[[str], object],
        run_info: Callable[[str, bytes], None] | None = None,
    ) -> None:
        self.recording = recording
        self.stats = stats
        self.now_ns = now_ns
        self.warn = warn
        self.run_info = run_info
        self.subscription: Any = None
        self._in_a_row = 0  # messages taken since the queue was last found empty

    def on_message(self, data: bytes, info: Mapping[str, Any]) -> None:
        """The executor's callback: this message, then whatever else is queued.

        rclpy's executor rebuilds its wait set for every message it delivers, which
        costs more than recording one; taking the queued messages here (bounded, so
        timers and services still run) more than doubles the rate kept without loss.
        How many are taken in a row before the queue is empty is the queue backlog the
        diagnostics report (Recording.note_queue).
        """
        self.record(data, info)
        self._in_a_row += 1
        sub = self.subscription
        if sub is None:
            return
        taken = 0
        try:
            with sub.handle:  # one hold of the handle for the whole batch
                take = sub.handle.take_message
                msg_type = sub.msg_type
                while taken < DRAIN_BATCH:
                    queued = take(msg_type, True)
                    if queued is None:
                        break
                    self.record(*queued)
                    taken += 1
        except AttributeError:  # an rclpy without Subscription.handle.take_message
            self.subscription = None
        self._in_a_row += taken
        if taken < DRAIN_BATCH:  # the queue is empty now
            self.recording.note_queue(self._in_a_row)
            self._in_a_row = 0

    def drain(self, deadline: float) -> int:
        """Record the messages still queued in the subscription (on close, so that
        what the middleware already delivered is not thrown away). Returns the count.

        Bounded: at most the subscription's history depth (what was queued when the
        close began) and nothing after ``deadline`` (time.monotonic() [s]), so that a
        publisher that goes on publishing cannot keep the recorder from closing."""
        sub = self.subscription
        if sub is None:
            return 0
        limit = max(int(getattr(sub.qos_profile, "depth", 0) or 0), 1000)
        taken = 0
        with contextlib.suppress(Exception):  # a destroyed handle or context: none left
            for data, info in take_queued(sub, limit, deadline):
                self.record(data, info)
                taken += 1
        return taken

    def record(self, data: bytes, info: Mapping[str, Any]) -> None:
        recording = self.recording
        written = recording.record(self.stats, data, info, self.now_ns())
        if written and self.run_info is not None and not recording.run_info_written:
            self.run_info(self.stats.name, data)

    def on_incompatible_qos(self, event: Any) -> None:
        self.stats.incompatible_publishers = int(event.total_count)
        policy = qos_policy_name_from_kind(event.last_policy_kind)
        self.warn(
            f"{self.stats.name}: a publisher offers a QoS incompatible with the recording "
            f"subscription ({self.stats.qos}; policy {policy}); its messages are not recorded. "
            "Give the topic a qos_overrides entry to record it."
        )

    def on_message_lost(self, event: Any) -> None:
        self.stats.middleware_lost = int(event.total_count)


def diagnostics_message(status: RecordingStatus, name: str, stamp: TimeMsg) -> DiagnosticArray:
    """``status`` as a diagnostic_msgs/DiagnosticArray of one status named ``name``."""
    item = DiagnosticStatus(
        level=bytes([status.level]),  # a byte: OK 0, WARN 1, ERROR 2
        name=name,
        message=status.message,
        hardware_id="",
        values=[KeyValue(key=k, value=v) for k, v in status.values],
    )
    msg = DiagnosticArray(status=[item])
    msg.header.stamp = stamp
    return msg


__all__ = ["DIAGNOSTICS_TOPIC", "DRAIN_BATCH", "TopicSink", "diagnostics_message"]
