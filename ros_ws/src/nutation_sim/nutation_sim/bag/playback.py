"""A bag replayed with its recorded timing, without rclpy: what plays, where and when.

:class:`Playback` maps the bag's log time onto the monotonic clock: message k is due
at

    wall(k) = wall_anchor + (log_time(k) - bag_anchor) / rate

so lateness never accumulates (the schedule is absolute, not a chain of sleeps).
Pausing keeps the playback time, resuming goes on from it, and a new rate applies
from the current playback time on. One thread runs :meth:`Playback.run` while others
pause, resume, change the rate or stop it: every method is thread-safe.

The topic selection (:func:`select_topics`, :func:`parse_remaps`) turns the player's
parameters into bag topics and their output names, raising ParameterError for
what does not fit the bag.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence

from nutation_sim.bag.errors import BagError
from nutation_sim.bag.reader import BagReader
from nutation_sim.bag.schemas import SchemaStore
from nutation_sim.errors import ParameterError

#: Polling period [s] of :meth:`Playback.wait_for`.
POLL_PERIOD = 0.01


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines included) as one space."""
    return " ".join(text.split())


def absolute(name: str) -> str:
    """A topic name with its leading slash."""
    return name if name.startswith("/") else "/" + name


def select_topics(bag_topics: Sequence[str], topics: Iterable[str] | None) -> list[str]:
    """The bag topics to play: ``topics`` (made absolute), or all when it is empty.

    Raises:
        ParameterError: a requested topic is not in the bag.
    """
    wanted = list(bag_topics)
    if topics:
        wanted = [absolute(str(t)) for t in topics if str(t)]
        unknown = [t for t in wanted if t not in bag_topics]
        if unknown:
            raise ParameterError(
                f"topics: the bag has no {', '.join(unknown)}; "
                f"it has {', '.join(bag_topics) or 'no topics'}"
            )
    return wanted


def parse_remaps(
    rules: Iterable[str] | None, bag_topics: Collection[str], resolve: Callable[[str], str]
) -> dict[str, str]:
    """``{bag topic: output topic}`` from ``from:=to`` rules; ``resolve`` makes the
    target a full name (it may raise for an invalid one).

    Raises:
        ParameterError: a malformed rule, a source not in the bag or an invalid target.
    """
    renames: dict[str, str] = {}
    for rule in rules or []:
        source, sep, target = str(rule).partition(":=")
        if not sep or not source or not target:
            raise ParameterError(f"remap: {rule!r} is not of the form from:=to")
        source = absolute(source)
        if source not in bag_topics:
            raise ParameterError(f"remap: the bag has no topic {source}")
        try:
            renames[source] = resolve(target)
        except Exception as exc:  # the resolver's own name validation errors
            raise ParameterError(f"remap: invalid topic name {target!r}: {exc}") from None
    return renames


def type_mismatch(store: SchemaStore, topic: str, type_name: str, recorded: str) -> str | None:
    """A warning when the bag's type hash differs from the installed definition's;
    None when they agree or either is unknown."""
    if not recorded:
        return None
    try:
        installed = store.get(type_name).type_hash
    except BagError:
        return None
    if installed and installed != recorded:
        return (
            f"{topic}: the bag's {type_name} ({recorded}) differs from the installed "
            f"definition ({installed}); subscribers may misread its messages"
        )
    return None


