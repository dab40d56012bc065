"""``nutation-sim compare BAG``: a recording's decay against the analytic predictions.

Reads the telemetry (DamperState, else Imu; ``--topic`` for another or a namespaced
one; ``--namespace /sc2`` for one vehicle of a fleet's bag, which without it is
refused with the list of its namespaces) and the parameters the bag stores (the
vehicle's own DecayPrediction in a fleet's bag; or ``--params FILE``), fits the decay after
the last impulse and the slider's transient, and prints measured and predicted side
by side. The analysis itself is :func:`nutation_sim.report.comparison.compare_bag`.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from nutation_sim.core.params import MODELS
from nutation_sim.errors import InputFileError, ParameterError

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``compare`` subcommand."""
    parser = subparsers.add_parser(
        "compare",
        help="compare a bag's nutation decay with the analytic predictions",
        description="Fit the recorded decay and set it against the exact roots of the "
        "model the bag was made with (and the other model), the paper's approximate "
        "formulas, y_max and the spin axis's final offset.",
    )
    parser.add_argument("bag", type=Path, help="rosbag2 directory (or .mcap file)")
    parser.add_argument(
        "--topic", help="telemetry topic (default: the DamperState topic, else Imu)"
    )
    parser.add_argument(
        "--namespace",
        metavar="NS",
        help="the vehicle of a fleet's bag, e.g. /sc2 (needed when the bag holds several)",
    )
    parser.add_argument(
        "--params", metavar="FILE", help="ROS parameter file (needed if the bag stores none)"
    )
    parser.add_argument("--model", choices=MODELS, help="override the bag's model")
    parser.add_argument(
        "--skip-transient",
        type=float,
        metavar="S",
        help="time after the start of the decay left out of the fit [s] "
        "(default: until the slider's slowest root has decayed 1000 times more than "
        "the nutation)",
    )
    parser.add_argument(
        "--end", type=float, metavar="S", help="last time fitted [s after the first sample]"
    )
    parser.add_argument(
        "--modes",
        type=int,
        choices=(1, 2),
        default=2,
        help="modes fitted (2, default: room for the elliptic nutation's counter-rotating "
        "part or the slider's leftover transient; 1: the nutation alone)",
    )
    parser.add_argument(
        "--detect-impulses",
        action="store_true",
        help="find impulses from the rates even when the bag's scenario lists them",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--json-out", type=Path, metavar="FILE", help="also write the JSON object to FILE"
    )
    parser.add_argument("--plot", type=Path, metavar="DIR", help="write PNG figures into DIR")
    parser.add_argument(
        "--report", type=Path, metavar="FILE.md", help="write a Markdown comparison"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from nutation_sim.report.comparison import compare_bag

    for name in ("skip_transient", "end"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise ParameterError(f"--{name.replace('_', '-')} must be finite, got {value!r}")
    if args.skip_transient is not None and args.skip_transient < 0:
        raise ParameterError(f"--skip-transient must be >= 0 s, got {args.skip_transient!r}")
    if args.params is not None and not Path(args.params).is_file():
        raise InputFileError(f"{args.params}: parameter file not found")
    comparison = compare_bag(
        args.bag,
        topic=args.topic,
        params_file=args.params,
        model=args.model,
        skip_transient=args.skip_transient,
        end=args.end,
        modes=args.modes,
        detect=args.detect_impulses,
        namespace=args.namespace,
    )
    figures: list[Path] = []
    if args.plot is not None or args.report is not None:
        from nutation_sim.report.plots import plot_comparison

        directory = args.plot if args.plot is not None else args.report.parent / "figures"
        figures = plot_comparison(comparison, directory)
    if args.report is not None:
        from nutation_sim.report.markdown import write_markdown

        write_markdown(comparison, args.report, figures)
    out = comparison.to_dict()
    out["figures"] = [str(f) for f in figures]
    if args.report is not None:
        out["report"] = str(args.report)
    text = json.dumps(out, allow_nan=False)
    if args.json_out is not None:
        args.json_out.parent.mkdir(parents=True, exist_ok=True)
        args.json_out.write_text(text + "\n", encoding="utf-8")
    if args.json:
        print(text)
        return 0
    from nutation_sim.report.markdown import format_comparison

    print(format_comparison(comparison))
    for fig in figures:
        print(f"figure       {fig}")
    if args.report is not None:
        print(f"report       {args.report}")
    return 0
