"""Benchmark of ``nutation-sim montecarlo``: campaign throughput against a serial loop.

The campaign is the example (config/campaign_spin_table.yaml: 20 s runs of the
spin table with end stops, sampled at 50 Hz, batch fit). In one run of this
script it measures, in runs/s:

- the baseline: a plain serial loop of the same runs (``runner.run_one``) in this
  process, measured before and after the engine runs (their mean is used);
- the engine (``engine.run_campaign``: Dask tasks, Parquet parts written as
  batches complete, final compaction) on an embedded LocalCluster of 1 and of 2
  worker processes, cluster start-up timed apart;

and reports the speed-up over the serial loop, the framework overhead on one
worker (wall time / serial time - 1, and the workers' CPU seconds against the
loop's, which the other jobs on a shared machine disturb less; the driver's CPU,
which includes writing the report once, is reported apart; and, on one clock so
that the load cancels, the workers' time outside the tasks' computation per unit
of computation, from Dask's task stream: scheduling, transfers, the idle tail),
and the projected time for 10^5 runs on the machine it runs on and per added worker. The
rows of every engine run are checked equal to the serial loop's. Writes
DIR/montecarlo.json and prints a table.

Usage: python benchmarks/bench_montecarlo.py [--quick] [--out DIR] [--runs N]
"""

from __future__ import annotations

import os

# One BLAS thread, as Dask's worker processes have: the fit's matrices are small.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import logging
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "ros_ws" / "src" / "nutation_sim"))

import dask  # noqa: E402

from nutation_sim.campaign.engine import run_campaign  # noqa: E402
from nutation_sim.campaign.runner import run_one  # noqa: E402
from nutation_sim.campaign.spec import CampaignSpec, load_campaign  # noqa: E402
from nutation_sim.campaign.store import read_results  # noqa: E402

CAMPAIGN = REPO / "ros_ws" / "src" / "nutation_sim" / "config" / "campaign_spin_table.yaml"
PROJECTED_RUNS = 100_000
LOAD0 = 0.0


def serial(spec: CampaignSpec, runs: int) -> tuple[float, float, list[dict[str, Any]]]:
    """Wall and CPU seconds of the plain loop, and its rows."""
    t0, c0 = time.perf_counter(), time.process_time()
    rows = [run_one(spec, i) for i in range(runs)]
    return time.perf_counter() - t0, time.process_time() - c0, rows


def engine(spec: CampaignSpec, runs: int, workers: int) -> dict[str, Any]:
    """One campaign on a fresh LocalCluster of ``workers`` processes."""
    from dask.distributed import Client, LocalCluster, get_task_stream

    from nutation_sim.campaign.engine import WORKER_CONFIG

    dask.config.set(WORKER_CONFIG)
    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    )
    client = Client(cluster)
    # Warm-up outside the timing: each worker imports the package and runs once
    # (a one-time cost per worker process, reported as start-up).
    client.run(run_one, spec, 0)
    startup = time.perf_counter() - t0
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cpu0 = client.run(time.process_time)
            d0 = time.process_time()
            with get_task_stream(client) as stream:
                result = run_campaign(spec, tmp, runs=runs, client=client)
            driver_cpu = time.process_time() - d0
            cpu1 = client.run(time.process_time)
            rows = read_results(Path(tmp) / "results.parquet").to_pylist()
    finally:
        client.close()
        cluster.close()
    worker_cpu = sum(cpu1[w] - cpu0[w] for w in cpu1 if w in cpu0)
    # Seconds the workers spent computing tasks (Dask's task stream), against the
    # worker-seconds the campaign took: the rest is the framework's (scheduling,
    # transfers, storing, the idle tail) on the same clock, so load cancels.
    computing = sum(
        ss["stop"] - ss["start"]
        for task in stream.data
        for ss in task["startstops"]
        if ss["action"] == "compute"
    )
    return {
        "workers": workers,
        "startup_s": startup,
        "wall_s": result.elapsed,
        "worker_cpu_s": worker_cpu,
        "driver_cpu_s": driver_cpu,
        "task_compute_s": computing,
        "rows": rows,
    }


def _same(rows: list[dict[str, Any]], reference: list[dict[str, Any]]) -> bool:
    return rows == reference


