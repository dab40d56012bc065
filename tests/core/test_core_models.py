"""The two models against their defining equations and invariants.

Each model is checked against references written independently of its code: the
paper's printed equations and its Lagrangian for "paper"; the vector form of the
rigid-body-plus-point-mass equations, the energy balance dE/dt = -c y'^2 and the
momentum balance H' + w x H = N for "coupled". ``test_*_checks_catch_every_flipped_term``
then breaks one term at a time and asserts the same checks fail, so that a sign
error in any term cannot pass the suite.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from core_cases import lively
from scipy.integrate import solve_ivp

from nutation_sim.core import DamperParameters, DynamicGroups, linear_roots
from nutation_sim.core.attitude import rotate
from nutation_sim.core.models import (
    angular_momentum_body,
    coupled_forcing,
    coupled_mass_matrix,
    coupled_rhs,
    derivative_kernel,
    energy,
    model_constants,
    nutation_angle,
    paper_rhs,
)

Rhs = Callable[[np.ndarray], np.ndarray]
RNG_SEED = 20240611


def random_states(params: DamperParameters, n: int = 8) -> list[np.ndarray]:
    rng = np.random.default_rng(RNG_SEED)
    out = []
    for _ in range(n):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        out.append(
            np.array(
                [
                    params.spin_rate * rng.uniform(0.8, 1.2),
                    rng.uniform(-1, 1),
                    rng.uniform(-1, 1),
                    rng.uniform(-0.5, 0.5) * params.slider_travel,
                    rng.uniform(-0.5, 0.5),
                    *quat,
                ]
            )
        )
    return out


def directional(fun: Callable[[np.ndarray], np.ndarray | float], x: np.ndarray, v: np.ndarray):
    h = 1e-6 / max(1.0, float(np.linalg.norm(v)))
    return (np.asarray(fun(x + h * v)) - np.asarray(fun(x - h * v))) / (2 * h)


def kinematics_error(rhs: Rhs, x: np.ndarray) -> float:
    """d/dt (R e) = R (w x e) for body-fixed e: the quaternion rate's definition."""
    xd = rhs(x)
    worst = 0.0
    for e in np.eye(3):
        lhs = directional(lambda s, e=e: rotate(s[5:9], e), x, xd)
        expected = rotate(x[5:9], np.cross(x[:3], e))
        worst = max(worst, float(np.max(np.abs(lhs - expected))))
    return worst


# ---------------------------------------------------------------------------------
# The paper's model


PAPER_TERMS = (
    "Omega_r",
    "Omega_q",
    "friction_moment",
    "spring_moment",
    "slider_friction",
    "r_squared",
    "p_squared",
    "omega_n_squared",
    "apq",
    "a_rdot",
    "attitude",
)


def paper_variant(params: DamperParameters, flip: str | None = None) -> Rhs:
    """The published equations, with optionally one term's sign flipped."""
    s = {term: (-1.0 if term == flip else 1.0) for term in PAPER_TERMS}
    ix, iy, m, a = (
        params.inertia_spin,
        params.inertia_transverse,
        params.slider_mass,
        params.slider_offset,
    )
    lam, wn = params.damping_ratio, params.omega_n

    def rhs(x: np.ndarray) -> np.ndarray:
        p, q, r, y, yd = x[:5]
        omega = p * (ix - iy) / iy
        qd = -s["Omega_r"] * omega * r
        rd = (
            s["Omega_q"] * omega * q
            + s["friction_moment"] * (2 * lam * wn * m * a / iy) * yd
            + s["spring_moment"] * (params.slider_stiffness * a / iy) * y
        )
        ydd = (
            -s["slider_friction"] * 2 * lam * wn * yd
            + (s["r_squared"] * r**2 + s["p_squared"] * p**2 - s["omega_n_squared"] * wn**2) * y
            - s["apq"] * a * p * q
            - s["a_rdot"] * a * rd
        )
        w = np.array([p, q, r]) * s["attitude"]
        qv, qw = x[5:8], x[8]
        dquat = 0.5 * np.append(qw * w + np.cross(qv, w), -qv @ w)
        return np.array([0.0, qd, rd, yd, ydd, *dquat])

    return rhs


