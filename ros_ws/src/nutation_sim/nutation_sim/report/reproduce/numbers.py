"""The numbers behind each claim: analytic checks, sweeps and simulations.

Pure computations on the suite's core (no figures, no prose): each function returns
the values a claim is judged on and the curves its figure draws. Rates in rad/s,
times in s, lengths in m unless a field says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from nutation_sim.core.analytic import (
    DynamicGroups,
    approx_damping_time,
    damping_times,
    linear_response,
    linear_roots,
    linear_state_matrix,
    nutation_root,
    predict,
    quartic_coefficients,
    y_max_approx,
)
from nutation_sim.core.integrator import STATUS_PINNED, InitialState, simulate
from nutation_sim.core.params import DamperParameters
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.report.comparison import Comparison, compare_telemetry
from nutation_sim.report.geometry import plane_basis
from nutation_sim.report.reproduce.cases import (
    F_RES,
    IMPULSE_TIME,
    LAMBDA,
    MU_FIGS,
    P_FIGS,
    SIGMA,
    SpinTableCase,
)

__all__ = [
    "TRACE_DURATION",
    "DesignCurves",
    "FHalf",
    "InverseTransforms",
    "ModelCurves",
    "MuScaling",
    "Periods",
    "QuarticErrors",
    "Runs",
    "SpinAxisOffsets",
    "SpinTableTimes",
    "TableModelRatios",
    "Unstable",
    "YMaxRatios",
    "circle_periods",
    "design_curves",
    "f_half_deviation",
    "inverse_transforms",
    "model_curves",
    "mu_scaling",
    "quartic_errors",
    "sigma_optima",
    "spin_axis_offsets",
    "spin_axis_traces",
    "spin_table_runs",
    "spin_table_times",
    "table_model_ratios",
    "unstable",
    "y_max_ratios",
]

#: Simulated runs of the spin table per model: telemetry and its comparison.
Runs = dict[str, tuple[Telemetry, Comparison]]
#: Length of the spin-axis traces, the exposure of Figs. 7 and 8 [s].
TRACE_DURATION = 5.0


# -- 1. the quartic ------------------------------------------------------------------


@dataclass(frozen=True)
class QuarticErrors:
    """Worst relative errors over random parameter sets [1]."""

    coefficients: float  #: Cramer's rule against quartic_coefficients
    printed_delta: float  #: the printed Delta(s) against the coefficients
    printed_transforms: float  #: the printed q*, r*, y* against the solved system
    eigenvalues: float  #: quartic roots against the state matrix's eigenvalues


@dataclass(frozen=True)
class InverseTransforms:
    """The residue inversion of the spin table against integrations, and its curves."""

    t: np.ndarray  #: time [s]
    q: np.ndarray  #: q from the residues [rad/s]
    r: np.ndarray  #: r from the residues [rad/s]
    r_integrated: np.ndarray  #: r of the integrated linear equations [rad/s]
    ode_error: float  #: residues vs integrated linear q, r (/ r0)
    y_error: float  #: residues vs integrated linear y (/ y_max)
    nonlinear_error: float  #: published nonlinear equations at a small r0 vs linear (/ r0)
    r_small: float  #: the small r0 of the nonlinear run [rad/s]


def _paper_groups(groups: dict[str, float]) -> DynamicGroups:
    """The paper's model's :class:`DynamicGroups` of a
    :meth:`DamperParameters.to_groups` dict."""
    return DynamicGroups.of(
        groups["spin_rate"],
        groups["inertia_ratio"],
        groups["mass_ratio"],
        groups["frequency_ratio"],
        groups["damping_ratio"],
    )


def _laplace_matrix(P: DamperParameters, s: complex) -> np.ndarray:
    """The paper's transformed equations in (q*, r*, y*), SI, exactly as printed."""
    m, a, k, iy = P.slider_mass, P.slider_offset, P.slider_stiffness, P.inertia_transverse
    w, lam, p = P.omega_n, P.damping_ratio, P.spin_rate
    om = P.nutation_frequency
    return np.array(
        [
            [s, om, 0.0],
            [-om, s, -((2 * lam * m * w * a / iy) * s + k * a / iy)],
            [a * p, a * s, s**2 + 2 * lam * w * s + (w**2 - p**2)],
        ],
        dtype=complex,
    )


