"""Recording topics into a bag, without rclpy: which topics, what was kept or lost.

* :class:`TopicSelection`: what to record, from explicit names, a regular
  expression, ``all`` and an exclusion pattern;
* :class:`TopicStats`: the counts of one recorded topic, sequence gaps included;
* :class:`Recording`: a started :class:`~nutation_sim.bag.BagWriter` with those
  counts, the first write error and the closing summary.

Losses are counted per topic from the publication sequence numbers the middleware
gives each message (per publisher gid, 1 for a publisher's first message): gaps
between a publisher's first and last message received (messages that never reached
the recorder, e.g. its history overflowed while the recorder lagged, or a best-effort
sample dropped), and, for a publisher that appeared while the topic was recorded,
the messages it sent before its first one received (sent while recording, lost at
the match); also messages the middleware reports lost and messages the writer could
not write. What cannot be known is reported as not checked instead: what a
publisher already on the graph sent before its first message here, messages
without sequence numbers, and what any publisher sent after its last one here.
After the first write error (e.g. a full disk) nothing more is written, every
further message counts as lost, and what is already on disk is kept.

:meth:`Recording.status` gives the recording's health for the recorder's
diagnostics: counts, the queue backlog (messages taken in a row before the
subscription queue was empty: how far behind the recorder is), the write latency
(reception by the middleware to the write into the bag) and the longest chunk write
(compression and the write to disk, during which nothing is taken).
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from nutation_sim.bag.errors import BagError, BagWriteError
from nutation_sim.bag.qos import Qos
from nutation_sim.bag.runinfo import write_run_info
from nutation_sim.bag.schemas import MessageDefinition
from nutation_sim.bag.writer import BagWriter
from nutation_sim.errors import ParameterError


class Log(Protocol):
    """Where a recording reports what happens (e.g. a node's logger)."""

    def info(self, message: str, /) -> object: ...

    def warning(self, message: str, /) -> object: ...

    def error(self, message: str, /) -> object: ...


#: rmw's "not provided" publication sequence number (RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED).
SEQUENCE_UNSUPPORTED = (1 << 64) - 1
#: The key of a topic's publisher when the message info names none (rclpy before
#: Kilted gives no ``publisher_gid``): its sequence numbers are checked while the
#: topic has a single publisher.
ANONYMOUS = b""


@dataclass
class PublisherCount:
    """What one publisher (one gid) of a topic delivered, by its publication sequence
    numbers (per publisher, 1 for its first message)."""

    first: int
    """Sequence number of its first message received."""
    last: int
    """Highest sequence number received."""
    preexisting: bool
    """On the graph when the topic was subscribed: what it sent before its first
    message here may have been sent before the recorder matched it (not checkable)."""
    gaps: int = 0
    """Sequence numbers skipped between ``first`` and ``last`` (never received)."""

    @property
    def before_first(self) -> int:
        """Messages it sent before the first one received here."""
        return self.first - 1


@dataclass
class TopicStats:
    """Counts of one recorded topic."""

    name: str
    type: str
    qos: str = ""
    received: int = 0
    written: int = 0
    write_failed: int = 0
    middleware_lost: int = 0
    """Messages the middleware reported lost (QoS message_lost events)."""
    incompatible_publishers: int = 0
    unsequenced: int = 0
    """Messages received without a publication sequence number (an rmw that does not
    provide them), or without a publisher gid while the topic has several publishers:
    losses around them cannot be known."""
    out_of_order: int = 0
    """Messages whose sequence number was not above the last one of their publisher."""
    known_publishers: frozenset[bytes] = frozenset()
    """Gids of the publishers on the graph when the topic was subscribed."""
    several_publishers: bool = False
    """The topic has had more than one publisher at once while recorded: messages
    without a publisher gid cannot be told apart (see ANONYMOUS)."""
    publishers: dict[bytes, PublisherCount] = field(default_factory=dict, repr=False)
    ended: list[PublisherCount] = field(default_factory=list, repr=False)
    """Anonymous publishers replaced by a later one (its numbers started again)."""

    def _all(self) -> list[PublisherCount]:
        return [*self.publishers.values(), *self.ended]

    @property
    def gaps(self) -> int:
        """Messages missing between the first and the last of each publisher."""
        return sum(p.gaps for p in self._all())

    @property
    def lost_at_start(self) -> int:
        """Messages sent before the first one received here by publishers that appeared
        while the topic was recorded (they were sent while the recorder was recording)."""
        return sum(p.before_first for p in self._all() if not p.preexisting)

    @property
    def unchecked_at_start(self) -> int:
        """Messages sent before the first one received here by publishers already on
        the graph when the topic was subscribed: whether the recorder had matched them
        then cannot be known."""
        return sum(p.before_first for p in self._all() if p.preexisting)

    @property
    def lost(self) -> int:
        """Messages published but not in the bag, as far as it can be known. Sequence
        gaps and middleware reports overlap (the middleware reports the same missing
        samples), so the larger counts."""
        return max(self.gaps + self.lost_at_start, self.middleware_lost) + self.write_failed

    def count(self, info: Mapping[str, Any]) -> None:
        """Count one received message; ``info`` is its rmw message info
        (``publication_sequence_number``, ``publisher_gid``), whose sequence numbers
        reveal the messages that never arrived."""
        self.received += 1
        seq = info.get("publication_sequence_number")
        gid = info.get("publisher_gid")
        if seq is None or not 0 < seq < SEQUENCE_UNSUPPORTED:
            self.unsequenced += 1
            return
        if gid is not None:
            key = bytes(gid.get("data", b""))
        elif self.several_publishers:
            self.unsequenced += 1  # whose number it is cannot be known
            return
        else:
            key = ANONYMOUS
        known = self.publishers.get(key)
        if known is None:
            # Without gids, the first publisher is the one the topic was subscribed for.
            preexisting = key in self.known_publishers or (key == ANONYMOUS and not self.ended)
            self.publishers[key] = PublisherCount(seq, seq, preexisting)
        elif seq > known.last:
            known.gaps += seq - known.last - 1
            known.last = seq
        elif key == ANONYMOUS:  # numbers that start again: a new publisher replaced it
            self.ended.append(known)
            self.publishers[key] = PublisherCount(seq, seq, preexisting=False)
        else:
            self.out_of_order += 1

    def describe(self) -> str:
        """The topic's line of the summary."""
        senders = len(self._all())
        text = (
            f"  {self.name} ({self.type}): received {self.received}, written {self.written}, "
            f"lost {self.lost} (sequence gaps {self.gaps}, at the start {self.lost_at_start}, "
            f"middleware-reported {self.middleware_lost}, write failures {self.write_failed}); "
            f"sequence numbers checked for {senders} publisher{'s' if senders != 1 else ''}"
        )
        unchecked = []
        if self.unchecked_at_start:
            unchecked.append(
                f"{self.unchecked_at_start} sent before the first one received by publishers "
                "already publishing when the topic was subscribed"
            )
        if self.unsequenced:
            unchecked.append(
                f"{self.unsequenced} received without a sequence number of a known "
                "publisher (losses around them unknown)"
            )
        if self.out_of_order:
            unchecked.append(f"{self.out_of_order} out of order")
        if unchecked:
            text += "\n    not checked: " + "; ".join(unchecked)
        return text


def _compile(name: str, pattern: Any) -> re.Pattern[str] | None:
    if not pattern:
        return None
    try:
        return re.compile(str(pattern))
    except re.error as exc:
        raise ParameterError(f"{name}: invalid regular expression {pattern!r}: {exc}") from None


class TopicSelection:
    """The topics to record.

    Args:
        topics: names to record (relative ones resolved by ``resolve``); None with
            neither ``regex`` nor ``record_all``: ``default``.
        regex: also record every topic whose name matches (``re.search``).
        exclude_regex: never record topics whose name matches.
        record_all: record every topic but hidden ones (a part starting with ``_``).
        resolve: a name as a full topic name (it may raise for an invalid one).
        default: the names recorded when nothing is selected.

    Raises:
        ParameterError: an invalid regular expression or topic name.
    """

    def __init__(
        self,
        topics: Iterable[str] | None,
        *,
        regex: str = "",
        exclude_regex: str = "",
        record_all: bool = False,
        resolve: Callable[[str], str] = str,
        default: Iterable[str] = (),
    ) -> None:
        self.regex = _compile("regex", regex)
        self.exclude = _compile("exclude_regex", exclude_regex)
        self.all = bool(record_all)
        if topics is None and self.regex is None and not self.all:
            topics = list(default)
        try:
            self.explicit = {resolve(t) for t in (topics or []) if t}
        except Exception as exc:  # the resolver's own name validation errors
            raise ParameterError(f"topics: invalid topic name: {exc}") from None

    def selected(self, name: str) -> bool:
        """Whether the topic ``name`` (a full name) is to be recorded."""
        if self.exclude is not None and self.exclude.search(name):
            return False
        if name in self.explicit:
            return True
        hidden = any(part.startswith("_") for part in name.split("/"))
        if hidden:
            return False
        if self.all:
            return True
        return self.regex is not None and self.regex.search(name) is not None

    def describe(self) -> str:
        """The selection in words, for the log."""
        what = []
        if self.explicit:
            what.append(", ".join(sorted(self.explicit)))
        if self.regex is not None:
            what.append(f"topics matching {self.regex.pattern!r}")
        if self.all:
            what.append("all topics")
        excluded = f", excluding {self.exclude.pattern!r}" if self.exclude else ""
        return f"{'; '.join(what)}{excluded}"


@dataclass
class Activity:
    """What a recording did over one diagnostics period (times in seconds)."""

    started: float = field(default_factory=time.monotonic)
    """time.monotonic() at the start of the period [s]."""
    received: int = 0
    latency_max: int = 0
    """Longest time from the middleware's reception of a message to its write [ns]."""
    latency_sum: int = 0
    """Sum of those times [ns]."""
    latency_count: int = 0
    queue_max: int = 0
    """Most messages taken in a row before the subscription queue was empty."""


@dataclass
class RecordingStatus:
    """A recording's health for its diagnostics: ``level`` 0 OK, 1 WARN, 2 ERROR
    (diagnostic_msgs/DiagnosticStatus levels), a one-line message and the values."""

    level: int
    message: str
    values: list[tuple[str, str]]


#: A queue this full (a fraction of the subscription's depth) or a write latency
#: this long [s] makes the recording's status a warning: it lags.
LAG_QUEUE_FRACTION = 0.5
LAG_LATENCY = 0.5


class Recording:
    """A bag being recorded: the started writer, the counts per topic and the first
    write error. The writer is finished by :meth:`finish` (idempotent)."""

    def __init__(self, writer: BagWriter, log: Log) -> None:
        self.writer = writer
        self.log = log
        self.stats: dict[str, TopicStats] = {}
        """Counts per recorded topic, in the order they were added."""
        self.closed = False
        self.failure: BagWriteError | None = None
        """The first write error: nothing is written after it."""
        self.lost_buffered = 0
        """Messages accepted by the writer but still in memory at the write error."""
        self.run_info_written = False
        self.activity = Activity()
        """The current diagnostics period (see :meth:`status`)."""
        self._lost_reported = 0
        self._skipped: dict[str, str] = {}  # topic -> why, reported once

    @property
    def received(self) -> int:
        return sum(s.received for s in self.stats.values())

    @property
    def written(self) -> int:
        return sum(s.written for s in self.stats.values())

    @property
    def lost(self) -> int:
        return sum(s.lost for s in self.stats.values()) + self.lost_buffered

    def skip(self, topic: str, why: str) -> None:
        """Report that ``topic`` is not recorded and why (once per reason)."""
        if self._skipped.get(topic) != why:
            self._skipped[topic] = why
            self.log.warning(f"not recording {topic}: {why}")

    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        qos: Sequence[Qos],
        schema: MessageDefinition,
        offered_hashes: Iterable[str],
        qos_text: str,
        publishers: Iterable[bytes] = (),
    ) -> TopicStats | None:
        """Add a topic to the bag and start its counts; None when the bag refuses it
        (reported with :meth:`skip`) or a write error stops the recording.

        ``qos`` are the profiles its publishers offered, ``qos_text`` the recording
        subscription's QoS in words, ``publishers`` the gids of its publishers on the
        graph now. The stored type hash is the publishers' when they agree on one, else
        the installed definition's.
        """
        hashes = set(offered_hashes) - {"INVALID", ""}
        type_hash = hashes.pop() if len(hashes) == 1 else schema.type_hash
        try:
            self.writer.add_topic(name, type_name, qos=qos, schema=schema, type_hash=type_hash)
        except BagWriteError as exc:
            self.fail(exc)
            return None
        except BagError as exc:
            self.skip(name, str(exc))
            return None
        stats = self.stats[name] = TopicStats(
            name=name, type=type_name, qos=qos_text, known_publishers=frozenset(publishers)
        )
        self._skipped.pop(name, None)
        return stats

    def record(
        self, stats: TopicStats, data: bytes, info: Mapping[str, Any], log_time_ns: int
    ) -> bool:
        """Write one message of ``stats``' topic; True if it is in the bag now.

        ``info`` is its rmw message info; the publish time is its source timestamp
        (the log time without one).
        """
        if self.closed:
            return False
        stats.count(info)
        activity = self.activity
        activity.received += 1
        publish_time = info.get("source_timestamp") or log_time_ns
        if self.failure is not None:
            stats.write_failed += 1
            return False
        try:
            self.writer.write(stats.name, data, log_time_ns, publish_time)
        except BagWriteError as exc:
            stats.write_failed += 1
            self.fail(exc)
            return False
        stats.written += 1
        received_at = info.get("received_timestamp")
        if received_at:  # system time [ns] at which the middleware received it
            latency = time.time_ns() - received_at
            if latency > activity.latency_max:
                activity.latency_max = latency
            activity.latency_sum += latency
            activity.latency_count += 1
        return True

    def note_queue(self, taken: int) -> None:
        """``taken`` messages were taken in a row before the subscription queue was empty."""
        self.activity.queue_max = max(self.activity.queue_max, taken)

    @property
    def unchecked(self) -> int:
        """Received messages around which a loss cannot be known (see TopicStats)."""
        return sum(s.unchecked_at_start + s.unsequenced for s in self.stats.values())

    def status(self, queue_depth: int) -> RecordingStatus:
        """The recording's health since the last call (which starts a new period):
        ERROR after a write error, WARN when messages were lost in the period or it
        lags (its queue over LAG_QUEUE_FRACTION of ``queue_depth`` [messages], or a
        write latency over LAG_LATENCY), else OK."""
        a, self.activity = self.activity, Activity()
        lost, new_losses = self.lost, self.lost - self._lost_reported
        self._lost_reported = lost
        mean = 1e-9 * a.latency_sum / a.latency_count if a.latency_count else 0.0
        latency_max = max(0.0, 1e-9 * a.latency_max)
        chunk_max = self.writer.take_chunk_seconds_max()
        lagging = a.queue_max > LAG_QUEUE_FRACTION * queue_depth or latency_max > LAG_LATENCY
        if self.failure is not None:
            level, message = 2, f"write error: {self.failure}"
        elif new_losses > 0:
            level, message = 1, f"{new_losses} messages lost since the last report"
        elif lagging:
            level, message = 1, "lagging: messages wait in the subscription queue"
        else:
            level, message = 0, "recording"
        buffered = max(0, self.writer.message_count - self.writer.flushed_message_count)
        values = [
            ("bag", str(self.writer.path)),
            ("topics", str(len(self.stats))),
            ("messages received", str(self.received)),
            ("messages written", str(self.written)),
            ("messages lost", str(lost)),
            ("messages not checked for loss", str(self.unchecked)),
            ("messages buffered, not yet on disk", str(buffered)),
            ("period [s]", f"{time.monotonic() - a.started:.3f}"),
            ("messages received in the period", str(a.received)),
            ("queue backlog, largest in the period [messages]", str(a.queue_max)),
            ("subscription queue depth [messages]", str(queue_depth)),
            ("write latency, largest in the period [s]", f"{latency_max:.6f}"),
            ("write latency, mean in the period [s]", f"{max(0.0, mean):.6f}"),
            ("longest chunk write in the period [s]", f"{chunk_max:.6f}"),
        ]
        return RecordingStatus(level, message, values)

    def fail(self, exc: BagWriteError) -> None:
        """Stop writing after ``exc`` (the first one counts; logged once)."""
        if self.failure is not None:
            return
        self.failure = exc
        self.lost_buffered = max(0, self.writer.message_count - self.writer.flushed_message_count)
        self.log.error(f"recording stopped: {exc}. Further messages are counted as lost.")

    def flush(self) -> None:
        """Write the chunks that are due (see BagWriter.flush_if_due)."""
        if self.closed or self.failure is not None:
            return
        try:
            self.writer.flush_if_due()
        except BagWriteError as exc:
            self.fail(exc)

    def store_run_info(
        self, topic: str, decode: Callable[[], tuple[dict[str, Any], dict[str, Any]]]
    ) -> None:
        """Store the run info (parameters, prediction) that ``decode`` returns, once;
        a run info that does not decode is logged and skipped."""
        self.run_info_written = True  # once: later predictions are in the topic itself
        try:
            parameters, prediction = decode()
            write_run_info(self.writer, parameters, prediction)
        except BagWriteError as exc:
            self.fail(exc)
        except (ParameterError, BagError) as exc:
            self.log.warning(f"run info from {topic} not stored: {exc}")
        except Exception as exc:  # a message that does not deserialise
            self.log.warning(f"run info from {topic} not stored: {exc}")
        else:
            self.log.info(f"run info stored from {topic}")

    def summary(self, expected: Collection[str] = ()) -> str:
        """Counts in all and per topic; ``expected`` topics never recorded are named."""
        lines = [
            f"bag {self.writer.path}: {self.written} of {self.received} received messages "
            f"written, {self.lost} lost, on {len(self.stats)} topics"
        ]
        lines += [s.describe() for s in self.stats.values()]
        if self.lost_buffered:
            lines.append(
                f"  {self.lost_buffered} messages written before the write error were still "
                "buffered and are lost"
            )
        missing = sorted(set(expected) - set(self.stats))
        if missing:
            lines.append(f"  never seen: {', '.join(missing)}")
        if self.received:
            lines.append(
                "  not checked: what a publisher sent after its last message received here "
                "(a subscriber cannot see a publisher's end)"
            )
        return "\n".join(lines)

    def finish(self, expected: Collection[str] = ()) -> None:
        """Finish the bag and log the summary, as a warning if anything was lost."""
        if self.closed:
            return
        self.closed = True
        state = "complete"
        try:
            self.writer.finish()
        except BagError as exc:
            state = "incomplete"
            self.log.error(f"closing the bag failed: {exc}")
        if self.failure is not None:
            state = "incomplete (write error; run `nutation-sim bag recover`)"
        text = self.summary(expected)
        log = self.log.warning if self.lost or self.failure else self.log.info
        log(f"{text}\n  bag {state}")


__all__ = [
    "ANONYMOUS",
    "SEQUENCE_UNSUPPORTED",
    "Activity",
    "Log",
    "PublisherCount",
    "Recording",
    "RecordingStatus",
    "TopicSelection",
    "TopicStats",
]
