"""integrate_runs (many runs on arrays) against the scalar simulate(): same states,
contacts and pinning run by run, for both models and mounts, with end stops,
restitution, pinning, impulses; a run's result does not depend on its batch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core_cases import lively, spin_table

from nutation_sim.core import DamperParameters, InitialState, simulate
from nutation_sim.core.integrator import STATUS_PINNED
from nutation_sim.core.integrator.array import (
    ArrayConstants,
    ArrayResult,
    check_impulse,
    initial_step,
    integrate_runs,
)
from nutation_sim.core.models import model_constants
from nutation_sim.errors import ParameterError

DURATION = 4.0  # [s]
RATE = 50.0  # [Hz]
RTOL = 1e-7
NAMES = ("ix", "iy", "iz", "m", "a", "k", "c", "travel")

Case = tuple[DamperParameters, InitialState, tuple[float, tuple[float, float, float]] | None]


def pinning_case() -> DamperParameters:
    """omega_n < p: the slider runs out to a stop and rests pinned there."""
    return DamperParameters.from_groups(
        spin_rate=6 * math.pi,
        inertia_ratio=1.2,
        mass_ratio=1.35e-2,
        frequency_ratio=0.8,
        damping_ratio=0.2,
        inertia_transverse=0.4,
        slider_offset=0.15,
        slider_travel=0.01,
    )


def cases(model: str, mount: str) -> list[Case]:
    """Free decays, hard end-stop hits, a pinned slider, impulses (one on a sample
    time, one while pinned), a start on a stop."""
    base = spin_table().replace(mount=mount, body_mass=20.0)
    short = base.replace(slider_travel=0.006)
    pin = pinning_case().replace(mount=mount, body_mass=20.0)
    lv = lively(mount=mount, body_mass=50.0, slider_travel=0.05)
    return [
        (base, InitialState(r=0.3), None),
        (short, InitialState(r=0.6, q=0.1), None),
        (short, InitialState(r=0.2), (1.02, (0.0, 0.0, 0.06))),  # impulse at a sample time
        (pin, InitialState(r=0.05, y=0.002), None),
        (pin, InitialState(r=0.05), (2.5, (0.0, 0.01, -0.02))),  # may act while pinned
        (lv, InitialState(r=1.5, q=-0.5, y_dot=0.1), (0.3333, (0.5, 0.2, 0.1))),
        (short, InitialState(r=0.1, y=0.006, y_dot=0.01), None),  # starts on the stop
    ]


def run_arrays(cases_: list[Case], model: str) -> ArrayResult:
    consts = [model_constants(p, model) for p, _, _ in cases_]
    C = ArrayConstants(consts[0].model, *(np.array([getattr(c, n) for c in consts]) for n in NAMES))
    x0 = np.array([ini.as_vector(p.spin_rate) for p, ini, _ in cases_]).T
    h0 = np.array(
        [
            initial_step(p.spin_rate, p.inertia_ratio, c.k, c.m)
            for (p, _, _), c in zip(cases_, consts, strict=True)
        ]
    )
    imp_t = np.array([math.inf if imp is None else imp[0] for _, _, imp in cases_])
    imp_v = np.array([(0.0, 0.0, 0.0) if imp is None else imp[1] for _, _, imp in cases_]).T
    times = np.arange(int(DURATION * RATE) + 1) / RATE
    return integrate_runs(C, x0, h0, times, imp_t, imp_v, rtol=RTOL, atol=1e-12, restitution=0.5)


@pytest.mark.parametrize(
    ("model", "mount"), [("paper", "pivot"), ("coupled", "pivot"), ("coupled", "free")]
)
def test_same_states_contacts_and_pinning_as_the_scalar_simulator(model: str, mount: str) -> None:
    runs = cases(model, mount)
    res = run_arrays(runs, model)
    assert res.failure == [None] * len(runs)
    contacts = pinned = 0
    for b, (params, initial, impulse) in enumerate(runs):
        traj = simulate(
            params,
            model,
            initial,
            duration=DURATION,
            rate=RATE,
            impulses=[] if impulse is None else [impulse],
            rtol=RTOL,
            atol=1e-12,
            restitution=0.5,
        )
        ref = np.column_stack([traj.p, traj.q, traj.r, traj.y, traj.y_dot, traj.quaternion])
        scale = np.max(np.abs(ref), axis=0)
        np.testing.assert_array_less(
            np.max(np.abs(res.x[b].T - ref), axis=0), 1e-10 * scale + 1e-15
        )
        assert res.contacts[b] == traj.contact_count[-1]
        np.testing.assert_array_equal(res.pinned[b], (traj.status & STATUS_PINNED) != 0)
        contacts += int(res.contacts[b])
        pinned += int(res.pinned[b].sum())
    assert contacts > 10 and pinned > 10  # the cases do exercise the stops and pinning


def test_a_run_does_not_depend_on_its_batch() -> None:
    runs = cases("coupled", "free")
    together = run_arrays(runs, "coupled")
    for b in (0, 3, 5):
        alone = run_arrays([runs[b]], "coupled")
        np.testing.assert_array_equal(alone.x[0], together.x[b])
        assert alone.contacts[0] == together.contacts[b]
    reordered = run_arrays(runs[::-1], "coupled")
    np.testing.assert_array_equal(reordered.x[::-1], together.x)


def test_impulse_is_checked_as_the_simulator_checks_it() -> None:
    params = spin_table()
    assert check_impulse(params, (0.0, 0.1, 0.0)) == (0.0, 0.1, 0.0)
    with pytest.raises(ParameterError, match="angular impulse magnitude"):
        check_impulse(params, (0.0, 1e6, 0.0))
    with pytest.raises(ParameterError, match="finite"):
        check_impulse(params, (0.0, math.nan, 0.0))
