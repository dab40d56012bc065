"""Recording topics into a bag, without rclpy: which topics, what was kept or lost.

* :class:`TopicSelection`: what to record, from explicit names, a regular
  expression, ``all`` and an exclusion pattern;
* :class:`TopicStats`: the counts of one recorded topic, sequence gaps included;
* :class:`Recording`: a started :class:`~nutation_sim.bag.BagWriter` with those
  counts, the first write error and the closing summary.

Losses are counted per topic: gaps in the publishers' sequence numbers (messages
that never reached the recorder), messages the middleware reports lost, and
messages the writer could not write. After the first write error (e.g. a full disk)
nothing more is written, every further message counts as lost, and what is already
on disk is kept.
"""

from __future__ import annotations

import re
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

    def count(self, info: Mapping[str, Any]) -> None:
        """Count one received message; ``info`` is its rmw message info
        (``publication_sequence_number``, ``publisher_gid``), whose sequence numbers
        reveal the messages that never arrived."""
        self.received += 1
        seq = info.get("publication_sequence_number")
        gid = info.get("publisher_gid")
        if seq is not None and gid is not None:
            key = gid.get("data", b"")
            last = self._last_seq.get(key)
            if last is None or seq > last:
                if last is not None and seq > last + 1:
                    self.gaps += seq - last - 1
                self._last_seq[key] = seq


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
    ) -> TopicStats | None:
        """Add a topic to the bag and start its counts; None when the bag refuses it
        (reported with :meth:`skip`) or a write error stops the recording.

        ``qos`` are the profiles its publishers offered, ``qos_text`` the recording
        subscription's QoS in words. The stored type hash is the publishers' when they
        agree on one, else the installed definition's.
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
        stats = self.stats[name] = TopicStats(name=name, type=type_name, qos=qos_text)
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
        return True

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
        for s in self.stats.values():
            lines.append(
                f"  {s.name} ({s.type}): received {s.received}, written {s.written}, "
                f"lost {s.lost} (sequence gaps {s.gaps}, middleware-reported "
                f"{s.middleware_lost}, write failures {s.write_failed})"
            )
        if self.lost_buffered:
            lines.append(
                f"  {self.lost_buffered} messages written before the write error were still "
                "buffered and are lost"
            )
        missing = sorted(set(expected) - set(self.stats))
        if missing:
            lines.append(f"  never seen: {', '.join(missing)}")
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


__all__ = ["Log", "Recording", "TopicSelection", "TopicStats"]
