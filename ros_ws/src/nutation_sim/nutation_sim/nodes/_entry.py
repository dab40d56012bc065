"""The node executables' entry points: stop signals are caught from their first line.

Importing a node module (rclpy, numpy, scipy) takes a second or more; a Ctrl-C in that
time would end the process with a KeyboardInterrupt traceback from inside an import.
Each function here (named in setup.py's ``console_scripts``) first makes SIGINT and
SIGTERM only record that they came, then imports its node module and runs its
``main``; :func:`nutation_sim.nodes._common.run_node` takes the recorded signals
over and then does not start the node at all. This module imports nothing heavy.

SIGUSR1 makes a node print every thread's Python stack to stderr and go on
(:mod:`faulthandler`, which works even while a thread is blocked in C code holding
the GIL): ``kill -USR1 <pid>`` asks a node that does not end where it is. A fatal
signal in C code (SIGSEGV, SIGABRT, SIGBUS, SIGFPE) prints the stacks before the
process dies, so that a crash says where it was.

A new node executable gets the same: ``name = nutation_sim.nodes._entry:name`` in
setup.py and a function ``name`` here.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
from importlib import import_module

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: The signal that prints the threads' stacks (see the module's docstring).
STACKS_SIGNAL = signal.SIGUSR1
#: Stop signals received before run_node took over (their numbers, in order).
EARLY: list[int] = []
#: True in a node executable: once the node has closed, its process is sure to end
#: within a bound (:mod:`nutation_sim.nodes._teardown`); False when a node runs
#: inside another program (a test, an embedding process), whose exit is its own.
BOUNDED = False


def _record(signum: int, _frame: object) -> None:
    EARLY.append(signum)


def catch_stop_signals() -> None:
    """Make SIGINT and SIGTERM only append to :data:`EARLY` (idempotent)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _record)


def _run(module: str) -> int:
    global BOUNDED
    catch_stop_signals()
    faulthandler.register(STACKS_SIGNAL, file=sys.stderr, all_threads=True)
    # A crash (SIGSEGV, SIGABRT, ...) in a C extension prints every thread's stack too.
    faulthandler.enable(file=sys.stderr, all_threads=True)
    BOUNDED = True
    main = import_module(f"nutation_sim.nodes.{module}").main
    code: int = main()
    # All is saved and rclpy is shut down: end here, without the interpreter's
    # finalization and the middleware's static destructors.
    from nutation_sim.nodes._teardown import end_process

    end_process(code)
    return code  # not reached


def dynamics() -> int:
    return _run("dynamics")


def estimator() -> int:
    return _run("estimator")


def recorder() -> int:
    return _run("recorder")


def player() -> int:
    return _run("player")


def damper() -> int:
    return _run("damper")


def host() -> int:
    return _run("host")


def basilisk_host() -> int:
    return _run("basilisk_host")
