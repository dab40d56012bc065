"""Predictions for a minor-axis spinner (the stack before separation, sigma < 1).

The reference is an independent linearisation written here from the equations of
motion, not from the code under test: the paper's four equations, and the coupled
body-plus-point-mass model from its angular momentum H = I w + m rho x (rho' + w x rho)
(dH/dt + w x H = 0) and the rail equation, each differentiated numerically about the
steady spin by the complex step (exact to round-off, no step-size error), with the
eigenvalues from numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from nutation_sim.core import DamperParameters, predict
from nutation_sim.core.params import Model

LN10 = math.log(10.0)
STEP = 1e-30  # complex step [state units]
SIGMAS = (0.3, 0.6, 0.9)
MOUNTS = ("pivot", "free")
BODY_MASS = 20.0  # [kg], hub mass of the free-floating points
Rhs = Callable[[np.ndarray], np.ndarray]


def stack_point(sigma: float, mount: str) -> DamperParameters:
    """The spin-table satellite's slider (mu = 1.35e-2, omega_n/p = 1.1, lambda = 0.5,
    p = 3 cps) on a body of inertia ratio ``sigma``."""
    return DamperParameters.from_groups(
        spin_rate=6.0 * math.pi,
        inertia_ratio=sigma,
        mass_ratio=1.35e-2,
        frequency_ratio=1.1,
        damping_ratio=0.5,
        inertia_transverse=0.4,
        slider_offset=0.15,
        mount=mount,  # type: ignore[arg-type]
        body_mass=BODY_MASS if mount == "free" else None,
    )


def _mass(params: DamperParameters) -> float:
    m = params.slider_mass
    if params.mount == "free":
        assert params.body_mass is not None
        return m * params.body_mass / (m + params.body_mass)
    return m


def paper_rhs(params: DamperParameters) -> Rhs:
    """The paper's equations for x = (q, r, y, y') at fixed p, r' substituted."""
    p, ix, iy = params.spin_rate, params.inertia_spin, params.inertia_transverse
    m, a, k, c = _mass(params), params.slider_offset, params.slider_stiffness, params.slider_damping
    big_omega = p * (ix - iy) / iy

    def f(x: np.ndarray) -> np.ndarray:
        q, r, y, yd = x
        qd = -big_omega * r
        rd = big_omega * q + (c * a * yd + k * a * y) / iy
        ydd = -(c / m) * yd + (r * r + p * p - k / m) * y - a * p * q - a * rd
        return np.array([qd, rd, yd, ydd])

    return f


def coupled_rhs(params: DamperParameters) -> Rhs:
    """Body plus point mass on a rail, from H and the rail equation, at fixed p.

    H = I w + m yd (rho x j) + m (|rho|^2 w - (rho . w) rho), rho = (a, y, 0);
    its time derivative is linear in (w', y''); with the rail equation
    m (y'' + [2 w x rho' + w' x rho + w x (w x rho)] . j) = -K y - c y' the four
    unknowns follow from one 4x4 solve.
    """
    p = params.spin_rate
    inertia = np.diag([params.inertia_spin, params.inertia_transverse, params.iz])
    m, a, k, c = _mass(params), params.slider_offset, params.slider_stiffness, params.slider_damping
    j = np.array([0.0, 1.0, 0.0])

    def f(x: np.ndarray) -> np.ndarray:
        q, r, y, yd = x
        w = np.array([p + 0.0 * q, q, r])
        rho = np.array([a + 0.0 * y, y, 0.0 * y])
        rho_d = yd * j
        rxj = np.cross(rho, j)
        h = inertia @ w + m * yd * rxj + m * (rho @ rho * w - (rho @ w) * rho)
        # dH/dt = D w' + e y'' + g
        d = inertia + m * (rho @ rho * np.eye(3) - np.outer(rho, rho))
        e = m * rxj
        g = m * (2.0 * (rho @ rho_d) * w - (rho_d @ w) * rho - (rho @ w) * rho_d)
        # rail: m (y'' + (w' x rho) . j) + m (2 w x rho' + w x (w x rho)) . j = -K y - c yd
        # (w' x rho) . j = w' . (rho x j)
        rail_rest = m * (np.cross(w, 2.0 * rho_d) + np.cross(w, np.cross(w, rho))) @ j
        matrix = np.zeros((4, 4), dtype=x.dtype)
        matrix[:3, :3] = d
        matrix[:3, 3] = e
        matrix[3, :3] = m * rxj
        matrix[3, 3] = m
        rhs = np.concatenate([-(g + np.cross(w, h)), [-k * y - c * yd - rail_rest]])
        sol = np.linalg.solve(matrix, rhs)
        return np.array([sol[1], sol[2], yd, sol[3]])

    return f


