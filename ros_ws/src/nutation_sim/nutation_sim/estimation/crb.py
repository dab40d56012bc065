"""Cramer-Rao bounds for one damped complex exponential in complex white noise.

Model: x_n = A exp(i phi) exp((alpha + i omega) t_n) + w_n with E|w_n|^2 = s2
(complex noise variance; for equal, independent per-axis gyro noise of standard
deviation s_g, s2 = 2 s_g^2). With mu_n the noiseless signal, the Fisher
information of theta = (A, phi, alpha, omega) is F = (2 / s2) Re(D^H D), D the
derivatives of mu. Since dmu/dA = mu/A, dmu/dphi = i mu, dmu/dalpha = t mu and
dmu/domega = i t mu, and |mu_n|^2 = A^2 w_n with w_n = exp(2 alpha t_n), F splits
into an (A, alpha) and a (phi, omega) block:

    (2/s2) [[S0, A S1], [A S1, A^2 S2]]   and   (2/s2) [[A^2 S0, A^2 S1], [A^2 S1, A^2 S2]]

with S_k = sum_n t_n^k w_n. Inverting either block gives

    CRB(alpha) = CRB(omega) = s2 / (2 A^2) * S0 / (S0 S2 - S1^2).

For uniform sampling t_n = n Ts this is estimation.md's
s2 / (2 A^2 Ts^2) * S0 / (S0 S2 - S1^2) with S_k = sum n^k rho^n, rho = exp(2 alpha Ts);
as alpha -> 0 it tends to 6 s2 / (A^2 Ts^2 N (N^2 - 1)). S0 S2 - S1^2 = S0^2 var_w(t),
the weighted variance of the sample times, which is how it is computed here (no
cancellation). A is the amplitude at the first sample time. For t_hat = ln(10)/|alpha|,
the delta method gives var(t_hat) = (ln(10) / alpha^2)^2 CRB(alpha); for a growing
nutation (alpha > 0), t_grow = ln(10)/alpha has the same bound (:func:`crb_t_grow`).

The estimators fit the nutation as an ellipse, w1 exp((alpha + i omega) t) +
w2 exp((alpha - i omega) t), two more real parameters (w2); :func:`crb_alpha_elliptic`
is the bound for that model (numerically from its 6 x 6 Fisher matrix). For a circular
signal (w2 = 0) it is within a few per cent of the bound above once the record spans
a nutation period, but well above it for shorter records (w2 then trades off against
alpha and omega): 1.04 x at 0.73 periods, 2.6 x at 0.37 periods, 11 x at 0.18 periods.

A gyro bias adds a constant c to x (two more real parameters, Re c and Im c, with
derivatives 1 and i): ``bias=True`` in :func:`crb_alpha_elliptic` and
:func:`crb_elliptic` gives the bound of the model the estimators fit by default. A
rotating phasor is nearly orthogonal to a constant over whole periods, so the cost
is small for records of several periods and grows for short or strongly damped ones.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.errors import ParameterError

LN10 = math.log(10.0)


def _check(amplitude: float, noise_var: float) -> None:
    if not (math.isfinite(amplitude) and amplitude > 0.0):
        raise ParameterError(f"amplitude must be finite and > 0, got {amplitude!r}")
    if not (math.isfinite(noise_var) and noise_var > 0.0):
        raise ParameterError(f"noise variance must be finite and > 0, got {noise_var!r}")


def crb_alpha_times(t: ArrayLike, *, amplitude: float, alpha: float, noise_var: float) -> float:
    """CRB of alpha (= CRB of omega) [1/s^2] for samples at arbitrary times ``t`` [s].

    ``amplitude`` is |z| at ``t[0]`` [rad/s], ``noise_var`` the complex noise variance
    E|w|^2 [rad^2/s^2] (2 s_g^2 for a per-axis gyro noise s_g).
    """
    _check(amplitude, noise_var)
    times = np.asarray(t, dtype=float)
    if times.ndim != 1 or times.size < 2:
        raise ParameterError("need at least two sample times")
    tau = times - times[0]
    # Weights relative to the largest one, so that neither over- nor underflow matters.
    log_w = 2.0 * alpha * tau
    shift = float(np.max(log_w))
    w = np.exp(log_w - shift)
    s0 = float(np.sum(w))
    mean = float(np.sum(w * tau)) / s0
    var = float(np.sum(w * (tau - mean) ** 2)) / s0
    if var <= 0.0:
        return math.inf
    # S0 var_w scaled back by exp(shift).
    return noise_var / (2.0 * amplitude**2 * s0 * var * math.exp(shift))


def crb_alpha(
    *, amplitude: float, alpha: float, noise_var: float, dt: float, samples: int
) -> float:
    """CRB of alpha [1/s^2] for ``samples`` uniform samples ``dt`` [s] apart."""
    if samples < 2:
        raise ParameterError(f"need at least two samples, got {samples}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"dt must be finite and > 0, got {dt!r}")
    return crb_alpha_times(
        np.arange(samples) * dt, amplitude=amplitude, alpha=alpha, noise_var=noise_var
    )


def crb_omega(
    *, amplitude: float, alpha: float, noise_var: float, dt: float, samples: int
) -> float:
    """CRB of the nutation frequency [rad^2/s^2]; equal to the CRB of alpha."""
    return crb_alpha(amplitude=amplitude, alpha=alpha, noise_var=noise_var, dt=dt, samples=samples)


def crb_alpha_limit(*, amplitude: float, noise_var: float, dt: float, samples: int) -> float:
    """The undamped limit 6 s2 / (A^2 Ts^2 N (N^2 - 1)) [1/s^2]."""
    _check(amplitude, noise_var)
    n = float(samples)
    return 6.0 * noise_var / (amplitude**2 * dt**2 * n * (n * n - 1.0))


def crb_t_hat(*, alpha: float, crb_alpha_value: float) -> float:
    """Delta-method bound on var(t_hat) [s^2]: (ln(10) / alpha^2)^2 CRB(alpha)."""
    if not (math.isfinite(alpha) and alpha < 0.0):
        raise ParameterError(f"t_hat exists only for alpha < 0, got {alpha!r}")
    return (LN10 / alpha**2) ** 2 * crb_alpha_value


def crb_t_grow(*, alpha: float, crb_alpha_value: float) -> float:
    """Delta-method bound on var(t_grow) [s^2] for a growing nutation, t_grow =
    ln(10)/alpha: (ln(10) / alpha^2)^2 CRB(alpha). The bound of alpha itself is the
    same expression as for a decay (:func:`crb_alpha_times` holds for either sign):
    with alpha > 0 the information comes mostly from the record's end, where the
    signal is strongest, and keeps growing with the record instead of saturating."""
    if not (math.isfinite(alpha) and alpha > 0.0):
        raise ParameterError(f"t_grow exists only for alpha > 0, got {alpha!r}")
    return (LN10 / alpha**2) ** 2 * crb_alpha_value


def fisher_information(
    t: ArrayLike, *, amplitude: float, phase: float, alpha: float, omega: float, noise_var: float
) -> np.ndarray:
    """The full 4x4 Fisher matrix of (A, phi, alpha, omega), for checks.

    Computed directly from F = (2/s2) Re(D^H D) without the block decomposition.
    """
    _check(amplitude, noise_var)
    times = np.asarray(t, dtype=float)
    tau = times - times[0]
    mu = amplitude * np.exp(1j * phase + (alpha + 1j * omega) * tau)
    d = np.stack([mu / amplitude, 1j * mu, tau * mu, 1j * tau * mu], axis=1)
    fisher: np.ndarray = (2.0 / noise_var) * np.real(d.conj().T @ d)
    return fisher


def crb_elliptic(
    t: ArrayLike,
    *,
    amplitude: float,
    alpha: float,
    omega: float,
    noise_var: float,
    counter_amplitude: float = 0.0,
    phase: float = 0.0,
    counter_phase: float = 0.0,
    bias: bool = False,
) -> np.ndarray:
    """The Cramer-Rao covariance bound of the elliptic model (plus offset), samples at
    times ``t`` [s].

    x(t) = A e^{i phase} e^{(alpha + i omega) tau} + B e^{i counter_phase}
    e^{(alpha - i omega) tau} (+ c) + w, tau = t - t[0], E|w|^2 = ``noise_var``; A =
    ``amplitude``, B = ``counter_amplitude`` (0: a circular signal fitted as an
    ellipse). Parameters, in this order: Re, Im of both amplitudes [rad/s], alpha
    [1/s], omega [rad/s], and with ``bias`` Re c, Im c [rad/s] (the bound does not
    depend on the value of c).
    """
    _check(amplitude, noise_var)
    times = np.asarray(t, dtype=float)
    if times.ndim != 1 or times.size < (6 if bias else 4):
        raise ParameterError("too few sample times for the model's parameters")
    tau = times - times[0]
    e1 = np.exp((alpha + 1j * omega) * tau)
    e2 = e1.conj()
    u = amplitude * np.exp(1j * phase) * e1
    v = counter_amplitude * np.exp(1j * counter_phase) * e2
    cols = [e1, 1j * e1, e2, 1j * e2, tau * (u + v), 1j * tau * (u - v)]
    if bias:
        one = np.ones(tau.size, dtype=complex)
        cols += [one, 1j * one]
    d = np.stack(cols, axis=1)
    fisher = (2.0 / noise_var) * np.real(d.conj().T @ d)
    out: np.ndarray = np.linalg.inv(fisher)
    return out


def crb_alpha_elliptic(
    t: ArrayLike,
    *,
    amplitude: float,
    alpha: float,
    omega: float,
    noise_var: float,
    counter_amplitude: float = 0.0,
    phase: float = 0.0,
    counter_phase: float = 0.0,
    bias: bool = False,
) -> float:
    """CRB of alpha [1/s^2] for the elliptic model (``bias``: plus a constant offset),
    samples at times ``t`` [s]; the arguments are those of :func:`crb_elliptic`."""
    cov = crb_elliptic(
        t,
        amplitude=amplitude,
        alpha=alpha,
        omega=omega,
        noise_var=noise_var,
        counter_amplitude=counter_amplitude,
        phase=phase,
        counter_phase=counter_phase,
        bias=bias,
    )
    return float(cov[4, 4])
