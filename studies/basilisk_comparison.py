"""Basilisk against the suite: damping time and nutation frequency at five points.

For each point (the spin table and four others, :func:`study_points`) three runs
start from the same state (spin p, lateral rate r0, slider at rest): the suite's
coupled free-floating model integrated monolithically ("suite"), Basilisk alone with
its own ``linearTranslationOneDOFStateEffector`` ("Basilisk"), and, with ``--cosim``,
the Basilisk host with the damper in lockstep ("lockstep", the ROS-free loop of
:func:`~nutation_sim.hosts.basilisk.cosimulate_basilisk`). All are fitted the same
way (the suite's batch fit, :func:`nutation_sim.estimation.fit_decay`, slider
transient skipped) and set against the coupled free-floating prediction. With
``--coupling`` it adds the lockstep's coupling error against the step for each
acceleration reading. Run it with::

    python -m studies.basilisk_comparison --out out/basilisk [--cosim] [--coupling] [--json]

which writes ``basilisk_comparison.md`` and ``basilisk_comparison.json`` there (needs
the Basilisk extra: ``make setup BASILISK=1``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from nutation_sim.config.shipped import spin_table
from nutation_sim.core import DamperParameters, InitialState, predict, simulate
from nutation_sim.errors import NutationSimError
from nutation_sim.estimation import DecayFit, fit_decay
from nutation_sim.hosts.basilisk import BasiliskReference, basilisk_version, cosimulate_basilisk
from nutation_sim.report.cosim_study import DEFAULT_STEPS, measured_order
from studies.basilisk_reference import transient_time

__all__ = [
    "STUDY_POINTS",
    "ComparisonRow",
    "CouplingPoint",
    "coupling_errors",
    "coupling_markdown",
    "main",
    "run_point",
    "study_points",
    "write_report",
]

#: The first point: the shipped spin table (config/spin_table.yaml) floating free on
#: a body of this many slider masses, kicked to this lateral rate r0 [rad/s].
SPIN_TABLE_POINT = ("spin table, M = 50 m", 50.0, 0.03)
#: Rail travel of every point [m]: twice the spin table's, so that no point reaches
#: an end stop (Basilisk's rail has none).
TRAVEL = 0.05
#: The other points: (name, spin rate [rad/s], sigma, mu, omega_n/p, lambda, M / m,
#: Iz / Iy, r0 [rad/s]). r0, the lateral rate at t = 0, is small enough for the linear
#: prediction: the light slider of mu = 1e-3 swings 22 mm at r0 = 0.03 rad/s, so it
#: starts at 0.003.
STUDY_POINTS: tuple[tuple[str, float, float, float, float, float, float, float, float], ...] = (
    ("sigma 1.1, mu 1e-3, lambda 0.1", 10.0, 1.1, 1e-3, 1.0, 0.1, 50.0, 1.0, 0.003),
    ("sigma 1.9, mu 3e-2, lambda 0.8, M = 5 m", 8.0, 1.9, 3e-2, 1.6, 0.8, 5.0, 1.0, 0.03),
    ("sigma 1.5, mu 1e-2, omega_n/p 1.2", 15.0, 1.5, 1e-2, 1.2, 0.3, 50.0, 1.0, 0.03),
    ("asymmetric Iz = 1.2 Iy, M = 5 m", 12.0, 1.6, 2e-2, 1.3, 0.5, 5.0, 1.2, 0.03),
)


def study_points() -> list[tuple[str, DamperParameters, float]]:
    """The study's points as (name, free-floating parameters, r0 [rad/s]): the spin
    table (config/spin_table.yaml), then :data:`STUDY_POINTS` with Iy = 0.4 kg m^2 and
    a = 0.15 m; every rail :data:`TRAVEL` long."""
    name, mass_ratio, r0 = SPIN_TABLE_POINT
    table, _ = spin_table()
    table = table.replace(body_mass=mass_ratio * table.slider_mass, slider_travel=TRAVEL)
    out = [(name, table, r0)]
    for name, p, sigma, mu, fr, lam, mass_ratio, iz_ratio, r0 in STUDY_POINTS:
        base = DamperParameters.from_groups(
            spin_rate=p,
            inertia_ratio=sigma,
            mass_ratio=mu,
            frequency_ratio=fr,
            damping_ratio=lam,
            inertia_transverse=0.4,
            slider_offset=0.15,
            slider_travel=TRAVEL,
        )
        params = base.replace(
            mount="free",
            body_mass=mass_ratio * base.slider_mass,
            inertia_transverse_z=None if iz_ratio == 1.0 else iz_ratio * 0.4,
        )
        out.append((name, params, r0))
    return out


@dataclass(frozen=True)
class ComparisonRow:
    """One point: the prediction, the suite's run (*_suite) and Basilisk alone
    (*_basilisk), SI.

    t_hat_* [s], frequency_* [rad/s]; *_ratio: fitted / predicted [1];
    momentum_drift_*: max relative |H| drift over the run [1]; max_travel [m];
    duration [s]; wall_basilisk [s]; r0 [rad/s]; *_cosim: the Basilisk host and the
    damper in lockstep at 1 kHz (None when not run).
    """

    name: str
    r0: float
    sigma: float
    mass_ratio: float
    frequency_ratio: float
    damping_ratio: float
    body_to_slider_mass: float
    iz_to_iy: float
    duration: float
    t_hat_predicted: float
    frequency_predicted: float
    t_hat_suite: float
    frequency_suite: float
    t_hat_basilisk: float
    frequency_basilisk: float
    momentum_drift_suite: float
    momentum_drift_basilisk: float
    max_travel: float
    wall_basilisk: float
    t_hat_cosim: float | None = None
    frequency_cosim: float | None = None
    momentum_drift_cosim: float | None = None

    @property
    def t_hat_ratio_basilisk(self) -> float:
        return self.t_hat_basilisk / self.t_hat_predicted

    @property
    def t_hat_ratio_suite(self) -> float:
        return self.t_hat_suite / self.t_hat_predicted

    @property
    def frequency_ratio_basilisk(self) -> float:
        return self.frequency_basilisk / self.frequency_predicted


def _fit(
    t: np.ndarray, q: np.ndarray, r: np.ndarray, params: DamperParameters, skip: float
) -> DecayFit:
    fit = fit_decay(
        t,
        q,
        r,
        inertia=(params.inertia_spin, params.inertia_transverse, params.iz),
        skip_transient=skip,
    )
    if fit.t_hat is None:
        raise NutationSimError(f"the fit found no decay ({fit.status.name})")
    return fit


def _drift(h: np.ndarray | None) -> float:
    if h is None:  # simulate always fills it; a Telemetry from elsewhere may not
        raise NutationSimError("the suite's run carries no |H|")
    return float(np.max(np.abs(h - h[0])) / h[0])


def run_point(
    name: str,
    params: DamperParameters,
    r0: float,
    step: float = 1e-3,
    csv: Path | None = None,
    cosim: bool = False,
) -> ComparisonRow:
    """The suite's and Basilisk's runs of one point (and with ``cosim`` the lockstep,
    :func:`cosimulate_basilisk`, which ``basilisk_host`` and ``damper`` run over ROS 2),
    1 kHz, fitted at 100 Hz; with ``csv`` Basilisk's run is also written there."""
    pred = predict(params, "coupled")
    if pred.t_hat is None or pred.nutation_root is None:
        raise NutationSimError(f"{name}: the coupled prediction has no decaying nutation")
    skip = transient_time(params)
    duration = skip + 3.0 * pred.t_hat
    initial = InitialState(r=r0)
    t0 = time.perf_counter()
    run = BasiliskReference(params, initial, step).run(duration, 100.0)
    wall = time.perf_counter() - t0
    if csv is not None:
        run.write_csv(csv)
    bsk = _fit(run.t, run.omega[:, 1], run.omega[:, 2], params, skip)
    suite = simulate(params, "coupled", initial, duration=duration, rate=100.0)
    fit = _fit(suite.t, suite.q, suite.r, params, skip)
    extra: dict[str, float] = {}
    if cosim:
        co = cosimulate_basilisk(params, initial, duration=duration, step=step)
        every = max(1, round(0.01 / step))
        co_fit = _fit(co.t[::every], co.q[::every], co.r[::every], params, skip)
        extra = {
            "t_hat_cosim": float(co_fit.t_hat or 0.0),
            "frequency_cosim": co_fit.nutation_frequency,
            "momentum_drift_cosim": co.momentum_drift,
        }
    return ComparisonRow(
        name=name,
        r0=r0,
        sigma=params.inertia_ratio,
        mass_ratio=params.mass_ratio,
        frequency_ratio=params.frequency_ratio,
        damping_ratio=params.damping_ratio,
        body_to_slider_mass=float(params.body_mass or 0.0) / params.slider_mass,
        iz_to_iy=params.iz / params.inertia_transverse,
        duration=duration,
        t_hat_predicted=pred.t_hat,
        frequency_predicted=abs(pred.nutation_root.imag),
        t_hat_suite=float(fit.t_hat or 0.0),
        frequency_suite=fit.nutation_frequency,
        t_hat_basilisk=float(bsk.t_hat or 0.0),
        frequency_basilisk=bsk.nutation_frequency,
        momentum_drift_suite=_drift(suite.angular_momentum),
        momentum_drift_basilisk=run.momentum_drift,
        max_travel=run.max_travel,
        wall_basilisk=wall,
        **extra,
    )