def _printed_delta(P: DamperParameters, s: complex) -> complex:
    """The paper's Delta(s) with its coefficients as printed, SI."""
    m, a, k, iy = P.slider_mass, P.slider_offset, P.slider_stiffness, P.inertia_transverse
    w, lam, p, om = P.omega_n, P.damping_ratio, P.spin_rate, P.nutation_frequency
    mu = m * a**2 / iy
    return (
        s**4
        + 2 * lam * w * (1 + mu) * s**3
        + (w**2 - p**2 + om**2 + k * a**2 / iy) * s**2
        + 2 * lam * w * (om**2 - om * p * mu) * s
        + om**2 * (w**2 - p**2 - p * k * a**2 / (om * iy))
    )


def _random_parameters(rng: np.random.Generator) -> DamperParameters:
    return DamperParameters.from_groups(
        spin_rate=float(rng.uniform(2, 40)),
        inertia_ratio=float(rng.uniform(1.05, 2.0)),
        mass_ratio=float(10 ** rng.uniform(-5, -1)),
        frequency_ratio=float(rng.uniform(0.8, 2.0)),
        damping_ratio=float(rng.uniform(0.02, 1.5)),
        inertia_transverse=float(10 ** rng.uniform(-1, 2)),
        slider_offset=float(10 ** rng.uniform(-1.5, 0)),
    )


def _cramer_errors(P: DamperParameters, c: np.ndarray, s: complex) -> tuple[float, float]:
    """At one complex s: the printed Delta against the coefficients, and the printed
    q*, r*, y* against the solved transformed equations (both relative)."""
    ref = np.polyval(c, s)
    printed_err = float(abs(_printed_delta(P, s) - ref) / abs(ref))
    a, om, p = P.slider_offset, P.nutation_frequency, P.spin_rate
    w, lam, mu = P.omega_n, P.damping_ratio, P.mass_ratio
    x = np.linalg.solve(_laplace_matrix(P, s), np.array([0.0, 1.0, a]))
    n = (
        s**2
        + 2 * lam * w * (1 + mu) * s
        + w**2
        - p**2
        + P.slider_stiffness * a**2 / P.inertia_transverse
    )
    printed = np.array([-om * n, s * n, a * (om**2 + p * om)]) / ref
    return printed_err, float(np.max(np.abs(x - printed) / np.abs(printed)))


def quartic_errors(sets: int = 40, seed: int = 6) -> QuarticErrors:
    """The quartic checked over ``sets`` random parameter sets: its coefficients from
    Cramer's rule (the determinant sampled at 5 points), the printed Delta and
    transforms at random complex s, its roots against the state matrix's eigenvalues."""
    rng = np.random.default_rng(seed)
    coeff_err = printed_err = cramer_err = eig_err = 0.0
    for _ in range(sets):
        P = _random_parameters(rng)
        groups = _paper_groups(P.to_groups())
        c = quartic_coefficients(groups)
        scale = P.spin_rate
        nodes = scale * np.exp(2j * np.pi * np.arange(5) / 5)
        dets = np.array([np.linalg.det(_laplace_matrix(P, s)) for s in nodes])
        fitted = np.linalg.solve(np.vander(nodes, 5), dets)
        weights = scale ** np.arange(5)[::-1].astype(float)
        norm = np.max(np.abs(c * weights))
        coeff_err = max(coeff_err, float(np.max(np.abs((fitted - c) * weights)) / norm))
        for s in scale * (rng.normal(size=3) + 1j * rng.normal(size=3)):
            e_printed, e_cramer = _cramer_errors(P, c, s)
            printed_err = max(printed_err, e_printed)
            cramer_err = max(cramer_err, e_cramer)
        roots = linear_roots(groups)
        ev = np.sort_complex(np.linalg.eigvals(linear_state_matrix(P, "paper")))
        eig_err = max(eig_err, float(np.max(np.abs(roots - ev)) / np.max(np.abs(roots))))
    return QuarticErrors(coeff_err, printed_err, cramer_err, eig_err)


