"""The quartic, its roots, t_hat and the paper's approximations, checked independently.

The references here are written from the paper's text, not from the code under
test: the 3x3 Laplace system, the printed transforms, the linearised equations.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from core_cases import figure_case, lively
from scipy.integrate import solve_ivp

from nutation_sim.core import (
    DamperParameters,
    DynamicGroups,
    analytic,
    damping_time,
    damping_times,
    linear_response,
    linear_roots,
    nutation_root,
    optimal_omega_n,
    predict,
    quartic_coefficients,
)
from nutation_sim.core.analytic import linear_state_matrix
from nutation_sim.core.models import coupled_rhs, paper_rhs
from nutation_sim.errors import ParameterError

LN10 = math.log(10.0)


def _si(params: DamperParameters) -> tuple[float, ...]:
    p = params.spin_rate
    return (
        p,
        p * (params.inertia_ratio - 1.0),
        params.slider_mass,
        params.slider_offset,
        params.slider_stiffness,
        params.slider_damping,
        params.inertia_transverse,
    )


def laplace_matrix(params: DamperParameters, s: complex) -> np.ndarray:
    """The paper's transformed equations, unknowns (q*, r*, y*), as printed."""
    p, omega, m, a, k, _c, iy = _si(params)
    lam, wn = params.damping_ratio, params.omega_n
    return np.array(
        [
            [s, omega, 0.0],
            [-omega, s, -((2 * lam * m * wn * a / iy) * s + k * a / iy)],
            [a * p, a * s, s**2 + 2 * lam * wn * s + (wn**2 - p**2)],
        ],
        dtype=complex,
    )


def paper_transforms(params: DamperParameters, s: complex) -> np.ndarray:
    """q*/r0, r*/r0, y*/r0 exactly as printed in the paper."""
    p, omega, _m, a, k, _c, iy = _si(params)
    lam, wn, mu = params.damping_ratio, params.omega_n, params.mass_ratio
    delta = (
        s**4
        + 2 * lam * wn * (1 + mu) * s**3
        + (wn**2 - p**2 + omega**2 + k * a**2 / iy) * s**2
        + 2 * lam * wn * (omega**2 - omega * p * mu) * s
        + omega**2 * (wn**2 - p**2 - p * k * a**2 / (omega * iy))
    )
    bracket = s**2 + 2 * lam * wn * (1 + mu) * s + wn**2 - p**2 + k * a**2 / iy
    return np.array([-omega * bracket, s * bracket, a * (omega**2 + p * omega)]) / delta


def linearised_paper(params: DamperParameters):
    """The paper's four equations with r^2 dropped, state (q, r, y, y')."""
    p, omega, m, a, k, _c, iy = _si(params)
    lam, wn = params.damping_ratio, params.omega_n

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, r, y, yd = x
        qd = -omega * r
        rd = omega * q + (2 * lam * wn * m * a / iy) * yd + (k * a / iy) * y
        ydd = -2 * lam * wn * yd + (p**2 - wn**2) * y - a * p * q - a * rd
        return np.array([qd, rd, yd, ydd])

    return rhs


def fitted_nutation_root(states: np.ndarray, dt: float) -> complex:
    """Exact exponent of a trajectory living in a 2-D invariant subspace (vector Prony).

    x_{k+2} = c1 x_{k+1} + c0 x_k holds exactly for such a motion; the roots of
    z^2 - c1 z - c0 are exp((alpha +- i beta) dt).
    """
    lhs = np.stack([states[1:-1], states[:-2]], axis=-1).reshape(-1, 2)
    rhs = states[2:].reshape(-1)
    (c1, c0), *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    z = np.roots([1.0, -c1, -c0])
    z = z[np.argmax(z.imag)]
    return complex(np.log(z)) / dt


SAMPLE_S = [0.3 + 2.0j, -0.7 + 5.5j, 1.1 - 0.4j, 4.0 + 0.0j, -2.0 - 9.0j]


