"""The claims of the paper as the report states them: the paper's words, the check,
the thresholds that make it PASS or FAIL, and the numbers shown.

Thresholds follow from the kind of check, not from the results: round-off for
algebraic identities, the integrator's tolerance for integrations, and the paper's
own words ("slightly", "about", "approximately") read as stated in each claim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nutation_sim.core.analytic import LN10
from nutation_sim.report.reproduce.cases import F_RES, LAMBDA, SIGMA, SpinTableCase, sci
from nutation_sim.report.reproduce.numbers import (
    DesignCurves,
    FHalf,
    InverseTransforms,
    ModelCurves,
    MuScaling,
    QuarticErrors,
    Runs,
    SpinAxisOffsets,
    SpinTableTimes,
    TableModelRatios,
    Unstable,
    YMaxRatios,
)

__all__ = [
    "Claim",
    "Reproduction",
    "approx_damping_claim",
    "approx_ymax_claim",
    "assumptions",
    "design_curves_claim",
    "models_claim",
    "quartic_claim",
    "spin_axis_claim",
    "spin_table_claim",
    "unstable_claim",
]


@dataclass
class Claim:
    """One claim of the paper and its check.

    Attributes:
        key: short name, the report's anchor.
        title: the claim in a line.
        paper: what the paper says (quoted where it is quoted).
        check: how it is checked, with its thresholds.
        passed: whether every threshold holds.
        numbers: (quantity, value) rows of the report's table.
        figures: file names of the figures, in the report's directory.
        notes: remarks below the table.
    """

    key: str
    title: str
    paper: str
    check: str
    passed: bool
    numbers: list[tuple[str, str]]
    figures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class Reproduction:
    """Every claim checked, the time taken [s] and the assumptions stated."""

    claims: list[Claim]
    elapsed: float
    assumptions: list[str]

    @property
    def passed(self) -> bool:
        """Whether every claim passes."""
        return all(c.passed for c in self.claims)


def _pct(x: float) -> str:
    return f"{100.0 * x:+.3g} %"


def assumptions(case: SpinTableCase) -> list[str]:
    """What the paper does not give and the checks assume, with the spin table's values."""
    P, g = case.params, case.groups
    return [
        f"sigma = Ix/Iy = {SIGMA} (not in the paper) for every case.",
        f"lambda = {LAMBDA} for Figs. 3-5 (the paper gives only mu and p; 0.5 is its "
        "test damper's value).",
        f"Spin table: p = {g['spin_rate'] / math.pi:g} pi rad/s "
        f"({g['spin_rate'] / (2.0 * math.pi):g} cps), mu = {sci(g['mass_ratio'])}, "
        f"omega_n/p = {g['frequency_ratio']:.3g}, lambda = {g['damping_ratio']:.3g}, "
        f"I_y = {P.inertia_transverse:g} kg m^2, a = {P.slider_offset:g} m, "
        f"travel +-{P.slider_travel * 1e3:g} mm, impulse I_y x {case.r0:g} rad/s about body z "
        "at 1 s (config/spin_table.yaml).",
        f"t_hat = ln(10)/|alpha| (the paper's 2.3/|alpha|, {LN10:.4f}).",
    ]


# -- 1. the quartic ------------------------------------------------------------------


