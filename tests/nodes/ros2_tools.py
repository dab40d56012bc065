"""Upstream ros2cli and launch for the tests: where ``make ros2-tools`` installs them,
the environment that uses them, and a fixture that skips without them (or fails in CI,
where the bundle is there to install them). Also what the tests that drive the suite
through ``ros2`` share: running a command in a process group of its own as a terminal
does (:class:`Ros2Process`), a ``ros2`` daemon per test module, and what ``ros2
launch`` and the nodes print once they are up or have ended."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
VENDOR = REPO.parent / "shared" / "vendor" / "ros2-tools"
_SUFFIX = (
    ""
    if os.environ.get("NUTATION_ROS_WHEELS", "kilted") == "kilted"
    else ("-" + os.environ.get("NUTATION_ROS_WHEELS", ""))
)
#: Where ``make ros2-tools`` installs the upstream ros2cli and launch (an ignored folder).
TOOLS = REPO / "tools" / f"ros2-tools{_SUFFIX}"


def _tools_environment() -> dict[str, str] | None:
    """The environment with the tools' ``env.sh`` sourced on top of this one, or None
    when they are not installed. Only the child processes get it: the bundle's
    launch_testing pytest plugins would break this pytest's start."""
    env_sh = TOOLS / "env.sh"
    if not env_sh.is_file():
        return None
    out = subprocess.run(
        ["bash", "-c", f'source "{env_sh}" >/dev/null && env -0'],
        capture_output=True,
        check=True,
        timeout=30,
    ).stdout.decode()
    return dict(item.split("=", 1) for item in out.split("\0") if "=" in item)


TOOLS_ENV = _tools_environment()
MISSING = (
    None
    if TOOLS_ENV is not None
    else f"ROS 2's launch and ros2cli are not installed in {TOOLS} (run `make ros2-tools`)"
)


@pytest.fixture
def ros2_tools() -> dict[str, str]:
    """The tools' environment (for a child process); skips without the tools, fails in
    CI, where the bundle is there to install them."""
    return require_tools()


def require_tools() -> dict[str, str]:
    """What the ``ros2_tools`` fixture gives, for module-scoped fixtures: the tools'
    environment; skips without the tools, fails in CI with the bundle there."""
    if TOOLS_ENV is not None:
        return TOOLS_ENV
    in_ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    if in_ci and VENDOR.is_dir():
        pytest.fail(f"{MISSING}; CI installs them with `make ros2-tools`")
    pytest.skip(MISSING)


#: ``ros2`` queries wait this long for discovery without a daemon [s]: on a loaded
#: 2-core machine the default 0.5 s misses nodes that are up.
SPIN_TIME = "3"


#: Held from a ``ros2`` command's start until its DDS participant exists: Fast DDS
#: participants created at the same instant on one host can miss each other for good,
#: and a ``ros2 service call`` or ``ros2 param`` whose reply reader the node never
#: discovers then waits for its answer forever.
_STARTING = threading.Lock()


def participant_up(pid: int) -> bool:
    """True once process ``pid`` has Fast DDS's shared-memory segments open (its
    participant exists), or is gone."""
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return True
    for fd in fds:
        try:
            if os.readlink(f"/proc/{pid}/fd/{fd}").startswith("/dev/shm/fast"):
                return True
        except OSError:
            continue
    return False


#: ``ros2`` verbs whose commands are safe to repeat (queries and idempotent sets).
REPEATABLE = frozenset({"param", "topic", "node", "interface", "pkg"})


