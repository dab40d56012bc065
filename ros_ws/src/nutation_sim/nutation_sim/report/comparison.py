"""Recorded (or simulated) telemetry against the analytic predictions.

:func:`compare_bag` reads a suite bag, finds where the free decay starts (the last
impulse, else the first sample), skips the slider's transient, batch-fits the decay
(:func:`nutation_sim.estimation.fit_decay`) and puts next to it:

* the analytic t_hat of the model the bag was made with, and of the other model;
* the paper's approximate formula (F/2) and approximate y_max;
* y_max measured (max |y| after the start) and from the exact linear response to the
  measured state at the start;
* the spin axis's final offset measured, the exact one (body x to H at the start)
  and the paper's r0/(p + Omega).

A growing nutation (a minor-axis spinner, sigma < 1: the stack before separation) is
compared the same way with t_grow = ln(10)/alpha, the time to grow tenfold, in place
of t_hat (:attr:`Comparison.regime` says which); its spin axis has no final direction,
so the final offsets are "not applicable" (:data:`GROWTH_NOT_APPLICABLE`).

A co-simulation bag (``nutation-sim cosim``) has no DamperState: its rates are the
host's ``imu`` and its slider is the ``damper``'s ``slider_state``
(nutation_msgs/SliderState). :func:`compare_bag` then takes y [m], y' [m/s] and the
end-stop contacts from ``slider_state`` (:func:`read_slider_states`,
:func:`with_slider_states`), so the report has y_max and contacts there too.

:func:`compare_telemetry` does the same on arrays already in memory (the demo calls
it without the CLI or a bag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.analytic import (
    LN10,
    Prediction,
    final_offset_angle,
    linear_state_matrix,
    paper_not_applicable,
    predict,
    spin_axis_final_offset_linear,
)
from nutation_sim.core.attitude import angle_between
from nutation_sim.core.models import angular_momentum_body
from nutation_sim.core.params import DamperParameters
from nutation_sim.core.serialise import finite_or_none
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.estimation import DecayFit, fit_decay
from nutation_sim.suite.telemetry import DAMPER_STATE_TYPE, sibling_state_topic

__all__ = [
    "GROWTH_NOT_APPLICABLE",
    "PAPER_ONLY",
    "SCENARIO_KEY",
    "TRANSIENT_DECADES",
    "Comparison",
    "compare_bag",
    "compare_telemetry",
    "detect_impulses",
    "linear_state_response",
    "transient_skip",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


#: custom_data key where ``simulate`` stores its scenario (impulse times...).
SCENARIO_KEY = "nutation_sim.scenario"
#: The slider's transient is skipped until it has decayed by this many decades
#: relative to the nutation.
TRANSIENT_DECADES = 3.0
_MIN_FIT_SAMPLES = 32
#: The comparison's items that only the paper's model gives (the approximate damping
#: time F/2, its y_max and the linear transforms' spin-axis offset, and the paper
#: model's own t_hat next to a coupled run): "not applicable" for a body the
#: paper's model does not describe (Iz != Iy).
PAPER_ONLY = ("t_hat_approx", "y_max_approx", "offset_linear", "offset_paper", "other_model")
#: The items a growing nutation has none of: the spin axis's final offsets.
GROWTH_NOT_APPLICABLE = ("offset_measured", "offset_exact", "offset_linear", "offset_paper")


@dataclass(frozen=True)
class Comparison:
    """Measured decay against the predictions; see :meth:`to_dict` for the JSON form.

    Times in s, rates in rad/s, lengths in m, angles in rad.
    """

    source: str
    topic: str
    topic_type: str
    model: str
    parameters: DamperParameters
    parameters_source: str
    samples: int
    dropped: dict[str, int]
    start: float
    start_source: str
    skip_transient: float
    fit_start: float
    fit_end: float
    r0: float
    fit: DecayFit
    analytic: Prediction
    other: Prediction | None
    y_max_measured: float | None
    y_max_linear: float | None
    y_max_approx: float | None
    offset_measured: float | None
    offset_exact: float | None
    offset_linear: float | None
    offset_paper: float | None
    contacts: int | None
    fit_modes: int
    time_origin: float
    not_applicable: dict[str, str]
    telemetry: Telemetry = field(repr=False, compare=False)
    prediction_time: FloatArray = field(repr=False, compare=False)
    prediction_state: FloatArray = field(repr=False, compare=False)

    @property
    def t_hat_measured(self) -> float | None:
        return self.fit.t_hat

    @property
    def t_hat_analytic(self) -> float | None:
        return self.analytic.t_hat

    @property
    def regime(self) -> str:
        """The predicted regime: ``decay``, ``growth``, ... (see :func:`predict`)."""
        return self.analytic.regime

    @property
    def growing(self) -> bool:
        """The prediction is a growing nutation: t_grow is compared, not t_hat."""
        return self.analytic.regime == "growth"

    def _times(self) -> tuple[float | None, float | None, tuple[float, float | None] | None]:
        """(measured, analytic, measured 95 % interval) of the compared time [s]:
        t_grow for a growing nutation, else t_hat."""
        if self.growing:
            return self.fit.t_grow, self.analytic.t_grow, self.fit.t_grow_interval
        return self.fit.t_hat, self.analytic.t_hat, self.fit.t_hat_interval

    @property
    def relative_error(self) -> float | None:
        """(measured - analytic) / analytic t_hat, or t_grow when it grows [1]."""
        m, a, _ = self._times()
        if m is None or a is None:
            return None
        return (m - a) / a

    @property
    def within_interval(self) -> bool:
        """The analytic t_hat (t_grow when it grows) lies in the measured 95 % interval."""
        _, a, interval = self._times()
        if a is None or interval is None:
            return False
        lower, upper = interval
        return lower <= a and (upper is None or a <= upper)

    def _analytic_dict(self) -> dict[str, Any]:
        """The prediction's part of :meth:`to_dict`: the run's model, then the other."""
        nut = self.analytic.nutation_root
        other: dict[str, Any] | None = None
        if self.other is not None:
            onut = self.other.nutation_root
            other = {
                "model": self.other.model,
                "t_hat": self.other.t_hat,
                "t_grow": self.other.t_grow,
                "alpha": None if onut is None else onut.real,
                "nutation_frequency": None if onut is None else onut.imag,
            }
        return {
            "model": self.analytic.model,
            "regime": self.analytic.regime,
            "t_hat": self.analytic.t_hat,
            "t_grow": self.analytic.t_grow,
            "doubling_time": self.analytic.doubling_time,
            "t_grow_approx": self.analytic.t_grow_approx,
            "damping_factor_approx": self.analytic.damping_factor_approx,
            "alpha": None if nut is None else nut.real,
            "nutation_frequency": None if nut is None else nut.imag,
            "stable": self.analytic.stable,
            "other_model": other,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (no NaN/inf) nested summary."""
        fit = self.fit.to_dict()
        measured = {
            "t_hat": fit["t_hat"],
            "t_hat_interval": fit["t_hat_interval"],
            "t_grow": fit["t_grow"],
            "t_grow_interval": fit["t_grow_interval"],
            "alpha": fit["alpha"],
            "alpha_std": fit["alpha_std"],
            "nutation_frequency": fit["nutation_frequency"],
            "nutation_frequency_std": fit["nutation_frequency_std"],
            "status": fit["status"],
            "converged": fit["converged"],
            "samples": fit["samples"],
            "noise_std": fit["noise_std"],
            "method": fit["method"],
            "amplitude": fit["amplitude"],
            "r0": self.r0,
        }
        out = {
            "source": self.source,
            "topic": self.topic,
            "topic_type": self.topic_type,
            "model": self.model,
            "regime": self.regime,
            "parameters_source": self.parameters_source,
            "groups": self.parameters.to_groups(),
            "samples": self.samples,
            "dropped": dict(self.dropped),
            "window": {
                "start": self.start,
                "start_source": self.start_source,
                "skip_transient": self.skip_transient,
                "fit_start": self.fit_start,
                "fit_end": self.fit_end,
                "time_origin": self.time_origin,
            },
            "measured": measured,
            "analytic": self._analytic_dict(),
            "approx": {"t_hat": self.analytic.t_hat_approx, "y_max": self.y_max_approx},
            "y_max": {
                "measured": self.y_max_measured,
                "linear": self.y_max_linear,
                "approx": self.y_max_approx,
                "travel": self.parameters.slider_travel,
            },
            "spin_axis_offset": {
                "measured": self.offset_measured,
                "exact": self.offset_exact,
                "linear": self.offset_linear,
                "paper": self.offset_paper,
            },
            "contacts": self.contacts,
            "not_applicable": dict(self.not_applicable),
            "relative_error": self.relative_error,
            "within_interval": self.within_interval,
        }
        cleaned: dict[str, Any] = finite_or_none(out)
        return cleaned


