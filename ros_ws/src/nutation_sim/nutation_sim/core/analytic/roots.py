"""The linearised equations' state matrices and roots, vectorised over groups.

For the paper's model, linearised about steady spin with r^2 neglected, the
characteristic function is

    Delta(s) = s^4 + 2 lambda w (1 + mu) s^3 + (w^2 (1 + mu) - p^2 + Omega^2) s^2
             + 2 lambda w (Omega^2 - Omega p mu) s + Omega^2 (w^2 - p^2) - Omega p mu w^2

(w = omega_n, K a^2/Iy = mu w^2), which factors as
(s^2 + Omega^2) D(s) + mu (2 lambda w s + w^2)(s^2 - Omega p), D = s^2 + 2 lambda w s + w^2 - p^2.
Its nutation pair alpha +- i beta (beta nearest Omega) gives t_hat = ln(10)/|alpha|.

The coupled model linearises to the same r and slider equations; only the q equation
differs: (1 + mu) q' = -(sigma - Iz/Iy - mu) p r + 2 mu p y'/a (the slider adds m a^2
to the transverse inertia, and its Coriolis force a moment about y). Its roots are the
eigenvalues of that 4x4 matrix, written analytically in :func:`state_matrix`.

Everything here broadcasts over numpy arrays: the roots of many parameter points come
from one stacked ``np.linalg.eigvals`` call. Units: rates rad/s, times s, roots 1/s
(real part) and rad/s (imaginary part).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.core.analytic.groups import LN10, ComplexArray, DynamicGroups, FloatArray

__all__ = [
    "damping_times",
    "growth_times",
    "linear_roots",
    "nutation_roots",
    "quartic_coefficients",
    "reference_frequency",
    "roots_and_nutation",
    "state_matrix",
]


def quartic_coefficients(groups: DynamicGroups) -> FloatArray:
    """Coefficients [1, c3, c2, c1, c0] of the paper's Delta(s) over the groups'
    broadcast shape, shape (..., 5).

    The paper's quartic whatever ``groups.model`` (``iz_ratio`` does not enter it).
    Returns: c3 [1/s], c2 [1/s^2], c1 [1/s^3], c0 [1/s^4] after the leading 1.
    """
    p, sigma, mu, f, lam, _ = groups.broadcast()
    w = f * p
    omega = p * (sigma - 1.0)
    out = np.empty((*p.shape, 5))
    out[..., 0] = 1.0
    out[..., 1] = 2.0 * lam * w * (1.0 + mu)
    out[..., 2] = w**2 * (1.0 + mu) - p**2 + omega**2
    out[..., 3] = 2.0 * lam * w * (omega**2 - omega * p * mu)
    out[..., 4] = omega**2 * (w**2 - p**2) - omega * p * mu * w**2
    return out


def _polish(coeffs: FloatArray, roots: ComplexArray, iterations: int = 2) -> ComplexArray:
    # Newton on Delta from the eigenvalue estimates: eigvals of a companion matrix
    # are backward-stable, but small decay rates (mu ~ 1e-3) gain a few digits here.
    c = coeffs[..., None, :].astype(np.complex128)
    s = roots.copy()
    for _ in range(iterations):
        value = (((c[..., 0] * s + c[..., 1]) * s + c[..., 2]) * s + c[..., 3]) * s + c[..., 4]
        slope = ((4.0 * c[..., 0] * s + 3.0 * c[..., 1]) * s + 2.0 * c[..., 2]) * s + c[..., 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(slope != 0, value / slope, 0.0)
        # Near a repeated root Newton is ill-conditioned: keep only small corrections.
        small = np.abs(step) < 1e-6 * (1.0 + np.abs(s))
        s = np.where(small, s - step, s)
    out: ComplexArray = s
    return out


def _quartic_roots(groups: DynamicGroups) -> ComplexArray:
    coeffs = quartic_coefficients(groups)
    companion = np.zeros((*coeffs.shape[:-1], 4, 4))
    companion[..., 0, :] = -coeffs[..., 1:]
    companion[..., 1, 0] = 1.0
    companion[..., 2, 1] = 1.0
    companion[..., 3, 2] = 1.0
    roots = np.linalg.eigvals(companion).astype(np.complex128)
    roots = _polish(coeffs, roots)
    out: ComplexArray = np.sort_complex(roots)
    return out


def state_matrix(groups: DynamicGroups) -> FloatArray:
    """Linearised state matrices A, x' = A x, for x = (q, r, eta, eta'), eta = y/a.

    Shape (..., 4, 4) [1/s] over the groups' broadcast shape, for ``groups.model``
    (derived in the module docstring; ``iz_ratio`` enters the coupled model only).
    """
    p, sigma, mu, f, lam, kappa = groups.broadcast()
    w = f * p
    A = np.zeros((*p.shape, 4, 4))
    if groups.model == "paper":
        A[..., 0, 1] = -p * (sigma - 1.0)
        rq, reta, retad = p * (sigma - 1.0), mu * w**2, 2.0 * mu * lam * w
    else:
        A[..., 0, 1] = -(sigma - kappa - mu) * p / (1.0 + mu)
        A[..., 0, 3] = 2.0 * mu * p / (1.0 + mu)
        rq, reta, retad = (sigma - 1.0) * p / kappa, mu * w**2 / kappa, 2.0 * mu * lam * w / kappa
    A[..., 1, 0] = rq
    A[..., 1, 2] = reta
    A[..., 1, 3] = retad
    A[..., 2, 3] = 1.0
    # eta'' = -(w^2 - p^2) eta - 2 lambda w eta' - p q - r'   (r' substituted)
    A[..., 3, 0] = -p - rq
    A[..., 3, 2] = -(w**2 - p**2) - reta
    A[..., 3, 3] = -2.0 * lam * w - retad
    return A


def linear_roots(groups: DynamicGroups) -> ComplexArray:
    """The four roots of ``groups.model``'s linearisation, shape (..., 4)
    [1/s + i rad/s], sorted by real part then imaginary part: the paper's quartic
    (companion matrix, Newton-polished) or the coupled model's eigenvalues."""
    if groups.model == "paper":
        return _quartic_roots(groups)
    out: ComplexArray = np.sort_complex(
        np.linalg.eigvals(state_matrix(groups)).astype(np.complex128)
    )
    return out


