"""Issue 12's proof table, rows 1 and 2: the monolithic coupled free-floating model
against the co-simulation over ROS 2 (built-in ``host`` + ``damper``, separate
processes, 1 kHz lockstep), at the points of :mod:`studies.basilisk_study`
(the spin table and four others), with columns left for rows 3 (Basilisk host +
damper) and 4 (Basilisk alone), which ``--hosts builtin,basilisk`` fills in for
row 3 when the Basilisk extra is installed.

Both rows start from the same state (spin p, lateral rate r0, slider at rest), run
for the slider transient plus three t_hat, are sampled at 1 kHz and are fitted the
same way (:func:`nutation_sim.report.comparison.compare_telemetry`, the slider
transient skipped); row 2 is read back from its bag as ``nutation-sim compare``
reads it.

    python -m studies.cosim_table --out out/cosim-table [--points 0,1] [--json]

writes ``cosim_table.md``, ``cosim_table.json`` and one bag per point and host.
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
import yaml

from nutation_sim.core import DamperParameters, InitialState, predict, simulate
from nutation_sim.errors import NutationSimError
from nutation_sim.hosts.basilisk import transient_time
from nutation_sim.orchestration.cosim import CosimSettings, run_cosim
from nutation_sim.report.comparison import compare_telemetry
from studies.basilisk_study import study_points

__all__ = ["main", "point_yaml", "row_monolithic", "table_markdown"]

HOST_EXECUTABLES = {"builtin": "host", "basilisk": "basilisk_host"}


def point_yaml(params: DamperParameters, r0: float, path: Path) -> Path:
    """A ROS parameter file (``/**``) for one point, as the nodes read it."""
    flat: dict[str, Any] = {**params.to_dict(), "model": "coupled", "initial.r": r0}
    nested: dict[str, Any] = {}
    for key, value in flat.items():
        node = nested
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": nested}}), encoding="utf-8")
    return path


def _fit(comparison: Any) -> tuple[float, float]:
    t_hat, freq = comparison.fit.t_hat, comparison.fit.nutation_frequency
    if t_hat is None or freq is None:
        raise NutationSimError("the decay could not be fitted")
    return float(t_hat), abs(float(freq))


def row_monolithic(
    params: DamperParameters, r0: float, duration: float, skip: float
) -> dict[str, float]:
    """Row 1: ``simulate --model coupled --mount free`` at 1 kHz, fitted."""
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


def row_cosim(
    host: str, params: DamperParameters, yaml_file: Path, duration: float, skip: float, bag: Path
) -> dict[str, Any]:
    """Row 2 (or 3): the co-simulation over ROS 2 at 1 kHz, fitted from its bag."""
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
    """The table (t_hat [s] and nutation frequency [rad/s]; in brackets the
    relative difference from row 1)."""
    lines = [
        "| point | t_hat predicted | (1) monolithic | (2) builtin + damper | (3) Basilisk + damper "
        "| (4) Basilisk alone | nutation freq. (1) | (2) | (3) | \\|H\\| drift (2) |",
        "|---|---|---|---|---|---|---|---|---|---|",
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
            f"{_cell(two, one, 't_hat')} | {_cell(three, one, 't_hat')} | see basilisk_study | "
            f"{one['frequency']:.6g} | {_cell(two, one, 'frequency')} | "
            f"{_cell(three, one, 'frequency')} | {drift} |"
        )
    return "\n".join(lines) + "\n"


def run_table(
    out: Path, hosts: Sequence[str], indices: Sequence[int] | None
) -> list[dict[str, Any]]:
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
            "monolithic": row_monolithic(params, r0, duration, skip),
        }
        for host in hosts:
            t0 = time.monotonic()
            row[host] = row_cosim(host, params, yaml_file, duration, skip, out / f"point{i}-{host}")
            print(f"[cosim_table] {name}, {host}: {time.monotonic() - t0:.0f} s", file=sys.stderr)
        rows.append(row)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cosim_table", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path("out/cosim-table"), help="output directory"
    )
    parser.add_argument("--hosts", default="builtin", help="comma-separated: builtin, basilisk")
    parser.add_argument("--points", help="comma-separated point indices (default: all)")
    parser.add_argument("--json", action="store_true", help="print the JSON object")
    args = parser.parse_args(argv)
    try:
        hosts = [h.strip() for h in args.hosts.split(",") if h.strip()]
        unknown = [h for h in hosts if h not in HOST_EXECUTABLES]
        if unknown:
            raise NutationSimError(f"unknown host(s) {unknown}; use builtin, basilisk")
        indices = None if args.points is None else [int(p) for p in args.points.split(",")]
        args.out.mkdir(parents=True, exist_ok=True)
        rows = run_table(args.out, hosts, indices)
    except (NutationSimError, ValueError, IndexError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = table_markdown(rows)
    (args.out / "cosim_table.md").write_text(text, encoding="utf-8")
    (args.out / "cosim_table.json").write_text(json.dumps(rows, allow_nan=False, indent=1) + "\n")
    print(json.dumps(rows, allow_nan=False) if args.json else text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
