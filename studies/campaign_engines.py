"""Campaign engines: the candidates measured, and the batch engine's equality table.

``candidates``: the machinery of a batch engine prototyped in each candidate on
the runs of ``config/campaign_spin_table.yaml`` (paper model, end stops, 20 s at
50 Hz) and timed side by side, 1 BLAS thread:

- numpy over a batch (state (9, B), per-run steps with masking): the project's own
  :func:`nutation_sim.core.integrator.array.integrate_runs` (the full engine:
  pinning and impulses too) and the stacked fit of
  :mod:`nutation_sim.estimation.batch`;
- numba, compiled per-run scalar code (:mod:`studies.engine_numba`);
- JAX with diffrax, vmap over runs (:mod:`studies.engine_jax`);

each for the derivative kernel [us per run], one run's integration with end-stop
events [ms], one Gauss-Newton iteration of the fit [ms], its start-up (compile)
time [s] and install size [MB], in CPU time (the steadier figure on a shared
machine); the scalar path (one run of ``simulate``, and ``fit_decay`` with the
measures of that run) is the reference. numba and jax run in the interpreter given by
``--proto-python`` (a scratch virtual environment with them installed); without it
those rows say "not run".

``equality``: the batch engine's rows against the scalar engine's over RUNS runs
of the same campaign on each model and mount (paper pivot and free, coupled pivot
and free): runs compared, statuses equal, requirement flags equal (runs near a
threshold counted apart), the worst relative difference per column
(:func:`nutation_sim.campaign.equality.compare_rows`, its tolerances). A run beyond
tolerance whose scalar fit stopped at MINPACK's evaluation limit
(estimation.batch.MAX_REFINE_EVALUATIONS) without converging is listed apart: the
scalar row then holds an iterate, not the minimum, which the batch engine
reaches, and that iterate moves with 1e-14 changes of the data.

    python -m studies.campaign_engines candidates [--runs 1024] [--proto-python PY]
    python -m studies.campaign_engines equality [--runs 2000] [--jobs 2] [--json OUT]
        [--chunk 100] [--deadline S]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from nutation_sim.campaign.batched import _prepare, run_batch_array
from nutation_sim.campaign.equality import compare_rows
from nutation_sim.campaign.runner import run_batch, run_one
from nutation_sim.campaign.spec import CampaignSpec, draw_run, parse_campaign
from nutation_sim.core.integrator.array import ArrayConstants, _paper, integrate_runs
from nutation_sim.estimation.batch import _lm_step, _stack_derivatives, _stack_residuals
from studies.engine_prototypes import fit_records, timed

__all__ = ["campaign_for", "candidates", "equality", "main"]

REPO = Path(__file__).resolve().parents[1]
CAMPAIGN = REPO / "ros_ws" / "src" / "nutation_sim" / "config" / "campaign_spin_table.yaml"
NAMES = ("ix", "iy", "iz", "m", "a", "k", "c", "travel")
COMBOS = (("paper", "pivot"), ("paper", "free"), ("coupled", "pivot"), ("coupled", "free"))
PACKAGES = {
    "numba": ("numba", "llvmlite"),
    "jax": ("jax", "jaxlib", "diffrax", "equinox", "lineax", "optimistix", "jaxtyping"),
}


def campaign_for(model: str, mount: str) -> CampaignSpec:
    """The shipped campaign on ``model`` and ``mount`` (a 20 kg body when free)."""
    doc = yaml.safe_load(CAMPAIGN.read_text(encoding="utf-8"))
    doc["model"], doc["mount"] = model, mount
    if mount == "free":
        doc["parameters"] = {"body.mass": 20.0}
    return parse_campaign(doc, CAMPAIGN.parent, str(CAMPAIGN))


def _inputs(spec: CampaignSpec, runs: int) -> dict[str, np.ndarray]:
    prepared = [_prepare(d) for d in (draw_run(spec, i) for i in range(runs)) if d.rejected is None]
    return {
        "constants": np.array([[getattr(r.constants, n) for n in NAMES] for r in prepared]),
        "x0": np.array([r.x0 for r in prepared]),
        "h0": np.array([r.h0 for r in prepared]),
        "times": np.arange(math.floor(spec.duration * spec.output_rate + 1e-9) + 1)
        / spec.output_rate,
        "rtol": np.array(spec.rtol),
    }


def _numpy_row(spec: CampaignSpec, inputs: dict[str, np.ndarray]) -> dict[str, Any]:
    c, x0 = inputs["constants"], inputs["x0"]
    b = x0.shape[0]
    C = ArrayConstants("paper", *(c[:, j].copy() for j in range(8)))
    _k0, k1 = timed(lambda: [_paper(x0.T, C) for _ in range(100)])
    _g0, g1 = timed(
        lambda: integrate_runs(
            C,
            x0.T,
            inputs["h0"],
            inputs["times"],
            np.full(b, math.inf),
            np.zeros((3, b)),
            rtol=spec.rtol,
            atol=1e-12,
            restitution=spec.restitution,
        ),
        1,
    )
    tau, z, theta = fit_records(b, inputs["times"].size)
    w, k = np.ones_like(tau), np.ones(b)

    def gn() -> None:
        res, e1, ex = _stack_residuals(theta, tau, z, k, w, True)
        _lm_step(_stack_derivatives(theta, tau, k, w, True, e1, ex), res, np.zeros(b))

    _f0, f1 = timed(gn)
    return {
        "candidate": f"numpy {np.__version__} (batch of {b})",
        "runs": b,
        "kernel_us": k1 / (100 * b) * 1e6,
        "integrate_ms": g1 / b * 1e3,
        "fit_ms": f1 / b * 1e3,
        "compile_s": 0.0,
        "install_mb": 0.0,
    }


def _scalar_row(spec: CampaignSpec) -> dict[str, Any]:
    from nutation_sim.campaign.runner import simulate_draw
    from nutation_sim.core.models import paper_derivative

    draw = draw_run(spec, 0)
    run = _prepare(draw)
    _f0, f1 = timed(
        lambda: [paper_derivative(run.x0, run.constants, 0.0, 0.0, 0.0) for _ in range(1000)]
    )
    _g0, g1 = timed(lambda: simulate_draw(draw, spec), 1)
    _r0, r1 = timed(lambda: run_one(spec, 0), 1)
    return {
        "candidate": "scalar reference (plain floats, scipy fit)",
        "runs": 1,
        "kernel_us": f1 / 1000 * 1e6,
        "integrate_ms": g1 * 1e3,
        "fit_ms": (r1 - g1) * 1e3,
        "fit_note": "whole fit_decay and measures of one run, not one iteration",
        "compile_s": 0.0,
        "install_mb": 0.0,
    }


def _install_mb(python: str, packages: tuple[str, ...]) -> float:
    code = (
        "import importlib.util, os, sys\n"
        "total = 0\n"
        "for name in sys.argv[1:]:\n"
        "    spec = importlib.util.find_spec(name)\n"
        "    if spec is None or not spec.submodule_search_locations: continue\n"
        "    for root, _, files in os.walk(list(spec.submodule_search_locations)[0]):\n"
        "        total += sum(os.path.getsize(os.path.join(root, f)) for f in files)\n"
        "print(total)\n"
    )
    out = subprocess.run(
        [python, "-c", code, *packages], capture_output=True, text=True, check=True
    )
    return int(out.stdout.strip()) / 1e6


def _proto_row(python: str, candidate: str, inputs_file: Path) -> dict[str, Any]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [
            python,
            str(REPO / "studies" / "engine_prototypes.py"),
            candidate,
            "--inputs",
            str(inputs_file),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=1800,
        check=False,
    )
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["failed"])[-1]
        return {"candidate": candidate, "error": tail}
    row: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    row["install_mb"] = _install_mb(python, PACKAGES[candidate])
    return row


def candidates(runs: int, proto_python: str | None) -> list[dict[str, Any]]:
    """The candidates' table rows (module docstring)."""
    spec = campaign_for("paper", "pivot")
    inputs = _inputs(spec, runs)
    rows = [_scalar_row(spec), _numpy_row(spec, inputs)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "runs.npz"
        np.savez(path, **inputs)
        for name in ("numba", "jax"):
            if proto_python is None:
                rows.append({"candidate": name, "error": "not run (no --proto-python)"})
            else:
                rows.append(_proto_row(proto_python, name, path))
    return rows


def _candidates_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| candidate | derivative [us/run] | integrate 20 s run [ms/run] | one fit iteration "
        "[ms/run] | start-up [s] | install [MB] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['candidate']} | {r['error']} | | | | |")
            continue
        lines.append(
            f"| {r['candidate']} | {r['kernel_us']:.3g} | {r['integrate_ms']:.3g} | "
            f"{r['fit_ms']:.3g} | {r['compile_s']:.2f} | {r['install_mb']:.0f} |"
        )
    return "\n".join(lines)


