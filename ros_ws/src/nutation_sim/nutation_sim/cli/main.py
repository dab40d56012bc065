"""Entry point of ``nutation-sim``.

Each subcommand lives in its own module of this package and exposes
``register(subparsers) -> None``; the parser it adds must set ``func`` to a
function ``(args: argparse.Namespace) -> int`` returning the exit code.
Domain errors (:class:`~nutation_sim.errors.NutationSimError`) become a one-line
message on stderr and exit code 2; argparse's own usage errors also exit with 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from nutation_sim import __version__
from nutation_sim.errors import NutationSimError

# Modules providing subcommands, in the order they appear in --help. A module
# that is missing (a partial install) is skipped rather than breaking the others.
SUBCOMMAND_MODULES = (
    "predict",
    "simulate",
    "compare",
    "fit",
    "sweep",
    "tune",
    "reproduce",
    "bag",
)

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nutation-sim",
        description="Spinning vehicle with a sliding mass-spring nutation damper "
        "(Wadleigh, Galloway and Mathur): predictions, simulation, fits and bags.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(f"nutation_sim.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"nutation_sim.cli.{name}":
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except NutationSimError as exc:
        print(f"nutation-sim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"nutation-sim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
