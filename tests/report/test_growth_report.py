"""The comparison, its text and Markdown forms and its figures on a growing nutation (a
minor-axis spinner, sigma < 1: the satellite on its upper stage before separation)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.cli.main import main
from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import DamperParameters, InitialState, predict, simulate
from nutation_sim.report.comparison import GROWTH_NOT_APPLICABLE, Comparison, compare_telemetry
from nutation_sim.report.markdown import comparison_markdown, format_comparison
from nutation_sim.report.plots import plot_comparison
from nutation_sim.report.reproduce.cases import spin_table_case
from nutation_sim.report.reproduce.stack import check_stack
from nutation_sim.report.stack_curves import design_curves, plot_design_curves

SPIN_TABLE = (
    Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim" / "config"
) / "spin_table.yaml"


@pytest.fixture(scope="module")
def stack() -> DamperParameters:
    """The spin table's slider on a body of sigma = 0.8."""
    table = load_parameters(SPIN_TABLE)[0]
    return table.replace(inertia_spin=0.8 * table.inertia_transverse)


def _growing(params: DamperParameters, model: str, noise: float, seed: int) -> Comparison:
    run = simulate(params, model, InitialState(r=0.05), duration=6.0, rate=100.0)
    rng = np.random.default_rng(seed)
    noisy = dataclasses.replace(
        run,
        q=run.q + noise * rng.standard_normal(run.t.size),
        r=run.r + noise * rng.standard_normal(run.t.size),
    )
    return compare_telemetry(noisy, params, model, source="simulated")


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_growing_run_compared_with_t_grow(stack: DamperParameters, model: str) -> None:
    c = _growing(stack, model, 2e-3, 3)
    assert c.regime == "growth" and c.growing
    assert c.fit.status.name == "GROWING"
    assert c.analytic.t_grow is not None and c.fit.t_grow is not None
    # The predicted growth lies inside the measured 95 % interval, the error is small.
    assert c.within_interval
    assert c.relative_error is not None and abs(c.relative_error) < 0.02
    data = c.to_dict()
    assert data["regime"] == "growth"
    assert data["measured"]["t_grow"] == pytest.approx(c.fit.t_grow)
    assert data["analytic"]["t_grow"] == pytest.approx(c.analytic.t_grow)
    assert data["analytic"]["damping_factor_approx"] < 0.0
    assert set(GROWTH_NOT_APPLICABLE) <= set(data["not_applicable"])
    json.dumps(data, allow_nan=False)


def test_growth_text_markdown_and_figures(stack: DamperParameters, tmp_path: Path) -> None:
    c = _growing(stack, "paper", 2e-3, 4)
    text = format_comparison(c)
    assert "t_grow (to 10 x)" in text and "t_hat (to 10 %)" not in text
    assert "growth from" in text and "inside the interval" in text
    assert "the spin axis has no final direction" in text
    # The predicted frequency carries Omega's sign, as the fit does.
    row = next(line for line in text.splitlines() if line.startswith("nutation frequency"))
    assert row.count("-") >= 2
    md = comparison_markdown(c)
    assert md.startswith("# Nutation growth: measured against predicted")
    paths = plot_comparison(c, tmp_path)
    assert [p.name for p in paths] == ["rates.png", "slider.png", "spin_axis.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_decay_report_keeps_t_hat(stack: DamperParameters) -> None:
    table = load_parameters(SPIN_TABLE)[0]
    run = simulate(table, "paper", InitialState(r=0.3), duration=6.0, rate=100.0)
    c = compare_telemetry(run, table, "paper")
    assert c.regime == "decay" and not c.growing
    text = format_comparison(c)
    assert "t_hat (to 10 %)" in text and "t_grow" not in text
    assert not set(GROWTH_NOT_APPLICABLE) & set(c.not_applicable)
    assert math.isfinite(c.offset_measured or math.nan)


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_design_curves_across_the_sign_change(model: str, tmp_path: Path) -> None:
    """t_hat where the nutation decays, t_grow where it grows: each point equals the
    one-design prediction, and sigma = 1 has neither in the paper's model."""
    sigmas = np.array([0.3, 0.8, 1.0, 1.2, 1.9])
    curves = design_curves(model, sigmas)
    for k, p in enumerate(curves.spin_rates):
        for j, sigma in enumerate(sigmas):
            params = DamperParameters.from_groups(
                spin_rate=float(p),
                inertia_ratio=float(sigma),
                mass_ratio=curves.mass_ratio,
                frequency_ratio=curves.frequency_ratio,
                damping_ratio=curves.damping_ratio,
            )
            pred = predict(params, model)
            expected_hat = math.nan if pred.t_hat is None else pred.t_hat
            expected_grow = math.nan if pred.t_grow is None else pred.t_grow
            assert curves.t_hat[k, j] == pytest.approx(expected_hat, rel=1e-9, nan_ok=True)
            assert curves.t_grow[k, j] == pytest.approx(expected_grow, rel=1e-9, nan_ok=True)
    assert np.all(np.isfinite(curves.t_grow[:, :2])) and np.all(np.isnan(curves.t_hat[:, :2]))
    assert np.all(np.isfinite(curves.t_hat[:, 3:])) and np.all(np.isnan(curves.t_grow[:, 3:]))
    if model == "paper":
        assert np.all(np.isnan(curves.t_hat[:, 2])) and np.all(np.isnan(curves.t_grow[:, 2]))
    json.dumps(curves.to_dict(), allow_nan=False)
    assert plot_design_curves([curves], tmp_path / "curves.png").stat().st_size > 10_000


@pytest.mark.slow
def test_reproduction_checks_the_second_requirement(tmp_path: Path) -> None:
    """Claim 9 of ``reproduce``: the shipped stack grows in both models, linear and
    nonlinear agree, and the design curves across sigma = 1 are drawn."""
    claim = check_stack(tmp_path, spin_table_case())[0]
    assert claim.key == "stack" and claim.passed
    assert (tmp_path / claim.figures[0]).stat().st_size > 10_000
    text = dict(claim.numbers)
    assert "coupled: growth rate, t_grow, doubling time" in text
    assert "-0.0235 1/s" in text["paper's F/2 on the stack, t_grow from it"]


@pytest.mark.slow
def test_simulate_and_compare_commands_on_a_growing_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The README's commands end to end on sigma = 0.8: ``simulate`` predicts t_grow,
    ``compare`` of the noisy gyro finds it inside the measured interval."""
    bag = tmp_path / "grow"
    assert (
        main(
            [
                "simulate",
                "--params",
                str(SPIN_TABLE),
                "--inertia-ratio",
                "0.8",
                "--initial-r",
                "0.05",
                "--duration",
                "6",
                "--gyro-noise-density",
                "2e-4",
                "--seed",
                "3",
                "--out",
                str(bag),
                "--json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["regime"] == "growth" and summary["t_hat_predicted"] is None
    assert main(["compare", str(bag), "--topic", "/imu", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["regime"] == "growth" and data["within_interval"] is True
    assert data["analytic"]["t_grow"] == pytest.approx(summary["t_grow_predicted"])
    assert abs(data["relative_error"]) < 0.02