@dataclass(frozen=True)
class CouplingPoint:
    """Basilisk host + damper (ROS-free lockstep) at one step and acceleration
    reading, against the suite's monolithic run fitted the same way [1]."""

    acceleration: str
    step: float
    t_hat_error: float
    frequency_error: float
    momentum_drift: float


def coupling_errors(
    params: DamperParameters,
    r0: float,
    steps: Sequence[float] = DEFAULT_STEPS,
    accelerations: Sequence[str] = ("corrected", "basilisk", "held"),
) -> list[CouplingPoint]:
    """The coupling error of the Basilisk host against step and reading."""
    pred = predict(params, "coupled")
    if pred.t_hat is None:
        raise NutationSimError("the coupled prediction has no decaying nutation")
    skip = transient_time(params)
    duration = skip + 2.0 * pred.t_hat
    initial = InitialState(r=r0)
    ref = simulate(params, "coupled", initial, duration=duration, rate=100.0)
    ref_fit = _fit(ref.t, ref.q, ref.r, params, skip)
    t_ref, f_ref = float(ref_fit.t_hat or 0.0), ref_fit.nutation_frequency
    out = []
    for mode in accelerations:
        for h in steps:
            co = cosimulate_basilisk(params, initial, duration=duration, step=h, acceleration=mode)
            every = max(1, round(0.01 / h))
            fit = _fit(co.t[::every], co.q[::every], co.r[::every], params, skip)
            out.append(
                CouplingPoint(
                    acceleration=mode,
                    step=h,
                    t_hat_error=float(fit.t_hat or 0.0) / t_ref - 1.0,
                    frequency_error=fit.nutation_frequency / f_ref - 1.0,
                    momentum_drift=co.momentum_drift,
                )
            )
    return out