@pytest.mark.parametrize("case", ["spin_table", "fig3", "lively"])
def test_quartic_is_the_determinant(case: str, spin_table: DamperParameters) -> None:
    params = {"spin_table": spin_table, "fig3": figure_case(8.79), "lively": lively()}[case]
    coeffs = quartic_coefficients(_groups(params))
    for s in SAMPLE_S:
        det = np.linalg.det(laplace_matrix(params, s))
        assert np.polyval(coeffs, s) == pytest.approx(det, rel=1e-10)


@pytest.mark.parametrize("case", ["spin_table", "lively"])
def test_printed_transforms_are_cramers_solutions(case: str, spin_table: DamperParameters) -> None:
    params = spin_table if case == "spin_table" else lively()
    a = params.slider_offset
    for s in SAMPLE_S:
        M = laplace_matrix(params, s)
        b = np.array([0.0, 1.0, a], dtype=complex)  # right-hand side for r0 = 1
        cramer = []
        for j in range(3):
            Mj = M.copy()
            Mj[:, j] = b
            cramer.append(np.linalg.det(Mj) / np.linalg.det(M))
        np.testing.assert_allclose(paper_transforms(params, s), cramer, rtol=1e-10)


def _groups(params: DamperParameters) -> DynamicGroups:
    g = params.to_groups()
    return DynamicGroups.of(
        g["spin_rate"],
        g["inertia_ratio"],
        g["mass_ratio"],
        g["frequency_ratio"],
        g["damping_ratio"],
    )