def _ros2_once(
    env: Mapping[str, str], args: Sequence[str], timeout: float
) -> subprocess.CompletedProcess[str] | None:
    """One ``ros2 ARGS...`` run; None if it had not ended after ``timeout`` [s]."""
    with _STARTING:
        proc = subprocess.Popen(
            ["ros2", *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=dict(env),
        )
        deadline = time.monotonic() + 30.0
        while proc.poll() is None and not participant_up(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.005)  # polling the kernel's view of the process, 5 ms apart
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def ros2(
    env: Mapping[str, str], *args: str, timeout: float = 60.0
) -> subprocess.CompletedProcess[str]:
    """``ros2 ARGS...`` run to its end (stdout and stderr apart); not checked. Two
    commands never create their participants at the same instant (:data:`_STARTING`).

    A CLI process whose discovery of the node never completes waits forever (seen
    rarely with Fast DDS on a loaded machine); a repeatable command (:data:`REPEATABLE`)
    is then run once more, each attempt getting half of ``timeout`` [s] (30 s at least)."""
    attempts = 2 if args and args[0] in REPEATABLE else 1
    each = max(30.0, timeout / attempts) if attempts > 1 else timeout
    for _ in range(attempts):
        done = _ros2_once(env, args, each)
        if done is not None:
            return done
    raise AssertionError(f"ros2 {' '.join(args)}: no end within {each:g} s, {attempts} attempt(s)")


def ros2_ok(env: Mapping[str, str], *args: str, timeout: float = 60.0) -> str:
    """``ros2 ARGS...``'s stdout; fails unless it exits 0 without a traceback."""
    done = ros2(env, *args, timeout=timeout)
    assert done.returncode == 0, (
        f"ros2 {' '.join(args)}: exit {done.returncode}\n{done.stdout}{done.stderr}"
    )
    assert "Traceback" not in done.stderr, done.stderr
    return done.stdout


def wait_until(check: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``check`` (each poll is a ros2 command, itself slow) until it is true."""
    deadline = time.monotonic() + timeout
    while not check():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout:g} s: {what}")
        time.sleep(0.2)  # between two polls of the graph, not a wait for something


@contextlib.contextmanager
def ros2_daemon() -> Iterator[dict[str, str]]:
    """A ``ros2`` daemon for this test domain while the block runs, stopped after it
    (queries through a daemon that has seen the graph are quick and complete; one left
    behind would serve a later session stale nodes). Gives the tools' environment;
    skips without the tools (a module-scoped fixture's body)."""
    env = require_tools()
    ros2(env, "daemon", "stop")  # one left by an interrupted run of this domain
    ros2_ok(env, "daemon", "start")
    try:
        yield env
    finally:
        ros2(env, "daemon", "stop")


def node_names(env: Mapping[str, str]) -> set[str]:
    """``ros2 node list`` through the daemon."""
    done = ros2(env, "node", "list")
    return set(done.stdout.split()) if done.returncode == 0 else set()


def wait_for_nodes(env: Mapping[str, str], names: Iterable[str], timeout: float = 60.0) -> None:
    """Until ``ros2 node list`` shows every one of ``names`` (full names)."""
    wanted = set(names)
    wait_until(lambda: wanted <= node_names(env), timeout, f"ros2 node list shows {sorted(wanted)}")


def sigterm_caught(pid: int) -> bool:
    """True once process ``pid`` has a SIGTERM handler of its own (/proc SigCgt): its
    entry point is running; Python itself catches SIGINT from its start already."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


class Ros2Process:
    """A long-running command (``ros2 launch``, ``ros2 run``, ``ros2 topic hz``, a
    README line through bash) in a process group of its own, as a terminal runs it;
    its output (stdout and stderr together) read line by line."""

    def __init__(
        self,
        argv: Sequence[str],
        env: Mapping[str, str],
        cwd: Path | None = None,
    ) -> None:
        self.argv = list(argv)
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=dict(env),
            cwd=cwd,
            start_new_session=True,  # the command and its children in one group
        )
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._eof = False
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line)
                self._cond.notify_all()
        with self._cond:
            self._eof = True
            self._cond.notify_all()

    @property
    def output(self) -> str:
        with self._cond:
            return "".join(self.lines)

    def wait_for(self, check: Callable[[str], bool], timeout: float = 90.0) -> bool:
        """Wait until ``check(output so far)`` holds; False on timeout or at its end."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not check("".join(self.lines)):
                left = deadline - time.monotonic()
                if self._eof or left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def interrupt(self, timeout: float = 60.0) -> int:
        """A terminal's Ctrl-C (SIGINT to the process group); its exit code."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        return self.finish(timeout)

    def finish(self, timeout: float = 60.0) -> int:
        """Its exit code once it has ended by itself (killed after ``timeout``)."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(
                f"{' '.join(self.argv)} still running {timeout:g} s on\n{self.output}"
            ) from None
        self._reader.join(timeout=5.0)
        return code

    def kill(self) -> None:
        """SIGKILL to the group of a command still running (a test's clean-up)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self._reader.join(timeout=5.0)

    def __enter__(self) -> Ros2Process:
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()


# What ``ros2 launch`` prints about its processes.
STARTED = re.compile(r"\[INFO\] \[([\w.]+)-(\d+)\]: process started with pid \[(\d+)\]")
FINISHED = re.compile(r"\[INFO\] \[([\w.]+)-(\d+)\]: process has finished cleanly")
#: The recorder's count of what it wrote (its summary at the end).
WRITTEN = re.compile(r"bag (\S+): (\d+) of (\d+) received messages written")
#: What each executable logs once it is up, as ``ros2 launch`` and ``ros2 run`` show
#: it (the recorder: once it records; the host: once it waits for its damper).
READY = {
    "dynamics": "model,",
    "estimator": "input damper_state",
    "recorder": "recording ",
    "player": "playing ",
    "damper": "coupling",
    "host": "waiting for the damper",
    "basilisk_host": "waiting for the damper",
}


def started_processes(output: str) -> dict[str, int]:
    """``{"dynamics-1": pid, ...}``: the processes launch says it started."""
    return {f"{m.group(1)}-{m.group(2)}": int(m.group(3)) for m in STARTED.finditer(output)}


def finished_cleanly(output: str) -> list[str]:
    """The executables (``dynamics``, ...) launch says finished cleanly, sorted."""
    return sorted(m.group(1) for m in FINISHED.finditer(output))


def process_ready(output: str, label: str) -> bool:
    """True once the launched process ``label`` (``dynamics-1``) has logged its ready
    line."""
    marker = READY[label.rsplit("-", 1)[0]]
    prefix = f"[{label}] "
    return any(line.startswith(prefix) and marker in line for line in output.splitlines())
