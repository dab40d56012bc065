"""Check every claim: numbers, then figures, then the claim, in the report's order."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from nutation_sim.report.reproduce import claims, figures, numbers
from nutation_sim.report.reproduce.cases import SpinTableCase, spin_table_case
from nutation_sim.report.reproduce.claims import Claim, Reproduction
from nutation_sim.report.reproduce.stack import check_stack

__all__ = ["CHECKS", "reproduce"]

#: One check: writes its figures into the directory and returns its claims.
Check = Callable[[Path, SpinTableCase], list[Claim]]


def check_quartic(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claim 1: the quartic and the transforms."""
    inverse = numbers.inverse_transforms(case)
    figure = figures.plot_quartic_response(out, inverse, case)
    return [claims.quartic_claim(numbers.quartic_errors(), inverse, figure)]


def check_approximations(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claims 2 and 3: the approximate F/2 and y_max (one figure)."""
    f_half = numbers.f_half_deviation(case)
    ratios = numbers.y_max_ratios(case)
    figure = figures.plot_approximations(out, f_half, ratios, case)
    return [
        claims.approx_damping_claim(f_half, case, figure),
        claims.approx_ymax_claim(ratios, figure),
    ]


def check_design_curves(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claim 4: the design curves of Figs. 3-5."""
    curves = numbers.design_curves()
    scaling = numbers.mu_scaling(case)
    names = [figures.plot_design_curves(out, curves), figures.plot_mu_scaling(out, scaling)]
    return [claims.design_curves_claim(curves, scaling, numbers.sigma_optima(), names)]


def check_unstable(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claim 5: omega_n < p unstable."""
    result = numbers.unstable(case)
    return [claims.unstable_claim(result, case, figures.plot_unstable(out, result, case))]


def check_spin_table(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claims 6 and 7: the spin-table test and the spin axis's final offset."""
    runs = numbers.spin_table_runs(case)
    fig_trace = figures.plot_spin_axis_traces(out, numbers.spin_axis_traces(case))
    fig_rates = figures.plot_spin_table_rates(out, runs, case)
    return [
        claims.spin_table_claim(runs, numbers.spin_table_times(case, runs), [fig_rates, fig_trace]),
        claims.spin_axis_claim(numbers.spin_axis_offsets(case, runs), case, fig_trace),
    ]


def check_models(out: Path, case: SpinTableCase) -> list[Claim]:
    """Claim 8: the paper's model against the coupled model."""
    curves = numbers.model_curves()
    figure = figures.plot_models(out, curves)
    return [claims.models_claim(curves, numbers.table_model_ratios(case), figure)]


#: The checks in the report's order.
CHECKS: tuple[Check, ...] = (
    check_quartic,
    check_approximations,
    check_design_curves,
    check_unstable,
    check_spin_table,
    check_models,
    check_stack,
)


def reproduce(out: Path | str) -> Reproduction:
    """Check every claim, writing the figures into ``out`` (created if missing).

    Raises:
        ParameterError: the shipped ``config/spin_table.yaml`` is missing or invalid.
    """
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    case = spin_table_case()
    found: list[Claim] = []
    for check in CHECKS:
        found.extend(check(directory, case))
    return Reproduction(
        claims=found,
        elapsed=time.monotonic() - started,
        assumptions=claims.assumptions(case),
    )
