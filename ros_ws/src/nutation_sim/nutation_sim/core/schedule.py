"""When inputs act and where simulation time comes from, without ROS.

What the ``dynamics``, ``damper`` and host nodes share, written once:

* :class:`ImpulseQueue`: impulses waiting for their simulation time, in time order
  (first in, first out among equal times);
* :class:`TorqueHold`: a torque that stays on for a hold time and then expires;
* :class:`Schedule`: both together, and :meth:`Schedule.run_to`, which integrates to
  a target time stopping exactly at every event on the way;
* :func:`boundary_index`: the lockstep rule "at the first step boundary at or after";
* :func:`classify_stamp`: how a lockstep stamp relates to the last one answered
  (repeated, next, a gap, time jumping back);
* :class:`SimulationClock`: the three clock modes (``internal``, ``publish``,
  ``external``): wall-clock pacing, an external clock's origin and its jumps back,
  and the stamp of each output;
* :class:`ClockGate`: a lockstep host that follows another's /clock steps only up
  to its latest tick;
* :class:`SimulatorRun`: a :class:`~nutation_sim.core.integrator.Simulator` restarted
  in place (new parameters from the current state, or a reset), carrying
  simulation time and the end-stop contact count across restarts.

Times are simulation seconds [s] unless a name says ``wall``.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Generic, Literal, TypeVar

import numpy as np

from nutation_sim.core.integrator import InitialState, SimState, Simulator
from nutation_sim.errors import NutationSimError

__all__ = [
    "CLOCK_MODES",
    "ClockGate",
    "ClockMode",
    "ImpulseOutcome",
    "ImpulseQueue",
    "PacingPlan",
    "Schedule",
    "SimulationClock",
    "SimulatorRun",
    "StampKind",
    "TorqueHold",
    "boundary_index",
    "classify_stamp",
    "continue_from",
    "stamp_tolerance",
]

T = TypeVar("T")
Vec3 = tuple[float, float, float]
ZERO: Vec3 = (0.0, 0.0, 0.0)

ClockMode = Literal["internal", "publish", "external"]
CLOCK_MODES: tuple[ClockMode, ...] = ("internal", "publish", "external")
StampKind = Literal["next", "repeat", "back", "gap", "inside"]

#: An external clock may step back by this much [s] without counting as a jump.
_CLOCK_SLACK = 1e-12
#: In as-fast-as-possible pacing, the wall time [s] one timer tick may integrate for.
_FAST_SLICE = 0.005


class ImpulseQueue(Generic[T]):
    """Impulses (any payload) due at a simulation time, popped in time order."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, T]] = []
        self._order = itertools.count()

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, due: float, impulse: T) -> None:
        """Queue ``impulse`` for simulation time ``due`` [s]."""
        heapq.heappush(self._heap, (float(due), next(self._order), impulse))

    def next_time(self) -> float:
        """Time of the earliest queued impulse [s]; inf when none is queued."""
        return self._heap[0][0] if self._heap else math.inf

    def pop_due(self, until: float) -> Iterator[T]:
        """Yield, and remove, every impulse due at or before ``until`` [s], earliest
        first; each is removed only when it is yielded."""
        while self._heap and self._heap[0][0] <= until:
            yield heapq.heappop(self._heap)[2]

    def clear(self) -> None:
        """Drop every queued impulse."""
        self._heap.clear()


class TorqueHold:
    """A torque [N m, body axes] applied from when it arrives until it expires."""

    def __init__(self) -> None:
        self.torque: Vec3 = ZERO
        self.until = -math.inf  # expiry [s]

    def hold(self, torque: Vec3, now: float, duration: float) -> None:
        """Apply ``torque`` from ``now`` for ``duration`` [s]; a zero torque ends the
        hold at once."""
        self.torque = torque
        self.until = now + duration if any(torque) else -math.inf

    def active(self, now: float) -> bool:
        """Whether the torque is on at ``now`` [s]."""
        return now < self.until

    def at(self, now: float) -> Vec3:
        """The torque applied at ``now`` [s]: the held one, or zero once expired."""
        return self.torque if now < self.until else ZERO

    def release(self) -> None:
        """End the hold now (the torque value is kept for reference)."""
        self.until = -math.inf