def quartic_claim(q: QuarticErrors, inv: InverseTransforms, figure: str) -> Claim:
    """Claim 1: the characteristic quartic, its transforms and their inversion."""
    passed = (
        q.coefficients < 1e-10
        and q.printed_delta < 1e-10
        and q.printed_transforms < 1e-9
        and q.eigenvalues < 1e-9
        and inv.ode_error < 1e-8
        and inv.y_error < 1e-7
        and inv.nonlinear_error < 1e-2
    )
    return Claim(
        key="quartic",
        title="The characteristic quartic and the transforms",
        paper="Delta(s) = s^4 + 2 lambda w_n [1 + ma^2/I_y] s^3 "
        "+ [w_n^2 - p^2 + Omega^2 + Ka^2/I_y] s^2 + 2 lambda w_n [Omega^2 - Omega p ma^2/I_y] s "
        "+ Omega^2 [w_n^2 - p^2 - pKa^2/(Omega I_y)]; "
        "q*/r0 = -Omega N/Delta, r*/r0 = s N/Delta, y*/r0 = a(Omega^2 + p Omega)/Delta.",
        check="40 random parameter sets: the determinant of the transformed equations (Cramer's "
        "rule) sampled at 5 points gives the quartic's coefficients; the printed Delta and "
        "transforms agree with the solved system at random complex s; the roots equal the "
        "eigenvalues of the linear state matrix. The residue inversion matches an integration "
        "of the linear equations, and the published nonlinear equations for a small r0.",
        passed=passed,
        numbers=[
            (
                "coefficients: Cramer vs quartic_coefficients (rel.)",
                f"{q.coefficients:.2e} (< 1e-10)",
            ),
            ("printed Delta vs coefficients (rel.)", f"{q.printed_delta:.2e} (< 1e-10)"),
            ("printed q*, r*, y* vs Cramer's rule (rel.)", f"{q.printed_transforms:.2e} (< 1e-9)"),
            ("quartic roots vs state-matrix eigenvalues (rel.)", f"{q.eigenvalues:.2e} (< 1e-9)"),
            ("residues vs integrated linear q, r (/ r0)", f"{inv.ode_error:.2e} (< 1e-8)"),
            ("residues vs integrated linear y (/ y_max)", f"{inv.y_error:.2e} (< 1e-7)"),
            (
                f"nonlinear paper model, r0 = {sci(inv.r_small)} rad/s, vs linear (/ r0)",
                f"{inv.nonlinear_error:.2e} (< 1e-2)",
            ),
        ],
        figures=[figure],
        notes=[
            "N(s) = s^2 + 2 lambda w_n (1 + mu) s + w_n^2 - p^2 + Ka^2/I_y, as printed.",
            "The paper's 'lambda = c(Km)^(1/2)/2' is a misprint for c/(2 (Km)^(1/2)); the check "
            "uses the damping ratio c/c_c.",
        ],
    )


# -- 2. the approximate formulas -----------------------------------------------------


def approx_damping_claim(fh: FHalf, case: SpinTableCase, figure: str) -> Claim:
    """Claim 2: the approximate damping factor F/2 against the exact roots."""
    f, ok_t, dev_t = fh.f, fh.ok_t, fh.dev_t
    worst_t = float(np.max(np.abs(dev_t)))
    f_design = case.groups["frequency_ratio"]
    return Claim(
        key="approx_damping",
        title="The approximate damping factor F/2",
        paper="'Results obtained using the approximate formula compare favorably with those "
        "obtained using the digital computer program.'",
        check="t_hat = ln10/(F/2) against the exact nutation root across omega_n/p, from the "
        "stability bound to 1.6, for the design curves' mu ('favorably' read as within 10 %).",
        passed=fh.worst < 0.10,
        numbers=[
            (
                "F/2 vs exact t_hat, mu 6.46e-4, omega_n/p from the stability bound to 1.6",
                f"worst {_pct(fh.worst)} at {fh.f_worst:.3f} (< 10 %)",
            ),
            (
                f"same, spin-table mu {sci(case.groups['mass_ratio'])} (not a design-curve case)",
                f"worst {_pct(worst_t)}, at {f_design:.3g}: "
                f"{_pct(float(dev_t[np.argmin(np.abs(f[ok_t] - f_design))]))}",
            ),
        ],
        figures=[figure],
        notes=[
            "F/2 stays finite for omega_n < p, where the exact roots are unstable"
            + (" (checked for omega_n/p 0.90-0.999)." if fh.unstable_but_approx else "."),
            "F/2 is first order in mu: at the spin table's mu it errs by up to "
            f"{100 * worst_t:.0f} % near the optimum (always long, i.e. conservative).",
        ],
    )