def print_table(results: dict[str, Any], spec: CampaignSpec) -> None:
    """The table on stdout."""
    runs = results["runs"]
    serial_wall = runs / results["serial"]["runs_per_s"]
    print(f"montecarlo: {runs} runs of {spec.duration:g} s, sampled at {spec.output_rate:g} Hz")
    print(
        f"{'':22s} {'wall [s]':>9s} {'runs/s':>8s} {'x serial':>9s} {'overhead':>9s} "
        f"{'cpu ovh':>8s} {'task ovh':>8s}"
    )
    print(f"{'serial loop':22s} {serial_wall:9.2f} {runs / serial_wall:8.3f} {1.0:9.2f}")
    for e in results["engine"]:
        print(
            f"{'engine, ' + str(e['workers']) + ' worker(s)':22s} {e['wall_s']:9.2f} "
            f"{e['runs_per_s']:8.3f} {e['speedup_vs_serial']:9.2f} "
            f"{e['overhead_wall']:9.1%} {e['overhead_cpu']:8.1%} {e['overhead_tasks']:8.1%}   "
            f"(start-up {e['startup_s']:.1f} s)"
        )
    proj = results["projection_1e5_runs"]
    print(
        f"10^5 runs: serial {proj['serial_h']:.1f} h, measured 2 workers "
        f"{proj['measured_2_workers_h']:.1f} h; per worker: "
        + ", ".join(f"{k}: {v:.1f} h" for k, v in proj["per_worker_h"].items())
    )
    print(
        f"load average (1 min) {LOAD0:.1f} at start, {os.getloadavg()[0]:.1f} at end, "
        f"{os.cpu_count()} CPUs: other jobs on the machine change every figure but the CPU one"
    )
    print(f"rows identical to the serial loop: {results['rows_identical']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks")
    parser.add_argument("--runs", type=int, default=None, help="runs per measurement")
    args = parser.parse_args()
    runs = args.runs or (12 if args.quick else 40)
    global LOAD0
    LOAD0 = os.getloadavg()[0]
    spec = load_campaign(CAMPAIGN)
    run_one(spec, 0)  # imports and caches outside the timing
    s1_wall, s1_cpu, reference = serial(spec, runs)
    one = engine(spec, runs, 1)
    two = engine(spec, runs, 2)
    s2_wall, s2_cpu, again = serial(spec, runs)
    serial_wall = (s1_wall + s2_wall) / 2.0
    serial_cpu = (s1_cpu + s2_cpu) / 2.0
    per_run = serial_wall / runs
    results: dict[str, Any] = {
        "campaign": str(CAMPAIGN.relative_to(REPO)),
        "runs": runs,
        "duration_per_run_s": spec.duration,
        "output_rate_hz": spec.output_rate,
        "serial": {
            "wall_s": [s1_wall, s2_wall],
            "cpu_s": [s1_cpu, s2_cpu],
            "runs_per_s": runs / serial_wall,
            "s_per_run": per_run,
        },
        "engine": [],
        "rows_identical": _same(one["rows"], reference)
        and _same(two["rows"], reference)
        and again == reference,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_average_1min_at_start": LOAD0,
            "load_average_1min_at_end": os.getloadavg()[0],
        },
    }
    for e in (one, two):
        rows = e.pop("rows")
        assert len(rows) == runs
        e["runs_per_s"] = runs / e["wall_s"]
        e["speedup_vs_serial"] = serial_wall / e["wall_s"]
        e["overhead_wall"] = e["wall_s"] * e["workers"] / serial_wall - 1.0
        # Workers' CPU seconds against the loop's; the driver's (results stored,
        # then the summary, figures and report once at the end) is reported apart.
        e["overhead_cpu"] = e["worker_cpu_s"] / serial_cpu - 1.0
        # Worker time outside the runs' computation, per unit of computation.
        e["overhead_tasks"] = e["wall_s"] * e["workers"] / e["task_compute_s"] - 1.0
        results["engine"].append(e)
    per_worker = per_run * (1.0 + max(one["overhead_cpu"], 0.0))
    results["projection_1e5_runs"] = {
        "serial_h": PROJECTED_RUNS * per_run / 3600.0,
        "measured_2_workers_h": PROJECTED_RUNS / two["runs_per_s"] / 3600.0,
        "per_worker_h": {
            str(k): PROJECTED_RUNS * per_worker / k / 3600.0 for k in (1, 2, 4, 8, 16)
        },
        "note": "k workers on k free cores: 1e5 x (serial s/run) x (1 + CPU overhead) / k",
    }
    print_table(results, spec)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "montecarlo.json").write_text(json.dumps(results, indent=2) + "\n")
    return 0 if results["rows_identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