def coupling_markdown(points: Sequence[CouplingPoint]) -> str:
    """The coupling error table with the measured order per reading."""
    lines = [
        "| acceleration | step [ms] | t_hat error | Omega error | \\|H\\| drift |",
        "|---|---|---|---|---|",
    ]
    for c in points:
        lines.append(
            f"| {c.acceleration} | {1e3 * c.step:g} | {c.t_hat_error:+.2e} | "
            f"{c.frequency_error:+.2e} | {c.momentum_drift:.1e} |"
        )
    lines.append("")
    for mode in dict.fromkeys(c.acceleration for c in points):
        pts = [c for c in points if c.acceleration == mode]
        order = measured_order([c.step for c in pts], [c.t_hat_error for c in pts])
        lines.append(f"- measured order of the t_hat error, `{mode}`: {order:.2f}")
    return "\n".join(lines) + "\n"


def _ratio(value: float | None, reference: float, offset: float = 0.0, fmt: str = ".6f") -> str:
    return "-" if value is None else format(value / reference - offset, fmt)


def markdown(rows: Sequence[ComparisonRow]) -> str:
    """The table: one line per point, ratios to the coupled free-floating prediction."""
    lines = [
        "pred: the suite's coupled free-floating prediction. suite: that model integrated "
        f"monolithically. lockstep: Basilisk {basilisk_version()} host + damper in lockstep "
        "at 1 kHz (the ROS-free loop; over ROS 2 the nodes reproduce it to 1e-12 rad/s). "
        "Basilisk: Basilisk alone, hub + linearTranslationOneDOFStateEffector, RK4 at 1 kHz. "
        "Slider at rest at t = 0; all fitted by the suite's batch fit after the slider "
        "transient.",
        "",
        "| point | sigma | mu | wn/p | lambda | M/m | Iz/Iy | r0 [rad/s] | t_hat pred [s] | "
        "t_hat suite/pred | t_hat lockstep/pred | t_hat Basilisk/pred | "
        "t_hat Basilisk/suite - 1 | Omega pred [rad/s] | Omega lockstep/pred - 1 | "
        "Omega Basilisk/pred - 1 | \\|H\\| drift suite | \\|H\\| drift lockstep | "
        "\\|H\\| drift Basilisk | max \\|y\\| [mm] |",
        "|" + "---|" * 20,
    ]
    for r in rows:
        drift3 = "-" if r.momentum_drift_cosim is None else f"{r.momentum_drift_cosim:.1e}"
        lines.append(
            f"| {r.name} | {r.sigma:.3g} | {r.mass_ratio:.3g} | {r.frequency_ratio:.3g} | "
            f"{r.damping_ratio:.3g} | {r.body_to_slider_mass:.3g} | {r.iz_to_iy:.3g} | "
            f"{r.r0:g} | {r.t_hat_predicted:.4f} | {r.t_hat_ratio_suite:.6f} | "
            f"{_ratio(r.t_hat_cosim, r.t_hat_predicted)} | "
            f"{r.t_hat_ratio_basilisk:.6f} | {r.t_hat_basilisk / r.t_hat_suite - 1.0:+.1e} | "
            f"{r.frequency_predicted:.5f} | "
            f"{_ratio(r.frequency_cosim, r.frequency_predicted, 1.0, '+.1e')} | "
            f"{r.frequency_ratio_basilisk - 1.0:+.1e} | {r.momentum_drift_suite:.1e} | "
            f"{drift3} | {r.momentum_drift_basilisk:.1e} | {1e3 * r.max_travel:.2f} |"
        )
    return "\n".join(lines) + "\n"