def approx_ymax_claim(ratios: YMaxRatios, figure: str) -> Claim:
    """Claim 3: the approximate slider amplitude y_max against the exact response."""
    at_design = {"figs": ratios.figs[2][1], "table": ratios.table[2][1]}  # omega_n/p = 1.1
    return Claim(
        key="approx_ymax",
        title="The approximate slider amplitude y_max",
        paper="'In order to estimate the maximum excursion of y, the following approximate "
        "formula is used: y_max ~ r0 a (p + Omega)/(2 lambda w_n Omega)', derived 'on the "
        "assumption that the sinusoidal character of Omega is not appreciably changed'.",
        check="y_max approx against max |y| of the exact linear response to r(0) = r0 at the "
        "test's design point omega_n/p = 1.1 ('approximate' read as within 25 %), for the "
        "design curves' mu and the spin table's; the other omega_n/p are listed to show where "
        "the formula holds.",
        passed=all(abs(v - 1.0) < 0.25 for v in at_design.values()),
        numbers=[
            (
                "y_max approx / exact at omega_n/p = 1.1",
                f"{at_design['figs']:.3f} (mu 6.46e-4), "
                f"{at_design['table']:.3f} (spin table) (within 25 %)",
            ),
            (
                f"at the slider resonance omega_n/p = sqrt(1+(sigma-1)^2) = {F_RES:.4f}",
                f"{ratios.figs[0][1]:.3g} (mu 6.46e-4), {ratios.table[0][1]:.3g} (spin table: "
                "below its stability bound, the exact response grows)",
            ),
            (
                "y_max approx / exact, mu 6.46e-4, other omega_n/p",
                ", ".join(f"{fr:.2f}: {ra:.2f}" for fr, ra in ratios.figs[1:]),
            ),
        ],
        figures=[figure],
        notes=[
            "The formula is the amplitude of the slider driven at resonance (omega_n^2 = p^2 + "
            "Omega^2) by a steady nutation of rate r0. Off resonance it overestimates (about "
            "5 times at omega_n/p = 1.6); at resonance itself, which for sigma = 1.2 lies next "
            "to the stability bound, a slow real root of the slider dominates the transient and "
            "the exact amplitude is larger than the formula's. Use the exact linear response "
            "(`tune --amplitude linear`) for design margins.",
        ],
    )


# -- 3. the design curves ------------------------------------------------------------


def design_curves_claim(
    dc: DesignCurves, ms: MuScaling, sigma_optima: list[tuple[float, float]], figures: list[str]
) -> Claim:
    """Claim 4: the design curves' shape, optimum and scaling with p and mu."""
    spread = (max(dc.t_p) - min(dc.t_p)) / min(dc.t_p)
    crit = [row[3] for row in dc.rows]
    passed = dc.optima_in_range and min(crit) > 2.0 and spread < 1e-9 and ms.spread < 0.02
    return Claim(
        key="design_curves",
        title="Design curves (Figs. 3-5): shape, optimum, scaling",
        paper="'The curves show the critical dependance of the damping time on the ratio "
        "omega_n/p ..., the least time occurring when omega_n is slightly larger than p'; "
        "conclusions: damping times for other ma^2/I follow from the curves (the formula's "
        "F/2 is proportional to ma^2/I_y).",
        check="t_hat against omega_n/p for mu = 6.46e-4 and p = 8.79, 11.3, 18.8 rad/s "
        "(sigma, lambda assumed). 'Slightly larger': the optimum lies in (1, 1.1]. "
        "'Critical': t_hat at omega_n/p = 1.2 is more than twice the least. The three curves "
        "are one curve scaled by 1/p (t_hat p equal). Damping time proportional to 1/mu: "
        "t_hat mu constant within 2 % for mu <= 1e-3.",
        passed=passed,
        numbers=[
            *[
                (
                    f"p = {p} rad/s",
                    f"least t_hat {tm:.4g} s at omega_n/p = {fo:.4f}; t_hat(1.2)/least = {c:.2f}",
                )
                for p, fo, tm, c in dc.rows
            ],
            (
                "t_hat p across the three figures (spread)",
                f"{spread:.1e} (< 1e-9); t_hat p = {dc.t_p[0]:.6g}",
            ),
            ("t_hat mu, mu from 1e-6 to 1e-3 (spread)", f"{_pct(ms.spread)} (< 2 %)"),
            (f"t_hat mu at the spin table's mu = {sci(ms.table_mu)} vs mu -> 0", _pct(ms.at_table)),
            (
                "optimum omega_n/p for other sigma",
                ", ".join(f"sigma {s}: {fo:.3f}" for s, fo in sigma_optima),
            ),
        ],
        figures=figures,
        notes=[
            "The paper's conclusion says damping times are 'directly proportional' to ma^2/I; "
            "its formula makes the damping rate F/2 proportional to it, i.e. t_hat ~ 1/mu, "
            "which is what holds here.",
            "The optimum sits near the slider's resonance sqrt(1+(sigma-1)^2): 'slightly larger "
            "than p' implies a sigma near 1 (at sigma = 2 it is 1.33 p).",
        ],
    )


