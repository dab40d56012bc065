"""Claim 9, the paper's second requirement: the damper on the parent vehicle before
separation, where the inertia ratio is unfavourable (sigma < 1).

Numbers: the shipped stack (``config/stack_spin_table.yaml``: the spin-table satellite
on a small kick stage) in both models, linear and from a nonlinear run to separation,
and the design curves of Figs. 3-5 carried across sigma = 1
(:mod:`nutation_sim.report.stack_curves`). The figure is those curves.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from nutation_sim.config.shipped import shipped_config
from nutation_sim.config.stackfile import load_stack
from nutation_sim.core.stack import StackPrediction, predict_stack
from nutation_sim.report.reproduce.cases import SpinTableCase
from nutation_sim.report.reproduce.claims import Claim
from nutation_sim.report.stack_curves import all_models, plot_design_curves

__all__ = ["STACK_FILE", "check_stack", "stack_claim"]

STACK_FILE = "stack_spin_table.yaml"
#: sigma grid of the design curves [1].
SIGMAS = np.linspace(0.3, 1.9, 321)
#: Largest relative difference between the linear and the nonlinear angle at
#: separation while the slider stays off its stops [1]: the linear range.
LINEAR_TOLERANCE = 0.01


def _stack_runs() -> dict[str, StackPrediction]:
    """The shipped stack in both models."""
    stack, satellite = load_stack(shipped_config(STACK_FILE))
    return {
        model: predict_stack(dataclasses.replace(stack, model=model), satellite)
        for model in ("coupled", "paper")
    }


def _rows(runs: dict[str, StackPrediction]) -> list[tuple[str, str]]:
    rows = []
    for model, r in runs.items():
        p = r.prediction
        rows += [
            (
                f"{model}: growth rate, t_grow, doubling time",
                f"{p.growth_rate:.4g} 1/s, {p.t_grow:.4g} s, {p.doubling_time:.4g} s",
            ),
            (
                f"{model}: nutation angle at separation, linear / run",
                f"{r.angle_linear * 1e3:.5g} / {r.angle_nonlinear * 1e3:.5g} mrad "
                f"(from {r.initial_angle * 1e3:.4g} mrad; growth x {r.growth_factor:.4g})",
            ),
        ]
    paper = runs["paper"].prediction
    rows.append(
        (
            "paper's F/2 on the stack, t_grow from it",
            f"{paper.damping_factor_approx:.4g} 1/s, {paper.t_grow_approx:.4g} s",
        )
    )
    return rows


def stack_claim(runs: dict[str, StackPrediction], figure: str) -> Claim:
    """Claim 9: the nutation of the stack grows, slowly, as both models predict."""

    def linear(r: StackPrediction) -> bool:
        return abs(r.angle_nonlinear / r.angle_linear - 1.0) < LINEAR_TOLERANCE

    passed = all(
        r.prediction.regime == "growth"
        and r.diverged_at is None
        and r.end_stop_contacts == 0
        and linear(r)
        and (r.prediction.damping_factor_approx or 0.0) < 0.0
        for r in runs.values()
    )
    stack = runs["coupled"].stack
    return Claim(
        key="stack",
        title="Requirement 2: the damper on the parent vehicle before separation (sigma < 1)",
        paper="'2) the damper must not appreciably disturb the motion of the parent or launch "
        "vehicle prior to separation of the satellite when the moment of inertia ratio may be "
        "unfavorable'",
        check="The shipped stack (config/stack_spin_table.yaml, sigma = "
        f"{runs['coupled'].parameters.inertia_ratio:.3g}, {stack.separation_time:g} s to "
        "separation): both models predict a growing nutation (regime growth, the paper's F/2 "
        "negative), and the nutation angle at separation from a nonlinear run with end stops "
        f"equals the linear one within {LINEAR_TOLERANCE:.0%} (the slider off its stops).",
        passed=passed,
        numbers=_rows(runs),
        figures=[figure],
        notes=[
            "Across sigma = 1 the damper tuned for the free satellite (Figs. 3-5's groups) "
            "turns from damping (t_hat) to destabilising (t_grow); at sigma = 1 exactly it is "
            "not driven. For a prolate stack the coupled model's growth is far slower than the "
            "paper's: to first order their ratio is 1 + 2(sigma-1)/(1+(sigma-1)^2)."
        ],
    )


def check_stack(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claim 9 (``case`` is the spin table the stack file's satellite names)."""
    figure = plot_design_curves(all_models(SIGMAS), out / "stack_design_curves.png")
    return [stack_claim(_stack_runs(), figure.name)]