# ---------------------------------------------------------------------------------
# Pieces


def detect_impulses(
    t: FloatArray,
    p: FloatArray,
    q: FloatArray,
    r: FloatArray,
    *,
    exclude: NDArray[np.bool_] | None = None,
    ratio: float = 4.0,
    floor_ratio: float = 4.0,
) -> list[float]:
    """Times of jumps in the body rates (angular impulses), from the samples alone.

    A jump J of the rates between samples k and k + 1 shows in the two second
    differences centred on k and k + 1 (both about |J|), and not in the ones centred
    on k - 1 and k + 2, which see only the smooth motion. A step is a jump when the
    smaller of the inner two exceeds ``ratio`` times the larger of the outer two and
    ``floor_ratio`` times the median second difference of the record (the noise, or
    the curvature of a noise-free record). The first sample after the jump is
    reported. ``exclude[k]`` (one per step) ignores step k, e.g. an end-stop impact,
    which jumps the rates as well. Jumps within two samples of either end are missed.
    """
    w = np.column_stack([p, q, r])
    n = w.shape[0]
    if n < 6:
        return []
    second = np.linalg.norm(np.diff(w, n=2, axis=0), axis=1)  # second[j] centred on j + 1
    k = np.arange(2, n - 3)
    inner = np.minimum(second[k - 1], second[k])
    outer = np.maximum(second[k - 2], second[k + 1])
    floor = floor_ratio * float(np.median(second))
    jump = (inner > ratio * outer) & (inner > floor) & (inner > 0.0)
    if exclude is not None:
        jump &= ~np.asarray(exclude, dtype=bool)[k]
    return [float(t[j + 1]) for j in k[jump]]


