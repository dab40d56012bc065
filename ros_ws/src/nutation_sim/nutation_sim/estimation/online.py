"""Online estimate of the nutation decay: an EKF on [Re z, Im z, alpha, Omega].

The state propagates exactly between any two sample times, z(t + dt) =
exp((alpha + i Omega) dt) z(t), so irregular steps and gaps need no special case.
alpha and Omega are constants without process noise: the filter is then a recursive
Gauss-Newton solution of the least-squares fit, and its covariance approaches the
Cramer-Rao bound. Cost per sample is constant (a few 4x4 products).

Start-up: the samples are buffered and fitted in batch (pencil + least squares,
``batch.solve``) when the buffer holds ``init_samples``, then at every doubling, until
the fit is locked: the nutation is detected and sigma_alpha T and sigma_Omega T over
the buffer's span T are below LOCK_RADIANS, so that the phase and log-amplitude the
filter predicts are within its linear range. The filter then starts from the fit's
state and covariance (propagated to the last buffered sample), which is the exact
posterior of the buffered data: nothing is counted twice and nothing is wasted. With
a prior Omega (p (Ix - Iy) / Iy, see ``lateral.nutation_frequency``) the start-up fit
is also tried from it and the better of the two fits is kept; the prior only seeds
the fit (the slider shifts the true nutation frequency, so it is not used as
information). The buffer is capped at ``max_init_samples``; the amortised cost per
sample stays constant, and after the start it is a few 4x4 products per sample.

Noise: with ``noise_std`` given, R = s_g^2 diag(1, k^2). Otherwise the filter runs
with the initial estimate s0^2 and rescales: without process noise and with a diffuse
prior, P is proportional to R, so the true covariance is c P with
c = sum(nu' S^-1 nu) / (2n - 4) from the innovations (the prediction-error
decomposition of the residual sum of squares), seeded with the start-up fit's RSS.

Time: a sample at or before the previous one is dropped and counted; a jump back by
more than ``backward_reset`` seconds is a new run and resets the filter (status RESET
until it has initialised again). Non-finite samples are dropped and counted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.estimation.batch import Solution, refine, solution_from, solve
from nutation_sim.estimation.detection import (
    DEFAULT_FALSE_ALARM,
    detection_statistic,
    detection_threshold,
)
from nutation_sim.estimation.lateral import axis_ratio
from nutation_sim.estimation.result import DecayFit, FitStatus, build_fit, empty_fit

METHOD = "ekf"
# Floor of the filter's noise variance [rad^2/s^2] (1e-10 rad/s, far below any gyro),
# so that noise-free or all-zero data cannot make the innovation covariance singular.
MIN_NOISE_VAR = 1e-20
LOCK_RADIANS = 0.3  # start the filter once sigma_alpha T and sigma_Omega T are below this
_EYE4 = np.eye(4)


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
        max_init_samples: the start-up buffer doubles up to this many samples while
            the fit is not yet locked; the filter then starts regardless.
        skip_transient: seconds after the first sample to ignore (slider transient).
        backward_reset: a time jump back by more than this [s] resets the filter.
        false_alarm: false-alarm probability of the NO_NUTATION test.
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
        self.out_of_order = 0  # samples dropped for arriving at or before the previous one
        self.rejected = 0  # samples dropped for being NaN or infinite
        self.resets = 0  # resets, explicit or after a backward time jump
        self._clear(FitStatus.WAITING)

    # -- state ---------------------------------------------------------------

    def _clear(self, idle_status: FitStatus) -> None:
        self._idle_status = idle_status
        self._t_last: float | None = None
        self._t_first: float | None = None
        self._buffer: list[tuple[float, float, float]] = []
        self._x = np.zeros(4)
        self._P = np.zeros((4, 4))
        self._R = np.eye(2)
        self._noise_var0 = 1.0
        self._t_state = 0.0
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

    def update(self, t: float, q: float, r: float) -> bool:
        """Feed one sample: time [s], lateral rates q, r [rad/s]. True if it was used."""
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
        self._t_last = t
        if self._t_first is None:
            self._t_first = t
        if t < self._t_first + self._skip_transient:
            return False
        if not self._ready:
            self._buffer.append((t, q, r))
            if len(self._buffer) >= self._next_try:
                self._try_start()
            return True
        self._step(t, q, self._k * r)
        return True

    def _try_start(self) -> None:
        """Fit the buffer; start the filter once the fit is locked (or the buffer full)."""
        buf = np.asarray(self._buffer)
        t, z = buf[:, 0], buf[:, 1] + 1j * self._k * buf[:, 2]
        noise_var = None if self._noise_std is None else self._noise_std**2
        try:
            sol = solve(t, z, self._k, modes=1, noise_var=noise_var)
        except (EstimationError, ValueError, np.linalg.LinAlgError):
            sol = None
        if self._prior_omega is not None:
            sol = self._best_with_prior(t, z, sol, noise_var)
        if sol is None:
            # Nothing fittable yet (e.g. all zeros): keep the newer half at the cap.
            if len(self._buffer) >= self._max_init_samples:
                self._buffer = self._buffer[len(self._buffer) // 2 :]
            self._next_try = min(2 * len(self._buffer), self._max_init_samples)
            return
        alpha, omega = float(sol.theta[2]), float(sol.theta[3])
        span = float(t[-1] - t[0])
        # Locked: the model's phase and log-amplitude over the buffer are known to a
        # fraction of a radian, so the filter's linearisation holds from here on.
        threshold = detection_threshold(t.size, false_alarm=self._false_alarm)
        locked = (
            math.sqrt(sol.cov[2, 2]) * span < LOCK_RADIANS
            and math.sqrt(sol.cov[3, 3]) * span < LOCK_RADIANS
            and self._buffer_statistic(sol) > threshold
        )
        self._buffer_fit = self._fit_from(sol, t, alpha, omega)
        if self.first_converged is None and self._buffer_fit.converged:
            self.first_converged = (float(t[-1]), int(t.size))
        if not locked and len(self._buffer) < self._max_init_samples:
            self._next_try = min(2 * len(self._buffer), self._max_init_samples)
            return
        # Start at the last buffered sample with the fit's state and covariance.
        tau_end = float(sol.tau[-1])
        self._x = np.array(sol.theta, dtype=float)
        self._P = np.array(sol.cov, dtype=float) * (
            max(sol.noise_var, MIN_NOISE_VAR) / sol.noise_var
        )
        noise_var = max(sol.noise_var, MIN_NOISE_VAR)
        self._noise_var0 = noise_var
        self._R = noise_var * np.diag([1.0, self._k**2])
        self._t_state = float(t[0])
        self._predict(float(t[0]) + tau_end)
        self._n = int(t.size)
        self._sum_q = sol.rss / noise_var
        self._sum_e = sol.total / noise_var
        self._ready = True
        self._buffer = []

    def _best_with_prior(
        self, t: np.ndarray, z: np.ndarray, sol: Solution | None, noise_var: float | None
    ) -> Solution | None:
        """Also refine from the prior frequency; keep whichever fit leaves less residual."""
        omega0 = float(self._prior_omega or 0.0)
        tau = t - t[0]
        b0 = complex(np.mean(z * np.exp(-1j * omega0 * tau)))
        try:
            theta, jac = refine(np.array([b0.real, b0.imag, 0.0, omega0]), tau, z, self._k)
        except (EstimationError, ValueError, np.linalg.LinAlgError):
            return sol
        other = solution_from(theta, jac, tau, z, self._k, noise_var)
        spread = self._prior_omega_std or 0.1 * abs(omega0)
        if sol is not None and abs(float(sol.theta[3]) - omega0) > 5.0 * spread:
            sol = None  # the data-only fit locked onto something else (noise, slider)
        if sol is None or other.rss < sol.rss:
            return other
        return sol

    def _buffer_statistic(self, sol: Solution) -> float:
        return detection_statistic(sol.total, sol.rss, sol.noise_var)

    def _fit_from(self, sol: Solution, t: np.ndarray, alpha: float, omega: float) -> DecayFit:
        tau_end = float(sol.tau[-1])
        amp = math.hypot(float(sol.theta[0]), float(sol.theta[1])) * math.exp(
            min(alpha * tau_end, 700.0)
        )
        return build_fit(
            method=METHOD,
            alpha=alpha,
            alpha_std=math.sqrt(max(float(sol.cov[2, 2]), 0.0)),
            nutation_frequency=omega,
            nutation_frequency_std=math.sqrt(max(float(sol.cov[3, 3]), 0.0)),
            amplitude=amp,
            samples=int(t.size),
            time=float(t[-1]),
            noise_std=math.sqrt(sol.noise_var),
            detection_statistic=self._buffer_statistic(sol),
            detection_threshold=detection_threshold(t.size, false_alarm=self._false_alarm),
            converge_rel_std=self._converge_rel_std,
        )

    def _predict(self, t: float) -> None:
        """Propagate state and covariance exactly to time t [s]."""
        dt = t - self._t_state
        if dt == 0.0:
            return
        x = self._x
        e = math.exp(min(x[2] * dt, 700.0))
        c, s = math.cos(x[3] * dt), math.sin(x[3] * dt)
        zr = e * (c * x[0] - s * x[1])
        zi = e * (s * x[0] + c * x[1])
        F = np.array(
            [
                [e * c, -e * s, dt * zr, -dt * zi],
                [e * s, e * c, dt * zi, dt * zr],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        self._x = np.array([zr, zi, x[2], x[3]])
        self._P = F @ self._P @ F.T
        self._t_state = t

    def _step(self, t: float, yr: float, yi: float) -> None:
        self._predict(t)
        x, P = self._x, self._P
        R = self._R
        nu = np.array([yr - x[0], yi - x[1]])
        S = P[:2, :2] + R
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        if not (det > 0.0 and math.isfinite(det)):
            self.rejected += 1  # numerically degenerate: skip rather than corrupt the state
            return
        Sinv = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
        K = P[:, :2] @ Sinv
        x = x + K @ nu
        # Joseph form: stays symmetric positive definite over long runs.
        A = _EYE4.copy()
        A[:, :2] -= K
        P = A @ P @ A.T + K @ R @ K.T
        self._x, self._P = x, 0.5 * (P + P.T)
        self._n += 1
        self._sum_q += float(nu @ Sinv @ nu)
        self._sum_e += yr * yr / R[0, 0] + yi * yi / R[1, 1]
        if self.first_converged is None and self._converged_now():
            self.first_converged = (t, self._n)

    # -- estimates -----------------------------------------------------------

    def _scale(self) -> float:
        """c: the ratio of the actual to the assumed noise variance."""
        if self._noise_std is not None:
            return 1.0
        dof = 2 * self._n - 4
        return self._sum_q / dof if dof > 0 else 1.0

    def _statistic(self, c: float) -> float:
        return max(self._sum_e - self._sum_q, 0.0) / (2.0 * c) if c > 0.0 else 0.0

    def _converged_now(self) -> bool:
        if self._n < 3:
            return False
        c = self._scale()
        alpha = self._x[2]
        var = c * self._P[2, 2]
        if not (alpha != 0.0 and var < (self._converge_rel_std * alpha) ** 2):
            return False
        return self._statistic(c) > detection_threshold(self._n, false_alarm=self._false_alarm)

    def estimate(self) -> DecayFit:
        """The current estimate (cost independent of the number of samples)."""
        if not self._ready:
            if self._buffer_fit is not None:
                return self._buffer_fit
            return empty_fit(METHOD, self._idle_status, len(self._buffer), self._t_last or 0.0)
        c = self._scale()
        cov = c * self._P
        x = self._x
        return build_fit(
            method=METHOD,
            alpha=float(x[2]),
            alpha_std=math.sqrt(max(float(cov[2, 2]), 0.0)),
            nutation_frequency=float(x[3]),
            nutation_frequency_std=math.sqrt(max(float(cov[3, 3]), 0.0)),
            amplitude=math.hypot(float(x[0]), float(x[1])),
            samples=self._n,
            time=self._t_state,
            noise_std=math.sqrt(c * self._noise_var0),
            detection_statistic=self._statistic(c),
            detection_threshold=detection_threshold(self._n, false_alarm=self._false_alarm),
            converge_rel_std=self._converge_rel_std,
        )