# -- 4. omega_n < p unstable ---------------------------------------------------------


def unstable_claim(un: Unstable, case: SpinTableCase, figure: str) -> Claim:
    """Claim 5: omega_n < p is unstable and the slider runs to its stop."""
    passed = (
        all(pos for _, _, pos in un.roots)
        and un.pinned > 0.9
        and un.pinned_coupled > 0.9
        and un.at_stop
        and un.good_contacts == 0
    )
    f_design = f"{case.groups['frequency_ratio']:.3g}"
    return Claim(
        key="unstable",
        title="omega_n < p is unstable: the slider runs to the stop",
        paper="'The case of omega_n < p represents an unstable situation where the slider moves "
        "out to the end of the case and stays there.'",
        check="A positive real root of the quartic for omega_n/p < 1; a simulation with end "
        "stops at omega_n/p = 0.9 ends pinned at the stop (pinned > 90 % of the second half), "
        f"while omega_n/p = {f_design} never touches it.",
        passed=passed,
        numbers=[
            *[
                (
                    f"omega_n/p = {f}",
                    f"largest real part {re:+.4g} 1/s, "
                    f"real positive root: {'yes' if pos else 'no'}",
                )
                for f, re, pos in un.roots
            ],
            (
                "omega_n/p = 0.9: first contact, final y",
                f"{un.first_contact:.3g} s, {un.bad.need('y')[-1] * 1e3:+.4g} mm "
                f"(stop at {un.travel * 1e3:g} mm)",
            ),
            (
                "pinned fraction over 5-10 s (paper / coupled)",
                f"{un.pinned:.1%} / {un.pinned_coupled:.1%}",
            ),
            (f"omega_n/p = {f_design}: contacts", str(un.good_contacts)),
        ],
        figures=[figure],
    )


# -- 5. the spin-table test, 6. the spin-axis displacement ---------------------------


