"""core/schedule.py: impulse queue, torque hold, event stops, clock modes, restarts."""

from __future__ import annotations

import math

import pytest

from nutation_sim.core import DamperParameters, InitialState, Simulator
from nutation_sim.core.schedule import (
    ImpulseQueue,
    Schedule,
    SimulationClock,
    SimulatorRun,
    TorqueHold,
    boundary_index,
    classify_stamp,
    continue_from,
)


def test_queue_pops_in_time_order_first_in_first_out_among_equal_times() -> None:
    queue: ImpulseQueue[str] = ImpulseQueue()
    for due, name in ((2.0, "c"), (1.0, "a"), (1.0, "b"), (3.0, "d")):
        queue.push(due, name)
    assert queue.next_time() == 1.0 and len(queue) == 4
    assert list(queue.pop_due(2.0)) == ["a", "b", "c"]
    assert queue.next_time() == 3.0
    queue.clear()
    assert queue.next_time() == math.inf and list(queue.pop_due(math.inf)) == []


def test_queue_removes_an_impulse_only_when_it_is_yielded() -> None:
    queue: ImpulseQueue[int] = ImpulseQueue()
    queue.push(0.0, 1)
    queue.push(0.0, 2)
    due = queue.pop_due(1.0)
    assert next(due) == 1 and len(queue) == 1


def test_torque_hold_expires_and_zero_ends_it() -> None:
    hold = TorqueHold()
    assert hold.at(0.0) == (0.0, 0.0, 0.0) and not hold.active(0.0)
    hold.hold((0.0, 0.0, 0.5), now=1.0, duration=0.2)
    assert hold.active(1.1) and hold.at(1.1) == (0.0, 0.0, 0.5)
    assert not hold.active(1.2) and hold.at(1.2) == (0.0, 0.0, 0.0)
    hold.hold((0.0, 0.0, 0.0), now=1.1, duration=5.0)
    assert not hold.active(1.1)
    hold.hold((1.0, 0.0, 0.0), now=0.0, duration=1.0)
    hold.release()
    assert not hold.active(0.5)


def test_run_to_stops_exactly_at_every_event() -> None:
    schedule: Schedule[str] = Schedule()
    schedule.torque.hold((0.0, 0.0, 1.0), now=0.0, duration=0.25)
    schedule.impulses.push(0.5, "kick")
    schedule.impulses.push(0.5, "kick2")
    schedule.impulses.push(2.0, "later")
    t = [0.0]
    log: list[tuple[str, float, object]] = []

    def advance(t_end: float, torque: tuple[float, float, float]) -> None:
        log.append(("advance", t_end, torque))
        t[0] = t_end

    schedule.run_to(
        1.0, now=lambda: t[0], advance=advance, apply=lambda j: log.append(("apply", t[0], j))
    )
    assert log == [
        ("advance", 0.25, (0.0, 0.0, 1.0)),
        ("advance", 0.5, (0.0, 0.0, 0.0)),
        ("apply", 0.5, "kick"),
        ("apply", 0.5, "kick2"),
        ("advance", 1.0, (0.0, 0.0, 0.0)),
    ]
    assert schedule.impulses.next_time() == 2.0


def test_an_overdue_impulse_is_applied_before_integrating() -> None:
    schedule: Schedule[str] = Schedule()
    schedule.impulses.push(0.1, "late")
    t = [0.3]
    log: list[object] = []

    def advance(t_end: float, torque: object) -> None:
        log.append(t_end)
        t[0] = t_end

    schedule.run_to(0.4, now=lambda: t[0], advance=advance, apply=log.append)
    assert log == ["late", 0.4]
    schedule.torque.hold((1.0, 0.0, 0.0), now=0.4, duration=1.0)
    schedule.impulses.push(0.5, "x")
    schedule.clear()
    assert schedule.next_stop(0.4, 0.6) == 0.6


@pytest.mark.parametrize(
    ("when", "k", "sent", "expected"),
    [(0.0, 0, False, 0), (0.0, 0, True, 1), (0.0105, 3, False, 11), (0.002, 5, True, 6),
     (0.01, 0, False, 10)],
)  # fmt: skip
def test_boundary_index_is_the_first_boundary_at_or_after(
    when: float, k: int, sent: bool, expected: int
) -> None:
    assert boundary_index(when, k, 1e-3, sent=sent) == expected


def test_stamps_are_classified_against_the_last_answer() -> None:
    assert classify_stamp(0.0, None, None) == "next"
    assert classify_stamp(1.0, 1.0 + 1e-10, 1.001) == "repeat"
    assert classify_stamp(0.5, 1.0, 1.001) == "back"
    assert classify_stamp(1.005, 1.0, 1.001) == "gap"
    assert classify_stamp(1.001, 1.0, 1.001) == "next"
    assert classify_stamp(1.0005, 1.0, 1.001) == "inside"