def transient_skip(prediction: Prediction, decades: float = TRANSIENT_DECADES) -> float:
    """Time [s] for the slowest slider root to decay by ``decades`` relative to the
    nutation root; 0 when there is no slider root slower than that."""
    nut = prediction.nutation_root
    if nut is None:
        return 0.0
    tol = 1e-9 * (1.0 + abs(nut))
    others = [z for z in prediction.roots if abs(z - nut) > tol and abs(z - nut.conjugate()) > tol]
    if not others:
        return 0.0
    slowest = min(-z.real for z in others)
    gap = slowest - (-nut.real)
    if gap <= 0.0:
        return 0.0
    return decades * LN10 / gap


def linear_state_response(
    params: DamperParameters, model: str, x0: FloatArray, t: FloatArray
) -> FloatArray:
    """Exact response of the linearised ``model`` to x0 = (q, r, y, y_dot) at t = 0.

    Eigen-expansion of the 4x4 matrix (the matrix exponential when it is defective).
    Returns (len(t), 4) [rad/s, rad/s, m, m/s].
    """
    from scipy.linalg import expm

    A = linear_state_matrix(params, model)
    values, vectors = np.linalg.eig(A)
    times = np.asarray(t, dtype=np.float64)
    if np.linalg.cond(vectors) > 1e8:
        out = np.array([expm(A * tk) @ x0 for tk in times])
        result: FloatArray = out.reshape(times.size, 4)
        return result
    coeff = np.linalg.solve(vectors, x0.astype(np.complex128))
    expo = np.exp(np.multiply.outer(times, values))
    states = ((expo * coeff) @ vectors.T).real
    res: FloatArray = np.asarray(states, dtype=np.float64)
    return res