@pytest.mark.parametrize("case", ["spin_table", "fig3", "fig5"])
def test_decay_rate_matches_integration_of_the_linearised_equations(
    case: str, spin_table: DamperParameters
) -> None:
    params = {"spin_table": spin_table, "fig3": figure_case(8.79), "fig5": figure_case(18.8)}[case]
    root = nutation_root(params, "paper")
    # Start in the slow mode's neighbourhood and let the slider modes die out (their
    # decay rates are > 2/s here): after 25 s they are below 1e-20.
    t_fit = np.linspace(25.0, 26.0, 41)
    sol = solve_ivp(
        linearised_paper(params),
        (0.0, 26.0),
        [0.0, 1.0, 0.0, 0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-16,
        t_eval=t_fit,
    )
    states = sol.y.T / np.max(np.abs(sol.y))
    fitted = fitted_nutation_root(states, t_fit[1] - t_fit[0])
    assert fitted.real == pytest.approx(root.real, rel=1e-6)
    assert fitted.imag == pytest.approx(root.imag, rel=1e-8)
    t_hat = damping_time(params, "paper")
    assert t_hat == pytest.approx(LN10 / abs(fitted.real), rel=1e-6)


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_roots_equal_eigenvalues_of_the_rhs_jacobian(model: str) -> None:
    """Analytic linearisation vs central differences of the full nonlinear rhs."""
    params = lively(inertia_transverse_z=2.2) if model == "coupled" else lively()
    rhs = paper_rhs if model == "paper" else coupled_rhs
    x0 = np.array([params.spin_rate, 0, 0, 0, 0, 0, 0, 0, 1.0])
    jac = np.empty((4, 4))
    index = [1, 2, 3, 4]
    for col, i in enumerate(index):
        h = 1e-6 if i < 3 else 1e-7
        dx = np.zeros(9)
        dx[i] = h
        diff = (rhs(0.0, x0 + dx, params) - rhs(0.0, x0 - dx, params)) / (2 * h)
        jac[:, col] = diff[index]
    np.testing.assert_allclose(linear_state_matrix(params, model), jac, rtol=1e-6, atol=1e-6)
    fd_roots = np.sort_complex(np.linalg.eigvals(jac))
    pred = predict(params, model)
    np.testing.assert_allclose(np.sort_complex(np.array(pred.roots)), fd_roots, rtol=1e-6)


def test_companion_roots_equal_state_matrix_eigenvalues() -> None:
    params = lively()
    A = linear_state_matrix(params, "paper")
    np.testing.assert_allclose(
        linear_roots(_groups(params)),
        np.sort_complex(np.linalg.eigvals(A)),
        rtol=1e-10,
    )


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_residue_response_matches_integration(model: str, spin_table: DamperParameters) -> None:
    r0 = 0.2
    t = np.linspace(0.0, 8.0, 161)
    resp = linear_response(spin_table, t, r0, model)
    assert resp.method == "residues"
    if model == "paper":
        rhs = linearised_paper(spin_table)
    else:
        A = linear_state_matrix(spin_table, "coupled")

        def rhs(_t: float, x: np.ndarray) -> np.ndarray:
            return A @ x

    sol = solve_ivp(rhs, (0, 8), [0, r0, 0, 0], method="DOP853", rtol=1e-12, atol=1e-15, t_eval=t)
    np.testing.assert_allclose(resp.q, sol.y[0], atol=1e-10 * r0)
    np.testing.assert_allclose(resp.r, sol.y[1], atol=1e-10 * r0)
    np.testing.assert_allclose(resp.y, sol.y[2], atol=1e-10 * r0 * spin_table.slider_offset)


def test_repeated_roots_fall_back_to_the_matrix_exponential(spin_table: DamperParameters) -> None:
    # lambda = 0, mu -> tiny, omega_n^2 = p^2 + Omega^2: the slider pair coincides
    # with the nutation pair (to round-off at mu -> 0).
    p, sigma = spin_table.spin_rate, 1.2
    f = math.hypot(1.0, sigma - 1.0)
    params = DamperParameters.from_groups(
        spin_rate=p, inertia_ratio=sigma, mass_ratio=1e-30, frequency_ratio=f, damping_ratio=0.0
    )
    t = np.linspace(0, 2, 5)
    resp = linear_response(params, t, 0.1)
    assert resp.method == "expm"
    omega = p * (sigma - 1)
    np.testing.assert_allclose(resp.r, 0.1 * np.cos(omega * t), atol=1e-12)
    np.testing.assert_allclose(resp.q, -0.1 * np.sin(omega * t), atol=1e-12)  # q' = -Omega r


def test_approximate_formula_agrees_for_small_mass_ratio() -> None:
    params = figure_case(11.3)
    pred = predict(params)
    assert pred.t_hat is not None and pred.t_hat_approx is not None
    assert pred.t_hat_approx == pytest.approx(pred.t_hat, rel=0.02)
    # F/2 against its definition: the real part of the bracket at s = i Omega.
    p, omega, m, a, k, _c, iy = _si(params)
    s = 1j * omega
    wn, lam = params.omega_n, params.damping_ratio
    y_over_r = params.inertia_ratio * a * p * omega / (s * (s**2 + 2 * lam * wn * s + wn**2 - p**2))
    bracket = -((2 * lam * m * wn * a / iy) * s + k * a / iy) * y_over_r
    assert pred.t_hat_approx == pytest.approx(LN10 / (bracket.real / 2), rel=1e-12)


@pytest.mark.parametrize("spin_rate", [8.79, 11.3, 18.8])
def test_figures_optimum_lies_just_above_p(spin_rate: float) -> None:
    params = figure_case(spin_rate)
    omega_opt = optimal_omega_n(params)
    assert omega_opt is not None
    ratio = omega_opt / spin_rate
    assert 1.0 < ratio < 1.05
    # A real minimum of t_hat over omega_n/p at the figure's lambda.
    curve = np.linspace(1.0005, 1.6, 400)
    groups = DynamicGroups.of(spin_rate, 1.2, 6.46e-4, curve, 0.5)
    t_hat = damping_times(groups)
    best = float(damping_times(groups.replace(frequency_ratio=ratio)))
    assert best <= np.nanmin(t_hat) * (1 + 1e-9)
    assert t_hat[-1] > 1.5 * best  # "critical dependence" on omega_n/p


def test_figures_scale_with_spin_rate() -> None:
    # t_hat depends on the groups and scales as 1/p at fixed groups.
    t = [damping_time(figure_case(p)) for p in (8.79, 11.3, 18.8)]
    assert t[0] * 8.79 == pytest.approx(t[1] * 11.3, rel=1e-9)
    assert t[2] * 18.8 == pytest.approx(t[1] * 11.3, rel=1e-9)


def test_spin_table_damps_in_a_few_seconds(spin_table: DamperParameters) -> None:
    paper = predict(spin_table, "paper", 0.3)
    coupled = predict(spin_table, "coupled", 0.3)
    assert paper.t_hat is not None and coupled.t_hat is not None
    assert 2.0 < paper.t_hat < 6.0  # "in approximately 6 s all of the coning motion was damped"
    assert 2.0 < coupled.t_hat < 6.0
    assert paper.stable and coupled.stable
    assert paper.nutation_root is not None
    assert paper.nutation_root.imag == pytest.approx(spin_table.nutation_frequency, rel=0.2)
    assert paper.y_max_approx is not None and 0 < paper.y_max_approx < spin_table.slider_travel


def test_grid_is_vectorised_and_matches_pointwise() -> None:
    f = np.linspace(0.9, 1.6, 7)[:, None]
    lam = np.array([0.05, 0.3, 0.7])[None, :]
    grid = damping_times(DynamicGroups.of(11.3, 1.3, 1e-3, f, lam))
    assert grid.shape == (7, 3)
    for i in range(7):
        for j in range(3):
            params = DamperParameters.from_groups(
                spin_rate=11.3,
                inertia_ratio=1.3,
                mass_ratio=1e-3,
                frequency_ratio=float(f[i, 0]),
                damping_ratio=float(lam[0, j]),
            )
            pred = predict(params)
            expected = pred.t_hat if pred.stable and pred.t_hat is not None else math.inf
            assert grid[i, j] == pytest.approx(expected, rel=1e-9)
    assert np.all(np.isinf(grid[0]))  # omega_n < p: unstable slider
    # A large grid in one call (its speed against a per-point loop is measured by
    # benchmarks/bench_sweep.py, not here): every point finite and stable.
    points = 200_000
    big = damping_times(
        DynamicGroups.of(
            np.full(points, 10.0), 1.2, 1e-3, np.linspace(1.01, 2.0, points), 0.4, model="coupled"
        )
    )
    assert big.shape == (points,) and np.all(np.isfinite(big)) and np.all(big > 0)


def test_coupled_decay_differs_from_paper_at_first_order() -> None:
    """For small mu: alpha_coupled / alpha_paper -> 1 + 2 (sigma-1) / (1 + (sigma-1)^2).

    (Derived by first-order perturbation of the nutation root: the slider's Coriolis
    force 2 m p y' acts on the body about y, which the paper leaves out.)
    """
    for sigma in (1.1, 1.3, 1.6, 1.9):
        params = DamperParameters.from_groups(
            spin_rate=10.0,
            inertia_ratio=sigma,
            mass_ratio=1e-6,
            frequency_ratio=1.4,
            damping_ratio=0.3,
        )
        comparison = analytic.compare_models(params)
        expected = 1 + 2 * (sigma - 1) / (1 + (sigma - 1) ** 2)
        assert comparison.decay_ratio == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_minor_axis_spinner_is_unstable_in_both_models(model: str) -> None:
    params = DamperParameters.from_groups(
        spin_rate=10.0, inertia_ratio=0.8, mass_ratio=0.01, frequency_ratio=1.3, damping_ratio=0.2
    )
    pred = predict(params, model)
    assert not pred.stable and pred.regime == "growth"
    assert pred.nutation_root is not None and pred.nutation_root.real > 0
    assert pred.t_hat is None and pred.t_grow is not None


def test_spin_axis_offsets(spin_table: DamperParameters) -> None:
    r0 = 0.3
    pred = predict(spin_table, "paper", r0)
    omega = spin_table.nutation_frequency
    assert pred.spin_axis_offset == pytest.approx(r0 / (spin_table.spin_rate + omega))
    ix, iy, m, a = 0.48, 0.4, spin_table.slider_mass, 0.15
    assert pred.final_offset_angle == pytest.approx(
        math.atan2((iy + m * a * a) * r0, ix * spin_table.spin_rate), rel=1e-12
    )
    # The paper's delta(t) starts at 0 and tends to -r0/(p + Omega).
    delta = analytic.spin_axis_displacement(spin_table, [0.0, 200.0], r0)
    assert abs(delta[0]) < 1e-15
    assert delta[1] == pytest.approx(-r0 / (spin_table.spin_rate + omega), rel=1e-9)
    linear = analytic.spin_axis_final_offset_linear(spin_table, r0)
    assert linear == pytest.approx(
        r0 / (spin_table.spin_rate + omega), rel=3 * spin_table.mass_ratio
    )


def test_prediction_to_dict_is_json(spin_table: DamperParameters) -> None:
    for model in ("paper", "coupled"):
        data = predict(spin_table, model, 0.3).to_dict()
        text = json.dumps(data, allow_nan=False)
        back = json.loads(text)
        assert back["model"] == model
        assert len(back["roots"]) == 4 and len(back["nutation_root"]) == 2
        assert back["parameters"]["slider_mass"] == spin_table.slider_mass


def test_dynamic_groups_validate_and_broadcast(spin_table: DamperParameters) -> None:
    g = analytic.dynamic_groups(spin_table, "coupled")
    assert g.model == "coupled" and isinstance(g.spin_rate, float)
    assert g.omega_n == pytest.approx(g.frequency_ratio * g.spin_rate)
    assert g.nutation_frequency == pytest.approx(spin_table.nutation_frequency)
    grid = g.replace(frequency_ratio=np.linspace(1.0, 1.5, 5)[:, None], damping_ratio=[0.1, 0.4])
    assert [a.shape for a in grid.broadcast()] == [(5, 2)] * 6
    t_grid, roots_grid = analytic.damping_times(grid), analytic.linear_roots(grid)
    assert t_grid.shape == (5, 2) and roots_grid.shape == (5, 2, 4)
    fs, lams = np.asarray(grid.frequency_ratio), np.asarray(grid.damping_ratio)
    for (i, j), value in np.ndenumerate(t_grid):
        point = g.replace(frequency_ratio=float(fs[i, 0]), damping_ratio=float(lams[j]))
        assert analytic.damping_times(point) == value
        np.testing.assert_array_equal(analytic.linear_roots(point), roots_grid[i, j])
    for bad in (
        {"mass_ratio": -1e-3},
        {"inertia_ratio": 0.0},
        {"damping_ratio": [0.1, math.nan]},
        {"frequency_ratio": 1 + 2j},
        {"model": "rigid"},
        {"slider_offset": -0.1},
    ):
        with pytest.raises(ParameterError):
            g.replace(**bad)
    with pytest.raises(ParameterError, match="unknown group"):
        g.replace(spin=1.0)


def test_golden_section_finds_the_minimum_scipy_finds() -> None:
    from scipy.optimize import minimize_scalar

    from nutation_sim.core.analytic.design import golden_section_minimum

    rng = np.random.default_rng(7)
    for _ in range(200):
        centre, width = rng.uniform(-5.0, 5.0), rng.uniform(0.1, 3.0)
        shape = rng.uniform(0.5, 4.0)

        def f(x: float, c: float = centre, s: float = shape) -> float:
            return s * (x - c) ** 2 + 0.1 * (x - c) ** 4

        low, high = centre - width * rng.uniform(0.1, 1.0), centre + width
        x = golden_section_minimum(f, low, high, xatol=1e-10)
        ref = minimize_scalar(f, bounds=(low, high), method="bounded", options={"xatol": 1e-10})
        assert abs(x - centre) < 1e-7 and abs(x - float(ref.x)) < 1e-7
    with pytest.raises(ParameterError):
        golden_section_minimum(abs, 1.0, 0.0, xatol=1e-9)


def test_optimal_omega_n_is_the_least_damping_time_on_a_fine_scan(
    spin_table: DamperParameters,
) -> None:
    omega_opt = optimal_omega_n(spin_table)
    assert omega_opt is not None
    p = spin_table.spin_rate
    around = np.linspace(0.999, 1.001, 2001) * omega_opt / p
    from nutation_sim.core.analytic import dynamic_groups

    groups: DynamicGroups = dynamic_groups(spin_table, "paper")
    t_scan = damping_times(groups.replace(frequency_ratio=around))
    t_opt = float(damping_times(groups.replace(frequency_ratio=omega_opt / p)))
    assert t_opt <= float(np.min(t_scan)) * (1.0 + 1e-12)
