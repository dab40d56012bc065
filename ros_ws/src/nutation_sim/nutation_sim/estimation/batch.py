"""Batch fit of the nutation decay: matrix pencil seed, nonlinear least squares.

Steps of :func:`fit_decay`:

1. Form z = q + i k r (k from the inertia for elliptic motion, see ``lateral``),
   optionally dropping the slider's fast transient (``skip_transient``) and keeping a
   time window.
2. Seed the poles with a matrix pencil of order 1 (or 2, nutation plus the slider
   mode) on the first gap-free stretch, block-averaged when it is long.
3. Refine all parameters by nonlinear least squares (scipy.optimize.least_squares,
   analytic Jacobian) on the exact, possibly irregular, sample times: non-uniform
   sampling and gaps need no resampling. The window grows by doubling from the
   seed's stretch to the whole record so that a long record cannot wrap the phase
   of an imprecise seed frequency.
4. Covariance (J^T J)^-1 s^2, s^2 the per-axis noise variance: given, or
   RSS / (2N - p) from the residuals.
5. Detect the nutation against the noise (``detection``), then classify.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike

from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.estimation.detection import (
    DEFAULT_FALSE_ALARM,
    detection_statistic,
    detection_threshold,
)
from nutation_sim.estimation.lateral import as_samples, lateral_signal
from nutation_sim.estimation.pencil import seed_poles
from nutation_sim.estimation.result import DecayFit, build_fit

METHOD = "matrix_pencil+nls"
MIN_SAMPLES_PER_MODE = 8
MAX_EXPONENT = 700.0  # keep exp() finite while the optimiser explores


def _model(theta: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum of modes and the per-mode exponentials exp((alpha + i omega) tau)."""
    p = theta.reshape(-1, 4)
    s = p[:, 2] + 1j * p[:, 3]
    expo = s[np.newaxis, :] * tau[:, np.newaxis]
    expo = np.minimum(expo.real, MAX_EXPONENT) + 1j * expo.imag
    e = np.exp(expo)
    b = p[:, 0] + 1j * p[:, 1]
    return e @ b, e


def _residuals(theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: float) -> np.ndarray:
    m, _ = _model(theta, tau)
    d = z - m
    return np.concatenate((d.real, d.imag / k))


def _jacobian(theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: float) -> np.ndarray:
    p = theta.reshape(-1, 4)
    _, e = _model(theta, tau)
    b = p[:, 0] + 1j * p[:, 1]
    n, modes = e.shape
    dm = np.empty((n, 4 * modes), dtype=complex)
    dm[:, 0::4] = e
    dm[:, 1::4] = 1j * e
    dm[:, 2::4] = tau[:, np.newaxis] * e * b[np.newaxis, :]
    dm[:, 3::4] = 1j * dm[:, 2::4]
    return -np.concatenate((dm.real, dm.imag / k), axis=0)