def _other_model(params: DamperParameters, model: str, r0: float | None) -> Prediction | None:
    other = "coupled" if model == "paper" else "paper"
    try:
        return predict(params, other, r0)
    except ParameterError:
        return None


def _final_direction(axis: FloatArray, t: FloatArray, period: float) -> FloatArray:
    """Mean direction of the spin axis over the last coning period(s)."""
    span = max(2.0 * period, 0.0)
    keep = t >= t[-1] - span
    if np.count_nonzero(keep) < 10:
        keep = np.zeros(t.size, dtype=bool)
        keep[-min(10, t.size) :] = True
    mean = np.mean(axis[keep], axis=0)
    out: FloatArray = mean / np.linalg.norm(mean)
    return out


# ---------------------------------------------------------------------------------
# The comparison


@dataclass(frozen=True)
class _Start:
    """Where the free decay starts: sample index, time [s], how it was found, r0."""

    index: int
    time: float
    source: str
    r0: float


def _gap_steps(t: FloatArray) -> NDArray[np.bool_]:
    """Steps next to an uneven step (one off the median by more than a quarter, as
    when samples are missing: a follower of a bursty /clock skips ticks). The second
    differences of :func:`detect_impulses` assume even steps; across an uneven one
    the rates change by more than between neighbours, no evidence of an impulse."""
    dt = np.diff(t)
    uneven = np.abs(dt - float(np.median(dt))) > 0.25 * float(np.median(dt)) if dt.size else dt > 0
    near: NDArray[np.bool_] = uneven.copy()
    near[1:] |= uneven[:-1]
    near[:-1] |= uneven[1:]
    return near


def _decay_start(tel: Telemetry, impulse_times: list[float] | None, impulse_source: str) -> _Start:
    """The last impulse (given, else detected from the rates), else the first sample."""
    t = tel.t
    if impulse_times is None:
        exclude = _gap_steps(t)
        if tel.contact_count is not None:
            exclude |= np.diff(tel.contact_count) != 0
        found = detect_impulses(t, tel.need("p"), tel.q, tel.r, exclude=exclude)
        source = "impulse detected" if found else "first sample"
    else:
        found = [x for x in impulse_times if t[0] <= x <= t[-1]]
        source = f"impulse ({impulse_source})" if found else "first sample"
    start = max(found) if found else float(t[0])
    i0 = int(np.searchsorted(t, start - 1e-9 * max(1.0, abs(start)), side="left"))
    return _Start(i0, float(t[i0]), source, float(math.hypot(tel.q[i0], tel.r[i0])))


def _skip(analytic: Prediction, skip_transient: float | None, start: float, t_end: float) -> float:
    """Time after the start left out of the fit [s]: given, else the slider transient
    (at most half the record after the start)."""
    if skip_transient is None:
        return min(transient_skip(analytic), 0.5 * max(t_end - start, 0.0))
    if not (math.isfinite(skip_transient) and skip_transient >= 0.0):
        raise ParameterError(f"skip_transient must be >= 0 s, got {skip_transient!r}")
    return float(skip_transient)


def _fit_inertia(params: DamperParameters, model: str) -> tuple[float, float, float] | None:
    """Principal moments [kg m^2] that weight an elliptic nutation circular (None when
    the body is axisymmetric about its spin axis's neighbours, nothing to weight)."""
    if model == "coupled":
        ma2 = params.effective_slider_mass * params.slider_offset**2
        inertia = (params.inertia_spin, params.inertia_transverse + ma2, params.iz + ma2)
    else:
        inertia = (params.inertia_spin, params.inertia_transverse, params.inertia_transverse)
    return inertia if inertia[0] not in (inertia[1], inertia[2]) else None


@dataclass(frozen=True)
class _Slider:
    """y_max measured, from the exact linear response, and the paper's approximation."""

    measured: float | None
    linear: float | None
    approx: float | None
    states: FloatArray


