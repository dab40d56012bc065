"""The batch fit (matrix pencil + least squares) on synthetic signals of known decay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from estimation_signals import ALPHA, AMPLITUDE, OMEGA, make_signal

from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.estimation import (
    FitStatus,
    crb_alpha,
    crb_alpha_elliptic,
    crb_alpha_times,
    fit_decay,
    matrix_pencil,
    nutation_frequency,
)

LN10 = math.log(10.0)


def test_pencil_is_exact_without_noise() -> None:
    dt = 0.01
    n = np.arange(200)
    s_true = np.array([-0.4 + 2.3j, -5.0 - 9.0j])
    x = 0.05 * np.exp(s_true[0] * n * dt) + 0.02j * np.exp(s_true[1] * n * dt)
    s, b = matrix_pencil(x, dt, order=2)
    order = np.argsort(s.real)[::-1]
    assert s[order] == pytest.approx(s_true, abs=1e-8)
    assert b[order] == pytest.approx([0.05, 0.02j], abs=1e-9)


@pytest.mark.parametrize(
    ("snr_db", "duration"), [(10.0, 2.0), (10.0, 8.0), (20.0, 1.0), (30.0, 5.0), (40.0, 0.5)]
)
def test_known_alpha_within_its_reported_std(snr_db: float, duration: float) -> None:
    rng = np.random.default_rng(int(snr_db * 100 + duration * 10))
    s = make_signal(rng, snr_db=snr_db, duration=duration)
    fit = fit_decay(s.t, s.q, s.r)
    # The fit models the ellipse (two more parameters): its bound, which for records
    # shorter than a nutation period (2.7 s here) is well above the circular one.
    bound = math.sqrt(
        crb_alpha_elliptic(
            s.t, amplitude=AMPLITUDE, alpha=ALPHA, omega=OMEGA, noise_var=s.noise_var
        )
    )
    circular = math.sqrt(
        crb_alpha(
            amplitude=AMPLITUDE, alpha=ALPHA, noise_var=s.noise_var, dt=0.01, samples=s.t.size
        )
    )
    assert bound >= circular
    if duration >= 2.0:
        assert bound < 1.1 * circular  # the ellipse costs little beyond 0.7 periods
    assert fit.method == "matrix_pencil+nls"
    assert abs(fit.alpha - ALPHA) < 4.5 * fit.alpha_std
    assert abs(fit.nutation_frequency - OMEGA) < 4.5 * fit.nutation_frequency_std
    assert fit.alpha_std == pytest.approx(bound, rel=0.25)  # its sigma matches the bound
    assert fit.noise_std == pytest.approx(s.noise_std, rel=0.15)
    assert fit.samples == s.t.size
    assert fit.amplitude == pytest.approx(AMPLITUDE, rel=0.2)


def test_coverage_and_efficiency_monte_carlo() -> None:
    """300 runs: the 95 % t_hat interval covers the truth 90 to 99 % of the time, and the
    spread of alpha is within 1.3 of the square root of the CRB."""
    rng = np.random.default_rng(5)
    runs, snr_db, duration = 300, 15.0, 3.0
    t_true = LN10 / -ALPHA
    covered, alphas = 0, []
    for _ in range(runs):
        s = make_signal(rng, snr_db=snr_db, duration=duration)
        fit = fit_decay(s.t, s.q, s.r)
        alphas.append(fit.alpha)
        assert fit.t_hat_interval is not None
        lo, hi = fit.t_hat_interval
        covered += lo <= t_true and (hi is None or t_true <= hi)
    noise_var = AMPLITUDE**2 / 10 ** (snr_db / 10)
    bound = crb_alpha(amplitude=AMPLITUDE, alpha=ALPHA, noise_var=noise_var, dt=0.01, samples=300)
    spread = math.sqrt(float(np.mean((np.array(alphas) - ALPHA) ** 2)))
    assert 0.90 <= covered / runs <= 0.99
    assert spread / math.sqrt(bound) < 1.3


def test_elliptic_motion_is_made_circular_by_the_inertia_weighting() -> None:
    rng = np.random.default_rng(8)
    inertia = (12.0, 10.0, 8.0)
    spin = 5.0
    omega = nutation_frequency(spin, inertia)
    a = math.sqrt(inertia[1] * (inertia[0] - inertia[1]))
    b = math.sqrt(inertia[2] * (inertia[0] - inertia[2]))
    t = np.arange(1000) * 0.01
    w = 0.05 * np.exp((-0.3 + 1j * omega) * t)  # w = a q + i b r, scaled by 1/a
    q = w.real + 1e-3 * rng.standard_normal(t.size)
    r = w.imag * a / b + 1e-3 * rng.standard_normal(t.size)
    fit = fit_decay(t, q, r, inertia=inertia)
    assert fit.nutation_frequency == pytest.approx(omega, abs=4 * fit.nutation_frequency_std)
    assert abs(fit.alpha + 0.3) < 4 * fit.alpha_std
    assert fit.amplitude == pytest.approx(0.05, rel=0.05)  # the q semi-axis
    # Unweighted, the ellipse is a counter-rotating component at -Omega with the same
    # pole: the elliptic model fits it as well, a single circular phasor cannot.
    plain = fit_decay(t, q, r)
    assert plain.noise_std == pytest.approx(fit.noise_std, rel=0.05)
    assert abs(plain.alpha + 0.3) < 4 * plain.alpha_std
    assert plain.nutation_frequency == pytest.approx(omega, abs=4 * plain.nutation_frequency_std)
    circle = fit_decay(t, q, r, elliptic=False)
    assert circle.noise_std > 1.5 * fit.noise_std


def test_nutation_frequency_of_the_axisymmetric_body() -> None:
    assert nutation_frequency(11.3, (1.2, 1.0, 1.0)) == pytest.approx(11.3 * 0.2)
    assert nutation_frequency(11.3, (0.8, 1.0, 1.0)) == pytest.approx(-11.3 * 0.2)
    with pytest.raises(ParameterError):
        nutation_frequency(1.0, (1.0, 1.2, 0.8))  # intermediate axis


def test_irregular_times_and_gaps_are_fitted_on_the_exact_times() -> None:
    rng = np.random.default_rng(9)
    t = np.cumsum(rng.uniform(0.005, 0.015, 800))
    t = t[(t < 2.0) | (t > 3.5)]  # a 1.5 s gap
    s = make_signal(rng, snr_db=25.0, t=t)
    fit = fit_decay(s.t, s.q, s.r)
    bound = math.sqrt(crb_alpha_times(s.t, amplitude=AMPLITUDE, alpha=ALPHA, noise_var=s.noise_var))
    assert abs(fit.alpha - ALPHA) < 4.5 * bound
    assert fit.alpha_std == pytest.approx(bound, rel=0.2)


def _with_slider(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(1000) * 0.01
    z = 0.05 * np.exp((ALPHA + 1j * OMEGA) * t) + 0.04 * np.exp((-4.0 + 9.0j) * t)
    z = z + 1e-3 * (rng.standard_normal(t.size) + 1j * rng.standard_normal(t.size))
    return t, z.real, z.imag


def test_slider_transient_two_modes_or_skip() -> None:
    rng = np.random.default_rng(10)
    t, q, r = _with_slider(rng)
    one = fit_decay(t, q, r)
    two = fit_decay(t, q, r, modes=2)
    skipped = fit_decay(t, q, r, skip_transient=1.5)
    # The transient biases one mode; the consistency check (a refit without the first
    # nutation period) sees it, and the reported std covers the bias.
    assert abs(one.alpha - ALPHA) > 0.05 * abs(ALPHA)
    assert abs(one.alpha - ALPHA) < 2 * one.alpha_std
    assert not one.converged
    assert abs(two.alpha - ALPHA) < 4 * two.alpha_std
    assert two.nutation_frequency == pytest.approx(OMEGA, abs=4 * two.nutation_frequency_std)
    assert abs(skipped.alpha - ALPHA) < 4 * skipped.alpha_std
    assert skipped.samples == 850
    picked = fit_decay(t, q, r, modes=2, nutation_frequency=9.0)
    assert picked.nutation_frequency == pytest.approx(9.0, abs=0.1)  # hint picks the mode


def test_growing_oscillation_has_no_damping_time() -> None:
    rng = np.random.default_rng(12)
    s = make_signal(rng, snr_db=20.0, duration=4.0, alpha=0.2, amplitude=0.01)
    fit = fit_decay(s.t, s.q, s.r)
    assert fit.status is FitStatus.GROWING
    assert fit.alpha == pytest.approx(0.2, abs=4 * fit.alpha_std)
    assert fit.t_hat is None
    assert fit.t_hat_interval is None


def test_pure_spin_is_no_nutation() -> None:
    rng = np.random.default_rng(13)
    t = np.arange(1000) * 0.01
    for noise in (1e-6, 1e-3, 1.0):
        fit = fit_decay(t, noise * rng.standard_normal(t.size), noise * rng.standard_normal(t.size))
        assert fit.status is FitStatus.NO_NUTATION
        assert fit.t_hat is None
        assert fit.t_hat_interval is None
        assert not fit.converged


def test_short_record_gives_an_honest_skewed_interval() -> None:
    rng = np.random.default_rng(14)
    s = make_signal(rng, snr_db=15.0, duration=0.4)  # a sixth of a nutation period
    fit = fit_decay(s.t, s.q, s.r)
    assert fit.status in (FitStatus.CONVERGING, FitStatus.GROWING)
    assert not fit.converged
    assert fit.alpha_std > 0.2 * abs(ALPHA)
    assert fit.t_hat_interval is not None
    lo, hi = fit.t_hat_interval
    t_true = LN10 / -ALPHA
    assert lo < t_true
    assert hi is None or hi > t_true
    if fit.t_hat is not None and hi is not None:
        assert hi - fit.t_hat > fit.t_hat - lo


def test_converge_threshold_is_configurable() -> None:
    rng = np.random.default_rng(15)
    s = make_signal(rng, snr_db=20.0, duration=1.0)
    fit = fit_decay(s.t, s.q, s.r)
    rel = fit.alpha_std / abs(fit.alpha)
    assert fit_decay(s.t, s.q, s.r, converge_rel_std=rel * 1.1).converged
    assert not fit_decay(s.t, s.q, s.r, converge_rel_std=rel * 0.9).converged


def test_given_noise_std_scales_the_covariance() -> None:
    rng = np.random.default_rng(16)
    s = make_signal(rng, snr_db=20.0, duration=3.0)
    fit = fit_decay(s.t, s.q, s.r, noise_std=2 * s.noise_std)
    est = fit_decay(s.t, s.q, s.r)
    assert fit.alpha == pytest.approx(est.alpha)
    assert fit.alpha_std / est.alpha_std == pytest.approx(2 * s.noise_std / est.noise_std)


def test_time_window() -> None:
    rng = np.random.default_rng(17)
    s = make_signal(rng, snr_db=20.0, duration=5.0)
    fit = fit_decay(s.t, s.q, s.r, start=1.0, end=3.0)
    assert fit.samples == 201
    assert fit.time == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("t", "q", "r", "message"),
    [
        ([0.0, 0.01, float("nan")] + [0.1 * i for i in range(1, 20)], None, None, "NaN"),
        ([0.0, 0.02, 0.01] + [0.1 * i for i in range(1, 20)], None, None, "strictly increasing"),
        ([0.01 * i for i in range(5)], None, None, "at least 8"),
    ],
)
def test_bad_input_raises_estimation_error(
    t: list[float], q: list[float] | None, r: list[float] | None, message: str
) -> None:
    n = len(t)
    with pytest.raises(EstimationError, match=message):
        fit_decay(t, q or [0.01] * n, r or [0.02] * n)


def test_mismatched_lengths_and_bad_options() -> None:
    with pytest.raises(EstimationError, match="length"):
        fit_decay([0.0, 1.0], [0.0], [0.0, 1.0])
    t = np.arange(50) * 0.01
    with pytest.raises(ParameterError):
        fit_decay(t, t, t, modes=3)
    with pytest.raises(ParameterError):
        fit_decay(t, t, t, noise_std=-1.0)