def _spin_table_numbers(runs: Runs, times: SpinTableTimes) -> list[tuple[str, str]]:
    comp_p, comp_c = runs["paper"][1], runs["coupled"][1]
    pp = times.periods
    t10, t5, t2 = times.below
    travel_mm = comp_p.parameters.slider_travel * 1e3
    return [
        (
            "t_hat predicted, paper / coupled model",
            f"{times.t_hat_paper:.4g} s / {times.t_hat_coupled:.4g} s",
        ),
        (
            "t_hat measured (simulation + fit), paper",
            f"{comp_p.fit.t_hat:.5g} s ({_pct(comp_p.relative_error or math.nan)} from predicted)",
        ),
        (
            "t_hat measured (simulation + fit), coupled",
            f"{comp_c.fit.t_hat:.5g} s ({_pct(comp_c.relative_error or math.nan)} from predicted)",
        ),
        (
            "coning below 10 / 5 / 2 % after the impulse (paper model)",
            f"{t10:.3g} / {t5:.3g} / {t2:.3g} s",
        ),
        ("circle period simulated, paper / coupled", f"{pp.period:.4f} / {pp.period_c:.4f} s"),
        (
            "circle period 2 pi/(p + beta), paper / coupled",
            f"{pp.predicted_period:.4f} / {pp.predicted_period_c:.4f} s",
        ),
        (
            "the paper's delta formula, 2 pi/(p + Omega)",
            f"{pp.paper_period:.4f} s ({_pct(pp.period / pp.paper_period - 1.0)} from the "
            "simulation)",
        ),
        ("circle period vs the paper's 1/3 s", _pct(pp.period * 3.0 - 1.0)),
        (
            f"slider peak, paper model (travel {travel_mm:g} mm)",
            f"{comp_p.y_max_measured * 1e3:.3g} mm" if comp_p.y_max_measured else "n/a",
        ),
    ]


def spin_table_claim(runs: Runs, times: SpinTableTimes, figures: list[str]) -> Claim:
    """Claim 6: the spin-table test's t_hat, time to damp and circle period."""
    pp = times.periods
    fit_ok = all(
        c.relative_error is not None and abs(c.relative_error) < 0.01 for _, c in runs.values()
    )
    passed = (
        1.0 <= times.t_hat_paper <= 10.0
        and fit_ok
        and 3.0 <= times.below[1] <= 9.0
        and abs(pp.period / pp.predicted_period - 1.0) < 0.01
        and abs(pp.period_c / pp.predicted_period_c - 1.0) < 0.01
        and abs(pp.period / (1.0 / 3.0) - 1.0) < 0.20
    )
    return Claim(
        key="spin_table",
        title="The spin-table test: t_hat of a few seconds, ~6 s to damp, 1/3 s per circle",
        paper="Spin 3 cps, ma^2/I = 1.35e-2, omega_n/p ~ 1.1, lambda ~ 0.5, impulse at 1 s; "
        "'In approximately 6 sec, all of the coning motion was damped'; 'the time for the light "
        "beam (or spin axis) to traverse a complete circle is about 1/3 sec'.",
        check="Predicted t_hat between 1 and 10 s; simulations of both models with an impulse at "
        "1 s fitted (compare) within 1 % of their own prediction; the coning falls below 5 % of "
        "its start (reads as 'all damped' on a time exposure) 6 s +- 50 % after the impulse; the "
        "simulated circle period equals 2 pi/(p + beta) within 1 % (beta the imaginary part of "
        "each model's nutation root) and 1/3 s within 20 % ('about').",
        passed=passed,
        numbers=_spin_table_numbers(runs, times),
        figures=figures,
        notes=[
            "sigma is not in the paper. The circle period is 2 pi/(sigma p), between 1/6 and 1/3 s "
            "at 3 cps for any rigid body (1 < sigma <= 2): 'about 1/3 s' points to a sigma near 1; "
            "with the assumed 1.2 it is 0.28 s.",
            "The damper lowers the body-frame nutation frequency from Omega to beta (by 16 % "
            "here), so the circle period is 2 pi/(p + beta), a few per cent longer than the "
            "delta formula's 2 pi/(p + Omega), which assumes Omega unchanged.",
            "Without the damper (a vanishing slider mass) the trace keeps circling (Fig. 8).",
        ],
    )


