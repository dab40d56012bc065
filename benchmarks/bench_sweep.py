"""Benchmark of the design-curve sweep: vectorised roots against a per-point loop.

For grids of omega_n/p (the x axis of the paper's Figs. 3-5) of several sizes it
measures design points per second of

- ``damping_times`` of a ``DynamicGroups`` grid (one stacked companion-matrix
  ``eigvals`` call, Newton polish, nutation-root choice, all vectorised), the engine
  of ``nutation-sim sweep``;
- ``run_sweep`` (the CLI's chunked driver, chunks of 100 000 points);
- a per-point Python loop calling ``numpy.roots`` on the same quartic and picking the
  same root (the baseline), measured in the same run so the machine's speed cancels;

and checks that both give the same t_hat. Writes DIR/sweep.json and prints a table.
Usage: python benchmarks/bench_sweep.py [--quick] [--out DIR] [--repeat N]
"""

from __future__ import annotations

import os

# One BLAS thread: the matrices are 4x4, threads only contend on a busy machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "ros_ws" / "src" / "nutation_sim"))

from nutation_sim.cli.sweep import ORDER, Axis, run_sweep  # noqa: E402
from nutation_sim.core import DynamicGroups, damping_times, quartic_coefficients  # noqa: E402

LN10 = math.log(10.0)
P, SIGMA, MU, LAMBDA = 8.79, 1.2, 6.46e-4, 0.5  # Fig. 3, sigma and lambda assumed
LOOP_LIMIT = 100_000


def loop_t_hat(ratios: np.ndarray) -> np.ndarray:
    """The baseline: numpy.roots per point, the root with Im > 0 nearest i Omega."""
    omega = P * (SIGMA - 1.0)
    out = np.empty(ratios.size)
    for i, f in enumerate(ratios):
        coeffs = quartic_coefficients(DynamicGroups.of(P, SIGMA, MU, float(f), LAMBDA))
        roots = np.roots(coeffs)
        upper = [z for z in roots if z.imag > 0.0]
        if not upper:
            out[i] = math.nan
            continue
        nut = min(upper, key=lambda z: abs(z - 1j * omega))
        unstable = any(z.real >= 0.0 for z in roots)
        out[i] = math.inf if unstable or nut.real >= 0.0 else LN10 / -nut.real
    return out


def best_time(fn: Any, repeat: int) -> tuple[float, Any]:
    best, value = math.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - start)
    return best, value


def measure(n: int, repeat: int, loop_limit: int) -> dict[str, Any]:
    """Points per second at ``n`` points: vectorised, through run_sweep and, up to
    ``loop_limit`` points, the per-point loop with the largest relative difference."""
    ratios = np.linspace(0.9, 1.5, n)
    t_vec, vec = best_time(
        lambda r=ratios: damping_times(DynamicGroups.of(P, SIGMA, MU, r, LAMBDA)), repeat
    )
    axes = [
        Axis(name, ratios if name == "frequency_ratio" else np.array([value]), "")
        for name, value in zip(ORDER, (P, SIGMA, MU, 0.0, LAMBDA), strict=True)
    ]
    t_cli, _ = best_time(lambda a=axes: run_sweep(a, model="paper", x="frequency_ratio"), repeat)
    row: dict[str, Any] = {
        "points": n,
        "vectorised_s": t_vec,
        "vectorised_points_per_s": n / t_vec,
        "run_sweep_s": t_cli,
        "run_sweep_points_per_s": n / t_cli,
        "loop_s": None,
        "loop_points_per_s": None,
        "speedup": None,
        "max_rel_diff": None,
    }
    if n <= loop_limit:
        t_loop, ref = best_time(lambda r=ratios: loop_t_hat(r), 1 if n > 10_000 else repeat)
        both = np.isfinite(vec) & np.isfinite(ref)
        same_inf = bool(np.all(np.isinf(vec) == np.isinf(ref)))
        diff = float(np.max(np.abs(vec[both] / ref[both] - 1.0))) if both.any() else 0.0
        row.update(
            {
                "loop_s": t_loop,
                "loop_points_per_s": n / t_loop,
                "speedup": t_loop / t_vec,
                "max_rel_diff": diff,
                "same_unstable_points": same_inf,
            }
        )
    return row


def _print_rows(rows: list[dict[str, Any]]) -> None:
    header = (
        f"{'points':>9} {'vectorised/s':>14} {'run_sweep/s':>13} {'np.roots loop/s':>16} "
        f"{'speed-up':>9} {'max rel diff':>13}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        loop = "-" if r["loop_points_per_s"] is None else f"{r['loop_points_per_s']:,.0f}"
        speed = "-" if r["speedup"] is None else f"{r['speedup']:.0f}x"
        diff = "-" if r["max_rel_diff"] is None else f"{r['max_rel_diff']:.1e}"
        print(
            f"{r['points']:>9} {r['vectorised_points_per_s']:>14,.0f} "
            f"{r['run_sweep_points_per_s']:>13,.0f} {loop:>16} {speed:>9} {diff:>13}"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small grids only")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks")
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs (3)")
    args = parser.parse_args()
    sizes = [100, 1_000, 10_000] if args.quick else [100, 1_000, 10_000, 100_000, 1_000_000]
    loop_limit = 10_000 if args.quick else LOOP_LIMIT
    rows = [measure(n, args.repeat, loop_limit) for n in sizes]
    result = {
        "benchmark": "sweep",
        "case": {"spin_rate": P, "inertia_ratio": SIGMA, "mass_ratio": MU, "damping_ratio": LAMBDA},
        "quick": args.quick,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "rows": rows,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "sweep.json"
    path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    _print_rows(rows)
    print(f"wrote {path}")
    bad = [r for r in rows if r["max_rel_diff"] is not None and r["max_rel_diff"] > 1e-9]
    if bad or any(r.get("same_unstable_points") is False for r in rows):
        print("the vectorised and looped t_hat disagree", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
