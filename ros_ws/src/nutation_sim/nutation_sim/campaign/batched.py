"""The batch engine: many campaign runs integrated, fitted and measured together.

:func:`run_batch_array` gives the rows :func:`~nutation_sim.campaign.runner.run_batch`
gives (the scalar engine, the reference), computed for up to :data:`ARRAY_CHUNK`
runs at once: the draws one by one (they are keyed by run and name), the
integration on arrays (:func:`~nutation_sim.core.integrator.array.integrate_runs`:
the scalar simulator's equations, steps, end stops, pinning and impulses, run by
run), the decay fit stacked (:mod:`~nutation_sim.campaign.fitting`), and the
metrics and requirement flags through the scalar engine's own functions
(:func:`~nutation_sim.campaign.runner.fit_input`,
:func:`~nutation_sim.campaign.runner.metric_columns`,
:func:`~nutation_sim.campaign.runner.judge`). A row depends only on the spec and
its run index, never on the batch it was computed in.

:data:`TIMINGS` accumulates the seconds spent per stage in this process
(``draws``, ``integration`` (events included), ``events`` is not separable from
it and is counted in ``integration``; ``fit``, ``measures``), for the benchmark.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nutation_sim.campaign.fitting import FitTask, fit_many
from nutation_sim.campaign.runner import (
    FitInput,
    Forecast,
    Record,
    _empty_row,
    fit_columns,
    fit_input,
    judge,
    metric_columns,
)
from nutation_sim.campaign.spec import CampaignSpec, Draw, draw_run
from nutation_sim.core.analytic.approximations import (
    approx_damping_time,
    paper_applicable,
    y_max_approx,
)
from nutation_sim.core.analytic.design import roots_of
from nutation_sim.core.analytic.groups import LN10, dynamic_groups
from nutation_sim.core.analytic.response import final_offset_angle
from nutation_sim.core.integrator.array import (
    ArrayConstants,
    ArrayResult,
    check_impulse,
    initial_step,
    integrate_runs,
    momentum_rows,
)
from nutation_sim.core.models import ModelConstants, model_constants
from nutation_sim.core.params import DamperParameters, Model
from nutation_sim.errors import ParameterError
from nutation_sim.report.comparison import TRANSIENT_DECADES

__all__ = ["ARRAY_CHUNK", "TIMINGS", "quick_forecast", "run_batch_array"]

#: Runs integrated together at most (memory: about 80 kB per run at 1000 samples).
ARRAY_CHUNK = 1024
#: Runs fitted together at most (the stacked Jacobians take about 0.5 MB per run
#: at 1000 samples).
FIT_CHUNK = 256
#: Seconds per stage in this process (see the module docstring).
TIMINGS: dict[str, float] = {"draws": 0.0, "integration": 0.0, "fit": 0.0, "measures": 0.0}
_CONSTANT_NAMES = ("ix", "iy", "iz", "m", "a", "k", "c", "travel")


def _finite(value: float | None) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _skip(roots: Sequence[complex], nut: complex | None) -> float:
    """report.comparison.transient_skip of a prediction with these roots."""
    if nut is None:
        return 0.0
    tol = 1e-9 * (1.0 + abs(nut))
    others = [z for z in roots if abs(z - nut) > tol and abs(z - nut.conjugate()) > tol]
    if not others:
        return 0.0
    gap = min(-z.real for z in others) - (-nut.real)
    return 0.0 if gap <= 0.0 else TRANSIENT_DECADES * LN10 / gap


def quick_forecast(params: DamperParameters, model: Model, r0: float | None) -> Forecast:
    """The row's prediction columns as :func:`~nutation_sim.campaign.runner.forecast`
    gives them, from the same analytic functions, without the parts of a full
    prediction the row does not report (the optimal omega_n search)."""
    checked = params.check_for_model(model)
    roots, nut = roots_of(params, checked)
    nut_or_none: complex | None = None if math.isnan(nut.real) else complex(nut)
    t_hat = LN10 / abs(nut.real) if nut_or_none is not None and nut.real < 0.0 else None
    t_hat_approx = y_max = None
    if checked == "paper" or paper_applicable(params):
        t_hat_approx = float(approx_damping_time(dynamic_groups(params, "paper")))
        y_max = None if r0 is None else y_max_approx(params, float(r0))
    final = None if r0 is None else final_offset_angle(params, float(r0), checked)
    return Forecast(
        columns={
            "t_hat_predicted": _finite(t_hat),
            "t_hat_approx": _finite(t_hat_approx),
            "y_max_predicted": _finite(y_max),
            "spin_axis_offset_predicted": _finite(final),
        },
        skip=_skip([complex(z) for z in roots], nut_or_none),
        hint=None if nut_or_none is None else nut_or_none.imag,
    )


@dataclass(frozen=True)
class _Run:
    """A drawn run ready to integrate: its constants, initial state, first step [s]
    and impulse (time [s], body-axis components [N m s]) or None."""

    draw: Draw
    constants: ModelConstants
    x0: list[float]
    h0: float
    impulse: tuple[float, tuple[float, float, float]] | None


def _prepare(draw: Draw) -> _Run:
    """The run's integration inputs; ParameterError as the scalar simulator raises it."""
    params, initial = draw.params, draw.initial
    assert params is not None and initial is not None
    constants = model_constants(params, draw.model)
    impulse = None
    if draw.impulse is not None:
        impulse = (draw.impulse[0], check_impulse(params, draw.impulse[1]))
    return _Run(
        draw=draw,
        constants=constants,
        x0=initial.as_vector(params.spin_rate),
        h0=initial_step(params.spin_rate, params.inertia_ratio, constants.k, constants.m),
        impulse=impulse,
    )


