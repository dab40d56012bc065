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
MODE_PARAMS = 4  # per extra mode: Re b, Im b, alpha, omega
BIAS_PARAMS = 2  # a constant offset c = c_q + i k c_r of z (the gyro bias), last in theta
CONSISTENCY_CHI2 = 6.63  # 99 % point of chi-square(1), see _consistency
NOISE_REJECT_SIGMAS = 4.0  # see noise_misfit


# Evaluations of the least-squares refinement before it stops where it is. A well-posed
# fit converges in tens (5 to 50 measured on the estimator node's start-up buffers of
# 48 to 200 samples); an ill-posed one (32 samples over a sixth of a nutation period,
# with the offset) ran to scipy's default of 800 without converging, 250 ms each, and
# blocked a node's executor for as long.
MAX_REFINE_EVALUATIONS = 100


def nutation_params(elliptic: bool) -> int:
    """Parameters of the nutation block: (Re w1, Im w1, [Re w2, Im w2,] alpha, Omega)."""
    return 6 if elliptic else 4


def bias_params(bias: bool) -> int:
    """Parameters of the bias block (Re c, Im c), at the end of theta: 2 or 0."""
    return BIAS_PARAMS if bias else 0


def extra_modes(theta: np.ndarray, elliptic: bool, bias: bool) -> np.ndarray:
    """The extra modes' rows (Re b, Im b, alpha, omega) of theta, a view."""
    m_nut = nutation_params(elliptic)
    return theta[m_nut : theta.size - bias_params(bias)].reshape(-1, MODE_PARAMS)