def inverse_transforms(case: SpinTableCase) -> InverseTransforms:
    """The residue inversion for the spin table against an integration of the linear
    equations (q, r / r0; y / y_max), and of the published nonlinear ones at r0 = 1e-3."""
    P, r0 = case.params, case.r0
    t = np.linspace(0.0, 12.0, 2401)
    lr = linear_response(P, t, r0, "paper")
    A = linear_state_matrix(P, "paper")
    sol = solve_ivp(lambda _t, x: A @ x, (0, 12), [0, r0, 0, 0], t_eval=t, rtol=1e-12, atol=1e-15)
    ode_err = float(np.max(np.abs(np.vstack([sol.y[0] - lr.q, sol.y[1] - lr.r]))) / r0)
    y_err = float(np.max(np.abs(sol.y[2] - lr.y)) / np.max(np.abs(lr.y)))
    r_small = 1e-3
    tr = simulate(P, "paper", InitialState(r=r_small), duration=12.0, rate=200.0)
    lr_small = linear_response(P, tr.t, r_small, "paper")
    nl_err = float(np.max(np.abs(tr.r - lr_small.r)) / r_small)
    return InverseTransforms(
        t=t,
        q=lr.q,
        r=lr.r,
        r_integrated=sol.y[1],
        ode_error=ode_err,
        y_error=y_err,
        nonlinear_error=nl_err,
        r_small=r_small,
    )


# -- 2. the approximate formulas -----------------------------------------------------


@dataclass(frozen=True)
class FHalf:
    """t_hat of the approximate F/2 against the exact t_hat over omega_n/p, for the
    figures' mu and the table's (deviations as ratios minus 1)."""

    f: np.ndarray  #: omega_n/p [1]
    ok: np.ndarray  #: where the exact roots are stable (figures' mu)
    dev: np.ndarray  #: deviation over f[ok] (figures' mu)
    ok_t: np.ndarray  #: where the exact roots are stable (table's mu)
    dev_t: np.ndarray  #: deviation over f[ok_t] (table's mu)
    worst: float  #: largest |dev|
    f_worst: float  #: omega_n/p of the largest |dev|
    unstable_but_approx: bool  #: F/2 finite for omega_n/p 0.90-0.999 where the roots are not


def f_half_deviation(case: SpinTableCase) -> FHalf:
    """F/2 against the exact t_hat for mu 6.46e-4 at p = 8.79 rad/s and for the table."""
    f = np.linspace(1.0, 1.6, 601)
    figs = DynamicGroups.of(P_FIGS[0], SIGMA, MU_FIGS, f, LAMBDA)
    th = damping_times(figs)
    ta = approx_damping_time(figs)
    ok = np.isfinite(th)
    dev = ta[ok] / th[ok] - 1.0
    table = _paper_groups(case.groups).replace(frequency_ratio=f)
    th_t = damping_times(table)
    ta_t = approx_damping_time(table)
    ok_t = np.isfinite(th_t)
    low = figs.replace(frequency_ratio=np.linspace(0.9, 0.999, 50))
    unstable_but_approx = bool(
        np.all(np.isinf(damping_times(low))) and np.all(np.isfinite(approx_damping_time(low)))
    )
    return FHalf(
        f=f,
        ok=ok,
        dev=dev,
        ok_t=ok_t,
        dev_t=ta_t[ok_t] / th_t[ok_t] - 1.0,
        worst=float(np.max(np.abs(dev))),
        f_worst=float(f[ok][np.argmax(np.abs(dev))]),
        unstable_but_approx=unstable_but_approx,
    )


@dataclass(frozen=True)
class YMaxRatios:
    """y_max approx / max |y| of the exact linear response, as (omega_n/p, ratio) rows:
    the resonance first, omega_n/p = 1.1 third."""

    figs: list[tuple[float, float]]  #: mu 6.46e-4, p = 8.79 rad/s
    table: list[tuple[float, float]]  #: the spin table's mu and p


#: omega_n/p of the y_max rows: the resonance, then 1.05 to 1.6.
Y_MAX_FREQUENCY_RATIOS = (F_RES, 1.05, 1.1, 1.2, 1.4, 1.6)


