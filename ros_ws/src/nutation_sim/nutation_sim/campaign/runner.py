"""One campaign run: draw, simulate (nonlinear, end stops on), measure, judge.

:func:`run_one` returns the run's row (a flat dict of plain Python values, None for
what does not exist, never NaN); :func:`run_batch` is the Dask task, several runs
per call. Everything here depends only on the spec and the run index, so a row is
the same on any worker, in any order and after any retry.

Row columns (units):

* ``run`` [1]; ``status``: ``ok``, ``rejected`` (impossible draw: ``reason`` says
  why) or ``error`` (the simulation failed: ``reason``); the drawn values under
  their parameter names; the paper's groups of the drawn point
  (``inertia_ratio``, ``mass_ratio``, ``frequency_ratio``, ``damping_ratio`` [1]);
* measured: ``t_hat_measured`` [s] with ``t_hat_lower``, ``t_hat_upper`` [s] (95 %;
  upper None when unbounded), ``fit_status``; ``r0`` [rad/s] (lateral rate at the
  start of the free decay); ``y_max`` [m]; ``contacts`` [1] (end-stop impacts);
  ``pinned_time`` [s] (time resting pinned on a stop, to 1/output_rate);
  ``nutation_angle_end`` [rad] (body x to H at the end); ``spin_axis_offset_end``
  [rad] (mean spin axis over the last two coning periods against its direction at
  the start of the decay); ``spin_rate_change`` [rad/s] (p at the end minus p at
  t = 0); ``nutation_angle_at`` [rad] (at the requirement's time, if set);
* predicted for the same drawn parameters (linear theory): ``t_hat_predicted`` [s]
  (the model's quartic root), ``t_hat_approx`` [s] (the paper's F/2 formula),
  ``y_max_predicted`` [m] (the paper's approximate amplitude for r0),
  ``spin_axis_offset_predicted`` [rad] (body x to H at the start);
* ``pass_t_hat``, ``pass_nutation_angle``, ``pass_travel``, ``pass_pinning`` (for
  the requirements set) and ``pass`` (all of them); None for a rejected run, False
  for a failed simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nutation_sim.campaign.spec import CampaignSpec, Draw, Requirements, draw_run
from nutation_sim.core.analytic import predict
from nutation_sim.core.attitude import angle_between
from nutation_sim.core.integrator import STATUS_PINNED, simulate
from nutation_sim.core.params import DamperParameters, Model
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.errors import EstimationError, IntegrationError, ParameterError
from nutation_sim.estimation import DecayFit, fit_decay
from nutation_sim.report.comparison import transient_skip

__all__ = ["GROUP_COLUMNS", "METRIC_COLUMNS", "run_batch", "run_one", "simulate_draw"]

GROUP_COLUMNS: tuple[str, ...] = ("inertia_ratio", "mass_ratio", "frequency_ratio", "damping_ratio")
#: Float metric columns of a row, in order.
METRIC_COLUMNS: tuple[str, ...] = (
    "t_hat_measured",
    "t_hat_lower",
    "t_hat_upper",
    "r0",
    "y_max",
    "pinned_time",
    "nutation_angle_end",
    "spin_axis_offset_end",
    "spin_rate_change",
    "nutation_angle_at",
    "t_hat_predicted",
    "t_hat_approx",
    "y_max_predicted",
    "spin_axis_offset_predicted",
)


def simulate_draw(draw: Draw, spec: CampaignSpec) -> Telemetry:
    """The campaign's one call into the simulator (nonlinear model, end stops on),
    sampled at ``spec.output_rate`` from 0 to ``spec.duration``."""
    assert draw.params is not None and draw.initial is not None
    impulses = [] if draw.impulse is None else [draw.impulse]
    return simulate(
        draw.params,
        draw.model,
        draw.initial,
        duration=spec.duration,
        rate=spec.output_rate,
        impulses=impulses,
        rtol=spec.rtol,
        atol=1e-12,
        restitution=spec.restitution,
    )


def _finite(value: float | None) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def final_offset(t: np.ndarray, axis: np.ndarray, i0: int, period: float) -> float:
    """Angle [rad] from the spin axis (body x in the inertial frame, (n, 3)) at sample
    i0 to its mean direction over the last two coning periods (at least ten samples)."""
    keep = t >= t[-1] - 2.0 * period
    if np.count_nonzero(keep) < 10:
        keep = np.zeros(t.size, dtype=bool)
        keep[-min(10, t.size) :] = True
    mean = np.mean(axis[keep], axis=0)
    return float(angle_between(axis[i0], mean / np.linalg.norm(mean)))


@dataclass(frozen=True)
class FitInput:
    """What the decay fit of one run needs, and the prediction its row reports.

    Attributes:
        i0: sample index where the free decay starts; r0: lateral rate there [rad/s];
        start: first time [s] fitted (transient skipped); inertia: the fit's
        principal moments [kg m^2] (None for a symmetric body); hint: the predicted
        nutation frequency [rad/s] that picks the nutation mode; prediction: the
        predicted row columns (``t_hat_predicted`` ... ``spin_axis_offset_predicted``).
    """

    i0: int
    r0: float
    start: float
    inertia: tuple[float, float, float] | None
    hint: float | None
    prediction: dict[str, float | None]


def fit_input(
    draw: Draw,
    spec: CampaignSpec,
    t: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    forecast: Callable[[DamperParameters, Model, float | None], Forecast],
) -> FitInput:
    """The fit's window and options for one run sampled at ``t`` with lateral rates
    q, r [rad/s]; ``forecast`` gives the linear theory's prediction."""
    params, model = draw.params, draw.model
    assert params is not None
    start = 0.0 if draw.impulse is None else draw.impulse[0]
    i0 = min(int(np.searchsorted(t, start - 1e-9, side="left")), t.size - 1)
    r0 = float(math.hypot(q[i0], r[i0]))
    pred = forecast(params, model, r0 if r0 > 0.0 else None)
    skip = min(pred.skip, 0.5 * max(spec.duration - float(t[i0]), 0.0))
    if model == "coupled":
        ma2 = params.effective_slider_mass * params.slider_offset**2
        inertia = (params.inertia_spin, params.inertia_transverse + ma2, params.iz + ma2)
    else:
        inertia = (params.inertia_spin, params.inertia_transverse, params.inertia_transverse)
    return FitInput(
        i0=i0,
        r0=r0,
        start=float(t[i0]) + skip,
        inertia=inertia if inertia[0] not in (inertia[1], inertia[2]) else None,
        hint=pred.hint,
        prediction=pred.columns,
    )


