"""Benchmark of ``nutation-sim montecarlo``: the batch engine against the scalar one.

The campaign is the example (config/campaign_spin_table.yaml: 20 s runs of the
spin table with end stops, sampled at 50 Hz, batch fit). In one run of this
script, in this process (one worker, one BLAS thread), it measures:

- the scalar engine (``runner.run_batch``: one run at a time, the reference):
  runs/s over the first RUNS runs;
- the batch engine (``batched.run_batch_array``) on the same campaign at several
  batch sizes: runs/s, the best batch size, its time split (draws, integration
  with its end-stop events, fit, measures, and storage: the rows written as a
  Parquet part) and its memory per run (the peak of Python and numpy allocations
  during a batch, tracemalloc, divided by the batch size); start-up (imports and
  first calls) timed apart;
- the ratio batch/scalar in runs/s, on wall time and on CPU time (the CPU figure
  is the steadier one on a shared machine: other jobs stretch wall time);
- the batch engine through the Dask engine on one worker (``run_campaign``), so
  that the framework's overhead shows;
- with ``--full N``: ``nutation-sim montecarlo`` on N runs with ``--workers 2``
  as a user runs it, its wall time and the peak memory of its process tree
  (driver plus workers, sampled every 0.5 s).

The batch rows are checked against the scalar rows (campaign.equality: same
statuses and flags, floats within tolerance). Writes DIR/montecarlo.json and
prints a table.

Usage: python benchmarks/bench_montecarlo.py [--quick] [--out DIR] [--runs N]
           [--sizes 64,256,1024] [--full 100000 [--only-full]]
"""

from __future__ import annotations

import os

# One BLAS thread, as Dask's worker processes have.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "ros_ws" / "src" / "nutation_sim"))

from nutation_sim.campaign import batched  # noqa: E402
from nutation_sim.campaign.engine import run_campaign  # noqa: E402
from nutation_sim.campaign.equality import compare_rows  # noqa: E402
from nutation_sim.campaign.runner import run_batch  # noqa: E402
from nutation_sim.campaign.spec import CampaignSpec, load_campaign  # noqa: E402
from nutation_sim.campaign.store import ResultStore  # noqa: E402

CAMPAIGN = REPO / "ros_ws" / "src" / "nutation_sim" / "config" / "campaign_spin_table.yaml"


def clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def scalar(spec: CampaignSpec, runs: int) -> tuple[dict[str, float], list[dict[str, Any]]]:
    w0, c0 = clocks()
    rows = run_batch(spec, range(runs))
    w1, c1 = clocks()
    return {"runs": runs, "wall_s": w1 - w0, "cpu_s": c1 - c0}, rows


def batch(spec: CampaignSpec, runs: int, size: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The batch engine on runs 0..runs-1 in tasks of ``size`` runs, and the time
    split (storage: the rows written as Parquet parts)."""
    for key in batched.TIMINGS:
        batched.TIMINGS[key] = 0.0
    rows: list[dict[str, Any]] = []
    store_cpu = 0.0
    w0, c0 = clocks()
    with tempfile.TemporaryDirectory() as tmp, ResultStore(tmp, spec) as store:
        for start in range(0, runs, size):
            part = batched.run_batch_array(spec, range(start, min(start + size, runs)), chunk=size)
            s0 = time.process_time()
            store.write(part)
            store_cpu += time.process_time() - s0
            rows.extend(part)
    w1, c1 = clocks()
    split = dict(batched.TIMINGS, storage=store_cpu)
    return {
        "size": size,
        "runs": runs,
        "wall_s": w1 - w0,
        "cpu_s": c1 - c0,
        "split_cpu_s": split,
    }, rows


def memory_per_run(spec: CampaignSpec, size: int) -> float:
    """Peak traced allocation of one batch of ``size`` runs, per run [bytes]."""
    tracemalloc.start()
    batched.run_batch_array(spec, range(size), chunk=size)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / size


def dask_one_worker(spec: CampaignSpec, runs: int, size: int) -> dict[str, float]:
    """The batch engine through Dask on one worker process, tasks of ``size`` runs:
    wall time and the worker's CPU seconds (the steadier figure under load)."""
    import dataclasses
    import logging

    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=1, threads_per_worker=1, dashboard_address=None, silence_logs=logging.CRITICAL
    )
    client = Client(cluster)
    try:
        client.run(batched.run_batch_array, spec, [0])  # imports outside the timing
        sized = dataclasses.replace(spec, batch_size=size)
        with tempfile.TemporaryDirectory() as tmp:
            cpu0 = sum(client.run(time.process_time).values())
            result = run_campaign(sized, tmp, runs=runs, client=client, engine="batch")
            cpu1 = sum(client.run(time.process_time).values())
    finally:
        client.close()
        cluster.close()
    return {
        "runs": runs,
        "size": size,
        "compute_wall_s": result.elapsed,
        "worker_cpu_s": cpu1 - cpu0,
    }


