"""A flight-like rate gyro and a physical accelerometer (numpy and scipy only).

The gyro error model uses the terms of IEEE Std 952 (fibre-optic gyros) and IEEE
Std 1293 (accelerometers, the same noise terms) as a datasheet quotes them. For the
true body rate w [rad/s] at a sample's instant, the output is

    y = sat(quant(M w + b_on + b_gm(t) + b_rw(t) + n))

- ``M = I + diag(scale_factor * 1e-6) + misalignment``: scale-factor error [ppm] per
  axis and a 3x3 axis misalignment [rad] (small angles, applied to the true rate);
- ``b_on``: the turn-on bias [rad/s], constant over a run;
- ``b_gm``: bias instability as a first-order Gauss-Markov process of stationary
  standard deviation ``bias_instability`` [rad/s] and correlation time
  ``bias_correlation_time`` [s], discretised exactly,
  b_k = exp(-dt/T) b_(k-1) + sigma sqrt(1 - exp(-2 dt/T)) w_k, started in its
  stationary distribution;
- ``b_rw``: rate random walk K [rad/s^2/sqrt(Hz)], b_k = b_(k-1) + K sqrt(dt) w_k,
  starting at 0;
- ``n``: angle random walk N [rad/s/sqrt(Hz)] = [rad/sqrt(s)], white with standard
  deviation N sqrt(f_s) at the output rate f_s (the output averages the rate over
  one nominal sample interval);
- ``quant``: rounding to the LSB [rad/s]; ``sat``: clipping to +- the range [rad/s],
  the sample flagged saturated.

Sampling: samples are nominally 1/f_s apart. Timestamp jitter moves each sampling
instant by a normal offset of standard deviation ``timestamp_jitter`` [s] (clipped to
0.4 of a sample interval so the order is kept); the stamp is the actual instant, so
the estimators see non-uniform sample times. Each sample is dropped with probability
``drop_probability``. Every term is off by default; the random streams (white
noise, Gauss-Markov, random walk, timing, drops) come from independent children of
``seed``, so switching one term on does not change the others' draws, and the same
seed gives the same samples whether they are drawn one at a time or as a series.

Allan variance of the terms, for the tests and the datasheet figures (IEEE 952
Annex C; the Gauss-Markov term as in El-Sheimy, Hou and Niu 2008, IEEE Trans.
Instrum. Meas. 57(1)): N^2 / tau, K^2 tau / 3, and
(2 sigma^2 T / tau) (1 - (T / (2 tau)) (3 - 4 exp(-tau/T) + exp(-2 tau/T))).

The accelerometer is exact (no noise): the specific force at the mounting point r
[m] (body axes) of a rigid body rotating at w with angular acceleration w_dot is
a_o + w_dot x r + w x (w x r), a_o the acceleration of the body origin; gravity is
not modelled (free space). The body origin is the body's own centre of mass, from
which the slider's position rho = a i + y j is measured (docs/models.md). On a fixed
pivot it is held still: a_o = 0. Free-floating, nothing pushes on the system, so its
centre of mass stays put: M r_o + m (r_o + rho) = const, hence
a_o = -(m / (m + M)) a_P with a_P = y'' j + 2 w x rho' + w_dot x rho + w x (w x rho)
the slider's acceleration relative to the origin (body axes), taken from the state
and its derivative (:func:`origin_acceleration`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError

Vector3 = tuple[float, float, float]
Matrix3 = tuple[float, float, float, float, float, float, float, float, float]
ZERO3: Vector3 = (0.0, 0.0, 0.0)
ZERO33: Matrix3 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
JITTER_CLIP = 0.4  # jitter is clipped to this fraction of a sample interval
MAX_MISALIGNMENT = 0.1  # [rad]: small-angle model
MAX_SCALE_FACTOR = 1e5  # [ppm] (10 %)


def _finite(name: str, value: float, lo: float, hi: float, unit: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ParameterError(f"{name} must be finite and in [{lo:g}, {hi:g}] {unit}, got {value!r}")
    return v


def _vector(
    name: str, value: Sequence[float], n: int, limit: float, unit: str
) -> tuple[float, ...]:
    values = tuple(float(v) for v in value)
    if len(values) != n:
        raise ParameterError(f"{name} needs {n} values, got {len(values)}")
    for v in values:
        _finite(name, v, -limit, limit, unit)
    return values


@dataclass(frozen=True)
class GyroSpec:
    """Error terms of a three-axis rate gyro, all off by default (see the module).

    Attributes:
        angle_random_walk: N [rad/s/sqrt(Hz)] (= rad/sqrt(s)), 0 to 1.
        bias_instability: Gauss-Markov sigma [rad/s], 0 to 1.
        bias_correlation_time: its correlation time T [s], > 0 (1e-3 to 1e7).
        rate_random_walk: K [rad/s^2/sqrt(Hz)], 0 to 1.
        turn_on_bias: constant bias per axis [rad/s], |b| <= 10.
        scale_factor: scale-factor error per axis [ppm], |s| <= 1e5.
        misalignment: 3x3 small-angle matrix, row-major [rad], |m| <= 0.1.
        quantization: LSB [rad/s], 0 (none) to 1.
        saturation: measurement range +- [rad/s], 0 (none) or > 0.
        rate: output rate [Hz]; 0 = the host's sample rate.
        timestamp_jitter: standard deviation of the sampling instant [s], >= 0.
        drop_probability: probability that a sample is lost [1], 0 to < 1.
        seed: seed of the random streams (0 to 2^63 - 1).
    """

    angle_random_walk: float = 0.0
    bias_instability: float = 0.0
    bias_correlation_time: float = 100.0
    rate_random_walk: float = 0.0
    turn_on_bias: Vector3 = ZERO3
    scale_factor: Vector3 = ZERO3
    misalignment: Matrix3 = field(default=ZERO33)
    quantization: float = 0.0
    saturation: float = 0.0
    rate: float = 0.0
    timestamp_jitter: float = 0.0
    drop_probability: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        _finite("angle_random_walk", self.angle_random_walk, 0.0, 1.0, "rad/s/sqrt(Hz)")
        _finite("bias_instability", self.bias_instability, 0.0, 1.0, "rad/s")
        _finite("bias_correlation_time", self.bias_correlation_time, 1e-3, 1e7, "s")
        _finite("rate_random_walk", self.rate_random_walk, 0.0, 1.0, "rad/s^2/sqrt(Hz)")
        object.__setattr__(
            self, "turn_on_bias", _vector("turn_on_bias", self.turn_on_bias, 3, 10.0, "rad/s")
        )
        sf = _vector("scale_factor", self.scale_factor, 3, MAX_SCALE_FACTOR, "ppm")
        object.__setattr__(self, "scale_factor", sf)
        m = np.asarray(self.misalignment, dtype=float).reshape(-1)
        mis = _vector("misalignment", m.tolist(), 9, MAX_MISALIGNMENT, "rad")
        object.__setattr__(self, "misalignment", mis)
        _finite("quantization", self.quantization, 0.0, 1.0, "rad/s")
        _finite("saturation", self.saturation, 0.0, 1e4, "rad/s")
        _finite("rate", self.rate, 0.0, 1e5, "Hz")
        _finite("timestamp_jitter", self.timestamp_jitter, 0.0, 1.0, "s")
        _finite("drop_probability", self.drop_probability, 0.0, 0.99, "")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise ParameterError(f"seed must be an integer in [0, 2^63), got {self.seed!r}")

    def output_rate(self, host_rate: float) -> float:
        """The gyro's output rate [Hz]: ``rate``, or the host's when it is 0."""
        f = self.rate if self.rate > 0.0 else float(host_rate)
        if not (math.isfinite(f) and f > 0.0):
            raise ParameterError(f"the gyro output rate must be finite and > 0 Hz, got {f!r}")
        return f

    def matrix(self) -> np.ndarray:
        """M = I + diag(scale_factor 1e-6) + misalignment [1]."""
        m: np.ndarray = np.eye(3) + np.diag(np.asarray(self.scale_factor) * 1e-6)
        m = m + np.asarray(self.misalignment).reshape(3, 3)
        return m

    def white_variance(self, rate: float) -> float:
        """Variance of one sample's white part [rad^2/s^2]: N^2 f_s + LSB^2 / 12."""
        return self.angle_random_walk**2 * rate + self.quantization**2 / 12.0

    def rate_variance(self, rate: float) -> float:
        """REP 145 angular-velocity variance per axis [rad^2/s^2].

        The white part plus the stationary bias-instability variance sigma^2 (the
        bias is unknown to a user of the message); the rate random walk has no
        stationary variance and the turn-on bias is a configured constant, so neither
        is included.
        """
        return self.white_variance(rate) + self.bias_instability**2

    def allan_variance(self, tau: ArrayLike) -> np.ndarray:
        """Allan variance [rad^2/s^2] of the ARW, Gauss-Markov and RRW terms at tau [s]."""
        t = np.asarray(tau, dtype=float)
        out: np.ndarray = self.angle_random_walk**2 / t + self.rate_random_walk**2 * t / 3.0
        out = out + gauss_markov_allan_variance(
            t, self.bias_instability, self.bias_correlation_time
        )
        return out


