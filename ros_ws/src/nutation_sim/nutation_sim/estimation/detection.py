"""Is there a nutation above the noise? A test on the energy the fit explains.

With r the residuals of the fitted damped exponential(s) and s_g^2 the per-axis noise
variance, the statistic is

    D = (sum |z|^2 - sum |r|^2) / (2 s_g^2),

the energy the model explains in units of the complex noise variance (for a known
frequency and decay it is the periodogram ordinate, exponentially distributed with
mean 1 under pure noise; for a true signal it is about the signal-to-noise ratio of
the whole record, sum |mu_n|^2 / E|w|^2). Searching over frequency is like taking the
largest of about N independent ordinates (P(max > x) ~ N exp(-x)); the free decay
rate (and a second mode) fatten the tail further. The threshold

    ln(N) + ln(modes) + slope_m ln(1 / p_fa) + offset_m

keeps the false-alarm probability near p_fa whatever the noise level: the test is on
the signal-to-noise ratio, not on an amplitude. slope_m and offset_m were fitted to
the 90 % and 99 % quantiles of D - ln(N) - ln(modes) over Monte-Carlo fits of pure
complex white noise (N = 50 to 2000, 300 runs each: 4.5 and 8.1 for one mode, 10.7
and 15.7 for two; the quantiles fall slowly with N, so the threshold errs towards
NO_NUTATION for long records). The elliptic model (the estimators' default: two
counter-rotating phasors with a common pole) was measured the same way: 4.4 and 8.2
for one mode (slope 1.65, offset 0.63, rounded up to 1.0), 9.4 and 13.2 for two (below
the circular two-mode quantiles, whose constants it keeps).
tests/estimation/test_detection.py checks the false-alarm rate and the detection of a
signal well above the threshold.
"""

from __future__ import annotations

import math

from nutation_sim.errors import ParameterError

DEFAULT_FALSE_ALARM = 1e-3
# Tail slope per e-fold of false-alarm probability and offset, per number of modes.
# Keys: (modes, elliptic).
_SLOPE = {(1, False): 1.55, (2, False): 2.1, (1, True): 1.65, (2, True): 2.1}
_OFFSET = {(1, False): 1.0, (2, False): 6.0, (1, True): 1.0, (2, True): 6.0}


def detection_threshold(
    samples: int,
    *,
    false_alarm: float = DEFAULT_FALSE_ALARM,
    modes: int = 1,
    elliptic: bool = False,
) -> float:
    """Threshold on D for ``samples`` complex samples and false-alarm probability.

    ``elliptic``: the nutation is fitted as an ellipse (two counter-rotating phasors).
    """
    if not 0.0 < false_alarm < 1.0:
        raise ParameterError(f"false_alarm must be in (0, 1), got {false_alarm!r}")
    key = (modes, bool(elliptic))
    if key not in _SLOPE:
        raise ParameterError(f"modes must be 1 or 2, got {modes!r}")
    n = max(int(samples), 2)
    return math.log(n) + math.log(modes) + _SLOPE[key] * math.log(1.0 / false_alarm) + _OFFSET[key]


def detection_statistic(total_energy: float, residual_energy: float, noise_var: float) -> float:
    """D = (total - residual) / (2 s_g^2); energies are sums of squared real components."""
    if noise_var <= 0.0 or not math.isfinite(noise_var):
        return math.inf if total_energy > residual_energy else 0.0
    return max(total_energy - residual_energy, 0.0) / (2.0 * noise_var)