def _equality_chunk(args: tuple[str, str, int, int]) -> dict[str, Any]:
    """Runs start..stop-1 of one model and mount: both engines' rows compared."""
    model, mount, start, stop = args
    spec = campaign_for(model, mount)
    t0 = time.process_time()
    reference = run_batch(spec, range(start, stop))
    t1 = time.process_time()
    rows = run_batch_array(spec, range(start, stop))
    t2 = time.process_time()
    table = compare_rows(reference, rows, spec)
    return {
        "model": model,
        "mount": mount,
        "runs": table.runs,
        "statuses_equal": table.statuses_equal,
        "flags_equal": table.flags_equal,
        "near_threshold": table.near_threshold,
        "near_flag_differs": table.near_flag_differs,
        "tolerated": table.tolerated,
        "beyond": table.beyond,
        "other_differences": table.other_differences,
        "worst": table.worst,
        "scalar_cpu_s": t1 - t0,
        "batch_cpu_s": t2 - t1,
    }


def _merge(total: dict[str, Any], part: dict[str, Any]) -> None:
    """Add a chunk's comparison to its model and mount's total."""
    for key in ("runs", "statuses_equal", "flags_equal", "scalar_cpu_s", "batch_cpu_s"):
        total[key] = total.get(key, 0) + part[key]
    for key in ("near_threshold", "near_flag_differs", "tolerated", "beyond", "other_differences"):
        total.setdefault(key, []).extend(part[key])
    worst = total.setdefault("worst", {})
    for name, (d, run) in part["worst"].items():
        if d >= worst.get(name, (-1.0, 0))[0]:
            worst[name] = (d, run)
    total["ok"] = (
        total["statuses_equal"] == total["runs"]
        and total["flags_equal"] + len(total["near_flag_differs"]) == total["runs"]
        and not total["other_differences"]
        and not total["beyond"]
    )