def _slider(
    tel: Telemetry, params: DamperParameters, model: str, s: _Start, analytic: Prediction
) -> _Slider:
    """Slider amplitude after the start; the linear response from the measured state."""
    i0 = s.index
    tt = tel.t[i0:] - s.time
    y0 = 0.0 if tel.y is None else float(tel.y[i0])
    yd0 = 0.0 if tel.y_dot is None else float(tel.y_dot[i0])
    x0 = np.array([float(tel.q[i0]), float(tel.r[i0]), y0, yd0])
    states = linear_state_response(params, model, x0, tt)
    return _Slider(
        measured=None if tel.y is None else float(np.max(np.abs(tel.y[i0:]))),
        linear=float(np.max(np.abs(states[:, 2]))) if states.size else None,
        # The prediction holds the paper's formula only where the paper's model applies.
        approx=analytic.y_max_approx if s.r0 > 0.0 else None,
        states=states,
    )


def _offsets(
    tel: Telemetry, params: DamperParameters, model: str, s: _Start, paper_applies: bool
) -> tuple[float, float | None, float | None]:
    """Spin-axis final offset [rad]: measured, exact (body x to H at the start) and
    the paper's linear transforms (None where they do not apply)."""
    i0, r0 = s.index, s.r0
    axis: FloatArray = tel.need("spin_axis")
    coning = 2.0 * math.pi / (params.spin_rate * params.inertia_ratio)
    final = _final_direction(axis[i0:], tel.t[i0:], coning)
    measured = angle_between(axis[i0], final)
    exact: float | None
    if tel.y is not None and tel.y_dot is not None and tel.quaternion is not None:
        # Body x to H at the start, from the whole measured state (an impulse also
        # sets the slider moving relative to its rail).
        x_start = [
            float(tel.need("p")[i0]),
            float(tel.q[i0]),
            float(tel.r[i0]),
            float(tel.y[i0]),
            float(tel.y_dot[i0]),
            *(float(v) for v in tel.quaternion[i0]),
        ]
        h = angular_momentum_body(x_start, params, model)
        exact = math.atan2(math.hypot(h[1], h[2]), h[0])
    else:
        exact = final_offset_angle(params, r0, model) if r0 > 0.0 else None
    linear = spin_axis_final_offset_linear(params, r0) if r0 > 0.0 and paper_applies else None
    return measured, exact, linear


def compare_telemetry(
    telemetry: Telemetry,
    params: DamperParameters,
    model: str,
    *,
    parameters_source: str = "given",
    source: str = "",
    impulse_times: list[float] | None = None,
    impulse_source: str = "scenario",
    skip_transient: float | None = None,
    end: float | None = None,
    modes: int = 2,
    time_origin: float = 0.0,
    bias: bool | None = None,
) -> Comparison:
    """Compare telemetry with the predictions of ``model`` for ``params``.

    Args:
        telemetry: the samples (``t``, ``p``, ``q``, ``r`` and ``quaternion`` at
            least; ``y``, ``y_dot`` and ``contact_count`` when there are).
        params, model: what the run was made with.
        parameters_source: where they came from (for the report).
        source: the bag (for the report).
        impulse_times: known impulse times [s]; None detects them from the rates.
        impulse_source: where ``impulse_times`` came from (for the report).
        time_origin: stamp [s] of the telemetry's t = 0 (for the report).
        skip_transient: time after the start to leave out of the fit [s]; None
            computes it from the slider roots (:func:`transient_skip`).
        end: last time fitted [s] (default: the end of the record).
        modes: modes in the fit (:func:`~nutation_sim.estimation.fit_decay`). The
            slider on its rail makes the nutation elliptic in (q, r) (the q and r
            amplitudes differ by 17 % in the spin-table case); one circular mode
            fitted to it is biased by a few per cent. 2 (the default) leaves room
            for the counter-rotating part (or, with an elliptic nutation model, for
            what remains of the slider's transient).
        bias: fit a constant gyro offset per lateral axis; None: for gyro telemetry
            (a topic of another type than DamperState; simulated telemetry and
            DamperState rates are the truth).
    """
    tel = telemetry
    if bias is None:
        bias = tel.type not in ("", DAMPER_STATE_TYPE)
    a = _analyse(
        tel, params, model, source, impulse_times, impulse_source, skip_transient, end, modes, bias
    )
    s, slider = a.start, a.slider
    return Comparison(
        source=source,
        topic=tel.topic,
        topic_type=tel.type,
        model=model,
        parameters=params,
        parameters_source=parameters_source,
        samples=tel.samples,
        dropped=tel.dropped,
        start=s.time,
        start_source=s.source,
        skip_transient=a.skip,
        fit_start=s.time + a.skip,
        fit_end=a.end,
        r0=s.r0,
        fit=a.fit,
        analytic=a.analytic,
        other=a.other,
        y_max_measured=slider.measured,
        y_max_linear=slider.linear,
        y_max_approx=slider.approx,
        offset_measured=a.offsets[0],
        offset_exact=a.offsets[1],
        offset_linear=a.offsets[2],
        offset_paper=a.analytic.spin_axis_offset,
        contacts=_contacts(tel),
        fit_modes=modes,
        time_origin=time_origin,
        not_applicable=_not_applicable(a.paper_reason, a.analytic.regime == "growth"),
        telemetry=tel,
        prediction_time=tel.t[s.index :],
        prediction_state=slider.states,
    )


