"""The Cramer-Rao bound: closed form against the Fisher matrix, limits, Monte-Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from estimation_signals import ALPHA, AMPLITUDE, OMEGA, make_signal

from nutation_sim.errors import ParameterError
from nutation_sim.estimation import (
    crb_alpha,
    crb_alpha_limit,
    crb_alpha_times,
    crb_omega,
    crb_t_hat,
    fisher_information,
    fit_decay,
)


@pytest.mark.parametrize("alpha", [-2.0, -0.4, -0.01, 0.0, 0.3])
def test_closed_form_equals_inverse_fisher(alpha: float) -> None:
    t = np.arange(300) * 0.01
    F = fisher_information(t, amplitude=0.05, phase=0.7, alpha=alpha, omega=2.3, noise_var=1e-5)
    inv = np.linalg.inv(F)
    bound = crb_alpha_times(t, amplitude=0.05, alpha=alpha, noise_var=1e-5)
    assert inv[2, 2] == pytest.approx(bound, rel=1e-9)
    assert inv[3, 3] == pytest.approx(bound, rel=1e-9)  # CRB(omega) = CRB(alpha)


def test_irregular_times_equal_inverse_fisher() -> None:
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 4.0, 250))
    F = fisher_information(t, amplitude=0.02, phase=0.0, alpha=-0.5, omega=1.0, noise_var=2e-6)
    bound = crb_alpha_times(t, amplitude=0.02, alpha=-0.5, noise_var=2e-6)
    assert np.linalg.inv(F)[2, 2] == pytest.approx(bound, rel=1e-9)


def test_estimation_md_formula_with_sums() -> None:
    # s2 / (2 A^2 Ts^2) S0 / (S0 S2 - S1^2), S_k = sum n^k rho^n, rho = exp(2 alpha Ts).
    a, s2, ts, n, alpha = 0.05, 1e-5, 0.01, 500, -0.4
    k = np.arange(n)
    rho = math.exp(2 * alpha * ts)
    s0, s1, s2k = (float(np.sum(k**j * rho**k)) for j in range(3))
    doc = s2 / (2 * a**2 * ts**2) * s0 / (s0 * s2k - s1**2)
    ours = crb_alpha(amplitude=a, alpha=alpha, noise_var=s2, dt=ts, samples=n)
    assert ours == pytest.approx(doc, rel=1e-9)
    assert crb_omega(amplitude=a, alpha=alpha, noise_var=s2, dt=ts, samples=n) == ours


def test_undamped_limit() -> None:
    kw = {"amplitude": 0.05, "noise_var": 1e-5, "dt": 0.01, "samples": 400}
    assert crb_alpha(alpha=-1e-9, **kw) == pytest.approx(crb_alpha_limit(**kw), rel=1e-6)


def test_information_saturates_after_a_few_time_constants() -> None:
    kw = {"amplitude": 0.05, "noise_var": 1e-5, "dt": 0.01, "alpha": -0.4}
    # 1/|alpha| = 2.5 s: beyond ~3 time constants more data hardly helps.
    b3 = crb_alpha(samples=int(7.5 / 0.01), **kw)
    b10 = crb_alpha(samples=int(25.0 / 0.01), **kw)
    assert b10 < b3
    assert b10 > 0.75 * b3


def test_t_hat_bound_and_errors() -> None:
    c = 1e-4
    assert crb_t_hat(alpha=-0.4, crb_alpha_value=c) == pytest.approx((math.log(10) / 0.16) ** 2 * c)
    with pytest.raises(ParameterError):
        crb_t_hat(alpha=0.1, crb_alpha_value=c)
    with pytest.raises(ParameterError):
        crb_alpha(amplitude=0.0, alpha=-0.4, noise_var=1e-5, dt=0.01, samples=10)
    with pytest.raises(ParameterError):
        crb_alpha(amplitude=1.0, alpha=-0.4, noise_var=1e-5, dt=0.01, samples=1)


def test_monte_carlo_of_an_efficient_estimator_lands_on_the_bound() -> None:
    """Least squares (the ML estimator here) at 20 dB: variance within MC error of the CRB."""
    rng = np.random.default_rng(11)
    runs, duration, snr_db = 300, 3.0, 20.0
    alphas, omegas = [], []
    for _ in range(runs):
        s = make_signal(rng, snr_db=snr_db, duration=duration)
        fit = fit_decay(s.t, s.q, s.r)
        alphas.append(fit.alpha)
        omegas.append(fit.nutation_frequency)
    noise_var = AMPLITUDE**2 / 10 ** (snr_db / 10)
    bound = crb_alpha(amplitude=AMPLITUDE, alpha=ALPHA, noise_var=noise_var, dt=0.01, samples=300)
    # The sample variance of 300 runs has a relative std of sqrt(2/300) ~ 8 %: +-25 % is 3 sigma.
    mse_alpha = float(np.mean((np.array(alphas) - ALPHA) ** 2))
    mse_omega = float(np.mean((np.array(omegas) - OMEGA) ** 2))
    assert 0.75 < mse_alpha / bound < 1.25
    assert 0.75 < mse_omega / bound < 1.25