def equality(
    runs: int,
    jobs: int,
    chunk: int = 100,
    deadline: float = math.inf,
    out: Path | None = None,
    first: int = 0,
) -> list[dict[str, Any]]:
    """The equality table rows (module docstring), one per model and mount, from
    chunks of ``chunk`` runs interleaved over the combinations; no chunk starts
    after ``deadline`` seconds (the table then says how many runs it compared), and
    ``out`` gets the table so far after every chunk; runs ``first``.. only."""
    work = [
        (model, mount, start, min(start + chunk, runs))
        for start in range(first, runs, chunk)
        for model, mount in COMBOS
    ]
    totals = {combo: {"model": combo[0], "mount": combo[1]} for combo in COMBOS}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        pending = set()
        queue = list(work)
        while queue or pending:
            while queue and len(pending) < jobs and time.perf_counter() - t0 < deadline:
                pending.add(pool.submit(_equality_chunk, queue.pop(0)))
            if not pending:
                break
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                part = future.result()
                _merge(totals[(part["model"], part["mount"])], part)
            if out is not None:
                rows = [t for t in totals.values() if "runs" in t]
                out.write_text(json.dumps(rows, indent=2, default=str) + "\n", encoding="utf-8")
    return [t for t in totals.values() if "runs" in t]


def reference_converged(model: str, mount: str, run: int) -> bool:
    """Whether the scalar engine's refinements of ``run`` converged (False: MINPACK
    stopped at its evaluation limit, estimation.batch.MAX_REFINE_EVALUATIONS, so
    the scalar row holds an iterate, not the minimum)."""
    import scipy.optimize

    original = scipy.optimize.least_squares
    statuses: list[int] = []

    def spy(*args: Any, **kwargs: Any) -> Any:
        result = original(*args, **kwargs)
        statuses.append(int(result.status))
        return result

    scipy.optimize.least_squares = spy
    try:
        run_one(campaign_for(model, mount), run)
    finally:
        scipy.optimize.least_squares = original
    return all(s > 0 for s in statuses)