@dataclass(frozen=True)
class Forecast:
    """The linear theory's part of a row: ``columns`` (the predicted columns),
    ``skip`` (the slider transient to leave out of the fit [s], report.comparison's
    transient_skip) and ``hint`` (the nutation frequency [rad/s], None without a
    nutation root)."""

    columns: dict[str, float | None]
    skip: float
    hint: float | None


def forecast(params: DamperParameters, model: Model, r0: float | None) -> Forecast:
    """:func:`~nutation_sim.core.analytic.predict`'s answer for one run."""
    pred = predict(params, model, r0)
    nut = pred.nutation_root
    return Forecast(
        columns={
            "t_hat_predicted": _finite(pred.t_hat),
            "t_hat_approx": _finite(pred.t_hat_approx),
            "y_max_predicted": _finite(pred.y_max_approx),
            "spin_axis_offset_predicted": _finite(pred.final_offset_angle),
        },
        skip=transient_skip(pred),
        hint=None if nut is None else nut.imag,
    )


def fit_columns(fit: DecayFit | EstimationError) -> dict[str, Any]:
    """The fit's columns of a row: a fit, or the reason it failed."""
    out: dict[str, Any] = {"t_hat_measured": None, "t_hat_lower": None, "t_hat_upper": None}
    if isinstance(fit, EstimationError):
        out["fit_status"] = f"FIT_FAILED: {fit}"
        return out
    out["fit_status"] = fit.status.name
    out["t_hat_measured"] = _finite(fit.t_hat)
    if fit.t_hat_interval is not None:
        out["t_hat_lower"] = _finite(fit.t_hat_interval[0])
        out["t_hat_upper"] = _finite(fit.t_hat_interval[1])
    return out


@dataclass(frozen=True)
class Record:
    """The sampled columns the metrics read (n samples): t [s], p [rad/s], y [m],
    nutation [rad] (body x to H), axis (n, 3) (body x in the inertial frame [1]),
    contacts (end-stop impacts by the last sample) and pinned (samples resting
    pinned on a stop)."""

    t: np.ndarray
    p: np.ndarray
    y: np.ndarray
    nutation: np.ndarray
    axis: np.ndarray
    contacts: int
    pinned: int


