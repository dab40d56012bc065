"""Entry point of ``nutation-sim``.

Each subcommand lives in its own module of this package and exposes
``register(subparsers) -> None``; the parser it adds must set ``func`` to a
function ``(args: argparse.Namespace) -> int`` returning the exit code.
Domain errors (:class:`~nutation_sim.errors.NutationSimError`) become a one-line
message on stderr and exit code 2; argparse's own usage errors also exit with 2.

Only the module of the subcommand named on the command line is imported (the
modules pull in numpy, scipy, the bag layer...): a command starts in the time its
own imports take. ``--help``, ``--version`` and an unknown command load them all.
"""

from __future__ import annotations

import argparse
import importlib
import os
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
    "montecarlo",
    "cosim",
    "demo",
)

EXIT_USAGE = 2


def _requested(argv: Sequence[str] | None) -> tuple[str, ...]:
    """The subcommand modules ``argv`` needs: the one it starts with when that is a
    known subcommand, else all of them (for the top-level help, version and errors)."""
    if argv and argv[0] in SUBCOMMAND_MODULES:
        return (argv[0],)
    return SUBCOMMAND_MODULES


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser for ``argv`` (None: every subcommand, as for ``--help``)."""
    parser = argparse.ArgumentParser(
        prog="nutation-sim",
        description="Spinning vehicle with a sliding mass-spring nutation damper "
        "(Wadleigh, Galloway and Mathur): predictions, simulation, fits and bags.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    names = _requested(argv)
    for name in names:
        try:
            module = importlib.import_module(f"nutation_sim.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"nutation_sim.cli.{name}":
                if len(names) == 1:  # not installed: argparse lists what is
                    return build_parser(None)
                continue
            # A dependency of this one subcommand is missing: keep the others
            # working and say what is missing when this one is asked for.
            _register_unavailable(subparsers, name, exc)
            continue
        module.register(subparsers)
    return parser


def _register_unavailable(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
    name: str,
    exc: ModuleNotFoundError,
) -> None:
    sub = subparsers.add_parser(
        name, help=f"(unavailable: missing Python module {exc.name!r})", add_help=False
    )
    sub.add_argument("rest", nargs=argparse.REMAINDER)

    def unavailable(args: argparse.Namespace) -> int:
        raise NutationSimError(
            f"this command needs the Python module {exc.name!r}, which is not installed "
            "(run `make setup`)"
        )

    sub.set_defaults(func=unavailable)


def main(argv: Sequence[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser(argv)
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
    except BrokenPipeError:
        # The reader went away (`nutation-sim ... | head`): not an error of ours.
        # Point stdout at /dev/null so the interpreter's final flush stays quiet.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
