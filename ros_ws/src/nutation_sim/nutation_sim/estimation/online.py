"""Online estimate of the nutation decay: an EKF on the elliptic nutation.

The lateral rates z = q + i k r of the nutation mode trace an ellipse, not a circle
(the slider acts on r only; Iy != Iz without the inertia weighting): two
counter-rotating phasors with a common pole,

    z(t) = w1(t) + w2(t),  w1(t + dt) = exp((alpha + i Omega) dt) w1(t),
                           w2(t + dt) = exp((alpha - i Omega) dt) w2(t).

The state is [Re w1, Im w1, Re w2, Im w2, alpha, Omega] (``elliptic=False``: the
circular [Re z, Im z, alpha, Omega]), held by a
:class:`~nutation_sim.estimation.phasor_filter.PhasorFilter`. It propagates exactly
between any two sample times, so irregular steps and gaps need no special case.
alpha and Omega are constants without process noise: the filter is then a
recursive Gauss-Newton solution of the least-squares fit, and its covariance
approaches the Cramer-Rao bound (the two extra states cost a few per cent of
information once the record spans a nutation period, more below). Cost per sample
is constant (a few 6x6 products).

Start-up: the samples are buffered and fitted in batch (pencil + least squares,
``batch.solve``) when the buffer holds ``init_samples``, then each time it has grown by
INIT_GROWTH, until
the fit is locked: the nutation is detected, sigma_alpha T and sigma_Omega T over
the buffer's span T are below LOCK_RADIANS, so that the phase and log-amplitude the
filter predicts are within its linear range, and (elliptic) T spans LOCK_PERIODS
nutation periods, so that the counter-rotating phasor is determined too. The filter
then starts from the fit's state and covariance (propagated to the last buffered
sample), which is the exact posterior of the buffered data: nothing is counted twice
and nothing is wasted. With
a prior Omega (p (Ix - Iy) / Iy, see ``lateral.nutation_frequency``) the start-up fit
is also tried from it and the better of the two fits is kept; the prior only seeds
the fit (the slider shifts the true nutation frequency, so it is not used as
information). The buffer is capped at ``max_init_samples``.

Noise: with ``noise_std`` given, R = s_g^2 diag(1, k^2). Otherwise the filter runs
with the initial estimate s0^2 and rescales: without process noise and with a diffuse
prior, P is proportional to R, so the true covariance is c P with
c = sum(nu' S^-1 nu) / (2n - m) from the innovations (m states; the prediction-error
decomposition of the residual sum of squares), seeded with the start-up fit's RSS.
With ``noise_std`` given, c = 1 unless that chi-square rejects the given noise (the
model misfit exceeds it: then c is the chi-square ratio, the residual variance).

Honesty checks (model error, e.g. the slider's leftover transient or nonlinear terms,
is not noise and is not seen by c when it is smooth):

- consistency: half of ``min_periods`` nutation periods after the first used sample,
  a second, check filter starts from the main filter's state with its covariance
  inflated CHECK_INFLATION times (a weak prior), so that it estimates alpha and Omega
  from the later data (after CHECK_FULL samples every CHECK_STRIDE-th, to keep the
  cost down). Nested
  estimates of a correct model differ by
  d^2 ~ var_check - var_main; when d^2 exceeds CONSISTENCY_CHI2 times that, the excess
  d^2 - (var_check - var_main) is added to the reported variance (a model-error term;
  the estimate itself stays the efficient one). Cost: a quarter of a second filter.
- CONVERGED needs ``min_periods`` nutation periods of data after the first used sample
  (the ellipse, the decay and the frequency separate only over a period) besides
  alpha_std / |alpha| below ``converge_rel_std`` with that model-error term included.
  The start-up fits report at most CONVERGING (with ``min_periods`` > 0).

Time: a sample at or before the previous one is dropped and counted; a jump back by
more than ``backward_reset`` seconds is a new run and resets the filter (status RESET
until it has initialised again). Non-finite samples are dropped and counted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.estimation.batch import (
    Solution,
    bias_params,
    constant_offsets,
    noise_misfit,
    nutation_params,
    refine,
    solution_from,
    solve,
)
from nutation_sim.estimation.detection import (
    DEFAULT_FALSE_ALARM,
    detection_statistic,
    detection_threshold,
)
from nutation_sim.estimation.lateral import axis_ratio
from nutation_sim.estimation.phasor_filter import LOCK_RADIANS, PhasorFilter
from nutation_sim.estimation.result import DecayFit, FitStatus, build_fit, empty_fit

METHOD = "ekf"
# Floor of the filter's noise variance [rad^2/s^2] (1e-10 rad/s, far below any gyro),
# so that noise-free or all-zero data cannot make the innovation covariance singular.
MIN_NOISE_VAR = 1e-20
# The filter starts once the start-up fit is within its linear range (LOCK_RADIANS)
# and (elliptic model) the buffer spans this many nutation periods: over a shorter
# span the counter-rotating phasor is poorly determined, and the filter, which does
# not re-linearise past samples, would keep the linearisation error.
LOCK_PERIODS = 0.5
# With a gyro bias in the model (constant, or drifting too), a whole period: over less,
# the offset trades off against the ellipse and the decay (the bound with the offset is
# 2x at 0.37 periods), and the filters keep that start-up linearisation error; the
# check filter, started from the main one with a weak prior, can then go astray and
# keep the estimate from converging. With drift states the start-up fit's offset is
# constant, so a drift that moves it by more than DRIFT_LOCK_NOISE noise levels over a
# period (a fast one, e.g. tau 5 s, sigma 2 s_g) keeps the half-period lock instead.
LOCK_PERIODS_BIAS = 1.0
DRIFT_LOCK_NOISE = 0.5
INIT_GROWTH = 1.5  # the start-up buffer is refitted each time it grows by this factor
REPORT_GROWTH = 1.2  # estimate() refits the buffer for its report after this growth
CHECK_INFLATION = 1e3  # the check filter's prior: the main covariance times this
CONSISTENCY_CHI2 = 6.63  # 99 % point of chi-square(1): main and check disagree beyond it
CHECK_MIN_SAMPLES = 8  # the check filter's samples before its estimate counts
CHECK_STRIDE = 4  # after CHECK_FULL samples the check filter takes every 4th sample
CHECK_FULL = 64  # (a diagnostic: about a quarter of the cost of a second filter)


def _check_bias_options(
    bias: bool, drift_std: float, corr_time: float | None, saturation: float | None
) -> tuple[float, float] | None:
    """Validate the bias options; (drift sigma [rad/s], correlation time [s]) or None."""
    if not (math.isfinite(drift_std) and drift_std >= 0.0):
        raise ParameterError(f"bias_drift_std must be finite and >= 0 rad/s, got {drift_std!r}")
    if saturation is not None and not (math.isfinite(saturation) and saturation > 0.0):
        raise ParameterError(f"saturation must be finite and > 0 rad/s, got {saturation!r}")
    if drift_std == 0.0:
        return None
    if not bias:
        raise ParameterError("bias_drift_std needs bias=True (the drift is of the bias)")
    if corr_time is None or not (math.isfinite(corr_time) and corr_time > 0.0):
        raise ParameterError(
            f"bias_correlation_time must be finite and > 0 s with a drift, got {corr_time!r}"
        )
    return float(drift_std), float(corr_time)


class OnlineDecayEstimator:
    """Recursive estimate of alpha, Omega from body-rate samples, one at a time.

    Args:
        nutation_frequency: prior Omega [rad/s] (p (Ix - Iy)/Iy); None: from the data.
        nutation_frequency_std: spread of that prior [rad/s], default 10 % of |Omega|
            (the slider shifts the nutation frequency); a start-up fit from the data
            alone that lands more than 5 spreads away is discarded.
        inertia: (Ix, Iy, Iz) [kg m^2] to weight elliptic motion circular.
        noise_std: per-axis rate noise [rad/s]; None: estimated from the innovations.
        converge_rel_std: converged once alpha_std / |alpha| is below this [1].
        init_samples: samples buffered before the first start-up fit (>= 8).
        max_init_samples: the start-up buffer grows up to this many samples while
            the fit is not yet locked; the filter then starts regardless. Until then
            :meth:`estimate` reports a fit of the whole buffer (refitted when it grew).
        skip_transient: seconds after the first sample to ignore (slider transient).
        backward_reset: a time jump back by more than this [s] resets the filter.
        false_alarm: false-alarm probability of the NO_NUTATION test.
        elliptic: model the nutation as an ellipse (two counter-rotating phasors with
            a common pole); False: one circular phasor.
        min_periods: nutation periods of data (from the first used sample) before
            CONVERGED; the consistency check starts at half of it. 0 turns both off.
        bias: estimate a constant gyro offset per lateral axis (two more states,
            reported with their standard deviations).
        bias_drift_std: with ``bias``, the offset also drifts as a first-order
            Gauss-Markov process of this stationary standard deviation [rad/s] per
            axis (two more states); 0: a constant offset.
        bias_correlation_time: that process's correlation time [s] (needed when
            ``bias_drift_std`` > 0).
        saturation: gyro range [rad/s]; a sample with |q| or |r| at or above it is
            saturated: counted in ``saturated`` and left out (as is one fed with
            ``saturated=True``).
        bridge_gaps: propagate the filter across a gap longer than a nutation
            period when it can, instead of restarting the fit (see Gaps below).

    Gaps (by default): once the filter runs, a gap between samples longer than one
    nutation period restarts the fit from the next sample, flagged: counted in
    ``gap_restarts``, and the status is RESET until it has initialised again.
    ``bridge_gaps=True`` instead propagates the filter exactly across such a gap when
    it can (counted in ``gaps_bridged``): when the phase and log-amplitude it predicts
    across the gap are uncertain by less than LOCK_RADIANS (sigma_Omega gap,
    sigma_alpha gap), so that the sample after it is within the linear range; a gap it
    cannot bridge restarts the fit as above. Bridging keeps the data before the gap,
    which restarting throws away: a restarted fit has only the (weaker, decayed)
    signal after the gap, so its alpha is much less precise, though still efficient
    against its own bound (``bench_estimation.py --gyro-only`` compares the two).
    """

    def __init__(
        self,
        *,
        nutation_frequency: float | None = None,
        nutation_frequency_std: float | None = None,
        inertia: Sequence[float] | None = None,
        noise_std: float | None = None,
        converge_rel_std: float = 0.1,
        init_samples: int = 32,
        max_init_samples: int = 1024,
        skip_transient: float = 0.0,
        backward_reset: float = 1.0,
        false_alarm: float = DEFAULT_FALSE_ALARM,
        elliptic: bool = True,
        min_periods: float = 1.0,
        bias: bool = False,
        bias_drift_std: float = 0.0,
        bias_correlation_time: float | None = None,
        saturation: float | None = None,
        bridge_gaps: bool = False,
    ) -> None:
        if nutation_frequency is not None and not math.isfinite(nutation_frequency):
            raise ParameterError(f"nutation_frequency must be finite, got {nutation_frequency!r}")
        if nutation_frequency_std is not None and not (
            math.isfinite(nutation_frequency_std) and nutation_frequency_std > 0.0
        ):
            raise ParameterError(
                f"nutation_frequency_std must be finite and > 0, got {nutation_frequency_std!r}"
            )
        if noise_std is not None and not (math.isfinite(noise_std) and noise_std > 0.0):
            raise ParameterError(f"noise_std must be finite and > 0, got {noise_std!r}")
        if not (math.isfinite(converge_rel_std) and converge_rel_std > 0.0):
            raise ParameterError(f"converge_rel_std must be > 0, got {converge_rel_std!r}")
        if init_samples < 8:
            raise ParameterError(f"init_samples must be >= 8, got {init_samples}")
        if max_init_samples < init_samples:
            raise ParameterError(
                f"max_init_samples ({max_init_samples}) must be >= init_samples ({init_samples})"
            )
        if not (math.isfinite(skip_transient) and skip_transient >= 0.0):
            raise ParameterError(f"skip_transient must be >= 0 s, got {skip_transient!r}")
        if not (math.isfinite(backward_reset) and backward_reset > 0.0):
            raise ParameterError(f"backward_reset must be > 0 s, got {backward_reset!r}")
        if not (math.isfinite(min_periods) and min_periods >= 0.0):
            raise ParameterError(f"min_periods must be >= 0, got {min_periods!r}")
        self._drift = _check_bias_options(bias, bias_drift_std, bias_correlation_time, saturation)
        self._bias = bool(bias)
        self._saturation = saturation
        self._bridge_gaps = bool(bridge_gaps)
        self._prior_omega = nutation_frequency
        self._prior_omega_std = nutation_frequency_std
        self._inertia = None if inertia is None else tuple(float(v) for v in inertia)
        self._k = axis_ratio(self._inertia)
        self._noise_std = noise_std
        self._converge_rel_std = converge_rel_std
        self._init_samples = int(init_samples)
        self._max_init_samples = int(max_init_samples)
        self._skip_transient = skip_transient
        self._backward_reset = backward_reset
        self._false_alarm = false_alarm
        self._elliptic = bool(elliptic)
        # Parameters of the start-up fit, and the filter's states (plus the drift).
        self._fit_states = nutation_params(self._elliptic) + bias_params(self._bias)
        self._states = self._fit_states + (2 if self._drift is not None else 0)
        self._min_periods = float(min_periods)
        self.out_of_order = 0  # samples dropped for arriving at or before the previous one
        self.rejected = 0  # samples dropped for being NaN or infinite
        self.resets = 0  # resets, explicit or after a backward time jump
        self.saturated = 0  # samples left out as saturated
        self.gap_restarts = 0  # restarts after a gap longer than a nutation period
        self.gaps_bridged = 0  # such gaps the filter propagated across (bridge_gaps)
        self._clear(FitStatus.WAITING)

    # -- state ---------------------------------------------------------------

    def _clear(self, idle_status: FitStatus) -> None:
        self._idle_status = idle_status
        self._t_last: float | None = None
        self._t_first: float | None = None
        self._t_used: float | None = None  # first sample used (after the transient)
        self._buffer: list[tuple[float, float, float]] = []
        m = self._states
        self._main = PhasorFilter(
            np.zeros(m), np.zeros((m, m)), 0.0, self._elliptic, self._drift_z()
        )
        self._check: PhasorFilter | None = None
        self._check_start = 0.0  # when the check filter started [s]
        self._R = np.eye(2)
        self._noise_var0 = 1.0
        self._ready = False
        self._next_try = self._init_samples
        self._buffer_fit: DecayFit | None = None
        self._n = 0  # measurement updates
        self._sum_q = 0.0  # sum of nu' S^-1 nu
        self._sum_e = 0.0  # sum of y' R^-1 y
        self.first_converged: tuple[float, int] | None = None  # (time [s], samples)

    def reset(self) -> None:
        """Forget everything (e.g. after a dynamics reset); status RESET until restarted."""
        self.resets += 1
        self._clear(FitStatus.RESET)

    @property
    def initialised(self) -> bool:
        return self._ready

    @property
    def samples(self) -> int:
        """Samples used so far (buffered ones included)."""
        return self._n if self._ready else len(self._buffer)

    # -- samples -------------------------------------------------------------

    def _drift_z(self) -> tuple[np.ndarray, float] | None:
        """The drift's variance per component of z = q + i k r, and its correlation time."""
        if self._drift is None:
            return None
        sigma, corr = self._drift
        return sigma**2 * np.array([1.0, self._k**2]), corr

    def update(self, t: float, q: float, r: float, saturated: bool = False) -> bool:
        """Feed one sample: time [s], lateral rates q, r [rad/s]. True if it was used.

        ``saturated``: the gyro flagged the sample (it is counted and left out).
        """
        t, q, r = float(t), float(q), float(r)
        if not (math.isfinite(t) and math.isfinite(q) and math.isfinite(r)):
            self.rejected += 1
            return False
        if self._t_last is not None and t <= self._t_last:
            if self._t_last - t > self._backward_reset:
                self.reset()
            else:
                self.out_of_order += 1
                return False
        limit = self._saturation
        if saturated or (limit is not None and (abs(q) >= limit or abs(r) >= limit)):
            self.saturated += 1
            return False
        if self._ready and self._t_last is not None and t - self._t_last > self._period():
            if self._bridge_gaps and self._bridges(t - self._t_last):
                self.gaps_bridged += 1
            else:
                self.gap_restarts += 1
                self._clear(FitStatus.RESET)
                self._t_first = t - self._skip_transient  # no slider transient to skip again
        self._t_last = t
        if self._t_first is None:
            self._t_first = t
        if t < self._t_first + self._skip_transient:
            return False
        if self._t_used is None:
            self._t_used = t
        if not self._ready:
            self._buffer.append((t, q, r))
            if len(self._buffer) >= self._next_try:
                self._try_start()
            return True
        self._step(t, q, self._k * r)
        return True

    def _fit_buffer(self) -> tuple[Solution, np.ndarray, float, bool] | None:
        """The start-up fit of the buffer: solution, covariance, misfit factor, locked."""
        buf = np.asarray(self._buffer)
        t, z = buf[:, 0], buf[:, 1] + 1j * self._k * buf[:, 2]
        noise_var = None if self._noise_std is None else self._noise_std**2
        try:
            sol: Solution | None = solve(
                t,
                z,
                self._k,
                modes=1,
                noise_var=noise_var,
                elliptic=self._elliptic,
                nutation_hint=self._prior_omega,
                bias=self._bias,
            )
        except (EstimationError, ValueError, np.linalg.LinAlgError):
            sol = None
        if self._prior_omega is not None:
            sol = self._best_with_prior(t, z, sol, noise_var)
        if sol is None:
            return None
        # Start-up honesty: with a given noise, a residual above it (model misfit)
        # inflates the covariance by the residual chi-square ratio.
        misfit = self._noise_misfit(sol.rss / sol.noise_var, 2 * t.size - sol.theta.size)
        cov = sol.cov * misfit
        span = float(t[-1] - t[0])
        ia = sol.i_alpha
        # Locked: the model's phase and log-amplitude over the buffer are known to a
        # fraction of a radian, so the filter's linearisation holds from here on.
        locked = (
            (not self._elliptic or span * abs(sol.omega) >= 2.0 * math.pi * self._lock_periods(sol))
            and math.sqrt(cov[ia, ia]) * span < LOCK_RADIANS
            and math.sqrt(cov[ia + 1, ia + 1]) * span < LOCK_RADIANS
            and detection_statistic(sol.total, sol.rss, sol.noise_var * misfit)
            > self._threshold(t.size)
        )
        self._buffer_fit = self._fit_from(sol, cov, misfit, t, z)
        return sol, cov, misfit, locked

    def _try_start(self) -> None:
        """Fit the buffer; start the filter once the fit is locked (or the buffer full)."""
        fitted = self._fit_buffer()
        if fitted is None:
            # Nothing fittable yet (e.g. all zeros): keep the newer half at the cap.
            if len(self._buffer) >= self._max_init_samples:
                self._buffer = self._buffer[len(self._buffer) // 2 :]
            self._next_try = self._grown()
            return
        sol, cov, _, locked = fitted
        if not locked and len(self._buffer) < self._max_init_samples:
            self._next_try = min(self._grown(), self._spanning(sol))
            return
        # Start at the last buffered sample with the fit's state and covariance.
        t0 = float(self._buffer[0][0])
        noise_var = max(sol.noise_var, MIN_NOISE_VAR)
        self._noise_var0 = noise_var
        self._R = noise_var * np.diag([1.0, self._k**2])
        m, mf = self._states, self._fit_states
        x = np.zeros(m)
        x[:mf] = sol.theta
        P = np.zeros((m, m))
        P[:mf, :mf] = np.array(cov, dtype=float) * (noise_var / sol.noise_var)
        drift = self._drift_z()
        if drift is not None:
            P[mf:, mf:] = np.diag(drift[0])  # the drift starts in its stationary spread
        self._main = PhasorFilter(x, P, t0, self._elliptic, drift)
        self._main.predict(t0 + float(sol.tau[-1]))
        self._check = None
        self._n = len(self._buffer)
        self._sum_q = sol.rss / noise_var
        self._sum_e = sol.total / noise_var
        self._ready = True
        self._buffer = []

    def _grown(self, factor: float = INIT_GROWTH) -> int:
        n = len(self._buffer)
        return min(max(math.ceil(factor * n), n + 1), self._max_init_samples)

    def _lock_periods(self, sol: Solution) -> float:
        """Nutation periods the start-up buffer must span before the filter starts."""
        if not self._bias:
            return LOCK_PERIODS
        if self._drift is not None and sol.omega != 0.0:
            # The drift's rms change over one period against the fit's noise level.
            sigma, corr = self._drift
            period = 2.0 * math.pi / abs(sol.omega)
            change = sigma * math.sqrt(2.0 * -math.expm1(-period / corr))
            if change > DRIFT_LOCK_NOISE * math.sqrt(sol.noise_var):
                return LOCK_PERIODS
        return LOCK_PERIODS_BIAS

    def _spanning(self, sol: Solution) -> int:
        """Buffered samples at which the buffer will span the lock's nutation periods
        (from the fitted Omega and the mean sample interval so far); the next start-up
        fit is tried there when that comes before the geometric growth, so that the
        lock is not missed by a few samples and then put off by a whole growth step."""
        n = len(self._buffer)
        span = float(self._buffer[-1][0] - self._buffer[0][0])
        omega = abs(sol.omega)
        if not self._elliptic or n < 2 or span <= 0.0 or omega == 0.0:
            return self._max_init_samples
        needed = 2.0 * math.pi * self._lock_periods(sol) / omega
        if needed <= span:
            return self._max_init_samples
        return min(max(math.ceil(1.0 + (n - 1) * needed / span), n + 1), self._max_init_samples)

    def _best_with_prior(
        self, t: np.ndarray, z: np.ndarray, sol: Solution | None, noise_var: float | None
    ) -> Solution | None:
        """Also refine from the prior frequency; keep whichever fit leaves less residual."""
        omega0 = float(self._prior_omega or 0.0)
        tau = t - t[0]
        b0 = complex(np.mean(z * np.exp(-1j * omega0 * tau)))
        start = np.zeros(self._fit_states)
        start[0], start[1] = b0.real, b0.imag
        start[nutation_params(self._elliptic) - 1] = omega0
        try:
            theta = refine(start, tau, z, self._k, self._elliptic, self._bias)
            other = solution_from(
                theta, tau, z, self._k, noise_var, elliptic=self._elliptic, bias=self._bias
            )
        except (EstimationError, ValueError, np.linalg.LinAlgError):
            return sol
        spread = self._prior_omega_std or 0.1 * abs(omega0)
        if sol is not None and abs(abs(sol.omega) - abs(omega0)) > 5.0 * spread:
            sol = None  # the data-only fit locked onto something else (noise, slider)
        if sol is None or other.rss < sol.rss:
            return other
        return sol

    def _threshold(self, samples: int) -> float:
        return detection_threshold(samples, false_alarm=self._false_alarm, elliptic=self._elliptic)

    def _noise_misfit(self, chi2: float, dof: int) -> float:
        """1, or chi2 / dof when a given noise is rejected by the residual chi-square."""
        return 1.0 if self._noise_std is None else noise_misfit(chi2, dof)

    def _fit_from(
        self, sol: Solution, cov: np.ndarray, misfit: float, t: np.ndarray, z: np.ndarray
    ) -> DecayFit:
        ia = sol.i_alpha
        statistic = detection_statistic(sol.total, sol.rss, sol.noise_var * misfit)
        offsets = None
        if self._bias:
            # Not detected: the offset alone is the model the data support.
            detected = statistic > self._threshold(t.size)
            offsets = (
                self._offsets(sol.offset, np.asarray(cov)[-2:, -2:])
                if detected
                else constant_offsets(z, self._k)
            )
        return build_fit(
            method=METHOD,
            alpha=sol.alpha,
            alpha_std=math.sqrt(max(float(cov[ia, ia]), 0.0)),
            nutation_frequency=sol.omega,
            nutation_frequency_std=math.sqrt(max(float(cov[ia + 1, ia + 1]), 0.0)),
            amplitude=sol.amplitude(float(sol.tau[-1])),
            samples=int(t.size),
            time=float(t[-1]),
            noise_std=math.sqrt(sol.noise_var * misfit),
            detection_statistic=statistic,
            detection_threshold=self._threshold(t.size),
            converge_rel_std=self._converge_rel_std,
            # Only the running filter, after its checks, converges (unless they are off).
            may_converge=self._min_periods == 0.0,
            bias=offsets,
            saturated=self.saturated,
        )

    def _offsets(self, c: complex, cov: np.ndarray) -> tuple[float, float, float, float]:
        """(bias_q, bias_r, their standard deviations) [rad/s] from the offset c of z."""
        k = self._k
        return (
            c.real,
            c.imag / k,
            math.sqrt(max(float(cov[0, 0]), 0.0)),
            math.sqrt(max(float(cov[1, 1]), 0.0)) / k,
        )

    def _offset_now(self) -> tuple[complex, np.ndarray]:
        """The filter's current total offset (constant + drift) of z and its covariance."""
        x, P = self._main.x, self._main.P
        j = self._fit_states - 2
        c = complex(x[j], x[j + 1])
        cov = P[j : j + 2, j : j + 2].copy()
        if self._drift is not None:
            c += complex(x[-2], x[-1])
            cov += P[-2:, -2:] + P[j : j + 2, -2:] + P[-2:, j : j + 2]
        return c, cov

    def _bridges(self, gap: float) -> bool:
        """Whether the filter's prediction across ``gap`` [s] stays linear."""
        return self._main.linear_over(gap, self._scale())

    def _period(self) -> float:
        omega = abs(float(self._main.x[self._main.i_alpha + 1]))
        return 2.0 * math.pi / omega if omega > 0.0 else math.inf

    def _step(self, t: float, yr: float, yi: float) -> None:
        main = self._main
        main.predict(t)
        chi = main.update(yr, yi, self._R)
        if chi is None:
            self.rejected += 1
            return
        self._n += 1
        self._sum_q += chi
        if self._bias:
            # Energy about the offset: a gyro bias is not a nutation.
            off, _ = self._offset_now()
            yr, yi = yr - off.real, yi - off.imag
        self._sum_e += yr * yr / self._R[0, 0] + yi * yi / self._R[1, 1]
        check = self._check
        if check is not None:
            if check.n < CHECK_FULL or self._n % CHECK_STRIDE == 0:
                check.predict(t)
                check.update(yr, yi, self._R)
        elif self._min_periods > 0.0 and self._span(t) >= 0.5 * self._min_periods * self._period():
            # From here on a second filter with a weak prior reads the later data.
            self._check = main.copy(CHECK_INFLATION)
            self._check_start = t
        if self.first_converged is None and self._converged_now():
            self.first_converged = (t, self._n)

    def _span(self, t: float) -> float:
        return t - (self._t_used if self._t_used is not None else t)

    # -- estimates -----------------------------------------------------------

    def _scale(self) -> float:
        """c: the ratio of the actual to the assumed noise variance."""
        dof = 2 * self._n - self._fit_states
        if self._noise_std is not None:
            return self._noise_misfit(self._sum_q, dof)
        return self._sum_q / dof if dof > 0 else 1.0

    def _statistic(self, c: float) -> float:
        return max(self._sum_e - self._sum_q, 0.0) / (2.0 * c) if c > 0.0 else 0.0

    def _model_error(self, c: float, i: int) -> float:
        """Excess variance of state i from the disagreement of main and check filters.

        The check's noise scale comes from its own innovations: a misfit confined to
        the early data (a transient) inflates the main filter's c but not the check's.
        """
        check = self._check
        if check is None or check.n < CHECK_MIN_SAMPLES:
            return 0.0
        c_check = c if self._noise_std is not None else check.sum_q / (2 * check.n)
        if not self._check_linear(check, c_check):
            return 0.0
        d = float(self._main.x[i] - check.x[i])
        excess = max(c_check * float(check.P[i, i]) - c * float(self._main.P[i, i]), 0.0)
        return d * d - excess if d * d > CONSISTENCY_CHI2 * excess else 0.0

    def _check_linear(self, check: PhasorFilter, c_check: float) -> bool:
        """Whether the check filter is in its linear range: sigma_alpha T and
        sigma_Omega T over the data it has read below LOCK_RADIANS (the main filter's
        own lock rule). Short of it the check, which started from a weak prior, is a
        nonlinear estimate with a bias of its own and no test of the main one: on the
        weak signal left after a gap it can stray far from the main filter, and
        counting that disagreement as model error would inflate the reported interval
        many times over.
        """
        return check.linear_over(check.t - self._check_start, c_check)

    def _may_converge(self) -> bool:
        if self._min_periods == 0.0:
            return True
        check = self._check
        return (
            check is not None
            and check.n >= CHECK_MIN_SAMPLES
            and self._span(self._main.t) >= self._min_periods * self._period()
        )

    def _converged_now(self) -> bool:
        if self._n < 3 or not self._may_converge():
            return False
        c = self._scale()
        ia = self._main.i_alpha
        alpha = float(self._main.x[ia])
        var = c * float(self._main.P[ia, ia]) + self._model_error(c, ia)
        # A growing nutation (alpha > 0, a minor-axis spinner) converges like a decay.
        if not (alpha != 0.0 and var < (self._converge_rel_std * alpha) ** 2):
            return False
        return self._statistic(c) > self._threshold(self._n)

    def estimate(self) -> DecayFit:
        """The current estimate (cost independent of the number of samples)."""
        if not self._ready:
            fit = self._buffer_fit
            if fit is not None and fit.samples * REPORT_GROWTH <= len(self._buffer):
                # The buffer has grown since the last start-up fit: refit it for the
                # report (the filter starts on its own schedule). Only after growth by
                # REPORT_GROWTH: a refit at every call (e.g. a node's 20 Hz publish
                # timer) would cost more than the samples themselves and starve a
                # node's subscription; this way the refits' total cost is a fixed multiple of
                # the last one, whatever the caller's rate.
                self._fit_buffer()
            if self._buffer_fit is not None:
                return self._buffer_fit
            return empty_fit(METHOD, self._idle_status, len(self._buffer), self._t_last or 0.0)
        c = self._scale()
        x, P = self._main.x, self._main.P
        ia = self._main.i_alpha
        alpha_var = c * float(P[ia, ia]) + self._model_error(c, ia)
        omega_var = c * float(P[ia + 1, ia + 1]) + self._model_error(c, ia + 1)
        a1 = math.hypot(float(x[0]), float(x[1]))
        a2 = math.hypot(float(x[2]), float(x[3])) if self._elliptic else 0.0
        omega = float(x[ia + 1])
        offsets = None
        if self._bias:
            off, off_cov = self._offset_now()
            offsets = self._offsets(off, c * off_cov)
        return build_fit(
            method=METHOD,
            alpha=float(x[ia]),
            alpha_std=math.sqrt(max(alpha_var, 0.0)),
            nutation_frequency=omega if a1 >= a2 else -omega,
            nutation_frequency_std=math.sqrt(max(omega_var, 0.0)),
            amplitude=a1 + a2,
            samples=self._n,
            time=self._main.t,
            noise_std=math.sqrt(c * self._noise_var0),
            detection_statistic=self._statistic(c),
            detection_threshold=self._threshold(self._n),
            converge_rel_std=self._converge_rel_std,
            may_converge=self._may_converge(),
            bias=offsets,
            saturated=self.saturated,
        )