def _cexp(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.exp(np.minimum(x.real, MAX_EXPONENT) + 1j * x.imag)
    return out


def _cexp1(x: complex) -> complex:
    return complex(np.exp(complex(min(x.real, MAX_EXPONENT), x.imag)))


def _model(
    theta: np.ndarray, tau: np.ndarray, elliptic: bool, bias: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Model z(tau), exp((alpha + i Omega) tau), its conjugate (elliptic) and the extra
    modes' exponentials exp(s_k tau); with ``bias`` plus the constant c."""
    m_nut = nutation_params(elliptic)
    alpha, omega = theta[m_nut - 2], theta[m_nut - 1]
    e1 = _cexp((alpha + 1j * omega) * tau)
    m = (theta[0] + 1j * theta[1]) * e1
    e2 = None
    if elliptic:
        e2 = e1.conj()  # exp((alpha - i Omega) tau): the counter-rotating phasor
        m = m + (theta[2] + 1j * theta[3]) * e2
    p = extra_modes(theta, elliptic, bias)
    ex = _cexp((p[:, 2] + 1j * p[:, 3])[np.newaxis, :] * tau[:, np.newaxis])
    if p.shape[0]:
        m = m + ex @ (p[:, 0] + 1j * p[:, 1])
    if bias:
        m = m + complex(theta[-2], theta[-1])
    return m, e1, e2, ex


def _residuals(
    theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: float, elliptic: bool, bias: bool = False
) -> np.ndarray:
    m, *_ = _model(theta, tau, elliptic, bias)
    d = z - m
    return np.concatenate((d.real, d.imag / k))


def _jacobian(
    theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: float, elliptic: bool, bias: bool = False
) -> np.ndarray:
    m_nut = nutation_params(elliptic)
    _, e1, e2, ex = _model(theta, tau, elliptic, bias)
    dm = np.empty((tau.size, theta.size), dtype=complex)
    u = (theta[0] + 1j * theta[1]) * e1
    dm[:, 0] = e1
    dm[:, 1] = 1j * e1
    if e2 is not None:
        v = (theta[2] + 1j * theta[3]) * e2
        dm[:, 2] = e2
        dm[:, 3] = 1j * e2
        dm[:, 4] = tau * (u + v)
        dm[:, 5] = 1j * tau * (u - v)
    else:
        dm[:, 2] = tau * u
        dm[:, 3] = 1j * tau * u
    p = extra_modes(theta, elliptic, bias)
    b = p[:, 0] + 1j * p[:, 1]
    nb = bias_params(bias)
    if bias:
        dm[:, -2] = 1.0
        dm[:, -1] = 1j
    dx = dm[:, m_nut : theta.size - nb]
    dx[:, 0::4] = ex
    dx[:, 1::4] = 1j * ex
    dx[:, 2::4] = tau[:, np.newaxis] * ex * b[np.newaxis, :]
    dx[:, 3::4] = 1j * dx[:, 2::4]
    return -np.concatenate((dm.real, dm.imag / k), axis=0)


def load_solvers() -> None:
    """Import the batch fit's solvers (scipy.optimize, scipy.linalg) now, for a caller
    that must not stall on its first fit: their import takes longer than a node start,
    so :func:`fit_decay` otherwise pays it on first use."""
    import scipy.linalg
    import scipy.optimize  # noqa: F401


def refine(
    theta: np.ndarray,
    tau: np.ndarray,
    z: np.ndarray,
    k: float,
    elliptic: bool = True,
    bias: bool = False,
) -> np.ndarray:
    """Least-squares refinement of ``theta`` (layout of :class:`Solution`)."""
    import scipy.optimize  # on first use: its import takes longer than a node start

    result = scipy.optimize.least_squares(
        _residuals,
        theta,
        jac=_jacobian,
        args=(tau, z, k, elliptic, bias),
        method="lm",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=MAX_REFINE_EVALUATIONS,
    )
    if not np.all(np.isfinite(result.x)):
        raise EstimationError(f"the least-squares refinement failed: {result.message}")
    return normalised(np.asarray(result.x, dtype=float), elliptic)


def normalised(theta: np.ndarray, elliptic: bool) -> np.ndarray:
    """The same model with w1 the larger phasor: Omega is the dominant rotation.

    w1 exp((alpha + i Omega) t) + w2 exp((alpha - i Omega) t) is unchanged by swapping
    w1 and w2 and negating Omega.
    """
    if not elliptic or math.hypot(theta[0], theta[1]) >= math.hypot(theta[2], theta[3]):
        return theta
    out: np.ndarray = theta.copy()
    out[0:2], out[2:4], out[5] = theta[2:4], theta[0:2], -theta[5]
    return out


def linear_amplitudes(
    poles: np.ndarray,
    tau: np.ndarray,
    z: np.ndarray,
    k: float,
    elliptic: bool,
    bias: bool = False,
) -> np.ndarray:
    """theta for fixed poles (nutation first), amplitudes (and bias) by linear least
    squares."""
    m_nut = nutation_params(elliptic)
    nb = bias_params(bias)
    theta = np.zeros(m_nut + MODE_PARAMS * (poles.size - 1) + nb)
    theta[m_nut - 2], theta[m_nut - 1] = poles[0].real, poles[0].imag
    if poles.size > 1:
        p = extra_modes(theta, elliptic, bias)
        p[:, 2], p[:, 3] = poles[1:].real, poles[1:].imag
    jac = -_jacobian(theta, tau, z, k, elliptic, bias)
    lin = [0, 1, 2, 3] if elliptic else [0, 1]
    lin += [m_nut + MODE_PARAMS * j + c for j in range(poles.size - 1) for c in (0, 1)]
    lin += list(range(theta.size - nb, theta.size))
    target = np.concatenate((z.real, z.imag / k))
    amp, *_ = np.linalg.lstsq(jac[:, lin], target, rcond=None)
    theta[lin] = amp
    return theta


def _select_nutation(
    poles: np.ndarray, nutation_hint: float | None, amplitudes: np.ndarray | None = None
) -> int:
    if poles.size == 1:
        return 0
    # Only poles carrying at least 5 % of the largest amplitude (not noise poles).
    big = np.ones(poles.size, dtype=bool)
    if amplitudes is not None and np.max(np.abs(amplitudes)) > 0.0:
        big = np.abs(amplitudes) >= 0.05 * np.max(np.abs(amplitudes))
    if nutation_hint is not None:
        # The ellipse holds both senses of rotation: compare |omega|.
        score = np.abs(np.abs(poles.imag) - abs(nutation_hint))
    else:
        # The slider mode is the fast-decaying one: nutation is the slowest decay.
        score = -poles.real
    return int(np.argmin(np.where(big, score, np.inf)))


def _drop_constant_index(
    s: np.ndarray,
    t: np.ndarray,
    z: np.ndarray,
    k: float,
    elliptic: bool,
    stretch: tuple[float, float],
) -> int:
    """The pole that models the constant offset: of the candidates, the one whose
    removal leaves the least residual on the seed ``stretch`` (first, last time [s])
    once the offset is fitted linearly.

    Neither nearness to s = 0 nor amplitude tells the two apart reliably: a slow
    nutation has a pole near 0 too, and an offset larger than the nutation (a gyro
    bias after the nutation has decayed, e.g. a fit restarted after a gap) is the
    strongest pole. Dropping the nutation would seed the refinement at s ~ 0, where it
    converges to a near-constant pair of phasors standing in for the offset (alpha ~ 0
    with a confident-looking interval).
    """
    inside = (t >= stretch[0]) & (t <= stretch[1])
    tau, zs = t[inside] - stretch[0], z[inside]
    rss = []
    for i in range(s.size):
        theta = linear_amplitudes(np.delete(s, i), tau, zs, k, elliptic, bias=True)
        res = _residuals(theta, tau, zs, k, elliptic, bias=True)
        rss.append(float(res @ res))
    return int(np.argmin(rss))


def _seed(
    t: np.ndarray,
    z: np.ndarray,
    modes: int,
    elliptic: bool,
    nutation_hint: float | None,
    bias: bool = False,
    k: float = 1.0,
) -> tuple[np.ndarray, float]:
    """Seed poles (nutation first) from the pencil, and the seed stretch's end [s].

    An elliptic nutation holds two poles, alpha +- i Omega: with extra modes the pencil
    is one order higher, and the nutation's mirror pole (the one nearest to
    alpha - i Omega) is dropped; the strongest of the rest are the extra modes. With
    ``bias`` the pencil has one more order for the constant (a pole at s = 0), which
    is then dropped (the offset itself is fitted linearly).
    """
    base = modes + 1 if elliptic and modes > 1 else modes
    order = base + (1 if bias else 0)
    s = b = np.empty(0, dtype=complex)
    t_seed_end = float(t[-1])
    for attempt in dict.fromkeys((order, base, modes)):
        try:
            s, b, t_seed_start, t_seed_end = seed_poles(t, z, order=attempt)
        except EstimationError:
            if attempt == modes:
                raise
            continue
        if bias and attempt > modes:
            i = _drop_constant_index(s, t, z, k, elliptic, (t_seed_start, t_seed_end))
            s, b = np.delete(s, i), np.delete(b, i)
        break
    i = _select_nutation(s, nutation_hint, b)
    rest = np.delete(np.arange(s.size), i)
    if rest.size > modes - 1:
        mirror = rest[int(np.argmin(np.abs(s[rest] - np.conj(s[i]))))]
        rest = rest[rest != mirror]
        rest = rest[np.argsort(-np.abs(b[rest]))][: modes - 1]
    return np.concatenate((s[i : i + 1], s[rest])), t_seed_end


@dataclass(frozen=True)
class Solution:
    """A converged least-squares fit: the nutation plus ``modes - 1`` extra modes.

    theta holds the nutation block (Re w1, Im w1, Re w2, Im w2, alpha, Omega) (without
    w2 when not elliptic; w1, w2 the co- and counter-rotating amplitudes at tau = 0,
    |w1| >= |w2|), then (Re b, Im b, alpha, omega) per extra mode, then (with
    ``bias``) the constant offset (Re c, Im c) of z = q + i k r. cov is its
    covariance (J^T J)^-1 s^2 with s^2 = noise_var, the per-axis noise variance
    (given, or RSS / (2N - p)), times ``misfit`` (>= 1, see :func:`misfit_factor`);
    rss and total are the residual and total sums of squares of the real components
    (Im scaled by 1/k).
    """

    theta: np.ndarray
    cov: np.ndarray
    tau: np.ndarray
    rss: float
    total: float
    noise_var: float
    elliptic: bool = True
    misfit: float = 1.0
    bias: bool = False

    @property
    def offset(self) -> complex:
        """The fitted constant offset c of z [rad/s] (0 without ``bias``)."""
        return complex(self.theta[-2], self.theta[-1]) if self.bias else 0j

    @property
    def offset_var(self) -> tuple[float, float]:
        """Variances of Re c and Im c [rad^2/s^2] (0 without ``bias``)."""
        if not self.bias:
            return 0.0, 0.0
        return float(self.cov[-2, -2]), float(self.cov[-1, -1])

    @property
    def i_alpha(self) -> int:
        return nutation_params(self.elliptic) - 2

    @property
    def alpha(self) -> float:
        return float(self.theta[self.i_alpha])

    @property
    def omega(self) -> float:
        return float(self.theta[self.i_alpha + 1])

    @property
    def alpha_var(self) -> float:
        return float(self.cov[self.i_alpha, self.i_alpha])

    @property
    def omega_var(self) -> float:
        return float(self.cov[self.i_alpha + 1, self.i_alpha + 1])

    def amplitude(self, tau: float = 0.0) -> float:
        """Semi-major axis |w1| + |w2| of the (weighted) ellipse at tau [rad/s]."""
        a = math.hypot(self.theta[0], self.theta[1])
        if self.elliptic:
            a += math.hypot(self.theta[2], self.theta[3])
        return a * math.exp(min(self.alpha * tau, MAX_EXPONENT))


def solve(
    t: np.ndarray,
    z: np.ndarray,
    k: float,
    *,
    modes: int,
    noise_var: float | None,
    elliptic: bool = True,
    nutation_hint: float | None = None,
    bias: bool = False,
) -> Solution:
    """Pencil seed and least-squares refinement of z(t) (t strictly increasing)."""
    needed = MIN_SAMPLES_PER_MODE * modes + bias_params(bias)
    poles, t_seed_end = _seed(t, z, modes, elliptic, nutation_hint, bias, k)
    t0 = float(t[0])
    tau = t - t0
    window_end = max(t_seed_end - t0, float(tau[min(tau.size - 1, 2 * needed)]))
    theta: np.ndarray | None = None
    while True:
        n_win = int(np.searchsorted(tau, window_end, side="right"))
        if n_win >= tau.size:
            break
        if n_win > needed:
            if theta is None:
                theta = linear_amplitudes(poles, tau[:n_win], z[:n_win], k, elliptic, bias)
            theta = refine(theta, tau[:n_win], z[:n_win], k, elliptic, bias)
        window_end *= 2.0
    if theta is None:
        theta = linear_amplitudes(poles, tau, z, k, elliptic, bias)
    theta = refine(theta, tau, z, k, elliptic, bias)
    return solution_from(theta, tau, z, k, noise_var, elliptic=elliptic, bias=bias)


def solution_from(
    theta: np.ndarray,
    tau: np.ndarray,
    z: np.ndarray,
    k: float,
    noise_var: float | None,
    *,
    elliptic: bool = True,
    bias: bool = False,
) -> Solution:
    """Residual sums, noise variance and covariance of a converged fit."""
    jac = _jacobian(theta, tau, z, k, elliptic, bias)
    res = _residuals(theta, tau, z, k, elliptic, bias)
    rss = float(res @ res)
    dof = max(2 * tau.size - theta.size, 1)
    # With an offset in the model, the energy the nutation (and extra modes) explain
    # is measured about the mean: a pure gyro bias is not a nutation (and a fit that
    # trades the offset against a near-constant "mode" cannot make it one).
    zc = z - np.mean(z) if bias else z
    total = float(np.sum(zc.real**2 + (zc.imag / k) ** 2))
    if noise_var is None:
        # Floored so that noise-free (or all-zero) data still give finite ratios.
        noise_var = max(rss / dof, 1e-24 * total / tau.size, 1e-300)
    # (J^T J)^-1 via the SVD of J, robust to a poorly determined slider mode.
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = sv[0] * 1e-14 if sv.size else 0.0
    inv_sv2 = 1.0 / np.maximum(sv, max(tiny, 1e-300)) ** 2
    cov = (vt.T * inv_sv2) @ vt * noise_var
    return Solution(
        theta=theta,
        cov=cov,
        tau=tau,
        rss=rss,
        total=total,
        noise_var=noise_var,
        elliptic=elliptic,
        bias=bias,
    )


def noise_misfit(chi2: float, dof: int) -> float:
    """1, or chi2 / dof when the residual chi-square rejects a given noise variance.

    chi2 = RSS / s^2 has mean dof and standard deviation sqrt(2 dof) when the model
    and s^2 are right; beyond NOISE_REJECT_SIGMAS of them the misfit dominates and
    the residual variance, not the given noise, sets the covariance.
    """
    if dof <= 0:
        return 1.0
    ratio = chi2 / dof
    return ratio if ratio > 1.0 + NOISE_REJECT_SIGMAS * math.sqrt(2.0 / dof) else 1.0


def shifted(theta: np.ndarray, tau0: float, elliptic: bool, bias: bool = False) -> np.ndarray:
    """theta with the amplitudes referred to tau0 instead of 0 (the offset is constant)."""
    m_nut = nutation_params(elliptic)
    out: np.ndarray = theta.copy()
    alpha, omega = theta[m_nut - 2], theta[m_nut - 1]
    g = _cexp1(complex(alpha, omega) * tau0)
    w1 = complex(theta[0], theta[1]) * g
    out[0], out[1] = w1.real, w1.imag
    if elliptic:
        w2 = complex(theta[2], theta[3]) * g.conjugate()
        out[2], out[3] = w2.real, w2.imag
    p = extra_modes(out, elliptic, bias)
    for row in p:
        b = complex(row[0], row[1]) * _cexp1(complex(row[2], row[3]) * tau0)
        row[0], row[1] = b.real, b.imag
    return out


def _consistency(
    sol: Solution, t: np.ndarray, z: np.ndarray, k: float, modes: int, misfit: float
) -> tuple[float, float]:
    """Model-error variances of alpha and Omega from a refit of the later data.

    The record without its first nutation period is refitted; for a correct model the
    two nested estimates differ by d with var(d) ~ var_late - var_all. When d^2
    exceeds CONSISTENCY_CHI2 times that (e.g. a leftover slider transient, which a
    smooth residual does not reveal), the excess d^2 - var(d) is model error and is
    added to the variance. Each fit's variance uses its own residual variance, so a
    misfit confined to the early data does not hide the disagreement.
    """
    period = 2.0 * math.pi / abs(sol.omega) if sol.omega != 0.0 else math.inf
    i0 = int(np.searchsorted(sol.tau, period, side="left"))
    needed = 4 * MIN_SAMPLES_PER_MODE * modes
    if not math.isfinite(period) or t.size - i0 < needed:
        return 0.0, 0.0
    tau0 = float(sol.tau[i0])
    start = shifted(sol.theta, tau0, sol.elliptic, sol.bias)
    # Extra modes that have died out by tau0 (below 1e-3 of the nutation or the
    # noise) are left out: undetermined, they would only slow the refit down.
    m_nut = nutation_params(sol.elliptic)
    floor = max(1e-3 * sol.amplitude(tau0), math.sqrt(sol.noise_var))
    extra = extra_modes(start, sol.elliptic, sol.bias)
    alive = [row for row in extra if math.hypot(row[0], row[1]) > floor]
    tail = start[start.size - bias_params(sol.bias) :]
    start = np.concatenate([start[:m_nut], *alive, tail])
    tau_late = sol.tau[i0:] - tau0
    try:
        theta = refine(start, tau_late, z[i0:], k, sol.elliptic, sol.bias)
        late = solution_from(theta, tau_late, z[i0:], k, None, elliptic=sol.elliptic, bias=sol.bias)
    except (EstimationError, ValueError, np.linalg.LinAlgError):
        return 0.0, 0.0
    out = []
    for d, v_late, v_all in (
        (late.alpha - sol.alpha, late.alpha_var, sol.alpha_var * misfit),
        (late.omega - sol.omega, late.omega_var, sol.omega_var * misfit),
    ):
        excess = max(v_late - v_all, 0.0)
        out.append(d * d - excess if d * d > CONSISTENCY_CHI2 * excess else 0.0)
    return out[0], out[1]


def _check_fit_options(
    modes: int,
    skip_transient: float,
    noise_std: float | None,
    converge_rel_std: float,
    saturation: float | None,
) -> None:
    """Raises ParameterError naming the first bad option of :func:`fit_decay`."""
    if modes not in (1, 2):
        raise ParameterError(f"modes must be 1 or 2, got {modes!r}")
    if not (math.isfinite(skip_transient) and skip_transient >= 0.0):
        raise ParameterError(f"skip_transient must be >= 0 s, got {skip_transient!r}")
    if noise_std is not None and not (math.isfinite(noise_std) and noise_std > 0.0):
        raise ParameterError(f"noise_std must be finite and > 0, got {noise_std!r}")
    if not converge_rel_std > 0.0:
        raise ParameterError(f"converge_rel_std must be > 0, got {converge_rel_std!r}")
    if saturation is not None and not (math.isfinite(saturation) and saturation > 0.0):
        raise ParameterError(f"saturation must be finite and > 0 rad/s, got {saturation!r}")


def _select_samples(
    t: ArrayLike,
    q: ArrayLike,
    r: ArrayLike,
    *,
    saturation: float | None,
    start: float | None,
    end: float | None,
    skip_transient: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The samples to fit (t [s], q, r [rad/s]) and how many were saturated."""
    tt, qq, rr = as_samples(t, q, r)
    keep = np.ones(tt.size, dtype=bool)
    saturated = 0
    if saturation is not None:
        sat = (np.abs(qq) >= saturation) | (np.abs(rr) >= saturation)
        saturated = int(sat.sum())
        keep &= ~sat
    if start is not None:
        keep &= tt >= start
    if end is not None:
        keep &= tt <= end
    if keep.any() and skip_transient > 0.0:
        keep &= tt >= tt[keep][0] + skip_transient
    return tt[keep], qq[keep], rr[keep], saturated


def _offsets(sol: Solution, k: float, misfit: float) -> tuple[float, float, float, float]:
    """(bias_q, bias_r, their standard deviations) [rad/s] from the fitted offset of z."""
    var_re, var_im = sol.offset_var
    return (
        sol.offset.real,
        sol.offset.imag / k,
        math.sqrt(max(var_re * misfit, 0.0)),
        math.sqrt(max(var_im * misfit, 0.0)) / k,
    )


def constant_offsets(z: np.ndarray, k: float) -> tuple[float, float, float, float]:
    """(bias_q, bias_r, their standard deviations) [rad/s] of the constant-only model.

    When no nutation is detected, the fitted nutation is a noise mode, and one slow
    enough trades off against the offset: its standard deviation then says nothing
    (up to 2e5 rad/s measured on 48 and 72 samples of a pure 0.01 rad/s offset with
    1.5 mrad/s noise). The model the data support is the offset alone: the sample
    mean per axis, with the standard error of the mean from the sample scatter.
    """
    q, r = z.real, z.imag / k
    n = z.size
    scatter = (float(np.std(q, ddof=1)), float(np.std(r, ddof=1))) if n > 1 else (0.0, 0.0)
    root = math.sqrt(n)
    return float(np.mean(q)), float(np.mean(r)), scatter[0] / root, scatter[1] / root


def _check_enough(samples: int, modes: int, bias: bool) -> None:
    """Raises EstimationError when too few samples are left for the model's parameters."""
    needed = MIN_SAMPLES_PER_MODE * modes + bias_params(bias)
    if samples < needed:
        raise EstimationError(
            f"{samples} samples left to fit; at least {needed} are needed for {modes} mode(s)"
        )


def _fit_result(
    sol: Solution,
    tt: np.ndarray,
    z: np.ndarray,
    k: float,
    *,
    modes: int,
    noise_std: float | None,
    false_alarm: float,
    elliptic: bool,
    converge_rel_std: float,
    bias: bool,
    saturated: int,
) -> DecayFit:
    """The :class:`DecayFit` of a solved record: variances scaled by the misfit to a
    given noise level, the two-mode consistency term added, the detection test."""
    misfit = 1.0
    if noise_std is not None:
        misfit = noise_misfit(sol.rss / sol.noise_var, 2 * sol.tau.size - sol.theta.size)
    alpha_var, omega_var = sol.alpha_var * misfit, sol.omega_var * misfit
    extra = _consistency(sol, tt, z, k, modes, misfit)
    alpha_var += extra[0]
    omega_var += extra[1]
    stat = detection_statistic(sol.total, sol.rss, sol.noise_var * misfit)
    threshold = detection_threshold(
        sol.tau.size, false_alarm=false_alarm, modes=modes, elliptic=elliptic
    )
    offsets = None
    if bias:
        offsets = _offsets(sol, k, misfit) if stat > threshold else constant_offsets(z, k)
    return build_fit(
        method=METHOD,
        alpha=sol.alpha,
        alpha_std=math.sqrt(alpha_var) if alpha_var >= 0.0 else math.inf,
        nutation_frequency=sol.omega,
        nutation_frequency_std=math.sqrt(omega_var) if omega_var >= 0.0 else math.inf,
        amplitude=sol.amplitude(),
        samples=int(sol.tau.size),
        time=float(tt[0]),
        noise_std=math.sqrt(sol.noise_var * misfit),
        detection_statistic=stat,
        detection_threshold=threshold,
        converge_rel_std=converge_rel_std,
        bias=offsets,
        saturated=saturated,
    )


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
    elliptic: bool = True,
    bias: bool = False,
    saturation: float | None = None,
) -> DecayFit:
    """Fit z = q + i r ~ b exp((alpha + i Omega) t) (+ c) to a record of body rates.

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
        elliptic: fit the nutation as an ellipse (two counter-rotating phasors).
        bias: also fit a constant gyro offset per lateral axis (c_q, c_r) [rad/s],
            reported with its standard deviation; its uncertainty is in alpha's.
        saturation: gyro range [rad/s]; samples with |q| or |r| at or above it are
            saturated: left out of the fit and counted (``DecayFit.saturated``).

    Returns:
        A :class:`DecayFit` whose amplitude refers to the first fitted sample.

    Raises:
        EstimationError: malformed input or too few samples.
        ParameterError: a bad option.
    """
    _check_fit_options(modes, skip_transient, noise_std, converge_rel_std, saturation)
    tt, qq, rr, saturated = _select_samples(
        t, q, r, saturation=saturation, start=start, end=end, skip_transient=skip_transient
    )
    _check_enough(tt.size, modes, bias)
    z, k = lateral_signal(qq, rr, inertia)
    try:
        sol = solve(
            tt,
            z,
            k,
            modes=modes,
            noise_var=None if noise_std is None else noise_std**2,
            elliptic=elliptic,
            nutation_hint=nutation_frequency,
            bias=bias,
        )
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise EstimationError(f"the fit failed: {exc}") from None
    return _fit_result(
        sol,
        tt,
        z,
        k,
        modes=modes,
        noise_std=noise_std,
        false_alarm=false_alarm,
        elliptic=elliptic,
        converge_rel_std=converge_rel_std,
        bias=bias,
        saturated=saturated,
    )


# ---------------------------------------------------------------------------------
# Many records at once: the refinement and the covariance of :func:`solve` for a
# stack of records of one layout (same ``elliptic`` and number of modes, no bias).
# Records are rows padded to one length with weight 0; every reduction runs along a
# row, so a record's result does not depend on the others in its stack.

#: Scaled step, relative to the scaled parameters, at which a stacked refinement
#: stops: the parameters then sit within about 1e-8 of the minimum (the data's
#: model error makes the convergence linear, so a tighter bound costs iterations
#: far below the campaign's 1e-6 comparison).
STACK_TOLERANCE = 1e-9
#: Relative cost reduction at which a stacked refinement stops.
STACK_FLAT = 1e-14
#: Iterations of a stacked refinement before a record counts as not converged.
STACK_MAX_ITERATIONS = 60


def start_theta(
    t: np.ndarray, z: np.ndarray, k: float, *, modes: int, elliptic: bool, hint: float | None
) -> np.ndarray | None:
    """The start :func:`solve` refines from when its first window is the whole record
    (the pencil's poles with linear amplitudes); None when :func:`solve` would first
    refine shorter windows (then only :func:`solve` itself gives its answer)."""
    needed = MIN_SAMPLES_PER_MODE * modes
    poles, t_seed_end = _seed(t, z, modes, elliptic, hint, False, k)
    tau = t - float(t[0])
    window_end = max(t_seed_end - float(t[0]), float(tau[min(tau.size - 1, 2 * needed)]))
    if int(np.searchsorted(tau, window_end, side="right")) < tau.size:
        return None
    return linear_amplitudes(poles, tau, z, k, elliptic)


def _stack_model(
    theta: np.ndarray, tau: np.ndarray, elliptic: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Model z (B, N), exp((alpha + i Omega) tau) (B, N) and the extra modes'
    exponentials (B, M, N) of stacked theta (B, P)."""
    m_nut = nutation_params(elliptic)
    alpha, omega = theta[:, m_nut - 2, None], theta[:, m_nut - 1, None]
    e1 = np.exp(np.minimum(alpha * tau, MAX_EXPONENT) + 1j * (omega * tau))
    m = (theta[:, 0] + 1j * theta[:, 1])[:, None] * e1
    if elliptic:
        m = m + (theta[:, 2] + 1j * theta[:, 3])[:, None] * e1.conj()
    p = theta[:, m_nut:].reshape(theta.shape[0], -1, MODE_PARAMS)
    arg = p[:, :, 2, None] * tau[:, None, :]
    ex = np.exp(np.minimum(arg, MAX_EXPONENT) + 1j * (p[:, :, 3, None] * tau[:, None, :]))
    for j in range(p.shape[1]):
        m = m + (p[:, j, 0] + 1j * p[:, j, 1])[:, None] * ex[:, j]
    return m, e1, ex


def _stack_residuals(
    theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: np.ndarray, w: np.ndarray, ell: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted residuals (B, 2N) as :func:`_residuals` stacks them, and the model's
    exponentials (for :func:`_stack_derivatives` at the same theta)."""
    m, e1, ex = _stack_model(theta, tau, ell)
    d = (z - m) * w
    out: np.ndarray = np.concatenate((d.real, d.imag / k[:, None]), axis=1)
    return out, e1, ex


def _put(rows: np.ndarray, col: int, value: np.ndarray, kinv: np.ndarray, turn: bool) -> None:
    """Row ``col`` of the (B, P, 2N) derivatives: the real and (scaled) imaginary
    parts of ``value`` (B, N), or of i ``value`` when ``turn``."""
    n = value.shape[1]
    if turn:
        rows[:, col, :n] = -value.imag
        rows[:, col, n:] = value.real * kinv
    else:
        rows[:, col, :n] = value.real
        rows[:, col, n:] = value.imag * kinv


def _stack_derivatives(
    theta: np.ndarray,
    tau: np.ndarray,
    k: np.ndarray,
    w: np.ndarray,
    elliptic: bool,
    e1: np.ndarray,
    ex: np.ndarray,
) -> np.ndarray:
    """d(model)/d(theta) stacked as rows (B, P, 2N), weighted: minus the transposed
    :func:`_jacobian`, each parameter's row contiguous."""
    m_nut = nutation_params(elliptic)
    rows = np.empty((theta.shape[0], theta.shape[1], 2 * tau.shape[1]))
    kinv = (1.0 / k)[:, None]
    e1w = e1 * w
    u = (theta[:, 0] + 1j * theta[:, 1])[:, None] * e1w
    _put(rows, 0, e1w, kinv, False)
    _put(rows, 1, e1w, kinv, True)
    if elliptic:
        e2w = e1w.conj()
        v = (theta[:, 2] + 1j * theta[:, 3])[:, None] * e2w
        _put(rows, 2, e2w, kinv, False)
        _put(rows, 3, e2w, kinv, True)
        _put(rows, 4, tau * (u + v), kinv, False)
        _put(rows, 5, tau * (u - v), kinv, True)
    else:
        _put(rows, 2, tau * u, kinv, False)
        _put(rows, 3, tau * u, kinv, True)
    p = theta[:, m_nut:].reshape(theta.shape[0], -1, MODE_PARAMS)
    for j in range(p.shape[1]):
        c = m_nut + MODE_PARAMS * j
        exw = ex[:, j] * w
        _put(rows, c, exw, kinv, False)
        _put(rows, c + 1, exw, kinv, True)
        tb = tau * exw * (p[:, j, 0] + 1j * p[:, j, 1])[:, None]
        _put(rows, c + 2, tb, kinv, False)
        _put(rows, c + 3, tb, kinv, True)
    return rows


def _lm_step(rows: np.ndarray, res: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt steps (B, P) with Marquardt's scaling, and the scales,
    from the derivative rows of :func:`_stack_derivatives` (J = -rows^T)."""
    a = np.matmul(rows, rows.transpose(0, 2, 1))
    g = np.matmul(rows, res[:, :, None])[:, :, 0]
    d = np.maximum(np.diagonal(a, axis1=1, axis2=2), 1e-300)
    m = a + (lam[:, None] * d)[:, :, None] * np.eye(a.shape[1])
    try:
        step = np.linalg.solve(m, g[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        step = np.stack(
            [np.linalg.lstsq(mi, gi, rcond=None)[0] for mi, gi in zip(m, g, strict=True)]
        )
    return step, d


def refine_stack(
    theta: np.ndarray, tau: np.ndarray, z: np.ndarray, k: np.ndarray, w: np.ndarray, elliptic: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares refinement of stacked starts theta (B, P) on records tau, z, with
    weights w (B, N) and axis ratios k (B,): the minimum :func:`refine` converges to.

    Returns (theta, converged (B,)); a record that did not converge within
    :data:`STACK_MAX_ITERATIONS` keeps its last iterate and converged False.
    """
    theta = np.array(theta, dtype=float)
    res, e1, ex = _stack_residuals(theta, tau, z, k, w, elliptic)
    cost = np.sum(res * res, axis=1)
    lam = np.full(theta.shape[0], 1e-3)
    live = np.isfinite(cost)
    done = np.zeros(theta.shape[0], dtype=bool)
    for _ in range(STACK_MAX_ITERATIONS):
        idx = np.flatnonzero(live & ~done)
        if not idx.size:
            break
        rows = _stack_derivatives(theta[idx], tau[idx], k[idx], w[idx], elliptic, e1[idx], ex[idx])
        step, d = _lm_step(rows, res[idx], lam[idx])
        trial = theta[idx] + step
        res_t, e1_t, ex_t = _stack_residuals(trial, tau[idx], z[idx], k[idx], w[idx], elliptic)
        cost_t = np.sum(res_t * res_t, axis=1)
        better = np.isfinite(cost_t) & (cost_t <= cost[idx])
        small = np.sqrt(np.sum(d * step**2, axis=1)) <= STACK_TOLERANCE * np.sqrt(
            np.sum(d * trial**2, axis=1)
        )
        flat = cost[idx] - cost_t <= STACK_FLAT * cost[idx]
        acc = idx[better]
        theta[acc], res[acc], cost[acc] = trial[better], res_t[better], cost_t[better]
        e1[acc], ex[acc] = e1_t[better], ex_t[better]
        lam[idx] = np.where(better, np.maximum(lam[idx] * 0.1, 1e-12), lam[idx] * 10.0)
        done[idx] = (better & (small | flat)) | (~better & small)
        live[idx] = lam[idx] < 1e16
    for i in np.flatnonzero(done):
        theta[i] = normalised(theta[i], elliptic)
    return theta, done


def stack_statistics(
    theta: np.ndarray,
    tau: np.ndarray,
    z: np.ndarray,
    k: np.ndarray,
    w: np.ndarray,
    elliptic: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`solution_from` (noise variance from the residuals, no bias) gives
    for stacked converged fits: (rss, total, noise_var (B,), covariance (B, P, P)).

    The covariance is (J^T J)^-1 s^2, inverted with J's columns scaled to unit norm
    so that the parameters' units do not set its conditioning."""
    res, e1, ex = _stack_residuals(theta, tau, z, k, w, elliptic)
    rows = _stack_derivatives(theta, tau, k, w, elliptic, e1, ex)
    rss = np.sum(res * res, axis=1)
    samples = np.sum(w, axis=1)
    dof = np.maximum(2.0 * samples - theta.shape[1], 1.0)
    zw = z * w
    total = np.sum(zw.real**2 + (zw.imag / k[:, None]) ** 2, axis=1)
    noise_var = np.maximum(np.maximum(rss / dof, 1e-24 * total / samples), 1e-300)
    a = np.matmul(rows, rows.transpose(0, 2, 1))
    scale = 1.0 / np.sqrt(np.maximum(np.diagonal(a, axis1=1, axis2=2), 1e-300))
    scaled = a * scale[:, :, None] * scale[:, None, :]
    inv = np.linalg.pinv(scaled, rcond=1e-14, hermitian=True)
    cov = inv * scale[:, :, None] * scale[:, None, :] * noise_var[:, None, None]
    return rss, total, noise_var, cov
