"""``nutation-sim reproduce --out DIR``: check every quantitative claim of the paper.

Writes ``DIR/report.md`` and its figures (``make paper`` writes ``out/paper``). Each
claim is PASS or FAIL with its numbers; the exit code is 0 when all pass, 1 if any
fails. The checks live in :mod:`nutation_sim.report.reproduce`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` subcommand."""
    parser = subparsers.add_parser(
        "reproduce",
        help="check the paper's quantitative claims and write a Markdown report",
        description="Check every quantitative claim of Wadleigh, Galloway and Mathur with "
        "this code (roots, approximations, design curves, instability, the spin-table "
        "test, the spin-axis offset, paper vs coupled model) and write DIR/report.md.",
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument("--quiet", action="store_true", help="print only the summary line")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from nutation_sim.errors import InputFileError
    from nutation_sim.report.reproduce import reproduce, write_report

    if args.out.exists() and not args.out.is_dir():
        raise InputFileError(f"--out {args.out}: exists and is not a directory")
    repro = reproduce(args.out)
    path = write_report(repro, args.out)
    if not args.quiet:
        for i, claim in enumerate(repro.claims, 1):
            print(f"{i}. {'PASS' if claim.passed else 'FAIL'}  {claim.title}")
            for key, value in claim.numbers:
                print(f"     {key}: {value}")
    passed = sum(c.passed for c in repro.claims)
    print(f"{passed}/{len(repro.claims)} claims pass ({repro.elapsed:.1f} s); report: {path}")
    return 0 if repro.passed else 1