def metric_columns(draw: Draw, spec: CampaignSpec, inp: FitInput, rec: Record) -> dict[str, Any]:
    """The measured metrics of a row (module docstring) and the prediction."""
    params = draw.params
    assert params is not None
    coning = 2.0 * math.pi / (params.spin_rate * params.inertia_ratio)
    at = spec.requirements.nutation_angle_time
    out: dict[str, Any] = {
        "r0": inp.r0,
        "y_max": float(np.max(np.abs(rec.y))),
        "contacts": rec.contacts,
        "pinned_time": float(rec.pinned) / spec.output_rate,
        "nutation_angle_end": float(rec.nutation[-1]),
        "spin_axis_offset_end": final_offset(rec.t, rec.axis, inp.i0, coning),
        "spin_rate_change": float(rec.p[-1] - rec.p[0]),
        "nutation_angle_at": None if at is None else float(np.interp(at, rec.t, rec.nutation)),
    }
    out.update(inp.prediction)
    return out


def _measure(draw: Draw, spec: CampaignSpec, traj: Telemetry) -> dict[str, Any]:
    """Fit and metrics of one simulated run (see the module docstring)."""
    t = traj.t
    inp = fit_input(draw, spec, t, traj.q, traj.r, forecast)
    fit: DecayFit | EstimationError
    try:
        fit = fit_decay(
            t,
            traj.q,
            traj.r,
            inertia=inp.inertia,
            start=inp.start,
            modes=2,
            nutation_frequency=inp.hint,
        )
    except EstimationError as exc:
        fit = exc
    out = fit_columns(fit)
    rec = Record(
        t=t,
        p=traj.need("p"),
        y=traj.need("y"),
        nutation=traj.need("nutation_angle"),
        axis=traj.need("spin_axis"),
        contacts=int(traj.need("contact_count")[-1]),
        pinned=int(np.count_nonzero(traj.need("status") & STATUS_PINNED)),
    )
    out.update(metric_columns(draw, spec, inp, rec))
    return out


def judge(row: dict[str, Any], req: Requirements, travel: float) -> dict[str, bool]:
    """pass_<requirement> for each requirement set, and ``pass`` (all of them)."""
    out: dict[str, bool] = {}
    if req.t_hat_max is not None:
        t_hat = row.get("t_hat_measured")
        out["pass_t_hat"] = t_hat is not None and t_hat <= req.t_hat_max
    if req.nutation_angle_max is not None:
        angle = row.get("nutation_angle_at")
        out["pass_nutation_angle"] = angle is not None and angle <= req.nutation_angle_max
    if req.travel_margin is not None:
        y_max = row.get("y_max")
        out["pass_travel"] = (
            y_max is not None and y_max <= travel - req.travel_margin and row["contacts"] == 0
        )
    if req.no_pinning:
        out["pass_pinning"] = row.get("pinned_time") == 0.0
    out["pass"] = all(out.values())
    return out


def _empty_row(draw: Draw, spec: CampaignSpec, status: str, reason: str | None) -> dict[str, Any]:
    row: dict[str, Any] = {"run": draw.index, "status": status, "reason": reason}
    for name in spec.dispersed:
        value = draw.values[name]
        row[name] = value if isinstance(value, str) else _finite(value)
    for name in GROUP_COLUMNS:
        row[name] = None if draw.params is None else _finite(getattr(draw.params, name))
    for name in METRIC_COLUMNS:
        row[name] = None
    row["contacts"] = None
    row["fit_status"] = None
    for name in [*(f"pass_{n}" for n in spec.requirements.names()), "pass"]:
        row[name] = None if status == "rejected" else False
    return row


def run_one(spec: CampaignSpec, index: int) -> dict[str, Any]:
    """Run ``index`` of the campaign, as a row (see the module docstring)."""
    draw = draw_run(spec, index)
    if draw.rejected is not None:
        return _empty_row(draw, spec, "rejected", draw.rejected)
    try:
        traj = simulate_draw(draw, spec)
        metrics = _measure(draw, spec, traj)
    except ParameterError as exc:
        return _empty_row(draw, spec, "rejected", str(exc))
    except IntegrationError as exc:
        return _empty_row(draw, spec, "error", f"simulation failed: {exc}")
    row = _empty_row(draw, spec, "ok", None)
    row.update(metrics)
    assert draw.params is not None
    row.update(judge(row, spec.requirements, draw.params.slider_travel))
    return row


def run_batch(spec: CampaignSpec, indices: Sequence[int]) -> list[dict[str, Any]]:
    """The Dask task: the rows of runs ``indices``, in that order."""
    return [run_one(spec, int(i)) for i in indices]
