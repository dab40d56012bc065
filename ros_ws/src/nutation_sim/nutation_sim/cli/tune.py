"""``nutation-sim tune``: the slider's omega_n and lambda that damp fastest within its travel.

Takes the body, slider mass, offset, spin, travel and the lateral rate r0 to damp
(same flags as ``predict``; the slider's stiffness and damping, if given, are only
ignored starting values) and prints the optimum with the constraint's activity. The
optimiser is :func:`nutation_sim.report.tuning.tune`.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from nutation_sim.cli.predict import add_parameter_arguments, parameters_from_args
from nutation_sim.config.paramwriter import write_parameter_file
from nutation_sim.errors import ParameterError

__all__ = ["register", "run"]

_START_RATIO = 1.1
_START_DAMPING = 0.5


def _bounds(flag: str, text: str) -> tuple[float, float]:
    try:
        lo_text, hi_text = text.split(":")
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        raise ParameterError(f"{flag} {text!r}: expected LO:HI") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ParameterError(f"{flag} {text!r}: need finite 0 < LO < HI")
    return lo, hi


def register(subparsers: Any) -> None:
    """Add the ``tune`` subcommand."""
    parser = subparsers.add_parser(
        "tune",
        help="omega_n and lambda minimising the damping time within the slider's travel",
        description="Minimise the damping time over omega_n/p and lambda subject to the "
        "predicted slider amplitude y_max (for the given r0) staying within the travel "
        "L. Give the body, slider mass and offset, spin, --slider-travel and --initial-r.",
    )
    add_parameter_arguments(parser)
    t = parser.add_argument_group("tuning")
    t.add_argument(
        "--amplitude",
        choices=("linear", "approx"),
        default="linear",
        help="y_max from the exact linear response to r0 (default) or the paper's formula",
    )
    t.add_argument(
        "--objective",
        choices=("slowest", "nutation"),
        default="slowest",
        help="minimise ln10/|Re| of the slowest root (default; every mode damped) or the "
        "t_hat of the root nearest i Omega (predict's t_hat)",
    )
    t.add_argument(
        "--frequency-bounds", default="1.0:2.0", metavar="LO:HI", help="omega_n/p (1.0:2.0)"
    )
    t.add_argument(
        "--damping-bounds", default="0.02:2.0", metavar="LO:HI", help="lambda (0.02:2.0)"
    )
    t.add_argument(
        "--margin",
        type=float,
        default=0.0,
        metavar="F",
        help="keep y_max below (1 - F) L (default 0)",
    )
    t.add_argument("--grid", type=int, default=61, metavar="N", help="initial grid N x N (61)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument(
        "--write-params", type=Path, metavar="FILE", help="write the tuned parameters (ROS YAML)"
    )
    parser.set_defaults(func=run)


def _fill_starting_values(args: argparse.Namespace) -> argparse.Namespace:
    """K and c (or omega_n/p and lambda) are outputs: give parameters_from_args a start."""
    ns = argparse.Namespace(**vars(args))
    groups = ("inertia_ratio", "mass_ratio", "frequency_ratio", "damping_ratio")
    if any(getattr(ns, g, None) is not None for g in groups):
        if ns.frequency_ratio is None:
            ns.frequency_ratio = _START_RATIO
        if ns.damping_ratio is None:
            ns.damping_ratio = _START_DAMPING
    elif ns.params is None:
        mass, spin = ns.slider_mass, ns.spin_rate
        if ns.slider_stiffness is None and mass is not None and spin is not None:
            if not (math.isfinite(mass) and math.isfinite(spin)):
                raise ParameterError("--slider-mass and --spin-rate must be finite")
            ns.slider_stiffness = mass * (_START_RATIO * spin) ** 2
        if ns.slider_damping is None and ns.slider_stiffness is not None and mass is not None:
            ns.slider_damping = 2.0 * _START_DAMPING * math.sqrt(abs(ns.slider_stiffness * mass))
    return ns


def _comment(result: Any, initial_r: float) -> str:
    return (
        "Tuned by `nutation-sim tune` "
        f"(objective {result.objective}, y_max {result.amplitude}, r0 {initial_r:g} rad/s)."
    )


def run(args: argparse.Namespace) -> int:
    from nutation_sim.report.tuning import tune

    if args.grid < 3:
        raise ParameterError(f"--grid must be >= 3, got {args.grid}")
    if not (math.isfinite(args.margin) and 0.0 <= args.margin < 1.0):
        raise ParameterError(f"--margin must be in [0, 1), got {args.margin!r}")
    fb = _bounds("--frequency-bounds", args.frequency_bounds)
    db = _bounds("--damping-bounds", args.damping_bounds)
    params, model, initial, r_given = parameters_from_args(_fill_starting_values(args))
    if not r_given or initial.r == 0.0:
        raise ParameterError("tune needs the lateral rate to damp: give --initial-r R0 [rad/s]")
    result = tune(
        params,
        model,
        initial.r,
        amplitude=args.amplitude,
        objective=args.objective,
        frequency_bounds=fb,
        damping_bounds=db,
        margin=args.margin,
        grid=(args.grid, args.grid),
    )
    if args.write_params is not None:
        write_parameter_file(
            args.write_params,
            result.parameters,
            model,
            initial_r=initial.r,
            comment=_comment(result, initial.r),
        )
    if args.json:
        out = result.to_dict()
        if args.write_params is not None:
            out["written"] = str(args.write_params)
        print(json.dumps(out, allow_nan=False))
        return 0
    o, u, p = result.optimum, result.unconstrained, result.parameters
    ymax = (
        "exact linear response" if result.amplitude == "linear" else "paper's approximate formula"
    )
    objective = (
        "slowest root, ln10/|Re s|"
        if result.objective == "slowest"
        else "t_hat of the nutation root (nearest i Omega)"
    )
    rows = [
        ("model", f"{model}, objective: {objective}"),
        ("y_max from", f"{ymax}, r0 = {result.initial_r:g} rad/s"),
        ("travel", f"+-{result.travel * 1e3:.4g} mm (limit {result.limit * 1e3:.4g} mm)"),
        (
            "omega_n",
            f"{o.frequency_ratio * p.spin_rate:.6g} rad/s (omega_n/p = {o.frequency_ratio:.6g})",
        ),
        ("lambda", f"{o.damping_ratio:.6g}"),
        ("K", f"{p.slider_stiffness:.6g} N/m"),
        ("c", f"{p.slider_damping:.6g} N s/m"),
        ("damping time", f"{o.objective:.6g} s (objective)"),
        ("t_hat (nutation)", f"{o.t_hat:.6g} s"),
        ("slowest root time", f"{o.slowest:.6g} s"),
        ("y_max", f"{o.y_max * 1e3:.5g} mm ({o.y_max / result.travel:.1%} of the travel)"),
        (
            "constraint",
            ("ACTIVE" if result.active else "inactive")
            + f": unconstrained optimum omega_n/p {u.frequency_ratio:.5g}, lambda "
            f"{u.damping_ratio:.5g}, {u.objective:.5g} s, y_max {u.y_max * 1e3:.4g} mm",
        ),
        (
            "search",
            f"{result.method}; {result.feasible_points} of {args.grid**2} grid points feasible",
        ),
    ]
    rows += [("not applicable", f"{k}: {why}") for k, why in result.not_applicable.items()]
    if args.write_params is not None:
        rows.append(("written", str(args.write_params)))
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    return 0
