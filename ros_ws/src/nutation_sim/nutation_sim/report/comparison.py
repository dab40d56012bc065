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

:func:`compare_telemetry` does the same on arrays already in memory (the demo calls
it without the CLI or a bag).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.bag.telemetry import DAMPER_STATE_TYPE
from nutation_sim.core.analytic import (
    LN10,
    Prediction,
    final_offset_angle,
    linear_state_matrix,
    predict,
    spin_axis_final_offset_linear,
    y_max_approx,
)
from nutation_sim.core.attitude import angle_between, rotate
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.models import angular_momentum_body
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.estimation import DecayFit, fit_decay

__all__ = [
    "SCENARIO_KEY",
    "TRANSIENT_DECADES",
    "Comparison",
    "Telemetry",
    "compare_bag",
    "compare_telemetry",
    "detect_impulses",
    "linear_state_response",
    "transient_skip",
]

FloatArray = NDArray[np.float64]

#: custom_data key where ``simulate`` stores its scenario (impulse times...).
SCENARIO_KEY = "nutation_sim.scenario"
#: The slider's transient is skipped until it has decayed by this many decades
#: relative to the nutation.
TRANSIENT_DECADES = 3.0
_MIN_FIT_SAMPLES = 32


@dataclass(frozen=True)
class Telemetry:
    """The arrays a comparison needs (N samples, sorted by time).

    Attributes: t [s]; p, q, r [rad/s]; quaternion (N, 4) body->inertial; y [m] or
    None (an Imu topic has no slider); contact_count or None; topic, type, source
    names; dropped: samples the reader dropped (duplicates, non-finite).
    """

    t: FloatArray
    p: FloatArray
    q: FloatArray
    r: FloatArray
    quaternion: FloatArray
    y: FloatArray | None = None
    y_dot: FloatArray | None = None
    contact_count: NDArray[np.int64] | None = None
    topic: str = ""
    type: str = ""
    dropped: dict[str, int] = field(default_factory=dict)

    @property
    def spin_axis(self) -> FloatArray:
        """Body x in inertial axes, (N, 3) [1]."""
        out: FloatArray = rotate(self.quaternion, np.array([1.0, 0.0, 0.0]))
        return out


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
    def relative_error(self) -> float | None:
        """(measured - analytic) / analytic t_hat [1]."""
        m, a = self.fit.t_hat, self.analytic.t_hat
        if m is None or a is None:
            return None
        return (m - a) / a

    @property
    def within_interval(self) -> bool:
        """The analytic t_hat lies in the measured 95 % interval."""
        a, interval = self.analytic.t_hat, self.fit.t_hat_interval
        if a is None or interval is None:
            return False
        lower, upper = interval
        return lower <= a and (upper is None or a <= upper)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (no NaN/inf) nested summary."""
        fit = self.fit.to_dict()
        measured = {
            "t_hat": fit["t_hat"],
            "t_hat_interval": fit["t_hat_interval"],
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
        nut = self.analytic.nutation_root
        other: dict[str, Any] | None = None
        if self.other is not None:
            onut = self.other.nutation_root
            other = {
                "model": self.other.model,
                "t_hat": self.other.t_hat,
                "alpha": None if onut is None else onut.real,
                "nutation_frequency": None if onut is None else onut.imag,
            }
        out = {
            "source": self.source,
            "topic": self.topic,
            "topic_type": self.topic_type,
            "model": self.model,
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
            "analytic": {
                "model": self.analytic.model,
                "t_hat": self.analytic.t_hat,
                "alpha": None if nut is None else nut.real,
                "nutation_frequency": None if nut is None else nut.imag,
                "stable": self.analytic.stable,
                "other_model": other,
            },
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
            "relative_error": self.relative_error,
            "within_interval": self.within_interval,
        }
        cleaned: dict[str, Any] = _finite_or_none(out)
        return cleaned


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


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
) -> Comparison:
    """Compare telemetry with the predictions of ``model`` for ``params``.

    Args:
        telemetry: the samples.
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
    """
    tel = telemetry
    t = tel.t
    if t.size < _MIN_FIT_SAMPLES:
        raise EstimationError(
            f"{t.size} samples in {source or 'the telemetry'}; at least {_MIN_FIT_SAMPLES} needed"
        )
    params.check_for_model(model)
    # Where the free decay starts: the last impulse, else the first sample.
    if impulse_times is None:
        exclude = None
        if tel.contact_count is not None:
            exclude = np.diff(tel.contact_count) != 0
        found = detect_impulses(t, tel.p, tel.q, tel.r, exclude=exclude)
        start_source = "impulse detected" if found else "first sample"
    else:
        found = [x for x in impulse_times if t[0] <= x <= t[-1]]
        start_source = f"impulse ({impulse_source})" if found else "first sample"
    start = max(found) if found else float(t[0])
    i0 = int(np.searchsorted(t, start - 1e-9 * max(1.0, abs(start)), side="left"))
    start = float(t[i0])
    r0 = float(math.hypot(tel.q[i0], tel.r[i0]))
    analytic = predict(params, model, r0 if r0 > 0.0 else None)
    other = _other_model(params, model, r0 if r0 > 0.0 else None)
    t_end = float(t[-1]) if end is None else float(end)
    if skip_transient is None:
        skip = transient_skip(analytic)
        skip = min(skip, 0.5 * max(t_end - start, 0.0))
    else:
        if not (math.isfinite(skip_transient) and skip_transient >= 0.0):
            raise ParameterError(f"skip_transient must be >= 0 s, got {skip_transient!r}")
        skip = float(skip_transient)
    fit_start = start + skip
    if model == "coupled":
        ma2 = params.effective_slider_mass * params.slider_offset**2
        inertia = (params.inertia_spin, params.inertia_transverse + ma2, params.iz + ma2)
    else:
        inertia = (params.inertia_spin, params.inertia_transverse, params.inertia_transverse)
    nut = analytic.nutation_root
    fit = fit_decay(
        t,
        tel.q,
        tel.r,
        inertia=inertia if inertia[0] not in (inertia[1], inertia[2]) else None,
        start=fit_start,
        end=t_end,
        modes=modes,
        nutation_frequency=None if nut is None else nut.imag,
    )
    # Predictions from the measured state at the start (exact linear response).
    after = slice(i0, None)
    tt = t[after] - start
    y0 = 0.0 if tel.y is None else float(tel.y[i0])
    yd0 = 0.0 if tel.y_dot is None else float(tel.y_dot[i0])
    x0 = np.array([float(tel.q[i0]), float(tel.r[i0]), y0, yd0])
    states = linear_state_response(params, model, x0, tt)
    y_lin = float(np.max(np.abs(states[:, 2]))) if states.size else None
    y_meas = None if tel.y is None else float(np.max(np.abs(tel.y[after])))
    y_apx = y_max_approx(params, r0) if r0 > 0.0 else None
    # Spin axis: from where it pointed at the start to where it settles.
    axis = tel.spin_axis
    coning = 2.0 * math.pi / (params.spin_rate * params.inertia_ratio)
    final = _final_direction(axis[after], t[after], coning)
    offset_measured = angle_between(axis[i0], final)
    if tel.y is not None and tel.y_dot is not None:
        # Body x to H at the start, from the whole measured state (an impulse also
        # sets the slider moving relative to its rail).
        x_start = [
            float(tel.p[i0]),
            float(tel.q[i0]),
            float(tel.r[i0]),
            float(tel.y[i0]),
            float(tel.y_dot[i0]),
            *(float(v) for v in tel.quaternion[i0]),
        ]
        h = angular_momentum_body(x_start, params, model)
        offset_exact: float | None = math.atan2(math.hypot(h[1], h[2]), h[0])
    else:
        offset_exact = final_offset_angle(params, r0, model) if r0 > 0.0 else None
    paper_applies = model == "paper" or other is not None
    offset_linear = (
        spin_axis_final_offset_linear(params, r0) if r0 > 0.0 and paper_applies else None
    )
    offset_paper = analytic.spin_axis_offset
    contacts = None
    if tel.contact_count is not None and tel.contact_count.size:
        contacts = int(tel.contact_count[-1] - tel.contact_count[0])
    return Comparison(
        source=source,
        topic=tel.topic,
        topic_type=tel.type,
        model=model,
        parameters=params,
        parameters_source=parameters_source,
        samples=int(t.size),
        dropped=dict(tel.dropped),
        start=start,
        start_source=start_source,
        skip_transient=skip,
        fit_start=fit_start,
        fit_end=t_end,
        r0=r0,
        fit=fit,
        analytic=analytic,
        other=other,
        y_max_measured=y_meas,
        y_max_linear=y_lin,
        y_max_approx=y_apx,
        offset_measured=offset_measured,
        offset_exact=offset_exact,
        offset_linear=offset_linear,
        offset_paper=offset_paper,
        contacts=contacts,
        fit_modes=modes,
        time_origin=time_origin,
        telemetry=tel,
        prediction_time=t[after],
        prediction_state=states,
    )


def read_telemetry(path: Path | str, topic: str | None = None) -> Telemetry:
    """Telemetry from a bag: every DamperState field, or rates and attitude of an Imu."""
    from nutation_sim.bag import find_telemetry_topic, read_damper_states, read_rates
    from nutation_sim.bag.reader import BagReader

    with BagReader(path) as reader:
        info = find_telemetry_topic(reader, topic)
    if info.type == DAMPER_STATE_TYPE:
        s = read_damper_states(path, info.name)
        return Telemetry(
            t=s.t,
            p=s.p,
            q=s.q,
            r=s.r,
            quaternion=s.quaternion,
            y=s.y,
            y_dot=s.y_dot,
            contact_count=s.contact_count,
            topic=s.topic,
            type=s.type,
            dropped={"duplicates": s.duplicates, "non_finite": s.non_finite},
        )
    rates = read_rates(path, info.name)
    return Telemetry(
        t=rates.t,
        p=rates.p,
        q=rates.q,
        r=rates.r,
        quaternion=rates.quaternion,
        topic=rates.topic,
        type=rates.type,
        dropped={"duplicates": rates.duplicates, "non_finite": rates.non_finite},
    )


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
) -> Comparison:
    """Read a suite bag and compare it with the predictions (see the module docstring).

    Args:
        path: the bag.
        topic: telemetry topic (default: the DamperState topic, else the Imu one).
        params_file: ROS parameter file; replaces the bag's stored parameters (needed
            when the bag stores none).
        model: override the model (default: the stored one, or the file's).
        skip_transient, end, modes: as for :func:`compare_telemetry`.
        detect: find impulses from the rates even when the bag's scenario lists them.
    """
    from nutation_sim.bag import read_rates, require_stored_run
    from nutation_sim.paramfile import load_parameters

    telemetry = read_telemetry(path, topic)
    if params_file is not None:
        params, file_model, _ = load_parameters(params_file)
        chosen = model or file_model
        source = f"file {params_file}"
    else:
        run = require_stored_run(path)
        params, chosen = run.parameters, model or run.model
        source = {"decay_prediction": "DecayPrediction message"}.get(
            run.source, f"run info ({run.source})"
        )
    impulses = None if detect else _scenario_impulses(path)
    impulse_source = "scenario"
    if impulses is None and telemetry.type != DAMPER_STATE_TYPE:
        # A noisy gyro hides small jumps; the DamperState next to it has none.
        truth = _sibling_state_topic(path, telemetry.topic)
        if truth is not None:
            rates = read_rates(path, truth)
            impulses = detect_impulses(rates.t, rates.p, rates.q, rates.r)
            impulse_source = f"detected on {truth}"
    # Times from the first sample: a recorder stamping with the wall clock starts at
    # ~1.7e9 s. Simulated bags start at 0, where the scenario's times are.
    origin = float(telemetry.t[0])
    if origin != 0.0:
        telemetry = dataclasses.replace(telemetry, t=telemetry.t - origin)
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
    )


def _sibling_state_topic(path: Path | str, topic: str) -> str | None:
    """The DamperState topic in the same namespace as ``topic``, if there is one."""
    from nutation_sim.bag.reader import BagReader

    namespace = topic.rsplit("/", 1)[0]
    with BagReader(path) as reader:
        found = [
            t.name
            for t in reader.topics
            if t.type == DAMPER_STATE_TYPE and t.name.rsplit("/", 1)[0] == namespace
        ]
    return found[0] if len(found) == 1 else None


def initial_state_at(comparison: Comparison) -> InitialState:
    """The measured state at the start of the free decay, as an InitialState."""
    tel = comparison.telemetry
    i0 = int(np.searchsorted(tel.t, comparison.start))
    return InitialState(
        q=float(tel.q[i0]),
        r=float(tel.r[i0]),
        y=0.0 if tel.y is None else float(tel.y[i0]),
        y_dot=0.0 if tel.y_dot is None else float(tel.y_dot[i0]),
    )