class _Wall:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_pacing_plans_the_due_steps_and_drops_a_large_backlog() -> None:
    wall = _Wall()
    clock = SimulationClock("internal", 100.0, wall=wall, epoch=lambda: 1.0e9)
    wall.t += 0.5
    plan = clock.plan(step=0, scale=2.0, budget=1000)
    assert (plan.steps, plan.dropped, plan.deadline) == (100, 0, None)
    wall.t += 100.0  # 20000 steps due at scale 2
    plan = clock.plan(step=100, scale=2.0, budget=1000)
    assert plan.steps == 1000 and plan.dropped == 20000 - 1000
    assert clock.steps_behind_max == 20000
    assert clock.plan(step=1100, scale=2.0, budget=1000).steps == 0  # backlog dropped
    fast = clock.plan(step=0, scale=0.0, budget=50)
    assert fast.steps == 50 and fast.deadline is not None
    assert not clock.past(fast, 14) and not clock.past(fast, 15)
    wall.t += 1.0
    assert clock.past(fast, 15) and not clock.past(fast, 16)


def test_anchor_paces_on_without_a_jump() -> None:
    wall = _Wall()
    clock = SimulationClock("publish", 100.0, wall=wall)
    clock.anchor(step=300, scale=3.0)  # 3 s of simulation at scale 3: 1 s of wall time
    assert clock.wall_start == pytest.approx(99.0)
    wall.t += 0.1005  # 0.3015 s of simulation: 30 steps due
    assert clock.plan(step=300, scale=3.0, budget=10**6).steps == 30
    assert clock.timer_period(3.0) == pytest.approx(0.005)
    assert clock.timer_period(0.0) == pytest.approx(0.01)


def test_stamps_in_each_clock_mode() -> None:
    wall = _Wall()
    internal = SimulationClock("internal", 10.0, wall=wall, epoch=lambda: 1.0e9)
    assert internal.stamp(2.5) == 1.0e9 + 2.5
    assert SimulationClock("publish", 10.0, wall=wall).stamp(2.5) == 2.5
    external = SimulationClock("external", 10.0, wall=wall)
    assert external.stamp(2.5) == 2.5  # no tick yet
    assert external.follow(50.0, 0.0) == (0.0, False)
    assert external.follow(50.2, 0.0) == pytest.approx((0.2, False))
    assert external.stamp(0.2) == pytest.approx(50.2)
    # Time going back: the tick becomes time 0.
    assert external.follow(40.0, 0.2) == (0.0, True)
    assert external.origin == 40.0
    external.rearm()
    assert external.follow(7.0, 0.0) == (0.0, False) and external.origin == 7.0


def _params(travel: float = 0.025) -> DamperParameters:
    return DamperParameters(
        inertia_spin=0.48,
        inertia_transverse=0.4,
        slider_mass=0.24,
        slider_offset=0.15,
        slider_stiffness=100.0,
        slider_damping=5.0,
        slider_travel=travel,
        spin_rate=18.0,
    )


def test_a_run_carries_time_and_contacts_across_restarts() -> None:
    applied: list[tuple[tuple[float, float, float], float]] = []
    sim = Simulator(_params(), initial=InitialState(r=0.3, y=0.02))
    run = SimulatorRun(sim, on_impulse=lambda j, t: applied.append((j, t)))
    assert run.request_torque((0.0, 0.0, 0.01), limit=1.0, hold=0.05) is None
    assert run.torque_active()
    outcome = run.request_impulse((0.0, 0.0, 0.01), when=0.1, limit=1.0)
    assert outcome.success and outcome.scheduled and outcome.time == 0.1
    run.advance_to(0.2)
    assert run.now == pytest.approx(0.2) and not run.torque_active()
    assert applied == [((0.0, 0.0, 0.01), pytest.approx(0.1))]
    here = continue_from(run.sim.state, 0.001)
    assert abs(here.y) <= 0.001 and here.p == run.sim.state.p
    run.carry_on(Simulator(_params(0.001), initial=here))
    run.advance_to(0.5)
    assert run.now == pytest.approx(0.5) and run.t0 == pytest.approx(0.2)
    assert run.contact_count >= run.contacts_before
    run.request_impulse((0.0, 0.0, 0.01), when=9.0, limit=1.0)
    run.restart(Simulator(_params()))
    assert run.now == 0.0 and run.contact_count == 0 and len(run.schedule.impulses) == 0


@pytest.mark.parametrize(
    ("impulse", "when", "refused"),
    [((math.nan, 0.0, 0.0), 0.0, "non-finite impulse [nan, 0.0, 0.0]"),
     ((0.0, 0.0, 5.0), 0.0, "impulse magnitude exceeds max_impulse = 1 N m s"),
     ((0.0, 0.0, 0.1), math.inf, "non-finite impulse time inf")],
)  # fmt: skip
def test_implausible_inputs_are_refused_with_the_reason(
    impulse: tuple[float, float, float], when: float, refused: str
) -> None:
    run = SimulatorRun(Simulator(_params()))
    outcome = run.request_impulse(impulse, when, limit=1.0)
    assert not outcome.success and outcome.refused == refused
    assert run.request_torque((0.0, math.inf, 0.0), 1.0, 0.1) == (
        "non-finite external torque [0.0, inf, 0.0]"
    )
    assert "exceeds 1 N m" in (run.request_torque((2.0, 0.0, 0.0), 1.0, 0.1) or "")
    now = run.request_impulse((0.0, 0.0, 0.1), 0.0, limit=1.0)
    assert now.success and not now.scheduled and "applied at t = 0.000000 s" in now.message