def _y_max_rows(p: float, sigma: float, mu: float, lam: float) -> list[tuple[float, float]]:
    rows = []
    for fr in Y_MAX_FREQUENCY_RATIOS:
        P = DamperParameters.from_groups(
            spin_rate=p, inertia_ratio=sigma, mass_ratio=mu, frequency_ratio=fr, damping_ratio=lam
        )
        t_hat = predict(P).t_hat or 100.0
        t = np.linspace(0.0, 4.0 * t_hat, 40001)
        exact = float(np.max(np.abs(linear_response(P, t, 0.01, "paper").y)))
        rows.append((fr, (y_max_approx(P, 0.01) or math.nan) / exact))
    return rows


def y_max_ratios(case: SpinTableCase) -> YMaxRatios:
    """y_max approx against the exact linear response to r0 = 0.01 rad/s per omega_n/p,
    for the figures' mu and the table's (sigma 1.2, lambda 0.5)."""
    g = case.groups
    return YMaxRatios(
        figs=_y_max_rows(P_FIGS[0], SIGMA, MU_FIGS, LAMBDA),
        table=_y_max_rows(g["spin_rate"], g["inertia_ratio"], g["mass_ratio"], g["damping_ratio"]),
    )


# -- 3. the design curves ------------------------------------------------------------


@dataclass(frozen=True)
class DesignCurves:
    """Figs. 3-5: t_hat against omega_n/p for mu 6.46e-4 at each p of :data:`P_FIGS`."""

    f: np.ndarray  #: omega_n/p [1]
    t_hat: list[np.ndarray]  #: t_hat over f per p [s] (inf where unstable)
    rows: list[tuple[float, float, float, float]]  #: (p, optimum f, least t_hat, t_hat(1.2)/least)
    t_p: list[float]  #: least t_hat times p per p [1]
    optima_in_range: bool  #: every optimum in (1, 1.1]


def design_curves() -> DesignCurves:
    """The design curves of Figs. 3-5 and their optima."""
    f = np.linspace(0.95, 1.5, 1101)
    curves, rows, t_p = [], [], []
    opt_ok = True
    for p in P_FIGS:
        th = damping_times(DynamicGroups.of(p, SIGMA, MU_FIGS, f, LAMBDA))
        i = int(np.argmin(np.where(np.isfinite(th), th, np.inf)))
        f_opt, t_min = float(f[i]), float(th[i])
        t12 = float(th[np.argmin(np.abs(f - 1.2))])
        curves.append(th)
        rows.append((p, f_opt, t_min, t12 / t_min))
        t_p.append(t_min * p)
        opt_ok &= 1.0 < f_opt <= 1.1
    return DesignCurves(f=f, t_hat=curves, rows=rows, t_p=t_p, optima_in_range=opt_ok)


@dataclass(frozen=True)
class MuScaling:
    """t_hat mu over mu at omega_n/p = 1.1, p = 8.79 rad/s."""

    mus: np.ndarray  #: mu [1]
    product: np.ndarray  #: t_hat mu [s]
    spread: float  #: relative spread of t_hat mu for mu <= 1e-3
    at_table: float  #: t_hat mu at the table's mu against mu -> 0, minus 1
    table_mu: float  #: the table's mu [1]


def mu_scaling(case: SpinTableCase) -> MuScaling:
    """t_hat proportional to 1/mu for small mu: the spread of t_hat mu, and its change
    at the spin table's mu."""
    mu_table = case.groups["mass_ratio"]
    mus = np.geomspace(1e-6, 3e-2, 40)
    prod = damping_times(DynamicGroups.of(P_FIGS[0], SIGMA, mus, 1.1, LAMBDA)) * mus
    small = mus <= 1e-3
    spread = float((np.max(prod[small]) - np.min(prod[small])) / np.min(prod[small]))
    at_table = float(prod[np.argmin(np.abs(mus - mu_table))] / prod[0] - 1.0)
    return MuScaling(mus=mus, product=prod, spread=spread, at_table=at_table, table_mu=mu_table)