class Schedule(Generic[T]):
    """Queued impulses and a held torque: the events an integration stops at."""

    def __init__(self) -> None:
        self.impulses: ImpulseQueue[T] = ImpulseQueue()
        self.torque = TorqueHold()

    def next_stop(self, now: float, target: float) -> float:
        """Where the integration from ``now`` towards ``target`` [s] must stop next:
        the torque's expiry, the next impulse (not before ``now``), or ``target``."""
        stop = target
        if now < self.torque.until < stop:
            stop = self.torque.until
        due = self.impulses.next_time()
        if due < stop:
            stop = max(due, now)
        return stop

    def run_to(
        self,
        target: float,
        *,
        now: Callable[[], float],
        advance: Callable[[float, Vec3], object],
        apply: Callable[[T], object],
    ) -> None:
        """Integrate exactly to ``target`` [s], stopping at every event on the way.

        Args:
            target: where to end [s].
            now: the integration's current time [s].
            advance: ``advance(t_end, torque)`` integrates to ``t_end`` [s] with
                ``torque`` [N m] held.
            apply: applies one impulse at the current time.
        """
        while True:
            t = now()
            stop = self.next_stop(t, target)
            torque = self.torque.at(t)
            if stop > t:
                advance(stop, torque)
            for impulse in self.impulses.pop_due(stop):
                apply(impulse)
            if stop >= target:
                return

    def clear(self) -> None:
        """Drop the queued impulses and end the held torque."""
        self.impulses.clear()
        self.torque.release()


def boundary_index(when: float, k: int, step: float, *, sent: bool) -> int:
    """Index of the first lockstep boundary t_j = j * step at or after ``when`` [s]
    and not before the current boundary k; after k if step k's motion is already
    out (``sent``), since its answer can no longer change."""
    at = max(when, k * step)
    index = math.ceil(at / step - 1e-9)
    return max(index, k + 1) if sent else index


def stamp_tolerance(t: float) -> float:
    """Two lockstep stamps within this [s] of ``t`` are the same instant."""
    return 1e-9 * max(1.0, abs(t))


def classify_stamp(t_k: float, answered: float | None, reached: float | None) -> StampKind:
    """How the stamp ``t_k`` [s] of a host's motion relates to the last one answered.

    Args:
        t_k: the new stamp [s].
        answered: the last stamp answered [s], None before the first.
        reached: where the effector's state has got to [s] (the end of the last
            interval), None before the first.
    Returns:
        ``"repeat"`` (the same stamp again), ``"back"`` (before the last one
        answered: the host was reset), ``"gap"`` (later than the last interval's
        end: messages were missed), ``"inside"`` (inside the last interval: the
        host shortened its step) or ``"next"``.
    """
    tol = stamp_tolerance(t_k)
    if answered is not None and abs(t_k - answered) <= tol:
        return "repeat"
    if answered is not None and t_k < answered:
        return "back"
    if reached is not None and t_k > reached + tol:
        return "gap"
    if reached is not None and t_k < reached - tol:
        return "inside"
    return "next"


@dataclass(frozen=True)
class PacingPlan:
    """What one timer tick integrates: ``steps`` output steps at most, stopping
    early once ``deadline`` (wall [s]) has passed; ``dropped`` steps of backlog
    were given up."""

    steps: int
    deadline: float | None
    dropped: int