def gauss_markov_allan_variance(tau: ArrayLike, sigma: float, corr_time: float) -> np.ndarray:
    """Allan variance [rad^2/s^2] of a first-order Gauss-Markov rate (module docstring)."""
    x = np.asarray(tau, dtype=float) / corr_time
    # 3 - 4 e^-x + e^-2x = 2x - 2x^3/3 + x^4/2 - ... : for small x the bracket is
    # x^2/3 - x^3/4 (its direct form cancels).
    bracket = np.where(
        x < 1e-3,
        x * x / 3.0 - x**3 / 4.0,
        1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * np.maximum(x, 1e-300)),
    )
    out: np.ndarray = 2.0 * sigma**2 * bracket / np.maximum(x, 1e-300)
    return out


def allan_deviation(rates: ArrayLike, rate: float, taus: ArrayLike) -> np.ndarray:
    """Overlapping Allan deviation [rad/s] of rate samples at ``rate`` [Hz].

    With theta the integrated angle, AVAR(m tau0) = sum (theta_(k+2m) - 2 theta_(k+m)
    + theta_k)^2 / (2 (m tau0)^2 (N - 2m)); taus [s] are rounded to whole multiples
    m of tau0 = 1/rate (1 <= m < N/2).
    """
    y = np.asarray(rates, dtype=float)
    if y.ndim != 1 or y.size < 3:
        raise ParameterError("allan_deviation needs a one-dimensional series of >= 3 samples")
    tau0 = 1.0 / rate
    theta = np.concatenate(([0.0], np.cumsum(y) * tau0))
    out = []
    for tau in np.asarray(taus, dtype=float).reshape(-1):
        m = round(tau / tau0)
        if not 1 <= m < y.size / 2:
            raise ParameterError(f"tau = {tau!r} s is outside the record's range")
        d = theta[2 * m :] - 2.0 * theta[m:-m] + theta[: -2 * m]
        out.append(math.sqrt(float(d @ d) / (2.0 * (m * tau0) ** 2 * d.size)))
    return np.asarray(out)