def sigma_optima() -> list[tuple[float, float]]:
    """(sigma, optimum omega_n/p) of the design curve at p = 8.79 rad/s for other sigma."""
    sig_opt = []
    for sig in (1.1, 1.5, 2.0):
        ff = np.linspace(1.0, 2.0, 2001)
        tt = damping_times(DynamicGroups.of(P_FIGS[0], sig, MU_FIGS, ff, LAMBDA))
        sig_opt.append((sig, float(ff[int(np.argmin(np.where(np.isfinite(tt), tt, np.inf)))])))
    return sig_opt


# -- 4. omega_n < p unstable ---------------------------------------------------------


@dataclass(frozen=True)
class Unstable:
    """The spin table below and above omega_n = p: roots and runs with end stops."""

    roots: list[tuple[float, float, bool]]  #: (omega_n/p, largest real part, real root > 0)
    r0: float  #: initial lateral rate of the runs [rad/s]
    travel: float  #: end stops at +-travel [m]
    bad: Telemetry  #: omega_n/p = 0.9, paper model
    bad_coupled: Telemetry  #: omega_n/p = 0.9, coupled model
    good: Telemetry  #: the table's omega_n/p, paper model
    pinned: float  #: fraction of 5-10 s pinned at a stop, paper model
    pinned_coupled: float  #: the same, coupled model
    at_stop: bool  #: the paper model's run ends at a stop
    first_contact: float  #: time of the first contact [s] (nan if none)
    good_contacts: int  #: contacts of the stable run


def _pinned_fraction(tr: Telemetry, late: np.ndarray) -> float:
    return float(np.mean((tr.need("status")[late] & STATUS_PINNED) != 0))


def unstable(case: SpinTableCase, r0: float = 0.05) -> Unstable:
    """Roots for omega_n/p < 1 at the table's groups, and 10 s runs at omega_n/p = 0.9
    (both models) and at the table's own value."""
    table = _paper_groups(case.groups)
    roots_pos = []
    for f in (0.5, 0.8, 0.9, 0.95, 0.99):
        roots = linear_roots(table.replace(frequency_ratio=f))
        real_positive = bool(np.any((roots.real > 0) & (np.abs(roots.imag) < 1e-9)))
        roots_pos.append((f, float(np.max(roots.real)), real_positive))
    P_bad = case.with_groups(frequency_ratio=0.9)
    bad = simulate(P_bad, "paper", InitialState(r=r0), duration=10.0, rate=100.0)
    good = simulate(case.params, "paper", InitialState(r=r0), duration=10.0, rate=100.0)
    bad_c = simulate(P_bad, "coupled", InitialState(r=r0), duration=10.0, rate=100.0)
    late = bad.t >= 5.0
    contacts = bad.need("contact_count")
    return Unstable(
        roots=roots_pos,
        r0=r0,
        travel=P_bad.slider_travel,
        bad=bad,
        bad_coupled=bad_c,
        good=good,
        pinned=_pinned_fraction(bad, late),
        pinned_coupled=_pinned_fraction(bad_c, late),
        at_stop=abs(abs(float(bad.need("y")[-1])) - P_bad.slider_travel) < 1e-9,
        first_contact=float(bad.t[np.argmax(contacts > 0)]) if contacts[-1] else math.nan,
        good_contacts=int(good.need("contact_count")[-1]),
    )


# -- 5. the spin-table test, 6. the spin-axis displacement ---------------------------


def spin_table_runs(case: SpinTableCase) -> Runs:
    """Both models, 10 s with the impulse at 1 s, compared with their predictions."""
    runs: Runs = {}
    for model in ("paper", "coupled"):
        tr = simulate(
            case.params,
            model,
            InitialState(),
            duration=10.0,
            rate=200.0,
            impulses=[(IMPULSE_TIME, case.impulse)],
        )
        comp = compare_telemetry(tr, case.params, model, impulse_times=[IMPULSE_TIME])
        runs[model] = (tr, comp)
    return runs


def spin_axis_traces(case: SpinTableCase) -> tuple[Telemetry, Telemetry]:
    """The spin table over :data:`TRACE_DURATION` with the impulse at 1 s, with the
    damper and without it (a vanishing slider mass): the light spot of Figs. 7 and 8."""
    traces = []
    for P in (case.params, case.with_groups(mass_ratio=1e-9)):
        traces.append(
            simulate(
                P,
                "paper",
                InitialState(),
                duration=TRACE_DURATION,
                rate=400.0,
                impulses=[(IMPULSE_TIME, case.impulse)],
            )
        )
    return traces[0], traces[1]