class SimulationClock:
    """Simulation time against its source, in one of :data:`CLOCK_MODES`.

    ``internal`` and ``publish``: time runs from 0, paced against the wall clock by
    a time scale (0: as fast as possible); ``internal`` stamps outputs with the wall
    clock's epoch time at start plus the simulation time, ``publish`` with the
    simulation time. ``external``: time follows an outside clock, whose first tick
    is simulation time 0.

    Args:
        mode: the clock mode.
        rate: output rate in simulation time [Hz].
        wall: monotonic wall clock [s]; epoch: wall-clock epoch time [s].
    """

    def __init__(
        self,
        mode: ClockMode,
        rate: float,
        *,
        wall: Callable[[], float] = time.monotonic,
        epoch: Callable[[], float] = time.time,
    ) -> None:
        self.mode = mode
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self._wall = wall
        self._epoch = epoch
        self.origin: float | None = None  # external clock time at simulation time 0 [s]
        self.steps_behind_max = 0
        self.wall_start = wall()
        self.epoch_start = epoch()

    def stamp(self, sim_time: float) -> float:
        """The stamp [s] of an output at ``sim_time`` [s]."""
        if self.mode == "external":
            # Before the first tick there is no origin yet: stamp with simulation time.
            return (self.origin or 0.0) + sim_time
        if self.mode == "publish":
            return sim_time
        return self.epoch_start + sim_time

    def restart(self) -> None:
        """Simulation time starts over at 0 now (pacing and the epoch of stamps)."""
        self.wall_start = self._wall()
        self.epoch_start = self._epoch()

    def rearm(self) -> None:
        """Make the next external tick simulation time 0."""
        self.origin = None

    def timer_period(self, scale: float) -> float:
        """Wall-clock period [s] of a timer that paces at time scale ``scale``.

        The timer only paces: each tick integrates every output step due by then
        (:meth:`plan`), so the output rate in simulation time is exact whatever the
        timer's jitter; at scale 0 it ticks as often as the executor allows.
        """
        period = self.dt if scale <= 0 else 0.5 * self.dt
        return max(min(period, 0.01), 1e-4)

    def anchor(self, step: int, scale: float) -> None:
        """Pace on from output step ``step`` at ``scale`` without a jump in time."""
        elapsed = step * self.dt / scale if scale > 0.0 else 0.0
        self.wall_start = self._wall() - elapsed

    def plan(self, step: int, scale: float, budget: int) -> PacingPlan:
        """The output steps due after ``step`` at time scale ``scale``, at most
        ``budget``; a larger backlog is dropped (pacing moves on) rather than burst."""
        if scale <= 0.0:
            return PacingPlan(budget, self._wall() + _FAST_SLICE, 0)
        target = (self._wall() - self.wall_start) * scale
        due = int(target * self.rate) - step
        self.steps_behind_max = max(self.steps_behind_max, due)
        if due <= budget:
            return PacingPlan(due, None, 0)
        self.wall_start += (due - budget) / (self.rate * scale)
        return PacingPlan(budget, None, due - budget)

    def past(self, plan: PacingPlan, k: int) -> bool:
        """Whether a tick should yield after its ``k``-th step (checked every 16)."""
        return plan.deadline is not None and k % 16 == 15 and self._wall() > plan.deadline

    def follow(self, clock: float, sim_now: float) -> tuple[float, bool]:
        """Map an external tick ``clock`` [s] to simulation time.

        Returns:
            (target simulation time [s], whether time jumped back before
            ``sim_now``: then the tick becomes time 0 and the caller starts over).
        """
        if self.origin is None:
            self.origin = clock
        target = clock - self.origin
        if target < sim_now - _CLOCK_SLACK:
            self.origin = clock
            return 0.0, True
        return target, False


class ClockGate:
    """The latest tick of a followed clock, and whether a time is reached by it.

    :meth:`tick` records a tick [s] and says whether the clock jumped back (before
    the latest tick by more than the stamps' 1 ns rounding); :meth:`allows` whether
    time ``t`` [s] lies at or before the latest tick (within that rounding). No tick
    yet: nothing is allowed.
    """

    def __init__(self) -> None:
        self.latest = -math.inf

    def tick(self, clock: float) -> bool:
        jumped = clock < self.latest - 1e-9 - 1e-12 * abs(self.latest)
        self.latest = clock if jumped else max(self.latest, clock)
        return jumped

    def allows(self, t: float) -> bool:
        return t <= self.latest + 1e-9 + 1e-12 * abs(t)


def continue_from(state: SimState, travel: float) -> InitialState:
    """The initial state that carries on from ``state`` (rates, attitude, slider),
    with the slider put back inside +-``travel`` [m] if it lies outside."""
    return InitialState(
        q=state.q,
        r=state.r,
        y=max(-travel, min(travel, state.y)),
        y_dot=state.y_dot,
        p=state.p,
        attitude=state.quaternion,
    )


@dataclass(frozen=True)
class ImpulseOutcome:
    """What became of a requested impulse.

    Attributes:
        success: applied or scheduled; message: the answer for the requester;
        time: when it acts [s] (the current time once applied); scheduled: queued
        for a later time; refused: why it counts as a rejected input, or None.
    """

    success: bool
    message: str
    time: float
    scheduled: bool = False
    refused: str | None = None


