"""``nutation-sim montecarlo``: a Monte Carlo dispersion campaign on Dask.

    nutation-sim montecarlo CAMPAIGN.yaml --out DIR [--runs N]
        [--workers K | --scheduler tcp://HOST:8786] [--engine batch|scalar] [--json]

Runs the campaign's missing runs (all of them the first time; after an
interruption only those not yet stored), then writes ``DIR/summary.json``,
``DIR/report.md`` and its figures. The campaign file's keys and units are in
:mod:`nutation_sim.campaign.spec`; the row columns in
:mod:`nutation_sim.campaign.runner`. SIGINT and SIGTERM stop it with every
completed run kept (exit 130); running the same command again resumes.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

from nutation_sim.campaign.errors import CampaignError

__all__ = ["register", "run"]


def _default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)


def register(subparsers: Any) -> None:
    """Add the ``montecarlo`` subcommand."""
    parser = subparsers.add_parser(
        "montecarlo",
        help="Monte Carlo dispersion campaign (Dask): P(fail), sensitivities, report",
        description="Draw the campaign's dispersed parameters for every run, simulate each "
        "(nonlinear, end stops on), measure t_hat, y_max, contacts, pinning, the final "
        "nutation and spin-axis offset, judge the requirements, and write a Parquet dataset, "
        "summary.json and a Markdown report with figures. Resumes an interrupted campaign.",
    )
    parser.add_argument("campaign", type=Path, metavar="CAMPAIGN.yaml", help="campaign file")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument(
        "--runs", type=int, default=None, metavar="N", help="number of runs (default: the file's)"
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="K",
        help="worker processes of the embedded Dask LocalCluster (default: the CPUs available)",
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="address of a running Dask scheduler (its workers need nutation_sim installed)",
    )
    parser.add_argument(
        "--engine",
        choices=("batch", "scalar"),
        default="batch",
        help="batch: many runs integrated and fitted together (default); scalar: one run "
        "at a time, the reference (same rows)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print summary.json on stdout (no progress bar)"
    )
    parser.set_defaults(func=run)


@contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt, like SIGINT, so both stop cleanly."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _text(summary: dict[str, Any], elapsed: float, computed: int, before: int) -> str:
    lo, hi = summary["p_fail_interval"] or (None, None)
    t_hat = summary["t_hat"]

    def f(x: Any) -> str:
        return "-" if x is None else f"{x:.4g}"

    lines = [
        f"runs: {summary['runs_requested']} ({before} stored before, {computed} computed in "
        f"{elapsed:.1f} s); simulated {summary['runs_completed']}, rejected "
        f"{summary['runs_rejected']}, simulation failed {summary['runs_simulation_failed']}",
        f"P(fail) = {f(summary['p_fail'])}  95 % interval [{f(lo)}, {f(hi)}]  "
        f"({summary['failures']} failures)",
        f"t_hat measured [s]: p5 {f(t_hat['p5'])}  median {f(t_hat['p50'])}  p95 {f(t_hat['p95'])}",
        f"results: {summary['output']['results']}",
        f"summary: {summary['output']['summary']}",
        f"report:  {summary['output']['report']}",
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the campaign; 0 when it completed."""
    from nutation_sim.campaign.engine import run_campaign
    from nutation_sim.campaign.spec import load_campaign

    spec = load_campaign(args.campaign)
    if args.runs is not None and args.runs < 1:
        raise CampaignError(f"--runs must be at least 1, got {args.runs}")
    workers = _default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise CampaignError(f"--workers must be at least 1, got {workers}")
    try:
        with _sigterm_interrupts():
            result = run_campaign(
                spec,
                args.out,
                runs=args.runs,
                workers=workers,
                scheduler=args.scheduler,
                progress=not args.json and sys.stderr.isatty(),
                engine=args.engine,
            )
    except KeyboardInterrupt:
        print(
            f"nutation-sim montecarlo: stopped; completed runs are kept in {args.out}: "
            "run the same command to resume",
            file=sys.stderr,
        )
        raise
    if args.json:
        print(json.dumps(result.summary, indent=2, allow_nan=False))
    else:
        print(_text(result.summary, result.elapsed, result.computed, result.stored_before))
    return 0