def reference_frequency(groups: DynamicGroups) -> FloatArray:
    """The rigid-body nutation frequency the nutation root is looked for near [rad/s]:
    |Omega| = |p (sigma - 1)| for the paper's model, for the coupled model that of the
    body with the slider locked at its neutral point (inertias Ix, Iy + m a^2,
    Iz + m a^2). Exactly 0 where that body is a symmetric top's sphere (paper:
    sigma = 1): the nutation does not turn in the body and the damper is not driven."""
    p, sigma, mu, _, _, kappa = groups.broadcast()
    if groups.model == "paper":
        paper: FloatArray = np.abs(p * (sigma - 1.0))
        return paper
    with np.errstate(invalid="ignore"):
        prod = (sigma - 1.0 - mu) * (sigma - kappa - mu) / ((1.0 + mu) * (kappa + mu))
    out: FloatArray = np.abs(p) * np.sqrt(np.abs(prod))
    return out


def nutation_roots(roots: ArrayLike, reference_frequency: ArrayLike) -> ComplexArray:
    """Pick, per point, the root with positive imaginary part nearest i * reference.

    The distance is measured in the complex plane, |s - i Omega|, not on the
    imaginary axis alone: with a well-damped slider (lambda ~ 0.5) the slider pair's
    imaginary part can cross Omega while its real part is two orders of magnitude
    larger than the nutation root's, and "imaginary part nearest Omega" would then
    pick the slider mode and report a t_hat of a fraction of a second.

    Args:
        roots: shape (..., n) complex roots.
        reference_frequency: shape (...) [rad/s], e.g. Omega.
    Returns: shape (...) complex; nan + nan i where no root has a positive imaginary part.
    """
    r = np.asarray(roots, dtype=np.complex128)
    ref = np.asarray(reference_frequency, dtype=np.float64)[..., None]
    distance = np.where(r.imag > 0.0, np.abs(r - 1j * ref), np.inf)
    index = np.argmin(distance, axis=-1)
    chosen = np.take_along_axis(r, index[..., None], axis=-1)[..., 0]
    found = np.isfinite(np.min(distance, axis=-1))
    out: ComplexArray = np.where(found, chosen, complex(np.nan, np.nan))
    return out


def roots_and_nutation(groups: DynamicGroups) -> tuple[ComplexArray, ComplexArray]:
    """(:func:`linear_roots`, the nutation root of each point) for ``groups``.

    The nutation root is the root with positive imaginary part nearest i Omega (for
    the coupled model, the locked-slider body's nutation frequency; see
    :func:`nutation_roots`); nan + nan i where that frequency is 0 (the damper is not
    driven: the oscillatory roots left are the slider's).
    """
    roots = linear_roots(groups)
    reference = reference_frequency(groups)
    nut = nutation_roots(roots, reference)
    out: ComplexArray = np.where(reference == 0.0, complex(np.nan, np.nan), nut)
    return roots, out


def damping_times(groups: DynamicGroups, *, require_stable: bool = True) -> FloatArray:
    """t_hat = ln(10)/|alpha| of the nutation root over the groups' broadcast shape [s].

    Returns: t_hat [s]; inf where the nutation root does not decay, or (with
    ``require_stable``) where any root has a non-negative real part; nan where no
    oscillatory root exists. No Python loop over points.
    """
    roots, nut = roots_and_nutation(groups)
    alpha = nut.real
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hat = np.where(alpha < 0.0, LN10 / np.abs(alpha), np.inf)
    if require_stable:
        unstable = np.any(roots.real >= 0.0, axis=-1)
        t_hat = np.where(unstable, np.inf, t_hat)
    out: FloatArray = np.where(np.isnan(alpha), np.nan, t_hat)
    return out


def growth_times(groups: DynamicGroups) -> FloatArray:
    """t_grow = ln(10)/alpha of a growing nutation root over the groups' broadcast
    shape [s]: the time for the lateral rates to grow tenfold (a minor-axis spinner,
    sigma < 1, with an energy-dissipating damper).

    Returns: t_grow [s]; inf where the nutation root does not grow; nan where no
    oscillatory root exists or the damper is not driven (reference frequency 0).
    """
    _, nut = roots_and_nutation(groups)
    alpha = nut.real
    with np.errstate(divide="ignore", invalid="ignore"):
        t_grow = np.where(alpha > 0.0, LN10 / alpha, np.inf)
    out: FloatArray = np.where(np.isnan(alpha), np.nan, t_grow)
    return out