def _tree_rss(pid: int) -> int:
    import psutil

    try:
        proc = psutil.Process(pid)
        procs = [proc, *proc.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0
    total = 0
    for p in procs:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:
            continue
    return total


def full_campaign(runs: int, workers: int = 2) -> dict[str, Any]:
    """``nutation-sim montecarlo`` on ``runs`` runs, timed, its tree's RSS sampled."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO / "ros_ws/src/nutation_sim"), env.get("PYTHONPATH", "")]
    )
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "nutation_sim", "montecarlo", str(CAMPAIGN), "--out", tmp]
        cmd += ["--runs", str(runs), "--workers", str(workers), "--json"]
        w0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        peak, samples = 0, []
        while proc.poll() is None:
            rss = _tree_rss(proc.pid)
            peak = max(peak, rss)
            samples.append((time.perf_counter() - w0, rss))
            time.sleep(0.5)
        out, err = proc.communicate()
        wall = time.perf_counter() - w0
    if proc.returncode != 0:
        return {"runs": runs, "error": (err.strip().splitlines() or ["failed"])[-1]}
    summary = json.loads(out)
    third = [rss for t, rss in samples if t < wall / 3.0]
    return {
        "runs": runs,
        "workers": workers,
        "wall_s": wall,
        "compute_s": summary["command"]["elapsed"],
        "peak_rss_mb": peak / 1e6,
        "peak_rss_first_third_mb": max(third, default=0) / 1e6,
        "p_fail": summary["p_fail"],
    }


def print_table(res: dict[str, Any]) -> None:
    sc = res["scalar"]
    print(f"montecarlo: {res['campaign']} (20 s runs at 50 Hz), 1 process, 1 BLAS thread")
    print(
        f"{'engine':24s} {'runs':>6s} {'wall [s]':>9s} {'cpu [s]':>8s} {'runs/s':>8s} "
        f"{'x scalar':>9s}"
    )
    print(
        f"{'scalar':24s} {sc['runs']:6d} {sc['wall_s']:9.2f} {sc['cpu_s']:8.2f} "
        f"{sc['runs_per_s']:8.2f} {1.0:9.2f}"
    )
    for b in res["batch"]:
        print(
            f"{'batch, size ' + str(b['size']):24s} {b['runs']:6d} {b['wall_s']:9.2f} "
            f"{b['cpu_s']:8.2f} "
            f"{b['runs_per_s']:8.2f} {b['ratio_cpu']:6.1f} (wall {b['ratio_wall']:.1f})"
        )
    best = res["best"]
    split = ", ".join(f"{k} {v * 1e3 / best['runs']:.2f}" for k, v in best["split_cpu_s"].items())
    print(
        f"best batch size {best['size']}: {best['ratio_cpu']:.1f}x scalar (CPU), "
        f"split [ms/run]: {split}"
    )
    print(
        f"memory per run {res['memory_per_run_kb']:.0f} kB (batch of {best['size']}); "
        f"start-up {res['startup_s']:.2f} s"
    )
    d = res["dask_one_worker"]
    print(
        f"Dask, 1 worker, batch engine, tasks of {d['size']}: {d['runs']} runs in "
        f"{d['compute_wall_s']:.1f} s wall, {d['worker_cpu_s']:.1f} s worker CPU "
        f"({d['runs'] / d['worker_cpu_s']:.1f} runs/s)"
    )
    if "full" in res:
        f = res["full"]
        print(f"full campaign: {json.dumps(f)}")
    print(f"rows equal to the scalar rows (campaign.equality): {res['rows_equal']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks")
    parser.add_argument("--runs", type=int, default=None, help="scalar runs (the batch runs 16x)")
    parser.add_argument("--sizes", default=None, help="batch sizes, comma-separated")
    parser.add_argument("--full", type=int, default=None, help="also run N runs with --workers 2")
    parser.add_argument("--only-full", action="store_true", help="run only the --full campaign")
    args = parser.parse_args()
    if args.only_full:
        full = full_campaign(args.full or 100_000)
        print(f"full campaign: {json.dumps(full)}")
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "montecarlo_full.json").write_text(json.dumps(full, indent=2) + "\n")
        return 0 if "error" not in full else 1
    runs = args.runs or (16 if args.quick else 64)
    sizes = [int(s) for s in (args.sizes or ("64,256" if args.quick else "64,256,1024")).split(",")]
    spec = load_campaign(CAMPAIGN)
    t0 = time.perf_counter()
    batched.run_batch_array(spec, range(4))
    run_batch(spec, range(1))
    startup = time.perf_counter() - t0
    sc, reference = scalar(spec, runs)
    sc["runs_per_s"] = runs / sc["cpu_s"]
    results: dict[str, Any] = {
        "campaign": str(CAMPAIGN.relative_to(REPO)),
        "scalar": sc,
        "batch": [],
    }
    batch_runs = max(16 * runs, max(sizes))
    equal = True
    for size in sizes:
        b, rows = batch(spec, batch_runs, size)
        b["runs_per_s"] = batch_runs / b["cpu_s"]
        b["ratio_cpu"] = (batch_runs / b["cpu_s"]) / (runs / sc["cpu_s"])
        b["ratio_wall"] = (batch_runs / b["wall_s"]) / (runs / sc["wall_s"])
        equal = equal and compare_rows(reference, rows[:runs], spec).ok()
        results["batch"].append(b)
    best = max(results["batch"], key=lambda b: b["runs_per_s"])
    results["best"] = best
    results["startup_s"] = startup
    results["memory_per_run_kb"] = memory_per_run(spec, best["size"]) / 1e3
    results["dask_one_worker"] = dask_one_worker(
        spec, best["size"] * (1 if args.quick else 2), best["size"]
    )
    if args.full:
        results["full"] = full_campaign(args.full)
    results["rows_equal"] = equal
    results["machine"] = {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "load_1min": os.getloadavg()[0],
    }
    print_table(results)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "montecarlo.json").write_text(json.dumps(results, indent=2) + "\n")
    return 0 if equal else 1


if __name__ == "__main__":
    sys.exit(main())