def paper_lagrangian(params: DamperParameters, x: np.ndarray) -> float:
    """The paper's L = T - V, T = m/2 v.v + Ix p^2/2 + Iy (q^2 + r^2)/2."""
    p, q, r, y, yd = x[:5]
    a = params.slider_offset
    rho = np.array([a, y, 0.0])
    v = np.array([0.0, yd, 0.0]) + np.cross([p, q, r], rho)
    t = 0.5 * params.slider_mass * v @ v + 0.5 * params.inertia_spin * p**2
    t += 0.5 * params.inertia_transverse * (q**2 + r**2)
    return float(t - 0.5 * params.slider_stiffness * y**2)


def paper_check_failures(params: DamperParameters, rhs: Rhs) -> list[str]:
    """Names of the checks ``rhs`` fails (empty: it is the paper's model)."""
    failures = set()
    iy, m, a = params.inertia_transverse, params.slider_mass, params.slider_offset
    c, k = params.slider_damping, params.slider_stiffness
    for x in random_states(params):
        xd = rhs(x)
        p, q, r, y, yd = x[:5]
        omega = p * (params.inertia_ratio - 1)
        euler = [
            xd[0],
            xd[1] + omega * r,
            xd[2] - omega * q - (c * a / iy) * yd - (k * a / iy) * y,
        ]
        if max(abs(e) for e in euler) > 1e-9 * params.spin_rate**2:
            failures.add("euler")

        # Lagrange: d/dt(dL/dy') - dL/dy + dF/dy' = 0, by numerical differentiation.
        # L is quadratic in y and y', and dL/dy' linear in the state, so central
        # differences with O(1) steps are exact and keep round-off small.
        def dl_dyd(s: np.ndarray) -> float:
            e = np.zeros(9)
            e[4] = 0.5
            return (paper_lagrangian(params, s + e) - paper_lagrangian(params, s - e)) / 1.0

        e_y = np.zeros(9)
        e_y[3] = 0.05
        dl_dy = (paper_lagrangian(params, x + e_y) - paper_lagrangian(params, x - e_y)) / 0.1
        step = 0.1 / float(np.linalg.norm(xd))
        d_dt = (dl_dyd(x + step * xd) - dl_dyd(x - step * xd)) / (2 * step)
        residual = d_dt - dl_dy + c * yd
        if abs(residual) > 1e-6 * m * params.spin_rate**2 * max(a, params.slider_travel):
            failures.add("lagrange")
        if kinematics_error(rhs, x) > 1e-7:
            failures.add("kinematics")
    # Agreement: eigenvalues of the linearisation equal the quartic's roots.
    x0 = np.array([params.spin_rate, 0, 0, 0, 0, 0, 0, 0, 1.0])
    jac = np.empty((4, 4))
    for col, i in enumerate((1, 2, 3, 4)):
        dx = np.zeros(9)
        dx[i] = 1e-7
        jac[:, col] = ((rhs(x0 + dx) - rhs(x0 - dx)) / 2e-7)[[1, 2, 3, 4]]
    g = params.to_groups()
    roots = linear_roots(
        DynamicGroups.of(
            g["spin_rate"],
            g["inertia_ratio"],
            g["mass_ratio"],
            g["frequency_ratio"],
            g["damping_ratio"],
        )
    )
    if not np.allclose(np.sort_complex(np.linalg.eigvals(jac)), roots, rtol=1e-5, atol=1e-6):
        failures.add("quartic")
    return sorted(failures)


def test_paper_rhs_is_the_published_model() -> None:
    params = lively()
    reference = paper_variant(params)
    for x in random_states(params):
        np.testing.assert_allclose(paper_rhs(0.0, x, params), reference(x), rtol=1e-13, atol=1e-13)
    assert paper_check_failures(params, lambda x: paper_rhs(0.0, x, params)) == []


@pytest.mark.parametrize("term", PAPER_TERMS)
def test_paper_checks_catch_every_flipped_term(term: str) -> None:
    params = lively()
    assert paper_check_failures(params, paper_variant(params, flip=term)) != []


def test_paper_torque_enters_the_euler_equations() -> None:
    params = lively()
    x = random_states(params)[0]
    torque = np.array([0.3, -0.2, 0.5])
    diff = paper_rhs(0.0, x, params, torque) - paper_rhs(0.0, x, params)
    ix, iy, a = params.inertia_spin, params.inertia_transverse, params.slider_offset
    expected = np.zeros(9)
    expected[:3] = torque / [ix, iy, iy]
    expected[4] = -a * torque[2] / iy  # through the a r' term of the slider equation
    np.testing.assert_allclose(diff, expected, atol=1e-14)


