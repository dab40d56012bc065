"""``nutation-sim cosim``: the damper as an effector in a host simulation, over ROS 2.

Starts the ``recorder``, the ``damper`` and a host (``host``, built in, or
``basilisk_host``) as separate processes, runs the scenario in lockstep (the host
owns time and waits for the damper's wrench every step), records the bag, stops
the nodes, and compares the recorded decay (the host's ``imu``) with the coupled
model's prediction for the free-floating mount (``nutation-sim compare`` reads
the same bag). ``--study`` instead runs the ROS-free coupling study (t_hat and
nutation-frequency error against the lockstep step, with the measured order and
a plot).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from nutation_sim.errors import InputFileError, ParameterError
from nutation_sim.orchestration.cosim import HOST_EXECUTABLES

__all__ = ["HOSTS", "register", "run"]

#: --host choice -> executable (:data:`nutation_sim.orchestration.cosim.HOST_EXECUTABLES`).
HOSTS = HOST_EXECUTABLES


def register(subparsers: Any) -> None:
    """Add the ``cosim`` subcommand."""
    parser = subparsers.add_parser(
        "cosim",
        help="co-simulate the damper as an effector inside a host's rigid body (ROS 2)",
        description=__doc__.splitlines()[0]
        + " Host and damper run as separate processes in lockstep; the bag is "
        "compared with the coupled free-floating prediction.",
    )
    parser.add_argument("--host", choices=tuple(HOSTS), default="builtin", help="host simulation")
    parser.add_argument(
        "--params", type=Path, help="ROS parameter file (default: config/spin_table.yaml)"
    )
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    parser.add_argument("--rate", type=float, default=1000.0, help="lockstep rate [Hz]")
    parser.add_argument(
        "--body-mass",
        type=float,
        help="hub mass [kg] when the file has no body.mass (default 20 kg, as dynamics)",
    )
    parser.add_argument(
        "--coupling", choices=("predictor", "zoh"), default="predictor", help="damper coupling"
    )
    parser.add_argument("--out", type=Path, help="bag directory to write (must not exist)")
    parser.add_argument("--timeout", type=float, default=60.0, help="discovery timeout [s]")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--study",
        type=Path,
        metavar="DIR",
        help="instead: the ROS-free coupling study (JSON, Markdown, PNG into DIR)",
    )
    parser.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    for name, low, high in (("duration", 0.0, 1e6), ("rate", 0.0, 1e5), ("timeout", 0.0, 1e5)):
        value = getattr(args, name)
        if not (math.isfinite(value) and low < value <= high):
            raise ParameterError(
                f"--{name} must be finite and in ({low:g}, {high:g}], got {value!r}"
            )
    mass = args.body_mass
    if mass is not None and not (math.isfinite(mass) and mass > 0):
        raise ParameterError(f"--body-mass must be finite and positive [kg], got {mass!r}")
    if args.params is not None and not args.params.is_file():
        raise InputFileError(f"{args.params}: parameter file not found")
    if args.study is None:
        if args.out is None:
            raise ParameterError("--out BAG is required (or --study DIR)")
        if args.out.exists():
            raise ParameterError(f"{args.out} exists: the recorder does not overwrite a bag")


def run(args: argparse.Namespace) -> int:
    _check(args)
    if args.study is not None:
        from nutation_sim.config.shipped import shipped_config
        from nutation_sim.report.cosim_study import write_study

        params = args.params or shipped_config()
        summary = write_study(args.study, params, args.body_mass, duration=args.duration)
        if args.json:
            print(json.dumps(summary, allow_nan=False))
        else:
            _print(summary)
        return 0
    from nutation_sim.orchestration.cosim import CosimSettings, run_cosim

    settings = CosimSettings(
        host=args.host,
        executable=HOSTS[args.host],
        params_file=args.params,
        duration=float(args.duration),
        step=1.0 / float(args.rate),
        body_mass=args.body_mass,
        coupling=args.coupling,
        bag=args.out,
        timeout=float(args.timeout),
    )
    summary = run_cosim(settings)
    if args.json:
        print(json.dumps(summary, allow_nan=False))
        return 0
    _print(summary)
    return 0


def _print(summary: dict[str, Any]) -> None:
    if "points" in summary:
        print(summary["markdown"])
        print(f"plot         {summary['plot']}")
        return
    m = summary["measured"]
    a = summary["analytic"]
    print(f"bag          {summary['bag']}")
    print(f"host         {summary['host']}  step {summary['step']:g} s, {summary['steps']} steps")
    print(f"t_hat        {m['t_hat']:.6g} s measured, {a['t_hat']:.6g} s coupled, free")
    print(f"rel. error   {summary['relative_error']:+.3e}")
    print(
        f"nutation     {m['nutation_frequency']:.6g} rad/s, predicted {a['nutation_frequency']:.6g}"
    )
    drift = summary["momentum_drift"]
    print(f"|H| drift    {'n/a' if drift is None else f'{drift:.3e}'} (relative, max over the run)")
    s = summary["slider"]
    print(
        f"damper       rejected {s['rejected']}, held {s['held']}, resets {s['resets']}, "
        f"contacts {s['contacts']}, |y|max {s['y_max']:.4g} m"
    )
    print(f"logs         {summary['log_dir']}")