def _finite(values: Vec3) -> bool:
    return all(math.isfinite(v) for v in values)


class SimulatorRun:
    """One run of simulation time over a sequence of :class:`Simulator` objects,
    with its :class:`Schedule` of impulses [N m s] and held torque.

    A change of parameters replaces the simulator by one that carries on from the
    current state (:meth:`carry_on`); the run's time and contact count go on from
    where they were. :meth:`restart` starts over at time 0 with nothing scheduled.

    Args:
        sim: the first simulator.
        on_impulse: called with each impulse and the time it was applied at [s].
    """

    def __init__(
        self, sim: Simulator, on_impulse: Callable[[Vec3, float], object] | None = None
    ) -> None:
        self.sim = sim
        self.t0 = 0.0  # run time at which self.sim started [s]
        self.contacts_before = 0
        self.schedule: Schedule[Vec3] = Schedule()
        self._on_impulse = on_impulse

    @property
    def now(self) -> float:
        """Run time [s]."""
        return self.t0 + self.sim.state.t

    @property
    def contact_count(self) -> int:
        """End-stop contacts since the run started [1]."""
        return self.contacts_before + self.sim.state.contact_count

    def torque_active(self) -> bool:
        """Whether a held torque is on now."""
        return self.schedule.torque.active(self.now)

    def advance_to(self, target: float) -> None:
        """Integrate to run time ``target`` [s], stopping exactly at the end of the
        held torque and at each scheduled impulse on the way."""
        self.schedule.run_to(target, now=lambda: self.now, advance=self._advance, apply=self.apply)

    def _advance(self, t_end: float, torque: Vec3) -> None:
        self.sim.advance(t_end - self.t0, torque=torque)

    def apply(self, impulse: Vec3) -> None:
        """Apply an angular impulse [N m s, body axes] now (raises the simulator's
        ParameterError when it is implausible)."""
        self.sim.apply_impulse(impulse)
        if self._on_impulse is not None:
            self._on_impulse(impulse, self.now)

    def request_impulse(self, impulse: Vec3, when: float, limit: float) -> ImpulseOutcome:
        """Apply ``impulse`` [N m s] at run time ``when`` [s]: queued if later than
        now, else at once; refused when not finite or larger than ``limit``."""
        shown = list(impulse)
        if not _finite(impulse):
            return ImpulseOutcome(
                False, "impulse must be finite", self.now, refused=f"non-finite impulse {shown}"
            )
        if float(np.linalg.norm(impulse)) > limit:
            text = f"impulse magnitude exceeds max_impulse = {limit:g} N m s"
            return ImpulseOutcome(False, text, self.now, refused=text)
        if not math.isfinite(when):
            return ImpulseOutcome(
                False, "time must be finite", self.now, refused=f"non-finite impulse time {when}"
            )
        if when > self.now:
            self.schedule.impulses.push(when, impulse)
            text = f"impulse {shown} N m s scheduled at t = {when} s"
            return ImpulseOutcome(True, text, float(when), scheduled=True)
        try:
            self.apply(impulse)
        except NutationSimError as exc:
            return ImpulseOutcome(False, str(exc), self.now, refused=str(exc))
        return ImpulseOutcome(
            True, f"impulse {shown} N m s applied at t = {self.now:.6f} s", self.now
        )

    def request_torque(self, torque: Vec3, limit: float, hold: float) -> str | None:
        """Hold ``torque`` [N m, body axes] for ``hold`` [s] from now; the reason to
        refuse it (not finite, larger than ``limit``), or None."""
        if not _finite(torque):
            return f"non-finite external torque {list(torque)}"
        if float(np.linalg.norm(torque)) > limit:
            return f"external torque |{list(torque)}| exceeds {limit:g} N m"
        self.schedule.torque.hold(torque, self.now, hold)
        return None

    def carry_on(self, sim: Simulator) -> None:
        """Go on with ``sim``, which starts from the current state."""
        self.t0 += self.sim.state.t
        self.contacts_before += self.sim.state.contact_count
        self.sim = sim

    def restart(self, sim: Simulator) -> None:
        """Start over at run time 0 with ``sim`` and an empty schedule."""
        self.schedule.clear()
        self.sim = sim
        self.t0 = 0.0
        self.contacts_before = 0
