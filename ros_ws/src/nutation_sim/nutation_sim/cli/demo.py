"""``nutation-sim demo``: the README's main job (``make demo``), the suite's nodes as
processes on the paper's spin-table test; see :mod:`nutation_sim.orchestration.demo`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["add_arguments", "register", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The demo's options, for ``nutation-sim demo``."""
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    parser.add_argument("--params", type=Path, help="parameter YAML (default: spin_table.yaml)")
    parser.add_argument("--duration", type=float, default=16.0, help="simulated time [s]")
    parser.add_argument("--impulse-time", type=float, default=1.0, help="impulse time [s]")
    parser.add_argument(
        "--initial-r", type=float, default=0.3, help="r just after the impulse [rad/s]"
    )
    parser.add_argument("--time-scale", type=float, default=8.0, help="sim s per wall s")
    parser.add_argument("--rate", type=float, default=200.0, help="output rate [Hz]")
    parser.add_argument(
        "--gyro-noise-density",
        type=float,
        default=1e-3,
        help="gyro white noise of the imu topic [rad/s/sqrt(Hz)]",
    )
    parser.add_argument("--timeout", type=float, default=60.0, help="discovery timeout [s]")


def register(subparsers: Any) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="run the nodes on the spin-table test: simulate, estimate, record, compare",
        description="Start the recorder, the estimator and the dynamics node as processes, "
        "apply the spin-table test's impulse, record a bag, compare it with the analytic "
        "prediction and write the report (OUT/report.md, figures, bag).",
    )
    add_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from nutation_sim.orchestration.demo import run as run_demo

    return run_demo(args)
