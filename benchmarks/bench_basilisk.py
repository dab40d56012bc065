"""The Basilisk host's lockstep step against the built-in host's, in one run.

What a host node spends per lockstep tick besides ROS: one 1 ms step of its plant
with the damper's wrench held, plus reading the motion it publishes. Three plants,
the spin-table hub (M = 20 kg, r0 = 0.3 rad/s), the same constant wrench:

1. the built-in host's ``RigidBody`` (Euler's equations, adaptive Dormand-Prince);
2. ``BasiliskPlant`` (a Basilisk ``Spacecraft`` hub with ``extForceTorque``, one
   ``ConfigureStopTime`` + ``ExecuteSimulation`` per tick, ``scStateOutMsg`` read);
3. the damper's ``RailEffector`` answering one step (the other side of the tick).

Reported: microseconds per tick and the ratios to the built-in host (1). Skips
(exit 0, says why) without the Basilisk extra.

    python benchmarks/bench_basilisk.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from nutation_sim.config.shipped import spin_table
from nutation_sim.core.effector import BodyMotionSample, RailEffector, SliderConfig, Wrench
from nutation_sim.core.rigid_body import RigidBody
from nutation_sim.hosts.basilisk import BasiliskPlant, BasiliskUnavailableError, HubSpec

STEP = 1e-3
PARAMS, INITIAL = spin_table()  # config/spin_table.yaml, free, M = 20 kg, r0 = 0.3 rad/s
WRENCH = Wrench(force=(0.0, 0.5, 0.0), torque=(0.0, 0.0, 0.075))


def per_tick(plant: Any, ticks: int) -> float:
    """Wall time per tick [s]: motion read, then one step with the wrench held."""
    start = time.perf_counter()
    for _ in range(ticks):
        plant.motion(STEP)
        plant.advance(STEP, WRENCH)
    return (time.perf_counter() - start) / ticks


def effector_per_tick(ticks: int) -> float:
    effector = RailEffector(SliderConfig.from_parameters(PARAMS), "predictor")
    start = time.perf_counter()
    for k in range(ticks):
        w = (PARAMS.spin_rate, INITIAL.q, INITIAL.r)
        effector.answer(BodyMotionSample(k * STEP, w, (0.0, -0.56, 0.0), (0.0, 0.0, 0.0), STEP))
    return (time.perf_counter() - start) / ticks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run")
    parser.add_argument("--out", type=Path, default=Path("out/benchmarks"))
    args = parser.parse_args()
    ticks = 500 if args.quick else 5000
    spec = HubSpec.from_parameters(PARAMS, INITIAL)
    try:
        basilisk = BasiliskPlant(spec, STEP)
    except BasiliskUnavailableError as exc:
        print(f"bench_basilisk: skipped: {exc}")
        return 0
    builtin = RigidBody(spec.inertia, spec.mass, spec.omega)
    results = {
        "builtin_host_us": 1e6 * per_tick(builtin, ticks),
        "basilisk_host_us": 1e6 * per_tick(basilisk, ticks),
        "damper_effector_us": 1e6 * effector_per_tick(ticks),
        "ticks": ticks,
    }
    base = results["builtin_host_us"]
    results["basilisk_over_builtin"] = results["basilisk_host_us"] / base
    results["effector_over_builtin"] = results["damper_effector_us"] / base
    print(f"{'plant':24s} {'us/tick':>10s} {'ratio':>8s}")
    for name, key in (
        ("builtin host (1)", "builtin_host_us"),
        ("Basilisk host", "basilisk_host_us"),
        ("damper effector", "damper_effector_us"),
    ):
        print(f"{name:24s} {results[key]:10.1f} {results[key] / base:8.2f}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_basilisk.json").write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