def refine(
    theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: float
) -> tuple[np.ndarray, np.ndarray]:
    result = scipy.optimize.least_squares(
        _residuals,
        theta,
        jac=_jacobian,
        args=(tau, z, k),
        method="lm",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    if not np.all(np.isfinite(result.x)):
        raise EstimationError(f"the least-squares refinement failed: {result.message}")
    return np.asarray(result.x, dtype=float), np.asarray(result.jac, dtype=float)


def _select_nutation(theta: np.ndarray, nutation_hint: float | None) -> int:
    p = theta.reshape(-1, 4)
    if p.shape[0] == 1:
        return 0
    if nutation_hint is not None:
        return int(np.argmin(np.abs(p[:, 3] - nutation_hint)))
    # The slider mode is the fast-decaying one: nutation is the slowest decay.
    return int(np.argmax(p[:, 2]))


@dataclass(frozen=True)
class Solution:
    """A converged least-squares fit of ``modes`` damped exponentials.

    theta holds (Re b, Im b, alpha, omega) per mode, b the amplitude at tau = 0;
    cov is its covariance (J^T J)^-1 s^2 with s^2 = noise_var, the per-axis noise
    variance (given, or RSS / (2N - p)); rss and total are the residual and total
    sums of squares of the real components (Im scaled by 1/k).
    """

    theta: np.ndarray
    cov: np.ndarray
    tau: np.ndarray
    rss: float
    total: float
    noise_var: float


def solve(
    t: np.ndarray, z: np.ndarray, k: float, *, modes: int, noise_var: float | None
) -> Solution:
    """Pencil seed and least-squares refinement of z(t) (t strictly increasing)."""
    needed = MIN_SAMPLES_PER_MODE * modes
    s, b, t_seed, t_seed_end = seed_poles(t, z, order=modes)
    t0 = float(t[0])
    tau = t - t0
    # Amplitudes referred to t0 instead of the seed stretch's start.
    b = b * np.exp(s * (t0 - t_seed))
    theta = np.column_stack((b.real, b.imag, s.real, s.imag)).ravel()

    window_end = max(t_seed_end - t0, float(tau[min(tau.size - 1, 2 * needed)]))
    while True:
        n_win = int(np.searchsorted(tau, window_end, side="right"))
        if n_win >= tau.size:
            break
        if n_win > needed:
            theta, _ = refine(theta, tau[:n_win], z[:n_win], k)
        window_end *= 2.0
    theta, jac = refine(theta, tau, z, k)
    return solution_from(theta, jac, tau, z, k, noise_var)


def solution_from(
    theta: np.ndarray,
    jac: np.ndarray,
    tau: np.ndarray,
    z: np.ndarray,
    k: float,
    noise_var: float | None,
) -> Solution:
    """Residual sums, noise variance and covariance of a converged fit."""
    res = _residuals(theta, tau, z, k)
    rss = float(res @ res)
    dof = max(2 * tau.size - theta.size, 1)
    total = float(np.sum(z.real**2 + (z.imag / k) ** 2))
    if noise_var is None:
        # Floored so that noise-free (or all-zero) data still give finite ratios.
        noise_var = max(rss / dof, 1e-24 * total / tau.size, 1e-300)
    # (J^T J)^-1 via the SVD of J, robust to a poorly determined slider mode.
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = sv[0] * 1e-14 if sv.size else 0.0
    inv_sv2 = 1.0 / np.maximum(sv, max(tiny, 1e-300)) ** 2
    cov = (vt.T * inv_sv2) @ vt * noise_var
    return Solution(theta=theta, cov=cov, tau=tau, rss=rss, total=total, noise_var=noise_var)


def fit_decay(
    t: ArrayLike,
    q: ArrayLike,
    r: ArrayLike,
    *,
    inertia: Sequence[float] | None = None,
    skip_transient: float = 0.0,
    modes: int = 1,
    start: float | None = None,
    end: float | None = None,
    noise_std: float | None = None,
    nutation_frequency: float | None = None,
    converge_rel_std: float = 0.1,
    false_alarm: float = DEFAULT_FALSE_ALARM,
) -> DecayFit:
    """Fit z = q + i r ~ b exp((alpha + i Omega) t) to a record of body rates.

    Args:
        t: sample times [s], strictly increasing (irregular spacing and gaps are fine).
        q, r: lateral body rates [rad/s].
        inertia: principal moments (Ix, Iy, Iz) [kg m^2]; with Iy != Iz the rates are
            weighted so that the elliptic motion becomes circular.
        skip_transient: time [s] after the first kept sample to drop (slider transient).
        modes: 1 (nutation only) or 2 (nutation plus the slider mode).
        start, end: keep only samples with start <= t <= end [s].
        noise_std: per-axis rate noise [rad/s]; estimated from the residuals if None.
        nutation_frequency: expected Omega [rad/s]; with ``modes=2`` it picks which
            mode is the nutation (otherwise the slowest-decaying mode is).
        converge_rel_std: CONVERGED when alpha_std / |alpha| is below this.
        false_alarm: false-alarm probability of the NO_NUTATION test.

    Returns:
        A :class:`DecayFit` whose amplitude refers to the first fitted sample.

    Raises:
        EstimationError: malformed input or too few samples.
        ParameterError: a bad option.
    """
    if modes not in (1, 2):
        raise ParameterError(f"modes must be 1 or 2, got {modes!r}")
    if not (math.isfinite(skip_transient) and skip_transient >= 0.0):
        raise ParameterError(f"skip_transient must be >= 0 s, got {skip_transient!r}")
    if noise_std is not None and not (math.isfinite(noise_std) and noise_std > 0.0):
        raise ParameterError(f"noise_std must be finite and > 0, got {noise_std!r}")
    if not converge_rel_std > 0.0:
        raise ParameterError(f"converge_rel_std must be > 0, got {converge_rel_std!r}")
    tt, qq, rr = as_samples(t, q, r)
    keep = np.ones(tt.size, dtype=bool)
    if start is not None:
        keep &= tt >= start
    if end is not None:
        keep &= tt <= end
    if keep.any() and skip_transient > 0.0:
        keep &= tt >= tt[keep][0] + skip_transient
    tt, qq, rr = tt[keep], qq[keep], rr[keep]
    needed = MIN_SAMPLES_PER_MODE * modes
    if tt.size < needed:
        raise EstimationError(
            f"{tt.size} samples left to fit; at least {needed} are needed for {modes} mode(s)"
        )
    z, k = lateral_signal(qq, rr, inertia)
    try:
        sol = solve(tt, z, k, modes=modes, noise_var=None if noise_std is None else noise_std**2)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise EstimationError(f"the fit failed: {exc}") from None
    theta, cov, noise_var, tau = sol.theta, sol.cov, sol.noise_var, sol.tau
    i = _select_nutation(theta, nutation_frequency)
    p = theta.reshape(-1, 4)[i]
    alpha, omega = float(p[2]), float(p[3])
    alpha_var = float(cov[4 * i + 2, 4 * i + 2])
    omega_var = float(cov[4 * i + 3, 4 * i + 3])
    stat = detection_statistic(sol.total, sol.rss, noise_var)
    return build_fit(
        method=METHOD,
        alpha=alpha,
        alpha_std=math.sqrt(alpha_var) if alpha_var >= 0.0 else math.inf,
        nutation_frequency=omega,
        nutation_frequency_std=math.sqrt(omega_var) if omega_var >= 0.0 else math.inf,
        amplitude=float(math.hypot(p[0], p[1])),
        samples=int(tau.size),
        time=float(tt[0]),
        noise_std=math.sqrt(noise_var),
        detection_statistic=stat,
        detection_threshold=detection_threshold(tau.size, false_alarm=false_alarm, modes=modes),
        converge_rel_std=converge_rel_std,
    )
