"""Unit checks of the report package: impulse detection, transient, responses, tuning."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import (
    DamperParameters,
    DynamicGroups,
    InitialState,
    damping_times,
    linear_response,
    predict,
    simulate,
)
from nutation_sim.core.analytic import dynamic_groups
from nutation_sim.report.comparison import (
    compare_telemetry,
    detect_impulses,
    linear_state_response,
    transient_skip,
)
from nutation_sim.report.tuning import slowest_times, tune, y_max_linear

SPIN_TABLE = (
    Path(__file__).resolve().parents[2]
    / "ros_ws"
    / "src"
    / "nutation_sim"
    / "config"
    / "spin_table.yaml"
)


@pytest.fixture(scope="module")
def table() -> DamperParameters:
    return load_parameters(SPIN_TABLE)[0]


def test_detect_impulses(table: DamperParameters) -> None:
    impulses = [(1.0, (0.0, 0.0, 0.12)), (4.5, (0.0, 0.05, 0.0))]
    tr = simulate(table, "paper", InitialState(), duration=8.0, rate=100.0, impulses=impulses)
    assert detect_impulses(tr.t, tr.p, tr.q, tr.r) == pytest.approx([1.0, 4.5])
    free = simulate(table, "paper", InitialState(r=0.3), duration=8.0, rate=100.0)
    assert detect_impulses(free.t, free.p, free.q, free.r) == []


def _printed_quartic_roots(params: DamperParameters) -> np.ndarray:
    """Roots of the paper's Delta(s) with its coefficients written out here, as printed
    (an independent path from the core's quartic and root polishing)."""
    g = params.to_groups()
    p, mu, lam = g["spin_rate"], g["mass_ratio"], g["damping_ratio"]
    wn = g["frequency_ratio"] * p
    om = p * (g["inertia_ratio"] - 1.0)
    ka2_iy = mu * wn**2  # K a^2 / I_y = (K/m) (m a^2 / I_y)
    coefficients = [
        1.0,
        2 * lam * wn * (1 + mu),
        wn**2 - p**2 + om**2 + ka2_iy,
        2 * lam * wn * (om**2 - om * p * mu),
        om**2 * (wn**2 - p**2 - p * ka2_iy / om),
    ]
    return np.roots(coefficients)


def test_transient_skip(table: DamperParameters) -> None:
    """Against the roots of the printed quartic: the nutation root is the one nearest
    i Omega; the skip lets the slowest other root fall 3 decades behind it."""
    roots = _printed_quartic_roots(table)
    omega = table.nutation_frequency
    nut = roots[np.argmin(np.abs(roots - 1j * omega))]
    others = [z for z in roots if abs(z - nut) > 1e-6 and abs(z - np.conj(nut)) > 1e-6]
    assert len(others) == 2
    gap = min(-z.real for z in others) - (-nut.real)
    assert gap > 0.0
    reference = 3.0 * math.log(10.0) / gap
    # The spin table's slider transient is about 2 s (the demo skips 2.06 s of it).
    assert 1.5 < reference < 2.5
    pred = predict(table, "paper")
    assert transient_skip(pred) == pytest.approx(reference, rel=1e-9)
    assert transient_skip(pred, decades=1.0) == pytest.approx(reference / 3.0, rel=1e-9)


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_linear_state_response_matches_core(table: DamperParameters, model: str) -> None:
    t = np.linspace(0.0, 5.0, 501)
    ours = linear_state_response(table, model, np.array([0.0, 0.3, 0.0, 0.0]), t)
    core = linear_response(table, t, 0.3, model)
    assert np.max(np.abs(ours[:, 1] - core.r)) < 1e-12
    assert np.max(np.abs(ours[:, 2] - core.y)) < 1e-12


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_compare_telemetry_two_mode_fit(table: DamperParameters, model: str) -> None:
    tr = simulate(table, model, InitialState(r=0.01), duration=10.0, rate=100.0)
    c = compare_telemetry(tr, table, model)
    assert c.start == 0.0 and c.start_source == "first sample"
    assert abs(c.relative_error) < 1e-4  # type: ignore[arg-type]
    one = compare_telemetry(tr, table, model, modes=1)
    assert abs(one.relative_error) < 1e-4  # type: ignore[arg-type]
    json.dumps(c.to_dict(), allow_nan=False)


def test_y_max_linear(table: DamperParameters) -> None:
    for model in ("paper", "coupled"):
        g = dynamic_groups(table, model)
        grid = y_max_linear(g.replace(frequency_ratio=np.array([g.frequency_ratio, 0.9])), 0.3)
        t = np.linspace(0.0, 20.0, 400001)
        exact = float(np.max(np.abs(linear_response(table, t, 0.3, model).y)))
        assert grid[0] == pytest.approx(exact, rel=2e-3)
        assert math.isinf(grid[1])  # omega_n < p: unstable


def test_slowest_root_time_bounds_t_hat() -> None:
    f, lam = np.meshgrid(np.linspace(1.0, 1.5, 40), np.linspace(0.05, 1.5, 40))
    groups = DynamicGroups.of(18.85, 1.2, 1.35e-2, f, lam)
    slow = slowest_times(groups)
    t_hat = damping_times(groups)
    both = np.isfinite(t_hat)
    assert np.all(slow[both] >= t_hat[both] * (1 - 1e-12))
    assert np.any(slow[both] > 1.2 * t_hat[both])  # the two differ near the optimum


def test_tune_grid_and_errors(table: DamperParameters) -> None:
    result = tune(table.replace(slider_travel=0.01), "coupled", 0.3)
    assert result.active and result.optimum.y_max <= 0.01 * (1 + 1e-9)
    assert result.parameters.frequency_ratio == pytest.approx(result.optimum.frequency_ratio)
    with pytest.raises(Exception, match="no design"):
        tune(table.replace(slider_travel=1e-5), "paper", 0.3)