def _integrate(runs: Sequence[_Run], spec: CampaignSpec, times: np.ndarray) -> ArrayResult:
    model = runs[0].constants.model
    C = ArrayConstants(
        model,
        *(np.array([getattr(r.constants, n) for r in runs]) for n in _CONSTANT_NAMES),
    )
    imp_t = np.array([math.inf if r.impulse is None else r.impulse[0] for r in runs])
    imp_v = np.array([(0.0, 0.0, 0.0) if r.impulse is None else r.impulse[1] for r in runs]).T
    return integrate_runs(
        C,
        np.array([r.x0 for r in runs]).T,
        np.array([r.h0 for r in runs]),
        times,
        imp_t,
        imp_v.reshape(3, len(runs)),
        rtol=spec.rtol,
        atol=1e-12,
        restitution=spec.restitution,
    )


def _records(runs: Sequence[_Run], res: ArrayResult, times: np.ndarray) -> list[Record]:
    """The sampled columns the metrics read, for every run of the chunk."""
    x = res.x.transpose(1, 0, 2)  # (9, B, n)
    C = ArrayConstants(
        runs[0].constants.model,
        *(np.array([getattr(r.constants, n) for r in runs])[:, None] for n in _CONSTANT_NAMES),
    )
    h0, h1, h2 = momentum_rows(x, C)
    nutation = np.arctan2(np.hypot(h1, h2), h0)
    qx, qy, qz, qw = x[5], x[6], x[7], x[8]
    axis = np.stack(
        (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qz * qw), 2.0 * (qx * qz - qy * qw)),
        axis=-1,
    )
    return [
        Record(
            t=times,
            p=x[0, b],
            y=x[3, b],
            nutation=nutation[b],
            axis=axis[b],
            contacts=int(res.contacts[b]),
            pinned=int(np.count_nonzero(res.pinned[b])),
        )
        for b in range(len(runs))
    ]


def _chunk_rows(
    runs: Sequence[_Run], spec: CampaignSpec, times: np.ndarray
) -> list[dict[str, Any]]:
    """The rows of runs integrated together (one model)."""
    t0 = time.process_time()
    res = _integrate(runs, spec, times)
    t1 = time.process_time()
    rows: list[dict[str, Any] | None] = [None] * len(runs)
    live: list[tuple[int, FitInput]] = []
    for b, run in enumerate(runs):
        failure = res.failure[b]
        if failure is not None:
            rows[b] = _empty_row(run.draw, spec, "error", f"simulation failed: {failure}")
            continue
        try:
            inp = fit_input(run.draw, spec, times, res.x[b, 1], res.x[b, 2], quick_forecast)
        except ParameterError as exc:
            rows[b] = _empty_row(run.draw, spec, "rejected", str(exc))
            continue
        live.append((b, inp))
    tasks = [
        FitTask(times, res.x[b, 1], res.x[b, 2], inp.start, inp.inertia, inp.hint)
        for b, inp in live
    ]
    t2 = time.process_time()
    fits = [
        fit
        for start in range(0, len(tasks), FIT_CHUNK)
        for fit in fit_many(tasks[start : start + FIT_CHUNK], times.size)
    ]
    t3 = time.process_time()
    records = _records(runs, res, times)
    for (b, inp), fit in zip(live, fits, strict=True):
        draw = runs[b].draw
        assert draw.params is not None
        row = _empty_row(draw, spec, "ok", None)
        row.update(fit_columns(fit))
        row.update(metric_columns(draw, spec, inp, records[b]))
        row.update(judge(row, spec.requirements, draw.params.slider_travel))
        rows[b] = row
    t4 = time.process_time()
    TIMINGS["integration"] += t1 - t0
    TIMINGS["fit"] += t3 - t2
    TIMINGS["measures"] += (t2 - t1) + (t4 - t3)
    done = [row for row in rows if row is not None]
    assert len(done) == len(runs)
    return done


def run_batch_array(
    spec: CampaignSpec, indices: Sequence[int], chunk: int = ARRAY_CHUNK
) -> list[dict[str, Any]]:
    """The Dask task of the batch engine: the rows of runs ``indices``, in that order,
    equal to :func:`~nutation_sim.campaign.runner.run_batch`'s."""
    t0 = time.process_time()
    n = math.floor(spec.duration * spec.output_rate + 1e-9) + 1
    times = np.arange(n) / spec.output_rate
    rows: dict[int, dict[str, Any]] = {}
    ready: dict[Model, list[_Run]] = {}
    for index in indices:
        draw = draw_run(spec, int(index))
        if draw.rejected is not None:
            rows[draw.index] = _empty_row(draw, spec, "rejected", draw.rejected)
            continue
        try:
            run = _prepare(draw)
        except ParameterError as exc:
            rows[draw.index] = _empty_row(draw, spec, "rejected", str(exc))
            continue
        ready.setdefault(run.constants.model, []).append(run)
    TIMINGS["draws"] += time.process_time() - t0
    for runs in ready.values():
        for start in range(0, len(runs), chunk):
            part = runs[start : start + chunk]
            for run, row in zip(part, _chunk_rows(part, spec, times), strict=True):
                rows[run.draw.index] = row
    return [rows[int(i)] for i in indices]