@dataclass(frozen=True)
class _Analysis:
    start: _Start
    analytic: Prediction
    other: Prediction | None
    skip: float
    end: float
    fit: DecayFit
    slider: _Slider
    offsets: tuple[float, float | None, float | None]
    paper_reason: str | None


def _analyse(
    tel: Telemetry,
    params: DamperParameters,
    model: str,
    source: str,
    impulse_times: list[float] | None,
    impulse_source: str,
    skip_transient: float | None,
    end: float | None,
    modes: int,
    bias: bool = False,
) -> _Analysis:
    """Everything :func:`compare_telemetry` reports, computed from the samples."""
    t = tel.t
    if t.size < _MIN_FIT_SAMPLES:
        raise EstimationError(
            f"{t.size} samples in {source or 'the telemetry'}; at least {_MIN_FIT_SAMPLES} needed"
        )
    params.check_for_model(model)
    s = _decay_start(tel, impulse_times, impulse_source)
    r0_or_none = s.r0 if s.r0 > 0.0 else None
    analytic = predict(params, model, r0_or_none)
    t_end = float(t[-1]) if end is None else float(end)
    skip = _skip(analytic, skip_transient, s.time, t_end)
    nut = analytic.nutation_root
    fit = fit_decay(
        t,
        tel.q,
        tel.r,
        inertia=_fit_inertia(params, model),
        start=s.time + skip,
        end=t_end,
        modes=modes,
        nutation_frequency=None if nut is None else nut.imag,
        bias=bias,
    )
    paper_reason = paper_not_applicable(params) if model != "paper" else None
    return _Analysis(
        start=s,
        analytic=analytic,
        other=_other_model(params, model, r0_or_none),
        skip=skip,
        end=t_end,
        fit=fit,
        slider=_slider(tel, params, model, s, analytic),
        offsets=_offsets(tel, params, model, s, paper_reason is None),
        paper_reason=paper_reason,
    )


def _contacts(tel: Telemetry) -> int | None:
    """End-stop contacts during the record (None without a contact count)."""
    if tel.contact_count is None or not tel.contact_count.size:
        return None
    return int(tel.contact_count[-1] - tel.contact_count[0])


def _not_applicable(paper_reason: str | None, growing: bool = False) -> dict[str, str]:
    """Each item that does not apply to these parameters, with why: the paper-only
    ones where its model does not describe the body, the final offsets when the
    nutation grows."""
    out: dict[str, str] = {}
    if paper_reason is not None:
        why = f"the paper's model does not apply: {paper_reason}"
        out.update({name: why for name in PAPER_ONLY})
    if growing:
        why = "the nutation grows: the spin axis has no final direction"
        out.update({name: why for name in GROWTH_NOT_APPLICABLE})
    return out