# ---------------------------------------------------------------------------------
# The coupled model


COUPLED_TERMS = (
    "gyroscopic",
    "coriolis",
    "centripetal",
    "slider_moment",
    "rail_inertial",
    "spring",
    "damper",
    "coupling",
    "slider_inertia",
    "attitude",
)


def coupled_variant(params: DamperParameters, flip: str | None = None) -> Rhs:
    """Vector form of the coupled model, optionally with one term's sign flipped."""
    s = {term: (-1.0 if term == flip else 1.0) for term in COUPLED_TERMS}
    C = model_constants(params, "coupled")
    inertia = np.diag([C.ix, C.iy, C.iz])
    j = np.array([0.0, 1.0, 0.0])

    def rhs(x: np.ndarray) -> np.ndarray:
        w, y, yd = x[:3], x[3], x[4]
        rho = np.array([C.a, y, 0.0])
        b = s["coriolis"] * 2 * np.cross(w, yd * j) + s["centripetal"] * np.cross(
            w, np.cross(w, rho)
        )
        M = np.zeros((4, 4))
        M[:3, :3] = inertia + s["slider_inertia"] * C.m * (
            rho @ rho * np.eye(3) - np.outer(rho, rho)
        )
        M[:3, 3] = M[3, :3] = s["coupling"] * C.m * np.cross(rho, j)
        M[3, 3] = C.m
        f = np.zeros(4)
        f[:3] = -s["gyroscopic"] * np.cross(w, inertia @ w) - s["slider_moment"] * C.m * np.cross(
            rho, b
        )
        f[3] = -s["spring"] * C.k * y - s["damper"] * C.c * yd - s["rail_inertial"] * C.m * b @ j
        acc = np.linalg.solve(M, f)
        wq = w * s["attitude"]
        qv, qw = x[5:8], x[8]
        dquat = 0.5 * np.append(qw * wq + np.cross(qv, wq), -qv @ wq)
        return np.array([*acc[:3], yd, acc[3], *dquat])

    return rhs


def coupled_check_failures(params: DamperParameters, rhs: Rhs) -> list[str]:
    """Names of the balance laws ``rhs`` violates at random states."""
    failures = set()
    C = model_constants(params, "coupled")
    for x in random_states(params):
        xd = rhs(x)
        e0 = energy(x, C)
        power = float(directional(lambda s: energy(s, C), x, xd))
        if abs(power + C.c * x[4] ** 2) > 1e-7 * e0 * params.spin_rate:
            failures.add("energy")
        h = angular_momentum_body(x, C)
        h_dot = directional(lambda s: angular_momentum_body(s, C), x, xd)
        if np.max(np.abs(h_dot + np.cross(x[:3], h))) > 1e-7 * np.linalg.norm(h) * params.spin_rate:
            failures.add("momentum")
        if kinematics_error(rhs, x) > 1e-7:
            failures.add("kinematics")
    return sorted(failures)


@pytest.mark.parametrize("iz", [None, 2.3])
def test_coupled_rhs_is_the_vector_form(iz: float | None) -> None:
    params = lively(inertia_transverse_z=iz) if iz else lively()
    reference = coupled_variant(params)
    for x in random_states(params):
        got = coupled_rhs(0.0, x, params)
        np.testing.assert_allclose(got, reference(x), rtol=1e-11, atol=1e-12)
        acc = np.linalg.solve(coupled_mass_matrix(x, params), coupled_forcing(x, params))
        np.testing.assert_allclose(got[[0, 1, 2, 4]], acc, rtol=1e-11, atol=1e-12)
    assert coupled_check_failures(params, lambda x: coupled_rhs(0.0, x, params)) == []


@pytest.mark.parametrize("term", COUPLED_TERMS)
def test_coupled_checks_catch_every_flipped_term(term: str) -> None:
    params = lively(inertia_transverse_z=2.3)
    assert coupled_check_failures(params, coupled_variant(params, flip=term)) != []


