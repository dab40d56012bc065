"""Bias-aware estimators: a constant gyro offset per lateral axis (batch and EKF), the
EKF's Gauss-Markov drift states, the bound with the offset, saturated samples, gaps,
and telemetry from the flight-like gyro model (jitter, drops, quantization)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nutation_sim.core.gyro import GyroSpec, measure_series
from nutation_sim.errors import ParameterError
from nutation_sim.estimation import (
    FitStatus,
    OnlineDecayEstimator,
    crb_alpha_elliptic,
    crb_elliptic,
    fit_decay,
)

# The flight-like gyro case: alpha = -0.23 /s, 80 Hz, 12 s, 1.5 mrad/s per axis.
ALPHA, OMEGA, AMPLITUDE, RATE, DURATION, NOISE = -0.23, 2.3, 0.05, 80.0, 12.0, 1.5e-3
LN10 = math.log(10.0)
T_TRUE = LN10 / -ALPHA


def _signal(
    rng: np.random.Generator, bias: tuple[float, float], t: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if t is None:
        t = np.arange(round(DURATION * RATE)) / RATE
    z = AMPLITUDE * np.exp(1j * rng.uniform(0, 2 * math.pi) + (ALPHA + 1j * OMEGA) * t)
    q = z.real + bias[0] + NOISE * rng.standard_normal(t.size)
    r = z.imag + bias[1] + NOISE * rng.standard_normal(t.size)
    return t, q, r


def _feed(est: OnlineDecayEstimator, t: np.ndarray, q: np.ndarray, r: np.ndarray) -> None:
    for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
        est.update(ti, qi, ri)


def _covers(interval: tuple[float, float | None] | None) -> bool:
    if interval is None:
        return False
    lo, hi = interval
    return lo <= T_TRUE and (hi is None or hi >= T_TRUE)


def test_bound_with_the_offset() -> None:
    t = np.arange(round(DURATION * RATE)) / RATE
    args = {"amplitude": AMPLITUDE, "alpha": ALPHA, "omega": OMEGA, "noise_var": 2 * NOISE**2}
    plain = crb_alpha_elliptic(t, **args)
    biased = crb_alpha_elliptic(t, **args, bias=True)
    assert plain <= biased < 1.05 * plain  # 4.4 nutation periods: nearly orthogonal
    short = t[: round(1.0 * RATE)]  # 0.37 periods: the offset trades off against the decay
    assert crb_alpha_elliptic(short, **args, bias=True) > 2.0 * crb_alpha_elliptic(short, **args)
    cov = crb_elliptic(t, **args, bias=True)
    assert cov.shape == (8, 8)
    # The offset of z = q + i r is known to about the noise over the record, s_g / sqrt(N).
    assert math.sqrt(cov[6, 6]) == pytest.approx(NOISE / math.sqrt(t.size), rel=0.1)


def test_batch_fit_reports_the_bias_with_its_std() -> None:
    rng = np.random.default_rng(40)
    bias = (0.011, -0.007)
    t, q, r = _signal(rng, bias)
    fit = fit_decay(t, q, r, bias=True)
    assert fit.bias_q is not None and fit.bias_r is not None
    assert abs(fit.alpha - ALPHA) < 4.0 * fit.alpha_std
    assert abs(fit.bias_q - bias[0]) < 4.0 * fit.bias_q_std
    assert abs(fit.bias_r - bias[1]) < 4.0 * fit.bias_r_std
    assert fit.bias_q_std == pytest.approx(NOISE / math.sqrt(t.size), rel=0.2)
    out = fit.to_dict()
    assert out["bias_q"] == pytest.approx(fit.bias_q)
    assert out["bias_r_std"] == pytest.approx(fit.bias_r_std)
    # Without the offset in the model the same data give a much wider miss.
    plain = fit_decay(t, q, r)
    assert plain.bias_q is None and plain.to_dict()["bias_q"] is None
    assert abs(plain.alpha - ALPHA) > 3.0 * abs(fit.alpha - ALPHA)


def test_a_pure_bias_is_not_a_nutation() -> None:
    rng = np.random.default_rng(41)
    t = np.arange(960) / RATE
    q = 0.01 + NOISE * rng.standard_normal(t.size)
    r = -0.02 + NOISE * rng.standard_normal(t.size)
    fit = fit_decay(t, q, r, bias=True)
    assert fit.status is FitStatus.NO_NUTATION
    assert fit.bias_q == pytest.approx(0.01, abs=4 * fit.bias_q_std)


def test_an_undetected_nutation_reports_the_bias_of_the_offset_alone() -> None:
    """No nutation: the fitted "nutation" is a noise mode, and a slow one traded off
    against the offset (bias std ~1e4-1e5 rad/s on 48 and 72 samples before). The
    bias is then the offset alone: the mean, with the standard error of the mean."""
    rng = np.random.default_rng(46)
    for n in (32, 48, 72, 108):
        t = np.arange(n) / RATE
        q = 0.01 + NOISE * rng.standard_normal(n)
        r = -0.02 + NOISE * rng.standard_normal(n)
        est = OnlineDecayEstimator(bias=True)
        _feed(est, t, q, r)
        for fit in (fit_decay(t, q, r, bias=True), est.estimate()):
            assert fit.status is FitStatus.NO_NUTATION, n
            assert fit.bias_q == pytest.approx(float(np.mean(q)), abs=1e-12)
            assert fit.bias_r == pytest.approx(float(np.mean(r)), abs=1e-12)
            assert fit.bias_q_std == pytest.approx(NOISE / math.sqrt(n), rel=0.35), n
            assert fit.bias_r_std == pytest.approx(NOISE / math.sqrt(n), rel=0.35), n
            assert fit.message_fields()["has_bias"]


def _gap_case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """16 s of the gyro case without samples from 6 to 9 s, offsets up to A/4."""
    t = np.arange(round(16.0 * RATE)) / RATE
    t = t[(t < 6.0) | (t > 9.0)]
    b = rng.uniform(-0.25, 0.25, 2) * AMPLITUDE
    return _signal(rng, (float(b[0]), float(b[1])), t)


def test_a_fit_restarted_after_a_gap_finds_the_nutation_under_a_larger_offset() -> None:
    """After the gap the nutation (6.3 mrad/s) is weaker than the offset (up to
    17.7 mrad/s): the seed used to drop the nutation's pencil pole as the strongest,
    and the fit converged to alpha ~ 0 (60 of 100 restarted runs, coverage 0.83 by
    the width of those intervals alone). Both the batch fit of the data after the gap
    and the restarted EKF find the nutation, with intervals that cover (the benchmark
    measures 100 runs)."""
    rng = np.random.default_rng(47)
    runs, covered, near_bound = 16, 0, 0
    for _ in range(runs):
        t, q, r = _gap_case(rng)
        after = t > 9.0
        batch = fit_decay(t[after], q[after], r[after], bias=True)
        est = OnlineDecayEstimator(bias=True)
        _feed(est, t, q, r)
        assert est.gap_restarts == 1 and est.initialised
        ekf = est.estimate()
        for fit in (batch, ekf):
            assert abs(fit.nutation_frequency - OMEGA) < 0.05
        assert batch.alpha_std < 0.02  # the bound after the gap: 0.011 1/s
        # The check filter's disagreement inflates the interval only when it is in
        # its linear range (7 of these 16 were inflated 10-40x by a check that was not).
        near_bound += ekf.alpha_std < 0.02
        covered += _covers(ekf.t_hat_interval)
    assert covered >= runs - 2
    assert near_bound >= runs - 2


def test_monte_carlo_with_random_biases_batch_and_online() -> None:
    """30 runs of the gyro case with offsets up to a quarter of the amplitude: both
    estimators near the bound with the offset (the benchmark measures 200 runs) and
    their 95 % intervals honest."""
    rng = np.random.default_rng(42)
    t = np.arange(round(DURATION * RATE)) / RATE
    bound = crb_alpha_elliptic(
        t, amplitude=AMPLITUDE, alpha=ALPHA, omega=OMEGA, noise_var=2 * NOISE**2, bias=True
    )
    runs = 30
    err: dict[str, list[float]] = {"batch": [], "ekf": []}
    covered = {"batch": 0, "ekf": 0}
    for _ in range(runs):
        b = rng.uniform(-0.25, 0.25, 2) * AMPLITUDE
        t, q, r = _signal(rng, (float(b[0]), float(b[1])))
        ekf = OnlineDecayEstimator(bias=True)
        _feed(ekf, t, q, r)
        for name, fit in (("batch", fit_decay(t, q, r, bias=True)), ("ekf", ekf.estimate())):
            err[name].append(fit.alpha - ALPHA)
            covered[name] += _covers(fit.t_hat_interval)
    for name in ("batch", "ekf"):
        efficiency = bound / float(np.mean(np.square(err[name])))
        assert efficiency > 0.55, name  # 30 runs: MC spread of the efficiency ~ 0.26
        assert covered[name] >= 0.85 * runs, name


def test_online_bias_estimate_and_its_std() -> None:
    rng = np.random.default_rng(43)
    t, q, r = _signal(rng, (-0.01, 0.005))
    est = OnlineDecayEstimator(bias=True)
    _feed(est, t, q, r)
    fit = est.estimate()
    assert fit.status is FitStatus.CONVERGED
    assert fit.bias_q is not None and fit.bias_r is not None
    assert abs(fit.bias_q + 0.01) < 4.0 * fit.bias_q_std
    assert abs(fit.bias_r - 0.005) < 4.0 * fit.bias_r_std
    assert fit.bias_q_std == pytest.approx(NOISE / math.sqrt(t.size), rel=0.3)


def test_online_gauss_markov_drift_states_follow_a_drifting_bias() -> None:
    """A bias drifting by several noise levels over the run (Gauss-Markov, sigma 3 mrad/s,
    tau 5 s): the drift states follow it; a constant-bias filter is misled."""
    sigma, corr = 3e-3, 5.0
    hits = {"drift": 0, "constant": 0}
    runs = 8
    for seed in range(runs):
        rng = np.random.default_rng(100 + seed)
        t = np.arange(round(DURATION * RATE)) / RATE
        spec = GyroSpec(
            angle_random_walk=NOISE / math.sqrt(RATE),
            bias_instability=sigma,
            bias_correlation_time=corr,
            turn_on_bias=(0.004, -0.006, 0.0),
            seed=seed,
        )
        z = AMPLITUDE * np.exp(1j * rng.uniform(0, 2 * math.pi) + (ALPHA + 1j * OMEGA) * t)
        truth = np.stack([np.full(t.size, 10.0), z.real, z.imag], axis=1)
        out = measure_series(spec, t, truth)
        drift = OnlineDecayEstimator(bias=True, bias_drift_std=sigma, bias_correlation_time=corr)
        constant = OnlineDecayEstimator(bias=True)
        for est in (drift, constant):
            _feed(est, out.t, out.rates[:, 1], out.rates[:, 2])
        hits["drift"] += _covers(drift.estimate().t_hat_interval)
        hits["constant"] += _covers(constant.estimate().t_hat_interval)
    assert hits["drift"] >= runs - 1
    assert hits["drift"] > hits["constant"]


def test_saturated_samples_are_flagged_and_left_out() -> None:
    rng = np.random.default_rng(44)
    t, q, r = _signal(rng, (0.0, 0.0))
    q[100:110] = 0.5  # clipped at the range
    fit = fit_decay(t, q, r, bias=True, saturation=0.5)
    assert fit.saturated == 10 and fit.samples == t.size - 10
    assert abs(fit.alpha - ALPHA) < 4.0 * fit.alpha_std
    est = OnlineDecayEstimator(bias=True, saturation=0.5)
    _feed(est, t, q, r)
    assert est.saturated == 10
    assert est.estimate().saturated == 10
    assert not est.update(t[-1] + 0.01, 0.0, 0.0, saturated=True)
    assert est.saturated == 11
    with pytest.raises(ParameterError, match="saturation"):
        fit_decay(t, q, r, saturation=math.nan)


def test_a_gap_longer_than_the_nutation_period_restarts_the_online_fit() -> None:
    """By default (the issue's rule) any gap longer than a period restarts the fit,
    flagged; ``bridge_gaps`` propagates across one the filter can bridge (3.5 s, once
    settled) and still restarts across one it cannot (296 s: sigma_Omega x gap beyond
    the linear range)."""
    rng = np.random.default_rng(45)
    alpha = -0.003
    t = np.arange(round(310.0 * RATE)) / RATE
    t = t[(t < 4.0) | (t > 300.0)]
    z = AMPLITUDE * np.exp(0.4j + (alpha + 1j * OMEGA) * t)
    q = z.real + 0.005 + NOISE * rng.standard_normal(t.size)
    r = z.imag + NOISE * rng.standard_normal(t.size)
    i_gap = int(np.searchsorted(t, 300.0))
    for bridge_gaps in (False, True):
        est = OnlineDecayEstimator(bias=True, bridge_gaps=bridge_gaps)
        _feed(est, t[:i_gap], q[:i_gap], r[:i_gap])
        assert est.initialised and est.gap_restarts == 0
        est.update(t[i_gap], q[i_gap], r[i_gap])
        assert est.gap_restarts == 1 and est.gaps_bridged == 0
        assert est.estimate().status in (FitStatus.RESET, FitStatus.WAITING)
        _feed(est, t[i_gap + 1 :], q[i_gap + 1 :], r[i_gap + 1 :])
        fit = est.estimate()
        assert fit.status in (FitStatus.CONVERGED, FitStatus.CONVERGING)
        assert abs(fit.alpha - alpha) < 4.5 * fit.alpha_std
    # Settled, a gap of 3.5 s (> the 2.7 s period): restarted by default, bridged on
    # request; a gap shorter than a period is no gap at all.
    t2, q2, r2 = _signal(rng, (0.0, 0.0))
    for lo, hi, bridge_gaps, restarts, bridged in (
        (8.0, 11.5, False, 1, 0),
        (8.0, 11.5, True, 0, 1),
        (4.0, 5.0, False, 0, 0),
    ):
        other = OnlineDecayEstimator(bias=True, bridge_gaps=bridge_gaps)
        keep = (t2 < lo) | (t2 > hi)
        _feed(other, t2[keep], q2[keep], r2[keep])
        assert (other.gap_restarts, other.gaps_bridged) == (restarts, bridged)
        fit = other.estimate()
        if restarts:
            # Only the 0.5 s after the gap: the fit starts over and has not locked.
            assert not other.initialised and 0 < fit.samples <= int(keep[t2 > hi].sum())
        else:
            assert abs(fit.alpha - ALPHA) < 4.5 * fit.alpha_std


def test_flight_like_gyro_telemetry() -> None:
    """The gyro model with ARW, bias instability, turn-on bias, quantization, jitter and
    drops: both bias-aware estimators cover the true damping time."""
    runs, covered = 6, {"batch": 0, "ekf": 0}
    for seed in range(runs):
        rng = np.random.default_rng(200 + seed)
        t = np.arange(round(DURATION * 400.0)) / 400.0  # dense truth, resampled by the gyro
        z = AMPLITUDE * np.exp(1j * rng.uniform(0, 2 * math.pi) + (ALPHA + 1j * OMEGA) * t)
        truth = np.stack([np.full(t.size, 10.0), z.real, z.imag], axis=1)
        spec = GyroSpec(
            angle_random_walk=NOISE / math.sqrt(RATE),
            bias_instability=2e-4,
            bias_correlation_time=300.0,
            turn_on_bias=(0.0, 0.01, -0.008),
            quantization=1e-3,
            rate=RATE,
            timestamp_jitter=1e-3,
            drop_probability=0.02,
            seed=seed,
        )
        out = measure_series(spec, t, truth)
        assert out.t.size < t.size / 5 * 0.99
        assert np.all(np.diff(out.t) > 0)
        ekf = OnlineDecayEstimator(bias=True)
        _feed(ekf, out.t, out.rates[:, 1], out.rates[:, 2])
        batch = fit_decay(out.t, out.rates[:, 1], out.rates[:, 2], bias=True)
        covered["batch"] += _covers(batch.t_hat_interval)
        covered["ekf"] += _covers(ekf.estimate().t_hat_interval)
    assert covered["batch"] >= runs - 1 and covered["ekf"] >= runs - 1


def test_bad_bias_options() -> None:
    with pytest.raises(ParameterError, match="bias_drift_std"):
        OnlineDecayEstimator(bias=True, bias_drift_std=-1.0)
    with pytest.raises(ParameterError, match="bias=True"):
        OnlineDecayEstimator(bias_drift_std=1e-3, bias_correlation_time=5.0)
    with pytest.raises(ParameterError, match="bias_correlation_time"):
        OnlineDecayEstimator(bias=True, bias_drift_std=1e-3)
    with pytest.raises(ParameterError, match="saturation"):
        OnlineDecayEstimator(saturation=0.0)