def _coning_period(tr: Telemetry, t0: float) -> float:
    """Period of the spin-axis circle around its final position, from the unwrapped angle."""
    axis = tr.need("spin_axis")
    keep = tr.t >= t0 + 0.05
    u, v = plane_basis(axis[0])
    final = np.mean(axis[tr.t >= tr.t[-1] - 0.5], axis=0)
    d = axis[keep] - final
    phase = np.unwrap(np.arctan2(d @ v, d @ u))
    tt = tr.t[keep]
    span = tt <= t0 + 3.0
    slope = float(np.polyfit(tt[span], phase[span], 1)[0])
    return 2.0 * math.pi / abs(slope)


def _coning_below(tr: Telemetry, fractions: tuple[float, ...]) -> list[float]:
    """Time after the impulse until the coning (lateral rate) stays below each
    fraction of its start [s] (inf if never)."""
    amp = np.hypot(tr.q, tr.r)
    after = tr.t >= IMPULSE_TIME
    env = np.maximum.accumulate(amp[after][::-1])[::-1]
    out = []
    for frac in fractions:
        idx = np.flatnonzero(env < frac * amp[after][0])
        out.append(float(tr.t[after][idx[0]] - IMPULSE_TIME) if idx.size else math.inf)
    return out


@dataclass(frozen=True)
class Periods:
    """Spin-axis circle periods [s]: simulated and 2 pi/(p + beta) for both models, and
    the paper's delta formula 2 pi/(p + Omega)."""

    period: float
    period_c: float
    predicted_period: float
    predicted_period_c: float
    paper_period: float


def circle_periods(P: DamperParameters, runs: Runs) -> Periods:
    """The circle periods of the runs against each model's nutation root."""
    tr_p, comp_p = runs["paper"]
    tr_c, comp_c = runs["coupled"]
    beta_p = comp_p.analytic.nutation_root.imag if comp_p.analytic.nutation_root else math.nan
    beta_c = comp_c.analytic.nutation_root.imag if comp_c.analytic.nutation_root else math.nan
    return Periods(
        period=_coning_period(tr_p, IMPULSE_TIME),
        period_c=_coning_period(tr_c, IMPULSE_TIME),
        predicted_period=2.0 * math.pi / (P.spin_rate + beta_p),
        predicted_period_c=2.0 * math.pi / (P.spin_rate + beta_c),
        paper_period=2.0 * math.pi / (P.spin_rate + P.nutation_frequency),
    )


@dataclass(frozen=True)
class SpinTableTimes:
    """Damping of the spin-table runs: predicted t_hat and the coning's fall [s]."""

    t_hat_paper: float  #: predicted by the paper's model
    t_hat_coupled: float  #: predicted by the coupled model
    below: list[float]  #: after the impulse until the coning stays below 10, 5, 2 %
    periods: Periods


def spin_table_times(case: SpinTableCase, runs: Runs) -> SpinTableTimes:
    """Predicted t_hat of both models, the paper model's coning fall, circle periods."""
    P = case.params
    return SpinTableTimes(
        t_hat_paper=predict(P, "paper").t_hat or math.nan,
        t_hat_coupled=predict(P, "coupled").t_hat or math.nan,
        below=_coning_below(runs["paper"][0], (0.10, 0.05, 0.02)),
        periods=circle_periods(P, runs),
    )


@dataclass(frozen=True)
class SpinAxisOffsets:
    """The spin axis's final offset from its direction at the impulse [rad]."""

    #: (model, measured, r0/(p + Omega), relative error, exact x-to-H, relative error)
    rows: list[tuple[str, float, float, float, float, float]]
    #: whether every run had a measured and a predicted offset
    complete: bool
    #: (model, relative error against r0/(p + Omega)) at r0 = ``small_r0``
    small: list[tuple[str, float]]
    small_r0: float  #: [rad/s]


