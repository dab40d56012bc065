"""Coupling error of the co-simulation against the monolithic coupled free-floating model.

For each lockstep step h and coupling scheme, the ROS-free loop
(:func:`nutation_sim.core.cosim.cosimulate`, the same scheme as the ``host`` and
``damper`` nodes) and the monolithic model (:func:`nutation_sim.core.simulate`,
``model='coupled'``, ``mount='free'``, sampled at the same times) are fitted the
same way (:func:`nutation_sim.report.comparison.compare_telemetry`), so fit
errors cancel and what remains is the coupling error: of t_hat, of the nutation
frequency, and of the rates themselves (max |w - w_ref|). The measured order is the
least-squares slope of log(error) against log(h).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nutation_sim.core import InitialState, simulate
from nutation_sim.core.cosim import CoSimRun, cosimulate
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import EstimationError, ParameterError
from nutation_sim.report.comparison import Comparison, compare_telemetry

__all__ = [
    "DEFAULT_STEPS",
    "StudyPoint",
    "StudyResult",
    "coupling_study",
    "fit_run",
    "measured_order",
    "plot_study",
    "study_markdown",
    "write_study",
]

#: Steps of the study [s].
DEFAULT_STEPS: tuple[float, ...] = (0.001, 0.002, 0.005, 0.01)


@dataclass(frozen=True)
class StudyPoint:
    """One (coupling, step) of the study; relative errors against the reference [1]."""

    coupling: str
    step: float
    t_hat: float
    t_hat_reference: float
    t_hat_error: float
    frequency: float
    frequency_reference: float
    frequency_error: float
    rate_error: float
    momentum_drift: float


@dataclass(frozen=True)
class StudyResult:
    """All points, and the measured order per coupling and quantity."""

    points: list[StudyPoint]
    orders: dict[str, dict[str, float]]
    duration: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "duration": self.duration,
            "points": [asdict(p) for p in self.points],
            "orders": self.orders,
        }


def fit_run(run: CoSimRun, params: DamperParameters) -> Comparison:
    """compare_telemetry of a co-simulated run against the coupled model."""
    return compare_telemetry(run.telemetry(), params, "coupled", impulse_times=[], source="cosim")


def _fit_values(comparison: Comparison) -> tuple[float, float]:
    t_hat = comparison.fit.t_hat
    freq = comparison.fit.nutation_frequency
    if t_hat is None or freq is None or not (math.isfinite(t_hat) and math.isfinite(freq)):
        raise EstimationError("the decay could not be fitted (run too short?)")
    return float(t_hat), float(freq)


def measured_order(steps: Sequence[float], errors: Sequence[float]) -> float:
    """Slope of log|error| against log(step) (least squares) [1]."""
    x = np.log(np.asarray(steps, dtype=float))
    e = np.abs(np.asarray(errors, dtype=float))
    y = np.log(np.maximum(e, 1e-300))
    return float(np.polyfit(x, y, 1)[0])


def coupling_study(
    params: DamperParameters,
    initial: InitialState,
    *,
    duration: float,
    steps: Sequence[float] = DEFAULT_STEPS,
    couplings: Sequence[str] = ("predictor", "zoh"),
) -> StudyResult:
    """Run the study (see the module docstring); ``params`` must be free-floating."""
    if params.mount != "free":
        raise ParameterError("the study compares with the free-floating model: mount 'free'")
    points: list[StudyPoint] = []
    for h in steps:
        rate = 1.0 / h
        ref = simulate(
            params, "coupled", initial, duration=duration, rate=rate, rtol=1e-11, atol=1e-14
        )
        ref_fit = compare_telemetry(ref, params, "coupled", impulse_times=[], source="reference")
        t_ref, f_ref = _fit_values(ref_fit)
        for coupling in couplings:
            run = cosimulate(params, initial, duration=duration, step=h, coupling=coupling)
            t_hat, freq = _fit_values(fit_run(run, params))
            n = min(run.t.size, ref.t.size)
            rate_error = float(
                np.max(np.abs(np.c_[run.q[:n] - ref.q[:n], run.r[:n] - ref.r[:n]]))
            ) / max(float(np.max(np.hypot(ref.q, ref.r))), 1e-300)
            points.append(
                StudyPoint(
                    coupling=coupling,
                    step=h,
                    t_hat=t_hat,
                    t_hat_reference=t_ref,
                    t_hat_error=(t_hat - t_ref) / t_ref,
                    frequency=freq,
                    frequency_reference=f_ref,
                    frequency_error=(freq - f_ref) / f_ref,
                    rate_error=rate_error,
                    momentum_drift=run.momentum_drift,
                )
            )
    orders: dict[str, dict[str, float]] = {}
    for coupling in couplings:
        pts = [p for p in points if p.coupling == coupling]
        hs = [p.step for p in pts]
        orders[coupling] = {
            "t_hat": measured_order(hs, [p.t_hat_error for p in pts]),
            "frequency": measured_order(hs, [p.frequency_error for p in pts]),
            "rates": measured_order(hs, [p.rate_error for p in pts]),
        }
    return StudyResult(points=points, orders=orders, duration=duration)


def plot_study(result: StudyResult, path: Path) -> Path:
    """Log-log plot of the relative coupling errors against the step (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    styles = {"t_hat": "o-", "frequency": "s--", "rate_error": "^:"}
    for coupling in sorted({p.coupling for p in result.points}):
        pts = sorted((p for p in result.points if p.coupling == coupling), key=lambda p: p.step)
        hs = np.array([p.step for p in pts]) * 1e3
        for key, label in (
            ("t_hat", "t_hat"),
            ("frequency", "nutation frequency"),
            ("rate_error", "rates (max)"),
        ):
            attr = (
                "t_hat_error"
                if key == "t_hat"
                else ("frequency_error" if key == "frequency" else "rate_error")
            )
            err = np.maximum(np.abs([getattr(p, attr) for p in pts]), 1e-16)
            order = result.orders[coupling]["rates" if key == "rate_error" else key]
            ax.loglog(hs, err, styles[key], label=f"{coupling}: {label} (order {order:.2f})")
    ax.set_xlabel("lockstep step h [ms]")
    ax.set_ylabel("relative error against the monolithic model [1]")
    ax.set_title("Co-simulation coupling error (coupled free-floating reference)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def study_markdown(result: StudyResult, title: str) -> str:
    """The study as a Markdown table, with the measured orders."""
    lines = [
        f"### {title}",
        "",
        f"Coupling error against the monolithic coupled free-floating model "
        f"(`simulate --model coupled --mount free`), {result.duration:g} s simulated, "
        "both fitted the same way; relative errors [1].",
        "",
        "| coupling | step [ms] | t_hat error | nutation frequency error | max rate error "
        "| \\|H\\| drift |",
        "|---|---|---|---|---|---|",
    ]
    for p in sorted(result.points, key=lambda p: (p.coupling, p.step)):
        lines.append(
            f"| {p.coupling} | {p.step * 1e3:g} | {p.t_hat_error:+.2e} | "
            f"{p.frequency_error:+.2e} | {p.rate_error:.2e} | {p.momentum_drift:.1e} |"
        )
    lines.append("")
    for coupling, orders in sorted(result.orders.items()):
        lines.append(
            f"- {coupling}: measured order {orders['t_hat']:.2f} (t_hat), "
            f"{orders['frequency']:.2f} (nutation frequency), {orders['rates']:.2f} (rates)"
        )
    return "\n".join(lines) + "\n"


def write_study(
    directory: Path, params_file: Path, body_mass: float | None, duration: float = 8.0
) -> dict[str, Any]:
    """Run the study for a parameter file's case (mount made free; ``body_mass``
    [kg], else the file's, else 20 kg) and write ``cosim_study.json``, ``.md`` and
    ``.png`` into ``directory``; returns the JSON object (with ``markdown`` and
    ``plot``)."""
    import json

    from nutation_sim.config.paramfile import load_parameters

    params, _, initial = load_parameters(params_file, ignore=("step", "duration"))
    mass = body_mass or params.body_mass or 20.0
    free = params.replace(mount="free", body_mass=mass)
    result = coupling_study(free, initial, duration=duration)
    directory.mkdir(parents=True, exist_ok=True)
    plot = plot_study(result, directory / "cosim_study.png")
    text = study_markdown(result, f"{params_file.name}, hub mass {mass:g} kg")
    (directory / "cosim_study.md").write_text(text, encoding="utf-8")
    out = result.to_dict()
    out.update({"params_file": str(params_file), "body_mass": mass, "plot": str(plot)})
    (directory / "cosim_study.json").write_text(json.dumps(out, allow_nan=False) + "\n")
    out["markdown"] = text
    return out