def write_report(rows: Sequence[ComparisonRow], out: Path, extra: str = "") -> tuple[Path, Path]:
    """Write ``basilisk_comparison.md`` (the table, then ``extra``) and
    ``basilisk_comparison.json`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    md = out / "basilisk_comparison.md"
    title = "# Basilisk against the suite: damping time and nutation frequency\n\n"
    md.write_text(title + markdown(rows) + extra)
    js = out / "basilisk_comparison.json"
    payload = [
        {
            **asdict(r),
            "t_hat_ratio_basilisk": r.t_hat_ratio_basilisk,
            "t_hat_ratio_suite": r.t_hat_ratio_suite,
            "frequency_ratio_basilisk": r.frequency_ratio_basilisk,
        }
        for r in rows
    ]
    js.write_text(json.dumps({"basilisk": basilisk_version(), "rows": payload}, indent=2))
    return md, js


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m studies.basilisk_comparison", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument(
        "--csv", action="store_true", help="also write each Basilisk run as point_N.csv"
    )
    parser.add_argument(
        "--cosim", action="store_true", help="add the Basilisk host + damper in lockstep"
    )
    parser.add_argument(
        "--coupling",
        action="store_true",
        help="add the coupling error against step (1, 2, 5, 10 ms) at the spin table",
    )
    args = parser.parse_args(argv)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        rows = []
        for i, (name, params, r0) in enumerate(study_points()):
            csv = args.out / f"point_{i}.csv" if args.csv else None
            rows.append(run_point(name, params, r0, csv=csv, cosim=args.cosim))
        extra = ""
        if args.coupling:
            _, params, r0 = study_points()[0]
            extra = "\nCoupling error, Basilisk host + damper (predictor), spin table:\n\n"
            extra += coupling_markdown(coupling_errors(params, r0))
        md, js = write_report(rows, args.out, extra)
        text = markdown(rows) + extra
    except (NutationSimError, OSError) as exc:
        print(f"basilisk_comparison: error: {exc}", file=sys.stderr)
        return 2
    print(js.read_text() if args.json else text)
    print(f"wrote {md} and {js}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
