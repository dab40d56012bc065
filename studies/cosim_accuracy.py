"""Co-simulation accuracy: damping time and nutation frequency, monolithic against ROS 2.

The monolithic coupled free-floating model against the lockstep co-simulation over
ROS 2, at the points of :mod:`studies.basilisk_comparison` (the spin table and four
others).

Every run starts from the same state (spin p, lateral rate r0, slider at rest), runs
for the slider transient plus three t_hat, is sampled at 1 kHz and is fitted the same
way (:func:`nutation_sim.report.comparison.compare_telemetry`, the slider transient
skipped); a co-simulation is read back from its bag as ``nutation-sim compare`` reads
it. The table's columns, per point:

- t_hat predicted: the coupled free-floating prediction [s];
- t_hat monolithic: ``simulate --model coupled --mount free`` at 1 kHz, fitted [s];
- t_hat builtin host + damper: the built-in ``host`` and the ``damper`` as separate
  processes in a 1 kHz lockstep over ROS 2;
- t_hat Basilisk host + damper: the same with ``basilisk_host`` (``--hosts
  builtin,basilisk``, needs the Basilisk extra; "not run" otherwise);
- the nutation frequency [rad/s] of the same three runs;
- |H| drift builtin host + damper: the largest relative drift of the system's
  angular momentum [1].

The co-simulations carry, in brackets, their relative difference from the monolithic
run. Basilisk alone (its own slider effector) is :mod:`studies.basilisk_comparison`.

    python -m studies.cosim_accuracy --out out/cosim-accuracy [--points 0,1] [--json]

writes ``cosim_accuracy.md``, ``cosim_accuracy.json`` and one bag per point and host.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nutation_sim.config.paramwriter import write_parameter_file
from nutation_sim.core import DamperParameters, InitialState, predict, simulate
from nutation_sim.errors import NutationSimError
from nutation_sim.orchestration.cosim import HOST_EXECUTABLES, CosimSettings, run_cosim
from nutation_sim.report.comparison import compare_telemetry
from studies.basilisk_comparison import study_points
from studies.basilisk_reference import transient_time

__all__ = ["cosim_fit", "main", "monolithic_fit", "point_yaml", "run_table", "table_markdown"]


def point_yaml(params: DamperParameters, r0: float, path: Path) -> Path:
    """A ROS parameter file (``/**``) for one point, as the nodes read it: the
    coupled model, ``params`` and the initial lateral rate ``r0`` [rad/s]."""
    return write_parameter_file(path, params, "coupled", initial_r=r0)


def _fit(comparison: Any) -> tuple[float, float]:
    t_hat, freq = comparison.fit.t_hat, comparison.fit.nutation_frequency
    if t_hat is None or freq is None:
        raise NutationSimError("the decay could not be fitted")
    return float(t_hat), abs(float(freq))


def monolithic_fit(
    params: DamperParameters, r0: float, duration: float, skip: float
) -> dict[str, float]:
    """``simulate --model coupled --mount free`` at 1 kHz, fitted: t_hat [s],
    nutation frequency [rad/s] and the relative |H| drift [1]."""
    run = simulate(params, "coupled", InitialState(r=r0), duration=duration, rate=1000.0)
    t_hat, freq = _fit(
        compare_telemetry(run, params, "coupled", impulse_times=[], skip_transient=skip)
    )
    h = np.asarray(run.angular_momentum)
    return {
        "t_hat": t_hat,
        "frequency": freq,
        "momentum_drift": float(np.max(np.abs(h - h[0])) / h[0]),
    }


def cosim_fit(
    host: str, params: DamperParameters, yaml_file: Path, duration: float, skip: float, bag: Path
) -> dict[str, Any]:
    """``host`` + ``damper`` co-simulated over ROS 2 at 1 kHz, fitted from its bag:
    t_hat [s], nutation frequency [rad/s], |H| drift [1], wall time [s], the bag and
    the damper's held and rejected steps."""
    from nutation_sim.report.comparison import compare_bag

    settings = CosimSettings(
        host=host,
        executable=HOST_EXECUTABLES[host],
        params_file=yaml_file,
        duration=duration,
        step=1e-3,
        body_mass=params.body_mass,
        coupling="predictor",
        bag=bag,
    )
    summary = run_cosim(settings)
    t_hat, freq = _fit(compare_bag(bag, skip_transient=skip))
    return {
        "t_hat": t_hat,
        "frequency": freq,
        "momentum_drift": summary["momentum_drift"],
        "wall_time": summary["wall_time"],
        "bag": str(bag),
        "held": summary["slider"]["held"],
        "rejected": summary["slider"]["rejected"],
    }


def _cell(row: dict[str, Any] | None, ref: dict[str, float], key: str) -> str:
    if row is None:
        return "not run"
    value = row[key]
    return f"{value:.6g} ({(value - ref[key]) / ref[key]:+.1e})"


def table_markdown(rows: list[dict[str, Any]]) -> str:
    """The table (t_hat [s] and nutation frequency [rad/s] per run; in brackets the
    relative difference from the monolithic run)."""
    lines = [
        "| point | t_hat predicted | t_hat monolithic | t_hat builtin host + damper "
        "| t_hat Basilisk host + damper | nutation freq. monolithic "
        "| nutation freq. builtin host + damper | nutation freq. Basilisk host + damper "
        "| \\|H\\| drift builtin host + damper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        one = r["monolithic"]
        two, three = r.get("builtin"), r.get("basilisk")
        drift = (
            "not run"
            if two is None or two["momentum_drift"] is None
            else f"{two['momentum_drift']:.1e}"
        )
        lines.append(
            f"| {r['name']} | {r['t_hat_predicted']:.6g} | {one['t_hat']:.6g} | "
            f"{_cell(two, one, 't_hat')} | {_cell(three, one, 't_hat')} | "
            f"{one['frequency']:.6g} | {_cell(two, one, 'frequency')} | "
            f"{_cell(three, one, 'frequency')} | {drift} |"
        )
    return "\n".join(lines) + "\n"


def run_table(
    out: Path, hosts: Sequence[str], indices: Sequence[int] | None
) -> list[dict[str, Any]]:
    """Run the points ``indices`` (default: all) monolithically and with each of
    ``hosts``, writing each point's parameter file and bags into ``out``; the rows."""
    points = study_points()
    chosen = range(len(points)) if indices is None else indices
    rows = []
    for i in chosen:
        name, params, r0 = points[i]
        pred = predict(params, "coupled")
        if pred.t_hat is None:
            raise NutationSimError(f"{name}: no decaying nutation predicted")
        skip = transient_time(params)
        duration = round(skip + 3.0 * pred.t_hat, 3)
        yaml_file = point_yaml(params, r0, out / f"point{i}.yaml")
        row: dict[str, Any] = {
            "name": name,
            "index": i,
            "duration": duration,
            "r0": r0,
            "groups": params.to_groups(),
            "body_to_slider_mass": (params.body_mass or math.nan) / params.slider_mass,
            "t_hat_predicted": pred.t_hat,
            "monolithic": monolithic_fit(params, r0, duration, skip),
        }
        for host in hosts:
            t0 = time.monotonic()
            row[host] = cosim_fit(host, params, yaml_file, duration, skip, out / f"point{i}-{host}")
            print(
                f"[cosim_accuracy] {name}, {host}: {time.monotonic() - t0:.0f} s", file=sys.stderr
            )
        rows.append(row)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m studies.cosim_accuracy", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--out", type=Path, default=Path("out/cosim-accuracy"), help="output directory"
    )
    parser.add_argument("--hosts", default="builtin", help="comma-separated: builtin, basilisk")
    parser.add_argument("--points", help="comma-separated point indices (default: all)")
    parser.add_argument("--json", action="store_true", help="print the JSON object")
    args = parser.parse_args(argv)
    try:
        hosts = [h.strip() for h in args.hosts.split(",") if h.strip()]
        unknown = [h for h in hosts if h not in HOST_EXECUTABLES]
        if unknown:
            raise NutationSimError(f"unknown host(s) {unknown}; use {', '.join(HOST_EXECUTABLES)}")
        indices = None if args.points is None else [int(p) for p in args.points.split(",")]
        args.out.mkdir(parents=True, exist_ok=True)
        rows = run_table(args.out, hosts, indices)
    except (NutationSimError, ValueError, IndexError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = table_markdown(rows)
    (args.out / "cosim_accuracy.md").write_text(text, encoding="utf-8")
    (args.out / "cosim_accuracy.json").write_text(
        json.dumps(rows, allow_nan=False, indent=1) + "\n"
    )
    print(json.dumps(rows, allow_nan=False) if args.json else text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