@dataclass(frozen=True)
class GyroSamples:
    """Gyro output: stamps t [s] (N,), rates (N, 3) [rad/s], saturated flags (N,)."""

    t: np.ndarray
    rates: np.ndarray
    saturated: np.ndarray


class Gyro:
    """A stateful gyro of :class:`GyroSpec` sampling at ``host_rate`` unless spec.rate.

    :meth:`schedule` gives the sampling instants (jittered, drops removed) and
    :meth:`measure` the outputs for the true rates at them; both continue from the
    previous call, so a stream of single samples equals one long series.
    """

    def __init__(self, spec: GyroSpec, host_rate: float = 0.0, t0: float = 0.0) -> None:
        self.spec = spec
        self.rate = spec.output_rate(host_rate)
        self._matrix = spec.matrix()
        self._white_std = spec.angle_random_walk * math.sqrt(self.rate)
        streams = np.random.SeedSequence(spec.seed).spawn(5)
        self._noise, self._bias_rng, self._walk_rng, self._timing, self._drops = (
            np.random.default_rng(s) for s in streams
        )
        self._gm = spec.bias_instability * self._bias_rng.standard_normal(3)
        self._rw = np.zeros(3)
        self._t_last: float | None = None
        self._next_k = 0
        self._t0 = float(t0)
        self.saturated_count = 0
        self.dropped_count = 0
        if spec.bias_instability > 0.0:
            # The Gauss-Markov filter's module, loaded with the gyro that needs it: a
            # real-time caller (the dynamics node) must not stall on its first sample.
            import scipy.signal  # noqa: F401

    @property
    def bias(self) -> np.ndarray:
        """The current total bias [rad/s] (turn-on + Gauss-Markov + random walk)."""
        out: np.ndarray = np.asarray(self.spec.turn_on_bias) + self._gm + self._rw
        return out

    def schedule(self, t_end: float) -> np.ndarray:
        """Sampling instants [s] of the samples due up to ``t_end`` (nominal time)."""
        k_end = math.floor((t_end - self._t0) * self.rate + 1e-9)
        if k_end < self._next_k:
            return np.empty(0)
        k = np.arange(self._next_k, k_end + 1)
        self._next_k = k_end + 1
        t = self._t0 + k / self.rate
        if self.spec.timestamp_jitter > 0.0:
            clip = JITTER_CLIP / self.rate
            jitter = self.spec.timestamp_jitter * self._timing.standard_normal(k.size)
            # Never before the gyro started (nor, with the clip, out of order).
            t = np.maximum(t + np.clip(jitter, -clip, clip), self._t0)
        if self.spec.drop_probability > 0.0:
            keep = self._drops.random(k.size) >= self.spec.drop_probability
            self.dropped_count += int(k.size - keep.sum())
            t = t[keep]
        return t

    def measure(self, t: ArrayLike, omega: ArrayLike) -> GyroSamples:
        """Outputs at instants t [s] (increasing) for true body rates omega (N, 3) [rad/s]."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        w = np.asarray(omega, dtype=float).reshape(tt.size, 3)
        bias = self._advance_bias(tt)
        y = w @ self._matrix.T + np.asarray(self.spec.turn_on_bias) + bias
        if self._white_std > 0.0:
            y = y + self._white_std * self._noise.standard_normal((tt.size, 3))
        lsb = self.spec.quantization
        if lsb > 0.0:
            y = np.round(y / lsb) * lsb
        sat = np.zeros(tt.size, dtype=bool)
        if self.spec.saturation > 0.0:
            limit = self.spec.saturation
            sat = np.any(np.abs(y) >= limit, axis=1)
            y = np.clip(y, -limit, limit)
            self.saturated_count += int(sat.sum())
        return GyroSamples(t=tt, rates=y, saturated=sat)

    def _advance_bias(self, t: np.ndarray) -> np.ndarray:
        """Gauss-Markov plus random-walk bias at each instant (N, 3) [rad/s]."""
        n = t.size
        prev = self._t_last if self._t_last is not None else (t[0] if n else 0.0)
        dt = np.diff(np.concatenate(([prev], t)))
        if n:
            self._t_last = float(t[-1])
        out = np.zeros((n, 3))
        spec = self.spec
        if spec.bias_instability > 0.0 and n:
            phi = np.exp(-dt / spec.bias_correlation_time)
            drive = spec.bias_instability * np.sqrt(1.0 - phi * phi)[:, None]
            w = drive * self._bias_rng.standard_normal((n, 3))
            gm = np.empty((n, 3))
            gm[0] = phi[0] * self._gm + w[0]
            steps = dt[1:]
            if steps.size and np.ptp(steps) > 1e-9 * float(np.mean(steps)):
                for i in range(1, n):  # irregular steps: the exact recursion per step
                    gm[i] = phi[i] * gm[i - 1] + w[i]
            elif n > 1:
                # Uniform steps: one linear filter per axis (fast for long series).
                from scipy.signal import lfilter

                a1 = float(phi[-1])
                gm[1:] = lfilter([1.0], [1.0, -a1], w[1:], axis=0, zi=a1 * gm[0][None, :])[0]
            self._gm = gm[-1].copy()
            out += gm
        if spec.rate_random_walk > 0.0 and n:
            steps = spec.rate_random_walk * np.sqrt(dt)[:, None]
            rw = self._rw + np.cumsum(steps * self._walk_rng.standard_normal((n, 3)), axis=0)
            self._rw = rw[-1].copy()
            out += rw
        return out


def measure_series(spec: GyroSpec, t: ArrayLike, omega: ArrayLike) -> GyroSamples:
    """The gyro's output for true rates omega (N, 3) [rad/s] sampled at t [s].

    The gyro samples at its own schedule (spec.rate, or the host rate 1/median(dt)
    when 0; jittered, drops removed); the true rate is interpolated linearly to its
    instants, so the host samples should be much denser than the nutation period.
    """
    tt = np.asarray(t, dtype=float)
    w = np.asarray(omega, dtype=float).reshape(tt.size, 3)
    if tt.size < 2:
        raise ParameterError("measure_series needs at least two host samples")
    host_rate = 1.0 / float(np.median(np.diff(tt)))
    gyro = Gyro(spec, host_rate, t0=float(tt[0]))
    eps = 1e-6 / gyro.rate  # rounding of the nominal grid
    times = gyro.schedule(float(tt[-1]) + eps)
    times = times[(times >= tt[0] - eps) & (times <= tt[-1] + eps)]
    truth = np.stack([np.interp(times, tt, w[:, j]) for j in range(3)], axis=1)
    return gyro.measure(times, truth)


@dataclass(frozen=True)
class ImuSample:
    """One IMU output: sampling instant t [s], gyro rates [rad/s], saturated flag, and
    the specific force at the mounting point [m/s^2] (body axes)."""

    t: float
    gyro: tuple[float, float, float]
    saturated: bool
    specific_force: tuple[float, float, float]


class ImuStream:
    """The gyro and accelerometer fed with a host's states, one host step at a time.

    The gyro samples on its own schedule (``spec.rate``, or the host's rate); the true
    rate and its derivative at a sampling instant are interpolated linearly between
    the host's previous and current states (with equal rates and no jitter the
    instants are the host's own times). ``position`` [m] is the mounting point in body
    axes; the origin's acceleration [m/s^2] is the host's (0 on a fixed pivot).
    """

    def __init__(
        self,
        spec: GyroSpec,
        host_rate: float,
        t0: float = 0.0,
        position: Sequence[float] = ZERO3,
    ) -> None:
        self.gyro = Gyro(spec, host_rate, t0=t0)
        self.position = np.asarray(_vector("position", position, 3, 1e3, "m"))
        self._last: tuple[float, np.ndarray] | None = None

    def step(
        self,
        t: float,
        rates: Sequence[float],
        rate_derivative: Sequence[float],
        origin_acceleration: Sequence[float] = ZERO3,
    ) -> list[ImuSample]:
        """The samples due up to host time t [s] with the host state at t."""
        here = np.concatenate((rates, rate_derivative, origin_acceleration)).astype(float)
        times = self.gyro.schedule(t + 1e-9 / self.gyro.rate)
        if times.size == 0:
            self._last = (t, here)
            return []
        if self._last is None or self._last[0] >= t:
            values = np.tile(here, (times.size, 1))
        else:
            t_prev, prev = self._last
            frac = np.clip((times - t_prev) / (t - t_prev), 0.0, 1.0)[:, None]
            values = prev + frac * (here - prev)
        self._last = (t, here)
        out = self.gyro.measure(times, values[:, 0:3])
        force = [specific_force(v[0:3], v[3:6], self.position, v[6:9]) for v in values]
        return [
            ImuSample(
                t=float(times[i]),
                gyro=(float(out.rates[i, 0]), float(out.rates[i, 1]), float(out.rates[i, 2])),
                saturated=bool(out.saturated[i]),
                specific_force=(float(force[i][0]), float(force[i][1]), float(force[i][2])),
            )
            for i in range(times.size)
        ]


def specific_force(
    omega: ArrayLike,
    omega_dot: ArrayLike,
    position: ArrayLike,
    origin_acceleration: ArrayLike = ZERO3,
) -> np.ndarray:
    """Specific force [m/s^2] at ``position`` [m] (body axes) of a rotating rigid body.

    a_o + omega_dot x r + omega x (omega x r), all in body axes: omega [rad/s],
    omega_dot [rad/s^2], origin_acceleration a_o [m/s^2] (no gravity: free space).
    """
    w = np.asarray(omega, dtype=float)
    r = np.asarray(position, dtype=float)
    out: np.ndarray = (
        np.asarray(origin_acceleration, dtype=float)
        + np.cross(np.asarray(omega_dot, dtype=float), r)
        + np.cross(w, np.cross(w, r))
    )
    return out


def origin_acceleration(
    x: Sequence[float], dx: Sequence[float], params: DamperParameters
) -> np.ndarray:
    """Inertial acceleration of the body origin [m/s^2] in body axes.

    ``x`` is the state (p, q, r [rad/s], y [m], y_dot [m/s], ...) and ``dx`` its time
    derivative (the model's right-hand side at x: w_dot [rad/s^2], y_dot, y_ddot
    [m/s^2], ...). 0 on a pivot; free-floating, -(m / (m + M)) times the slider's
    acceleration relative to the origin (module docstring).
    """
    if params.mount != "free":
        return np.zeros(3)
    assert params.body_mass is not None  # validated for mount 'free'
    w = np.array(x[0:3], dtype=float)
    w_dot = np.array(dx[0:3], dtype=float)
    y, y_dot, y_ddot = float(x[3]), float(x[4]), float(dx[4])
    rho = np.array([params.slider_offset, y, 0.0])
    rho_dot = np.array([0.0, y_dot, 0.0])
    a_slider = (
        np.array([0.0, y_ddot, 0.0])
        + 2.0 * np.cross(w, rho_dot)
        + np.cross(w_dot, rho)
        + np.cross(w, np.cross(w, rho))
    )
    share = params.slider_mass / (params.slider_mass + params.body_mass)
    out: np.ndarray = -share * a_slider
    return out