class Playback:
    """The timed replay of some of a bag's topics from a start time.

    Args:
        reader: the open bag (left open: its owner closes it).
        topics: the bag topics to play.
        start_ns: log time [ns] playback starts at.
        rate: speed factor [1] (> 0).
        paused: start paused (:meth:`resume` starts the playback time).
        loop: start again at ``start_ns`` after the end.
        clock_period: period [s] of the ``tick`` calls of :meth:`run` (the /clock
            messages between the bag's messages); None: no ticks.
        monotonic: the wall clock [s].
    """

    def __init__(
        self,
        reader: BagReader,
        topics: Sequence[str],
        *,
        start_ns: int,
        rate: float = 1.0,
        paused: bool = False,
        loop: bool = False,
        clock_period: float | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self._reader = reader
        self._topics = list(topics)
        self.start_ns = start_ns
        self._loop = loop
        self._clock_period = clock_period
        self._monotonic = monotonic
        self._cond = threading.Condition()
        self._rate = rate
        self._paused = paused
        self._stop = False
        self._started = False
        self._anchor_wall = monotonic()
        self._anchor_bag = start_ns
        self._next_clock = 0.0
        self.loops = 0
        """Passes played to their end."""
        self.published = 0
        """Messages handed to ``publish`` (latched ones before the start included)."""
        self.lateness_max = 0.0
        """Latest a message was handed over after it was due [s]."""
        self.lateness_sum = 0.0
        """Sum of the lateness of the played messages [s]."""

    # ------------------------------------------------------------------ playback time
    def _bag_now(self) -> int:
        """The playback time [ns of log time]; call with the lock held."""
        if self._paused or not self._started:
            return self._anchor_bag
        elapsed = self._monotonic() - self._anchor_wall
        return self._anchor_bag + round(elapsed * self._rate * 1e9)

    def _reanchor(self) -> None:
        self._anchor_bag = self._bag_now()
        self._anchor_wall = self._monotonic()

    @property
    def time_ns(self) -> int:
        """The playback time [ns of log time]: where the bag is being played."""
        with self._cond:
            return self._bag_now()

    @property
    def rate(self) -> float:
        """The speed factor [1]."""
        return self._rate

    @rate.setter
    def rate(self, rate: float) -> None:
        with self._cond:
            self._reanchor()
            self._rate = rate
            self._cond.notify_all()

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def stopped(self) -> bool:
        """True once :meth:`stop` was called."""
        return self._stop

    def pause(self) -> bool:
        """Pause; False if already paused."""
        with self._cond:
            if self._paused:
                return False
            self._reanchor()
            self._paused = True
            self._cond.notify_all()
            return True

    def resume(self) -> bool:
        """Resume from the paused playback time; False if not paused."""
        with self._cond:
            if not self._paused:
                return False
            self._anchor_wall = self._monotonic()
            self._paused = False
            self._cond.notify_all()
            return True

    def stop(self) -> None:
        """End the playback: :meth:`run` and :meth:`wait_for` return soon after."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()

    # ------------------------------------------------------------------ playing
    def _start_pass(self) -> None:
        with self._cond:
            self._anchor_bag = self.start_ns
            self._anchor_wall = self._monotonic()
            self._next_clock = self._anchor_wall
            self._started = True

    def wait_until(self, log_time_ns: int, tick: Callable[[int], None] | None = None) -> bool:
        """Block until the message at ``log_time_ns`` is due, calling ``tick`` with the
        playback time every clock period meanwhile; False when stopped."""
        period = self._clock_period if tick is not None else None
        with self._cond:
            while True:
                if self._stop:
                    return False
                now = self._monotonic()
                if tick is not None and period is not None and now >= self._next_clock:
                    tick(self._bag_now())
                    self._next_clock += period
                    if self._next_clock <= now:
                        self._next_clock = now + period
                timeout: float | None = None
                if not self._paused:
                    due = self._anchor_wall + (log_time_ns - self._anchor_bag) / (self._rate * 1e9)
                    if now >= due:
                        late = now - due
                        self.lateness_max = max(self.lateness_max, late)
                        self.lateness_sum += late
                        return True
                    timeout = due - now
                if period is not None:
                    until_clock = max(0.0, self._next_clock - now)
                    timeout = until_clock if timeout is None else min(timeout, until_clock)
                self._cond.wait(timeout)

    def wait_for(self, missing: Callable[[], list[str]], timeout: float) -> list[str]:
        """Poll ``missing`` until it returns nothing, the playback stops or ``timeout``
        [s] passes; what is still missing at the timeout ([] otherwise)."""
        deadline = self._monotonic() + timeout
        while True:
            still = missing()
            if not still:
                return []
            if self._monotonic() >= deadline:
                return still
            with self._cond:
                if self._stop:
                    return []
                self._cond.wait(POLL_PERIOD)

    def _latched_before_start(
        self, latched: Collection[str], publish: Callable[[str, bytes], None]
    ) -> None:
        """With a start offset, latched topics start with their last earlier message."""
        if not latched or self.start_ns <= self._reader.start_time_ns:
            return
        last: dict[str, bytes] = {}
        for rec in self._reader.records(list(latched), stop=self.start_ns):
            last[rec.topic] = rec.data
        for name, data in last.items():
            publish(name, data)
            self.published += 1

    def run(
        self,
        publish: Callable[[str, bytes], None],
        *,
        latched: Collection[str] = (),
        tick: Callable[[int], None] | None = None,
    ) -> bool:
        """Play: each message is handed to ``publish(topic, data)`` when due, after the
        last message before the start of each ``latched`` topic. False when stopped
        while playing, True at the end (the last pass with ``loop``, once stopped).

        Raises:
            BagError: the bag turns out corrupt or truncated while reading it.
        """
        self._latched_before_start(latched, publish)
        while True:
            self._start_pass()
            for rec in self._reader.records(self._topics, start=self.start_ns):
                if not self.wait_until(rec.log_time_ns, tick):
                    return False
                publish(rec.topic, rec.data)
                self.published += 1
            self.loops += 1
            if not self._loop or self._stop:
                return True

    # ------------------------------------------------------------------ text
    def status(self, *, finished: bool) -> str:
        """State, playback time since the bag's start [s] and the messages published."""
        with self._cond:
            t = (self._bag_now() - self._reader.start_time_ns) / 1e9
        state = "finished" if finished else "paused" if self._paused else "playing"
        return f"{state} at {t:.3f} s, {self.published} messages published"

    def summary(self, published: Mapping[str, int]) -> str:
        """The closing line, with the messages published per output topic."""
        n = max(1, self.published)
        per_topic = ", ".join(f"{topic} {count}" for topic, count in published.items())
        return (
            f"played {self.published} messages ({per_topic}) from {self._reader.path}, "
            f"{self.loops} pass(es) at rate {self._rate:g}; lateness mean "
            f"{1e3 * self.lateness_sum / n:.2f} ms, max {1e3 * self.lateness_max:.2f} ms"
        )


__all__ = [
    "Playback",
    "absolute",
    "one_line",
    "parse_remaps",
    "select_topics",
    "type_mismatch",
]