def spin_axis_offsets(case: SpinTableCase, runs: Runs, small_r0: float = 0.01) -> SpinAxisOffsets:
    """Offsets of the runs, and of both models started at a smaller r0 (the linear
    formula's domain)."""
    rows = []
    complete = True
    for model, (_, comp) in runs.items():
        paper_value, measured = comp.offset_paper, comp.offset_measured
        if paper_value is None or measured is None:
            complete = False
            continue
        exact = math.nan if comp.offset_exact is None else comp.offset_exact
        err_exact = measured / exact - 1.0 if comp.offset_exact else math.nan
        rows.append((model, measured, paper_value, measured / paper_value - 1.0, exact, err_exact))
    small = []
    for model in ("paper", "coupled"):
        tr = simulate(case.params, model, InitialState(r=small_r0), duration=12.0, rate=200.0)
        comp = compare_telemetry(tr, case.params, model)
        if comp.offset_measured is not None and comp.offset_paper:
            small.append((model, comp.offset_measured / comp.offset_paper - 1.0))
    return SpinAxisOffsets(rows=rows, complete=complete, small=small, small_r0=small_r0)


# -- 7. paper model against coupled model --------------------------------------------


@dataclass(frozen=True)
class ModelCurves:
    """Decay rate of the coupled model's linearisation over the paper's, over sigma,
    at omega_n/p = 1.1, p = 8.79 rad/s, lambda 0.5."""

    sigmas: np.ndarray  #: sigma [1]
    mus: tuple[float, ...]  #: mu of each curve [1]
    ratios: list[np.ndarray]  #: alpha coupled / alpha paper over sigmas, per mu
    first_order: np.ndarray  #: 1 + 2(sigma-1)/(1+(sigma-1)^2)
    worst_first: float  #: largest deviation of the smallest mu's curve from first order
    rows: list[tuple[float, float, float]]  #: (mu, sigma, ratio) at sigma 1.2, 1.5, 2


def model_curves() -> ModelCurves:
    """The two models' decay rates over sigma for several mu."""
    sigmas = np.linspace(1.05, 2.0, 39)
    mus = (1e-5, 1e-3, 1e-2, 3e-2)
    first_order = 1.0 + 2.0 * (sigmas - 1.0) / (1.0 + (sigmas - 1.0) ** 2)
    ratios, rows = [], []
    for mu in mus:
        paper = DynamicGroups.of(8.79, sigmas, mu, 1.1, LAMBDA, model="paper")
        tp = damping_times(paper)
        tc = damping_times(paper.replace(model="coupled"))
        ratio = tp / tc  # = alpha_coupled / alpha_paper
        ratios.append(ratio)
        for s in (1.2, 1.5, 2.0):
            i = int(np.argmin(np.abs(sigmas - s)))
            rows.append((mu, float(sigmas[i]), float(ratio[i])))
    return ModelCurves(
        sigmas=sigmas,
        mus=mus,
        ratios=ratios,
        first_order=first_order,
        worst_first=float(np.max(np.abs(ratios[0] / first_order - 1.0))),
        rows=rows,
    )


@dataclass(frozen=True)
class TableModelRatios:
    """The two models at the spin table: coupled over paper [1]."""

    decay_predicted: float  #: real parts of the nutation roots
    frequency_predicted: float  #: imaginary parts of the nutation roots
    decay_simulated: float  #: fitted decay rates of small-r0 runs (nan if a fit failed)


def table_model_ratios(case: SpinTableCase, r0: float = 0.01) -> TableModelRatios:
    """Predicted ratios, and the simulated one from each model's run at a small r0
    (each simulation agrees with its own linearisation: the difference is physics)."""
    P = case.params
    coupled, paper = nutation_root(P, "coupled"), nutation_root(P, "paper")
    fits = {}
    for model in ("paper", "coupled"):
        tr = simulate(P, model, InitialState(r=r0), duration=12.0, rate=200.0)
        fits[model] = compare_telemetry(tr, P, model).fit
    sim_ratio = math.nan
    if fits["paper"].alpha and fits["coupled"].alpha:
        sim_ratio = fits["coupled"].alpha / fits["paper"].alpha
    return TableModelRatios(
        decay_predicted=coupled.real / paper.real,
        frequency_predicted=coupled.imag / paper.imag,
        decay_simulated=sim_ratio,
    )