def spin_axis_claim(offsets: SpinAxisOffsets, case: SpinTableCase, figure: str) -> Claim:
    """Claim 7: the spin axis's final offset r0/(p + Omega)."""
    passed = (
        offsets.complete
        and all(abs(err) < 0.03 for _, _, _, err, _, _ in offsets.rows)
        and all(abs(err) < 0.03 for _, err in offsets.small)
    )
    return Claim(
        key="spin_axis",
        title="The spin axis converges to r0/(p + Omega) from where it started",
        paper="delta = theta + i psi = [r0/(p + Omega)] {exp[-Ft/2 + i(p + Omega)t] - 1}: 'the "
        "spinning vehicle will oscillate about and eventually converge to a displacement of "
        "approximately r0/(p + Omega) from its original inertial space position'.",
        check="The spin axis's final direction (mean over the last two circles) against its "
        "direction at the impulse, in the spin-table simulations: within 3 % of r0/(p + Omega) "
        f"('approximately'), for r0 = {case.r0:g} rad/s and {offsets.small_r0:g} rad/s; also "
        "shown: the exact final offset (angle from body x to H at the start, exact for the "
        "coupled model).",
        passed=passed,
        numbers=[
            *[
                (
                    f"{m} model, r0 = {case.r0:g} rad/s",
                    f"measured {me * 1e3:.4g} mrad; r0/(p+Omega) {pv * 1e3:.4g} mrad ({_pct(er)}); "
                    f"x to H {ex * 1e3:.4g} mrad ({_pct(ee)})",
                )
                for m, me, pv, er, ex, ee in offsets.rows
            ],
            *[
                (f"{m} model, r0 = {offsets.small_r0:g} rad/s", f"{_pct(e)} from r0/(p+Omega)")
                for m, e in offsets.small
            ],
        ],
        figures=[figure],
        notes=[
            "For a rigid body H_lat/H_x = I_y r0/(I_x p) = r0/(sigma p) = r0/(p + Omega): the "
            "paper's value is the exact final offset to first order; the slider's own angular "
            "momentum adds about mu to it in the coupled model.",
        ],
    )


# -- 7. paper model against coupled model --------------------------------------------


def models_claim(mc: ModelCurves, table: TableModelRatios, figure: str) -> Claim:
    """Claim 8: the paper's model against the coupled model."""
    cmp_table, sim_ratio = table.decay_predicted, table.decay_simulated
    passed = mc.worst_first < 0.01 and abs(sim_ratio / cmp_table - 1.0) < 0.01
    return Claim(
        key="models",
        title="The paper's model against the coupled model (nothing neglected)",
        paper="The paper keeps only the spring and friction forces of the slider as moments on "
        "the body (and neglects the slider's rotational kinetic energy).",
        check="Decay rates of the coupled model's linearisation against the paper's quartic over "
        "sigma and mu; at small mu their ratio is 1 + 2(sigma-1)/(1+(sigma-1)^2) (within 1 %); the "
        "simulated decay rates of the two models (spin table, r0 = 0.01 rad/s) differ by the "
        "predicted ratio (within 1 %).",
        passed=passed,
        numbers=[
            (
                f"first-order ratio at mu = {sci(mc.mus[0])}, sigma 1.05-2 (worst)",
                f"{_pct(mc.worst_first)} (< 1 %)",
            ),
            *[
                (f"mu = {mu:g}, sigma = {s:.2f}", f"alpha coupled / alpha paper = {r:.3f}")
                for mu, s, r in mc.rows
            ],
            (
                "spin table: decay-rate ratio predicted / simulated",
                f"{cmp_table:.4f} / {sim_ratio:.4f}",
            ),
            ("spin table: nutation frequency coupled / paper", f"{table.frequency_predicted:.4f}"),
        ],
        figures=[figure],
        notes=[
            "The difference is first order in mu and does not vanish as mu -> 0: the rail's "
            "Coriolis reaction 2 m p y' on the slider, left out of the paper's equations, gives a "
            "moment about y in phase with the nutation. The paper's t_hat is conservative by "
            f"that factor (1.38 at sigma = 1.2, small mu; {cmp_table:.2f} for the spin table).",
            "The coupled model also conserves |H| and, undamped, the energy; the paper's does not.",
        ],
    )