def test_coupled_torque_does_work_and_changes_momentum() -> None:
    params = lively(inertia_transverse_z=2.3)
    C = model_constants(params, "coupled")
    torque = np.array([0.4, -0.3, 0.2])
    for x in random_states(params, 3):
        xd = coupled_rhs(0.0, x, params, torque)
        power = float(directional(lambda s: energy(s, C), x, xd))
        assert power == pytest.approx(-C.c * x[4] ** 2 + torque @ x[:3], rel=1e-7, abs=1e-9)
        h = angular_momentum_body(x, C)
        h_dot = directional(lambda s: angular_momentum_body(s, C), x, xd)
        np.testing.assert_allclose(h_dot + np.cross(x[:3], h), torque, atol=1e-7)


def test_free_mount_uses_the_reduced_mass() -> None:
    pivot = lively()
    free = pivot.replace(mount="free", body_mass=3 * pivot.slider_mass)
    reduced = pivot.replace(
        slider_mass=0.75 * pivot.slider_mass,
        slider_stiffness=pivot.slider_stiffness,
        slider_damping=pivot.slider_damping,
    )
    x = random_states(pivot)[0]
    np.testing.assert_allclose(coupled_rhs(0.0, x, free), coupled_rhs(0.0, x, reduced), rtol=1e-13)


def test_nutation_angle_of_a_steady_spin_and_a_tilted_h() -> None:
    params = lively()
    x = np.array([params.spin_rate, 0.0, 0.0, 0.0, 0.0, 0, 0, 0, 1.0])
    assert nutation_angle(x, params, "coupled") == 0.0
    x[2] = 0.5
    h = angular_momentum_body(x, params, "coupled")
    assert nutation_angle(x, params, "coupled") == pytest.approx(math.atan2(h[2], h[0]))


# ---------------------------------------------------------------------------------
# Long-run invariants of the coupled model (model, not integrator: scipy's DOP853)


def _long_run(params: DamperParameters, periods: int) -> tuple[np.ndarray, np.ndarray, float]:
    C = model_constants(params, "coupled")
    kernel = derivative_kernel("coupled")

    def rhs(t: float, x: np.ndarray) -> list[float]:
        d = list(kernel(x[:9].tolist(), C, 0.0, 0.0, 0.0))
        d.append(C.c * x[4] ** 2)  # dissipated energy, integrated alongside
        return d

    omega = abs(params.nutation_frequency)
    duration = periods * 2 * math.pi / omega
    x0 = [params.spin_rate, 0.5, 0.3, 0.01, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    sol = solve_ivp(
        rhs,
        (0, duration),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        t_eval=np.linspace(0, duration, 2001),
    )
    assert sol.success
    return sol.t, sol.y.T, duration


@pytest.mark.slow
def test_coupled_invariants_over_1000_nutation_periods_undamped() -> None:
    params = lively(inertia_transverse_z=2.3).replace(slider_damping=0.0)
    C = model_constants(params, "coupled")
    _, states, _ = _long_run(params, 1000)
    e = np.array([energy(x[:9], C) for x in states])
    h_inertial = np.array([rotate(x[5:9], angular_momentum_body(x[:9], C)) for x in states])
    assert np.ptp(e) / e[0] < 1e-9
    assert np.max(np.abs(h_inertial - h_inertial[0])) / np.linalg.norm(h_inertial[0]) < 1e-9
    # Still nutating at the end: the slider keeps exchanging energy with the body.
    assert np.ptp(states[-200:, 3]) > 1e-3


@pytest.mark.slow
def test_coupled_invariants_over_1000_nutation_periods_damped() -> None:
    base = lively(inertia_transverse_z=2.3)
    params = base.replace(slider_damping=0.05 * base.slider_damping)
    C = model_constants(params, "coupled")
    _, states, _ = _long_run(params, 1000)
    e = np.array([energy(x[:9], C) for x in states])
    dissipated = states[:, 9]
    h_inertial = np.array([rotate(x[5:9], angular_momentum_body(x[:9], C)) for x in states])
    assert np.max(np.abs(h_inertial - h_inertial[0])) / np.linalg.norm(h_inertial[0]) < 1e-9
    assert np.all(np.diff(e) <= 1e-11 * e[0])  # never rises
    # ... and really falls: most of the energy above the pure spin about x with the
    # same |H| (the minimum for a major-axis spinner) is gone.
    excess = e[0] - np.linalg.norm(h_inertial[0]) ** 2 / (2 * C.ix)
    assert e[0] - e[-1] > 0.5 * excess
    # dE/dt = -c y'^2, integrated: E(t) + D(t) = E(0).
    np.testing.assert_allclose(e + dissipated, e[0], rtol=1e-9)