def _scenario_impulses(path: Path | str) -> list[float] | None:
    import json

    from nutation_sim.bag.reader import BagReader

    with BagReader(path) as reader:
        text = reader.custom_data.get(SCENARIO_KEY)
    if not text:
        return None
    try:
        scenario = json.loads(text)
        return [float(item[0]) for item in scenario.get("impulses", [])]
    except (ValueError, TypeError, KeyError, IndexError):
        return None


def _run_of(
    path: Path | str, topic: str, params_file: Path | str | None, model: str | None
) -> tuple[DamperParameters, str, Any, str]:
    """(parameters, model, initial state, where they came from) of the run behind
    ``topic``: the file's, else the bag's (a fleet's bag: that vehicle's own
    DecayPrediction)."""
    from nutation_sim.config.paramfile import load_parameters
    from nutation_sim.suite.telemetry import require_stored_run, topic_namespace

    if params_file is not None:
        params, file_model, initial = load_parameters(params_file)
        return params, model or file_model, initial, f"file {params_file}"
    run = require_stored_run(path, namespace=topic_namespace(topic))
    source = {"decay_prediction": "DecayPrediction message"}.get(
        run.source, f"run info ({run.source})"
    )
    return run.parameters, model or run.model, run.initial, source


def compare_bag(
    path: Path | str,
    *,
    topic: str | None = None,
    params_file: Path | str | None = None,
    model: str | None = None,
    skip_transient: float | None = None,
    end: float | None = None,
    modes: int = 2,
    detect: bool = False,
    bias: bool | None = None,
    namespace: str | None = None,
) -> Comparison:
    """Read a suite bag and compare it with the predictions (see the module docstring).

    Args:
        path: the bag.
        topic: telemetry topic (default: the DamperState topic, else the Imu one).
        namespace: the vehicle of a fleet's bag (``/sc2``): its telemetry and its own
            DecayPrediction; a relative ``topic`` is resolved in it. A bag of several
            vehicles needs it (or an absolute ``topic``), a bag of one does not.
        params_file: ROS parameter file; replaces the bag's stored parameters (needed
            when the bag stores none).
        model: override the model (default: the stored one, or the file's).
        skip_transient, end, modes, bias: as for :func:`compare_telemetry`.
        detect: find impulses from the rates even when the bag's scenario lists them.
    """
    from nutation_sim.suite.telemetry import (
        read_rates,
        read_slider_states,
        read_telemetry,
        with_slider_states,
    )

    telemetry = read_telemetry(path, topic, namespace=namespace)
    params, chosen, initial, source = _run_of(path, telemetry.topic, params_file, model)
    if telemetry.y is None:
        slider = read_slider_states(path, beside=telemetry.topic)
        if slider is not None:
            telemetry = with_slider_states(telemetry, slider, initial)
    impulses = None if detect else _scenario_impulses(path)
    impulse_source = "scenario"
    if impulses is None and telemetry.type != DAMPER_STATE_TYPE:
        # A noisy gyro hides small jumps; the DamperState next to it has none.
        truth = sibling_state_topic(path, telemetry.topic)
        if truth is not None:
            rates = read_rates(path, truth)
            impulses = detect_impulses(
                rates.t, rates.need("p"), rates.q, rates.r, exclude=_gap_steps(rates.t)
            )
            impulse_source = f"detected on {truth}"
    # Times from the first sample: a recorder stamping with the wall clock starts at
    # ~1.7e9 s. Simulated bags start at 0, where the scenario's times are.
    origin = float(telemetry.t[0])
    if origin != 0.0:
        telemetry = telemetry.shifted(origin)
        if impulses is not None:
            impulses = [x - origin for x in impulses]
    return compare_telemetry(
        telemetry,
        params,
        chosen,
        parameters_source=source,
        source=str(path),
        impulse_times=impulses,
        impulse_source=impulse_source,
        skip_transient=skip_transient,
        end=end,
        modes=modes,
        time_origin=origin,
        bias=bias,
    )
