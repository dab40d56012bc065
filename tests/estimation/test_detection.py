"""The NO_NUTATION test works on the signal-to-noise ratio, not on an amplitude."""

from __future__ import annotations

import numpy as np
from estimation_signals import make_signal

from nutation_sim.estimation import FitStatus, detection_threshold, fit_decay


def test_false_alarms_are_rare_at_any_noise_level() -> None:
    rng = np.random.default_rng(40)
    t = np.arange(400) * 0.01
    alarms = 0
    runs = 0
    for noise in (1e-7, 1e-3, 10.0):
        for _ in range(40):
            fit = fit_decay(t, noise * rng.standard_normal(400), noise * rng.standard_normal(400))
            alarms += fit.status is not FitStatus.NO_NUTATION
            runs += 1
    assert alarms <= 2  # p_fa = 1e-3 nominal; 120 runs


def test_statistic_is_scale_invariant() -> None:
    rng = np.random.default_rng(41)
    t = np.arange(300) * 0.01
    q, r = rng.standard_normal(300), rng.standard_normal(300)
    a, b = fit_decay(t, 1e-6 * q, 1e-6 * r), fit_decay(t, 1e3 * q, 1e3 * r)
    assert abs(a.detection_statistic - b.detection_statistic) < 1e-6 * a.detection_statistic + 1e-9


def test_weak_but_sufficient_signal_is_detected() -> None:
    """A record whose total SNR is ~4x the threshold is detected, whatever its amplitude."""
    rng = np.random.default_rng(42)
    n = 400
    threshold = detection_threshold(n)
    for amplitude in (1e-6, 1.0):
        # per-sample SNR so that sum |mu|^2 / E|w|^2 ~ 4 threshold (alpha = -0.4, 4 s)
        energy = float(np.sum(np.exp(2 * -0.4 * np.arange(n) * 0.01)))
        snr_db = 10 * np.log10(4 * threshold / energy)
        for _ in range(10):
            s = make_signal(rng, snr_db=snr_db, duration=4.0, amplitude=amplitude)
            fit = fit_decay(s.t, s.q, s.r)
            assert fit.status is not FitStatus.NO_NUTATION
            assert fit.detection_statistic > threshold
