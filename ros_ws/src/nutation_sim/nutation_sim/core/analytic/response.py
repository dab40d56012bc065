"""The exact linear response to a lateral rate, and the spin-axis offset it leaves.

Units: times s, rates rad/s, slider displacement m, angles rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.core.analytic.design import linear_state_matrix, roots_of
from nutation_sim.core.analytic.groups import ComplexArray, FloatArray, dynamic_groups
from nutation_sim.core.analytic.roots import quartic_coefficients
from nutation_sim.core.models import angular_momentum_body, model_constants
from nutation_sim.core.params import DamperParameters, check_model

__all__ = [
    "LinearResponse",
    "final_offset_angle",
    "linear_response",
    "spin_axis_final_offset_linear",
]


@dataclass(frozen=True)
class LinearResponse:
    """Exact linear response to r(0) = r0 (everything else zero).

    Attributes:
        t: times [s]; q, r: body rates [rad/s]; y: slider displacement [m];
        method: 'residues' or 'expm' (fallback for (nearly) repeated roots).
    """

    t: FloatArray
    q: FloatArray
    r: FloatArray
    y: FloatArray
    method: str


def _repeated(roots: ComplexArray, tol: float = 1e-7) -> bool:
    scale = max(1.0, float(np.max(np.abs(roots))))
    gaps = np.abs(roots[:, None] - roots[None, :])
    np.fill_diagonal(gaps, np.inf)
    return bool(np.min(gaps) < tol * scale)


def _paper_residues(
    params: DamperParameters, times: FloatArray, r0: float, roots: ComplexArray
) -> LinearResponse:
    """The paper's transforms summed over their residues at the (simple) ``roots``."""
    g = dynamic_groups(params, "paper")
    p, w, mu, lam = g.spin_rate, g.omega_n, g.mass_ratio, g.damping_ratio
    omega = g.nutation_frequency
    coeffs = quartic_coefficients(g)
    s = roots
    d_delta = ((4.0 * s + 3.0 * coeffs[1]) * s + 2.0 * coeffs[2]) * s + coeffs[3]
    numer = s**2 + 2.0 * lam * w * (1.0 + mu) * s + w**2 * (1.0 + mu) - p**2
    expo = np.exp(np.multiply.outer(times, s))
    q = r0 * (expo @ (-omega * numer / d_delta)).real
    r = r0 * (expo @ (s * numer / d_delta)).real
    y = r0 * (expo @ (g.slider_offset * (omega**2 + p * omega) / d_delta)).real
    return LinearResponse(times, q, r, y, "residues")


def linear_response(
    params: DamperParameters, t: ArrayLike, initial_r: float, model: str = "paper"
) -> LinearResponse:
    """q(t), r(t), y(t) of the linearised ``model`` after r(0) = r0.

    "paper": residues of the paper's transforms,
    q*/r0 = -Omega N(s)/Delta, r*/r0 = s N(s)/Delta, y*/r0 = a (Omega^2 + p Omega)/Delta,
    N(s) = s^2 + 2 lambda w (1 + mu) s + w^2 (1 + mu) - p^2, i.e. sum over the roots
    s_k of num(s_k)/Delta'(s_k) exp(s_k t). "coupled": eigenvector expansion of its
    linear matrix. When two roots (nearly) coincide the residue form is singular;
    the response then comes from the matrix exponential instead (exact for any root
    structure) and ``method`` says so.

    Args:
        params: the parameters.
        t: times [s].
        initial_r: r0 [rad/s].
        model: 'paper' or 'coupled'.
    """
    checked = check_model(model)
    times = np.asarray(t, dtype=np.float64)
    r0 = float(initial_r)
    roots, _ = roots_of(params, checked)
    A = linear_state_matrix(params, checked)
    x0 = np.array([0.0, r0, 0.0, 0.0])
    if _repeated(roots):
        from scipy.linalg import expm

        flat = times.reshape(-1)
        states = np.array([expm(A * tk) @ x0 for tk in flat]).reshape(*times.shape, 4)
        return LinearResponse(times, states[..., 0], states[..., 1], states[..., 2], "expm")
    if checked == "paper":
        return _paper_residues(params, times, r0, roots)
    values, vectors = np.linalg.eig(A)
    coeff = np.linalg.solve(vectors, x0.astype(np.complex128))
    expo = np.exp(np.multiply.outer(times, values))
    states = (expo * coeff) @ vectors.T
    return LinearResponse(
        times, states[..., 0].real, states[..., 1].real, states[..., 2].real, "residues"
    )


def spin_axis_final_offset_linear(params: DamperParameters, initial_r: float) -> float:
    """|delta(inf)| from the paper's linear transforms [rad].

    With phi = p t, theta' + i psi' = (q + i r) e^{i p t}, so
    delta(inf) = q*(-i p) + i r*(-i p) exactly (to linear order) when every root decays.
    """
    g = dynamic_groups(params, "paper")
    p, w, mu, lam, omega = (
        g.spin_rate,
        g.omega_n,
        g.mass_ratio,
        g.damping_ratio,
        g.nutation_frequency,
    )
    s = -1j * p
    coeffs = quartic_coefficients(g)
    delta = np.polyval(coeffs, s)
    numer = s**2 + 2.0 * lam * w * (1.0 + mu) * s + w**2 * (1.0 + mu) - p**2
    return float(abs(initial_r * (-omega * numer + 1j * s * numer) / delta))


def final_offset_angle(params: DamperParameters, initial_r: float, model: str = "coupled") -> float:
    """Angle between body x and H at the start, w = (p, 0, r0), slider at rest [rad].

    When the nutation has died out body x lies along H, which is fixed in inertial
    space for the coupled model: this is then the exact final spin-axis offset.
    """
    C = model_constants(params, model)
    x0 = [params.spin_rate, 0.0, float(initial_r), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    h = angular_momentum_body(x0, C)
    return math.atan2(math.hypot(h[1], h[2]), h[0])