def _classify_beyond(rows: list[dict[str, Any]]) -> None:
    """Split each table's runs beyond tolerance into those whose scalar reference
    did not converge (``reference_unconverged``) and the rest (``beyond``)."""
    for r in rows:
        runs = sorted({run for run, _ in r["beyond"]})
        bad = [run for run in runs if not reference_converged(r["model"], r["mount"], run)]
        r["reference_unconverged"] = bad
        r["beyond"] = [(run, col) for run, col in r["beyond"] if run not in bad]
        flags_ok = r["flags_equal"] + len(r["near_flag_differs"]) + len(bad) >= r["runs"]
        r["ok"] = (
            r["statuses_equal"] == r["runs"]
            and flags_ok
            and not r["beyond"]
            and all(run in bad for run, _ in r["other_differences"])
        )


def _equality_table(rows: list[dict[str, Any]]) -> str:
    columns = sorted({c for r in rows for c in r["worst"]})
    lines = [
        "| model, mount | runs | statuses equal | flags equal | near threshold | beyond 1e-6 "
        "(within the column's tolerance) | scalar fit unconverged | " + " | ".join(columns) + " |",
        "|---|---:|---:|---:|---:|---:|---:|" + "---:|" * len(columns),
    ]
    for r in rows:
        worst = " | ".join(f"{r['worst'].get(c, (0.0, 0))[0]:.1e}" for c in columns)
        lines.append(
            f"| {r['model']}, {r['mount']} | {r['runs']} | {r['statuses_equal']} | "
            f"{r['flags_equal']} | {len(r['near_threshold'])} | {len(r['tolerated'])} | "
            f"{len(r.get('reference_unconverged', []))} | {worst} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    cand = sub.add_parser("candidates")
    cand.add_argument("--runs", type=int, default=1024)
    cand.add_argument("--proto-python", default=None)
    eq = sub.add_parser("equality")
    eq.add_argument("--runs", type=int, default=2000)
    eq.add_argument("--jobs", type=int, default=2)
    eq.add_argument("--chunk", type=int, default=100, help="runs per comparison task")
    eq.add_argument("--first", type=int, default=0, help="first run compared")
    eq.add_argument(
        "--deadline", type=float, default=math.inf, help="start no task after this many s"
    )
    for p in (cand, eq):
        p.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = parser.parse_args(argv)
    if args.what == "candidates":
        rows = candidates(args.runs, args.proto_python)
        print(_candidates_table(rows))
    else:
        rows = equality(args.runs, args.jobs, args.chunk, args.deadline, args.json, args.first)
        _classify_beyond(rows)
        print(_equality_table(rows))
        for r in rows:
            print(
                f"{r['model']}, {r['mount']}: ok={r['ok']} near={r['near_threshold']} "
                f"tolerated={r['tolerated']} beyond={r['beyond']} other={r['other_differences']} "
                f"scalar fit unconverged={r.get('reference_unconverged', [])} "
                f"cpu scalar {r['scalar_cpu_s']:.0f} s, batch {r['batch_cpu_s']:.0f} s"
            )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2, default=str) + "\n", encoding="utf-8")
    return 0 if all(r.get("ok", True) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
