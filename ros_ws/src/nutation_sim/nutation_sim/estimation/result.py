"""The result of a decay estimate, mirroring ``nutation_msgs/msg/DecayEstimate``.

Both estimators (the online EKF and the batch pencil + least squares) return a
:class:`DecayFit`. The damping time is t_hat = ln(10) / |alpha|, the time for the
lateral rates to fall to 10 %; it exists only for a damped fit (alpha < 0). Its 95 %
interval comes from the alpha interval: by the delta method while the relative
standard deviation of alpha is at most 0.2, otherwise by mapping the ends of the
alpha interval (t_hat is then strongly skewed, and unbounded above when the alpha
interval reaches 0).

A growing nutation (alpha > 0: a minor-axis spinner, such as the satellite on its upper
stage before separation) has instead the time to grow tenfold, t_grow = ln(10) / alpha,
with its interval from the same alpha interval and the same two rules
(:func:`growth_time`, :func:`growth_time_interval`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

LN10 = math.log(10.0)
Z95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal
SKEW_LIMIT = 0.2  # sigma_alpha / |alpha| above which the t_hat interval is mapped
#: DecayEstimate.msg's bias fields [rad/s], in DecayFit's order.
BIAS_FIELDS = ("bias_q", "bias_r", "bias_q_std", "bias_r_std")


class FitStatus(IntEnum):
    """Status codes, equal to the ``STATUS_*`` constants of DecayEstimate.msg."""

    WAITING = 0  # too few samples to say anything
    CONVERGING = 1  # estimating; interval still wide
    CONVERGED = 2  # relative standard deviation of alpha below the threshold
    NO_NUTATION = 3  # lateral rates are at the noise level: nothing to fit
    GROWING = 4  # alpha > 0: the nutation grows, no damping time exists
    RESET = 5  # started over (dynamics reset or time jumped back)


def damping_time(alpha: float) -> float | None:
    """t_hat = ln(10) / |alpha| [s] for alpha < 0 [1/s]; None when alpha >= 0."""
    if not math.isfinite(alpha) or alpha >= 0.0:
        return None
    return LN10 / -alpha


def damping_time_interval(
    alpha: float, alpha_std: float, *, z: float = Z95
) -> tuple[float, float | None] | None:
    """The interval of t_hat [s] matching alpha +- z alpha_std.

    Returns ``(lower, upper)`` with ``upper`` None when the alpha interval reaches 0
    (the data cannot exclude an undamped motion), or None when the whole alpha
    interval is >= 0 (no damping time is consistent with the data).
    """
    if not (math.isfinite(alpha) and math.isfinite(alpha_std)) or alpha_std < 0.0:
        return None
    lo = alpha - z * alpha_std
    hi = alpha + z * alpha_std
    if lo >= 0.0:
        return None
    if alpha < 0.0 and alpha_std <= SKEW_LIMIT * -alpha:
        t_hat = LN10 / -alpha
        half = z * LN10 * alpha_std / (alpha * alpha)
        return (t_hat - half, t_hat + half)
    # t_hat = ln10 / (-alpha) decreases as alpha falls: the lower alpha end gives the
    # shortest damping time.
    return (LN10 / -lo, LN10 / -hi if hi < 0.0 else None)


def growth_time(alpha: float) -> float | None:
    """t_grow = ln(10) / alpha [s] for alpha > 0 [1/s]; None when alpha <= 0."""
    if not math.isfinite(alpha) or alpha <= 0.0:
        return None
    return LN10 / alpha


def growth_time_interval(
    alpha: float, alpha_std: float, *, z: float = Z95
) -> tuple[float, float | None] | None:
    """The interval of t_grow [s] matching alpha +- z alpha_std.

    Returns ``(lower, upper)`` with ``upper`` None when the alpha interval reaches 0
    (the data cannot exclude a motion that does not grow), or None when the whole
    alpha interval is <= 0 (no growth is consistent with the data).
    """
    if not (math.isfinite(alpha) and math.isfinite(alpha_std)) or alpha_std < 0.0:
        return None
    lo = alpha - z * alpha_std
    hi = alpha + z * alpha_std
    if hi <= 0.0:
        return None
    if alpha > 0.0 and alpha_std <= SKEW_LIMIT * alpha:
        t_grow = LN10 / alpha
        half = z * LN10 * alpha_std / (alpha * alpha)
        return (t_grow - half, t_grow + half)
    # t_grow = ln10 / alpha decreases as alpha rises: the upper alpha end gives the
    # shortest time.
    return (LN10 / hi, LN10 / lo if lo > 0.0 else None)


def damping_time_std(alpha: float, alpha_std: float) -> float | None:
    """Delta-method standard deviation of t_hat: ln(10) alpha_std / alpha^2 [s]."""
    if not math.isfinite(alpha) or alpha >= 0.0:
        return None
    return LN10 * alpha_std / (alpha * alpha)


@dataclass(frozen=True)
class DecayFit:
    """One estimate of the nutation decay z = q + i r ~ b exp((alpha + i Omega) t).

    Attributes mirror DecayEstimate.msg; quantities that do not exist are None here
    (``t_hat``, ``t_hat_interval``) and become 0 plus a false flag in the message
    (see :meth:`message_fields`). While ``status`` is WAITING or RESET, the numeric
    fields are 0.
    """

    method: str
    status: FitStatus
    alpha: float  # decay rate, negative when damped [1/s]
    alpha_std: float  # one standard deviation of alpha [1/s]
    nutation_frequency: float  # body-frame nutation frequency Omega [rad/s]
    nutation_frequency_std: float  # [rad/s]
    amplitude: float  # |z| at ``time`` [rad/s]
    t_hat: float | None  # damping time to 10 % [s]
    t_hat_interval: tuple[float, float | None] | None  # 95 % [s]; upper None: unbounded
    samples: int  # samples used
    converged: bool
    time: float = 0.0  # the time the amplitude refers to [s]
    noise_std: float = 0.0  # per-axis rate noise, given or estimated [rad/s]
    detection_statistic: float = 0.0  # explained energy over noise [1], see detection
    detection_threshold: float = 0.0  # NO_NUTATION below this [1]
    bias_q: float | None = None  # fitted constant gyro offset on q [rad/s]; None: not fitted
    bias_r: float | None = None  # ... on r [rad/s]
    bias_q_std: float = 0.0  # one standard deviation of bias_q [rad/s]
    bias_r_std: float = 0.0  # one standard deviation of bias_r [rad/s]
    saturated: int = 0  # samples left out of the fit as saturated [1]
    t_grow: float | None = None  # time to grow tenfold ln(10)/alpha (GROWING only) [s]
    t_grow_interval: tuple[float, float | None] | None = None  # 95 % [s]; upper None: unbounded

    @property
    def relative_std(self) -> float:
        """alpha_std / |alpha| [1]; inf when alpha is 0."""
        return self.alpha_std / abs(self.alpha) if self.alpha != 0.0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict (no NaN or inf: missing values are None)."""

        def finite(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        interval = None if self.t_hat_interval is None else list(self.t_hat_interval)
        grow = None if self.t_grow_interval is None else list(self.t_grow_interval)
        return {
            "method": self.method,
            "status": self.status.name,
            "status_code": int(self.status),
            "alpha": finite(self.alpha),
            "alpha_std": finite(self.alpha_std),
            "nutation_frequency": finite(self.nutation_frequency),
            "nutation_frequency_std": finite(self.nutation_frequency_std),
            "amplitude": finite(self.amplitude),
            "t_hat": self.t_hat,
            "t_hat_interval": interval,
            "t_grow": self.t_grow,
            "t_grow_interval": grow,
            "samples": self.samples,
            "converged": self.converged,
            "time": finite(self.time),
            "noise_std": finite(self.noise_std),
            "detection_statistic": finite(self.detection_statistic),
            "detection_threshold": finite(self.detection_threshold),
            "bias_q": None if self.bias_q is None else finite(self.bias_q),
            "bias_r": None if self.bias_r is None else finite(self.bias_r),
            "bias_q_std": finite(self.bias_q_std) if self.bias_q is not None else None,
            "bias_r_std": finite(self.bias_r_std) if self.bias_r is not None else None,
            "saturated": self.saturated,
        }

    def message_fields(self) -> dict[str, Any]:
        """The DecayEstimate.msg fields this estimate fills (all but header/prediction).

        Missing quantities become 0 with the matching flag false; nothing is NaN.
        """

        def zero_if_bad(x: float) -> float:
            return float(x) if math.isfinite(x) else 0.0

        lower, upper = (0.0, None) if self.t_hat_interval is None else self.t_hat_interval
        return {
            "method": self.method,
            "status": int(self.status),
            "alpha": zero_if_bad(self.alpha),
            "alpha_std": zero_if_bad(self.alpha_std),
            "nutation_frequency": zero_if_bad(self.nutation_frequency),
            "nutation_frequency_std": zero_if_bad(self.nutation_frequency_std),
            "amplitude": zero_if_bad(self.amplitude),
            "has_t_hat": self.t_hat is not None,
            "t_hat": 0.0 if self.t_hat is None else float(self.t_hat),
            "t_hat_lower": float(lower),
            "t_hat_upper": 0.0 if upper is None else float(upper),
            "t_hat_upper_bounded": upper is not None,
            "samples": int(self.samples),
            "converged": bool(self.converged),
            **self._bias_fields(),
        }

    def _bias_fields(self) -> dict[str, Any]:
        """DecayEstimate's has_bias and the bias fields [rad/s]: 0 when not fitted."""
        if self.bias_q is None or self.bias_r is None:
            return {"has_bias": False, **dict.fromkeys(BIAS_FIELDS, 0.0)}
        values = (self.bias_q, self.bias_r, self.bias_q_std, self.bias_r_std)
        fields = {
            k: float(v) if math.isfinite(v) else 0.0
            for k, v in zip(BIAS_FIELDS, values, strict=True)
        }
        return {"has_bias": True, **fields}


def classify(
    *,
    alpha: float,
    alpha_std: float,
    detected: bool,
    converge_rel_std: float,
) -> tuple[FitStatus, bool]:
    """Status and converged flag of a finished fit.

    Priority: NO_NUTATION (not detected above the noise) > GROWING (alpha > 0) >
    CONVERGED (alpha_std / |alpha| below ``converge_rel_std``) > CONVERGING.
    """
    converged = bool(
        detected
        and math.isfinite(alpha_std)
        and alpha != 0.0
        and alpha_std < converge_rel_std * abs(alpha)
    )
    if not detected:
        return FitStatus.NO_NUTATION, False
    if alpha > 0.0:
        return FitStatus.GROWING, converged
    return (FitStatus.CONVERGED if converged else FitStatus.CONVERGING), converged


def empty_fit(method: str, status: FitStatus, samples: int = 0, time: float = 0.0) -> DecayFit:
    """A fit with nothing to report yet (WAITING or RESET)."""
    return DecayFit(
        method=method,
        status=status,
        alpha=0.0,
        alpha_std=0.0,
        nutation_frequency=0.0,
        nutation_frequency_std=0.0,
        amplitude=0.0,
        t_hat=None,
        t_hat_interval=None,
        samples=samples,
        converged=False,
        time=time,
    )


def build_fit(
    *,
    method: str,
    alpha: float,
    alpha_std: float,
    nutation_frequency: float,
    nutation_frequency_std: float,
    amplitude: float,
    samples: int,
    time: float,
    noise_std: float,
    detection_statistic: float,
    detection_threshold: float,
    converge_rel_std: float,
    may_converge: bool = True,
    bias: tuple[float, float, float, float] | None = None,
    saturated: int = 0,
) -> DecayFit:
    """Assemble a :class:`DecayFit`, deriving status, t_hat and its interval.

    ``may_converge`` False caps the status at CONVERGING (the estimator's own checks,
    e.g. too little data to test its model, do not yet allow CONVERGED). ``bias`` is
    (bias_q, bias_r, bias_q_std, bias_r_std) [rad/s] when the offsets were fitted.
    """
    detected = detection_statistic > detection_threshold
    status, converged = classify(
        alpha=alpha, alpha_std=alpha_std, detected=detected, converge_rel_std=converge_rel_std
    )
    if converged and not may_converge:
        converged = False
        if status is FitStatus.CONVERGED:
            status = FitStatus.CONVERGING
    has_decay = detected and status is not FitStatus.GROWING
    growing = detected and status is FitStatus.GROWING
    return DecayFit(
        method=method,
        status=status,
        alpha=alpha,
        alpha_std=alpha_std,
        nutation_frequency=nutation_frequency,
        nutation_frequency_std=nutation_frequency_std,
        amplitude=amplitude,
        t_hat=damping_time(alpha) if has_decay else None,
        t_hat_interval=damping_time_interval(alpha, alpha_std) if detected else None,
        samples=samples,
        converged=converged,
        time=time,
        noise_std=noise_std,
        detection_statistic=detection_statistic,
        detection_threshold=detection_threshold,
        bias_q=None if bias is None else bias[0],
        bias_r=None if bias is None else bias[1],
        bias_q_std=0.0 if bias is None else bias[2],
        bias_r_std=0.0 if bias is None else bias[3],
        saturated=saturated,
        t_grow=growth_time(alpha) if growing else None,
        t_grow_interval=growth_time_interval(alpha, alpha_std) if growing else None,
    )