def jacobian_eigenvalues(rhs: Rhs) -> np.ndarray:
    """Eigenvalues of d rhs/dx at x = 0 (steady spin), complex-step Jacobian."""
    jac = np.empty((4, 4))
    for col in range(4):
        x = np.zeros(4, dtype=np.complex128)
        x[col] = 1j * STEP
        jac[:, col] = rhs(x).imag / STEP
    return np.linalg.eigvals(jac)


def growing_root(eigenvalues: np.ndarray) -> complex:
    """The oscillatory eigenvalue with positive imaginary part that grows fastest."""
    upper = eigenvalues[eigenvalues.imag > 1e-6]
    return complex(upper[np.argmax(upper.real)])


def paper_half_f(params: DamperParameters) -> float:
    """The paper's F/2 written out from its text [1/s] (with m_eff for a free mount)."""
    s1 = params.inertia_ratio - 1.0
    mu = _mass(params) * params.slider_offset**2 / params.inertia_transverse
    w = math.sqrt(params.slider_stiffness / _mass(params))
    lam = params.slider_damping / (2.0 * math.sqrt(params.slider_stiffness * _mass(params)))
    f = w / params.spin_rate
    num = mu * lam * w * params.inertia_ratio * s1 * (1.0 + s1**2)
    return num / ((f**2 - 1.0 - s1**2) ** 2 + 4.0 * lam**2 * f**2 * s1**2)


@pytest.mark.parametrize("model", ["paper", "coupled"])
@pytest.mark.parametrize("mount", MOUNTS)
@pytest.mark.parametrize("sigma", SIGMAS)
def test_stack_point_equals_independent_linearisation(
    sigma: float, mount: str, model: Model
) -> None:
    params = stack_point(sigma, mount)
    rhs = paper_rhs(params) if model == "paper" else coupled_rhs(params)
    reference = jacobian_eigenvalues(rhs)
    pred = predict(params, model, 0.1)
    for root in pred.roots:
        assert np.min(np.abs(reference - root)) < 1e-9
    alpha = growing_root(reference)
    assert alpha.real > 0.0
    assert pred.regime == "growth" and not pred.stable and pred.t_hat is None
    assert pred.nutation_root is not None
    assert abs(pred.nutation_root - alpha) < 1e-9
    assert pred.growth_rate == pytest.approx(alpha.real, abs=1e-9)
    assert pred.t_grow == pytest.approx(LN10 / alpha.real, rel=1e-9)
    assert pred.doubling_time == pytest.approx(math.log(2.0) / alpha.real, rel=1e-9)
    half_f = paper_half_f(params)
    assert half_f < 0.0
    assert pred.damping_factor_approx == pytest.approx(half_f, rel=1e-12)
    assert pred.t_grow_approx == pytest.approx(LN10 / -half_f, rel=1e-12)


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_the_linearisation_checks_itself_on_a_decaying_point(model: Model) -> None:
    """The same reference at sigma = 1.2 reproduces the decaying root (the test's own
    equations are not built to agree only with growth)."""
    params = stack_point(1.2, "pivot")
    rhs = paper_rhs(params) if model == "paper" else coupled_rhs(params)
    reference = jacobian_eigenvalues(rhs)
    pred = predict(params, model)
    assert pred.regime == "decay" and pred.t_grow is None and pred.growth_rate is None
    for root in pred.roots:
        assert np.min(np.abs(reference - root)) < 1e-9


def test_f2_changes_sign_with_sigma_minus_one() -> None:
    values = [predict(stack_point(s, "pivot")).damping_factor_approx for s in (0.9, 1.0, 1.1)]
    assert values[0] is not None and values[2] is not None
    assert values[0] < 0.0 < values[2]
    assert values[1] == 0.0


def test_sigma_one_is_reported_as_not_driven() -> None:
    params = stack_point(1.0, "pivot")
    pred = predict(params, "paper", 0.1)
    assert pred.regime == "not_driven"
    assert pred.nutation_root is None
    assert pred.t_hat is None and pred.t_grow is None and pred.doubling_time is None
    assert pred.t_hat_approx is None and pred.t_grow_approx is None
    assert pred.y_max_approx is None
    data = pred.to_dict()
    assert data["regime"] == "not_driven" and "not driven" in data["regime_note"]
    fields = pred.to_message_fields()
    assert fields["regime"] == 2 and fields["has_t_grow"] is False
    assert all(math.isfinite(v) for v in fields["roots_real"])
    # The coupled model at sigma = 1 is a slightly minor-axis body once the slider's
    # m a^2 joins Iy: it grows, slowly.
    coupled = predict(params, "coupled")
    assert coupled.regime == "growth" and coupled.t_grow is not None
    faster = predict(stack_point(0.8, "pivot"), "coupled").t_grow
    assert faster is not None and coupled.t_grow > 3.0 * faster
