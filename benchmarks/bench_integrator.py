"""The core integrator against scipy's, stepped the way a node steps it, in one run.

A node calls ``Simulator.advance`` once per output sample (1 kHz here), so what
matters is the cost of one short call, not of one long integration. Three ways to
advance the same right-hand side (the simulator's own kernel, spin-table case,
rtol 1e-9, atol 1e-12) to every millisecond:

1. ``Simulator.advance`` (the core's plain-float Dormand-Prince 5(4), persistent step);
2. one persistent ``scipy.integrate.RK45`` stepped by hand, its ``t_bound`` moved for
   each call (the same Butcher tableau, on numpy arrays);
3. ``scipy.integrate.solve_ivp`` created for every 1 ms call.

All three must end in the same state (checked here and in
tests/benchmarks/test_bench_integrator.py), so the ratios compare equal work.

    python benchmarks/bench_integrator.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.integrate import RK45, solve_ivp

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import InitialState, Simulator

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "ros_ws" / "src" / "nutation_sim" / "config" / "spin_table.yaml"
RTOL, ATOL = 1e-9, 1e-12
STEP = 1e-3  # output interval [s]

Stepper = Callable[[int], np.ndarray]


def make_simulator(model: str) -> Simulator:
    params, _, _ = load_parameters(CONFIG)
    return Simulator(params, model, InitialState(r=0.3), rtol=RTOL, atol=ATOL)


def own(model: str) -> Stepper:
    """Stepper 1: the core's ``advance`` to each output time; returns the final state."""

    def run(calls: int) -> np.ndarray:
        sim = make_simulator(model)
        for k in range(1, calls + 1):
            sim.advance(k * STEP)
        return np.asarray(sim._x, dtype=float)  # the integrated state vector

    return run


def _rhs(model: str) -> tuple[Callable[[float, np.ndarray], np.ndarray], np.ndarray]:
    sim = make_simulator(model)
    x0 = np.asarray(sim._x, dtype=float)
    deriv = sim._deriv  # the very kernel the core integrates (no end stop reached here)
    return (lambda _t, x: np.asarray(deriv(x.tolist()), dtype=float)), x0


def rk45_persistent(model: str) -> Stepper:
    """Stepper 2: one RK45 object, ``t_bound`` moved to each output time."""

    def run(calls: int) -> np.ndarray:
        f, x0 = _rhs(model)
        solver = RK45(f, 0.0, x0, STEP, rtol=RTOL, atol=ATOL)
        for k in range(1, calls + 1):
            solver.t_bound = k * STEP
            solver.status = "running"
            while solver.status == "running":
                solver.step()
        return np.asarray(solver.y, dtype=float)

    return run


def solve_ivp_per_call(model: str) -> Stepper:
    """Stepper 3: a new ``solve_ivp`` for every output interval."""

    def run(calls: int) -> np.ndarray:
        f, x = _rhs(model)
        for k in range(calls):
            sol = solve_ivp(f, (k * STEP, (k + 1) * STEP), x, rtol=RTOL, atol=ATOL)
            x = sol.y[:, -1]
        return np.asarray(x, dtype=float)

    return run


STEPPERS: dict[str, Callable[[str], Stepper]] = {
    "core": own,
    "rk45_persistent": rk45_persistent,
    "solve_ivp_per_call": solve_ivp_per_call,
}


def measure(model: str, calls: int) -> dict[str, dict[str, float]]:
    """Calls per second of each stepper and its final state's largest deviation from
    the core's (state units: rad/s, m, m/s, 1)."""
    results: dict[str, dict[str, float]] = {}
    reference: np.ndarray | None = None
    for name, factory in STEPPERS.items():
        run = factory(model)
        start = time.perf_counter()
        final = run(calls)
        rate = calls / (time.perf_counter() - start)
        if reference is None:
            reference = final
        results[name] = {
            "calls_per_s": rate,
            "max_state_diff": float(np.max(abs(final - reference))),
        }
    core_rate = results["core"]["calls_per_s"]
    for row in results.values():
        row["ratio_to_core"] = row["calls_per_s"] / core_rate
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "benchmarks")
    args = parser.parse_args()
    calls = 500 if args.quick else 4000
    out: dict[str, object] = {"calls": calls, "step": STEP, "rtol": RTOL, "atol": ATOL}
    print(f"{'model':8s} {'stepper':20s} {'calls/s':>10s} {'x core':>8s} {'state diff':>11s}")
    for model in ("paper", "coupled"):
        rows = measure(model, calls)
        out[model] = rows
        for name, row in rows.items():
            print(
                f"{model:8s} {name:20s} {row['calls_per_s']:10.0f} "
                f"{row['ratio_to_core']:8.2f} {row['max_state_diff']:11.2e}"
            )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "integrator.json").write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
