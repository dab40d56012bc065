"""Every executable survives the signals ``ros2 launch`` sends on Ctrl-C.

Ctrl-C under launch: the terminal sends SIGINT to the whole process group, then
launch forwards its own SIGINT to each child, and escalates to SIGTERM after 5 s.
Each executable is started as a real process from the installed layout
(``lib/nutation_sim/<exe>``, what ``ros2 run`` and launch start) in its own process
group, and gets, once it is up:

* ``sigint_sigint``: SIGINT to its group, then SIGINT to it 0-50 ms later;
* ``sigint_sigterm``: SIGINT to its group, then SIGTERM to it 0-50 ms later;
* ``third_while_closing`` (recorder): both SIGINTs, then SIGTERM as soon as it says
  it is closing its bag;
* ``while_starting``: both SIGINTs as soon as the process catches SIGTERM (its entry
  point's handlers are in, /proc/<pid>/status SigCgt), while it is still importing.

It must exit with 0, print no traceback, and (recorder) leave a complete bag that
holds exactly the messages it said it wrote. Processes run concurrently; every wait
is on a line the process prints (readiness), never a fixed sleep. The only sleeps
are the random spacing between two signals, which is what is under test.
"""

from __future__ import annotations

import importlib.util
import os
import random
import re
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from nutation_sim.bag import bag_info

# 20 runs per executable and sequence; CI's second and third runs of the
# same suite (jazzy, docker) may ask for fewer with NUTATION_SIGNAL_REPETITIONS.
REPETITIONS = int(os.environ.get("NUTATION_SIGNAL_REPETITIONS", "20"))
MAX_SPACING = 0.050  # [s] between the group's SIGINT and the child's signal
WORKERS = 8  # processes started at once
NAMESPACE = "/shutdown_test"
SEQUENCES = ("sigint_sigint", "sigint_sigterm")
WRITTEN = re.compile(r"bag (\S+): (\d+) of (\d+) received messages written")


def executable(name: str) -> str:
    return str(Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim" / name)


class Child:
    """A node process in its own process group, its stderr read line by line."""

    def __init__(self, argv: Sequence[str]) -> None:
        self.proc = subprocess.Popen(
            list(argv),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # its own process group, as under launch
        )
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._eof = False
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            with self._cond:
                self.lines.append(line)
                self._cond.notify_all()
        with self._cond:
            self._eof = True
            self._cond.notify_all()

    @property
    def stderr(self) -> str:
        with self._cond:
            return "".join(self.lines)

    def wait_for(self, text: str, timeout: float = 60.0) -> bool:
        """Wait until a line contains ``text``; False if the process ended first."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not any(text in line for line in self.lines):
                left = deadline - time.monotonic()
                if self._eof or left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def wait_catching(self, timeout: float = 30.0) -> bool:
        """Wait until the process has a handler for SIGTERM (not the default action)."""
        deadline = time.monotonic() + timeout
        bit = 1 << (signal.SIGTERM - 1)
        while time.monotonic() < deadline and self.proc.poll() is None:
            try:
                status = Path(f"/proc/{self.proc.pid}/status").read_text()
            except OSError:
                return False
            caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
            if int(caught.split()[1], 16) & bit:
                return True
            time.sleep(0.001)  # polling the kernel's view: a readiness check, 1 ms apart
        return False

    def signal_group(self, sig: int) -> None:
        os.killpg(self.proc.pid, sig)

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def finish(self, timeout: float = 30.0) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            stacks = _stacks(self.proc.pid)
            self.proc.kill()
            self.proc.wait()
            self._reader.join(timeout=5.0)
            raise AssertionError(
                f"{self.proc.args[0]} still running {timeout:.0f} s after the signals\n"
                f"stderr:\n{self.stderr}\nstacks:\n{stacks}"
            ) from None
        self._reader.join(timeout=5.0)
        return code


def _stacks(pid: int) -> str:
    """The threads' stacks of a hung process, for the report: its own Python stacks on
    its stderr (SIGUSR1, the nodes' faulthandler) and py-spy's native ones if installed."""
    os.kill(pid, signal.SIGUSR1)
    spy = shutil.which("py-spy")
    if spy is None:
        return "(py-spy not installed)"
    done = subprocess.run(
        [spy, "dump", "--native", "--pid", str(pid)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    return done.stdout + done.stderr


@dataclass
class Outcome:
    executable: str
    sequence: str
    spacing: float
    code: int
    stderr: str
    bag: Path | None = None

    @property
    def clean(self) -> bool:
        return self.code == 0 and "Traceback" not in self.stderr


#: Held from a child's start until it has logged its first line (its node, and so its
#: DDS participant, exists): Fast DDS participants created at the same instant on one
#: host can miss each other for good (a recorder then never discovers its topics).
_STARTING = threading.Lock()


def _start(argv: Sequence[str]) -> Child:
    with _STARTING:
        child = Child(argv)
        child.wait_for("", timeout=60.0)  # its first line, or its end
    return child


def _run(
    name: str,
    argv: Sequence[str],
    ready: str,
    sequence: str,
    spacing: float,
    bag: Path | None = None,
) -> Outcome:
    child = Child(argv) if sequence == "while_starting" else _start(argv)
    try:
        up = child.wait_catching() if sequence == "while_starting" else child.wait_for(ready)
        if not up:  # no signal was sent: say so, with what the child logged
            stacks = _stacks(child.proc.pid) if child.proc.poll() is None else ""
            child.proc.kill()
            child.finish()
            text = f"not ready ({ready!r} never logged):\n{child.stderr}{stacks}"
            return Outcome(name, sequence, spacing, -999, text, bag)
        child.signal_group(signal.SIGINT)
        time.sleep(spacing)  # the spacing under test, not a wait for something
        child.signal(signal.SIGTERM if sequence == "sigint_sigterm" else signal.SIGINT)
        if sequence == "third_while_closing" and child.wait_for("closing the bag", 20.0):
            child.signal(signal.SIGTERM)
        code = child.finish()
    finally:
        if child.proc.poll() is None:
            child.proc.kill()
            child.proc.wait()
    return Outcome(name, sequence, spacing, code, child.stderr, bag)


def _in_parallel(jobs: list[Callable[[], Outcome]]) -> list[Outcome]:
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        return list(pool.map(lambda job: job(), jobs))


def _check(outcomes: list[Outcome]) -> dict[str, str]:
    """``{sequence: "clean/total"}``; fails naming every unclean run."""
    tally: dict[str, list[int]] = {}
    bad = []
    for o in outcomes:
        counts = tally.setdefault(o.sequence, [0, 0])
        counts[1] += 1
        counts[0] += o.clean
        if not o.clean:
            bad.append(f"{o.sequence} at {1e3 * o.spacing:.0f} ms: exit {o.code}\n{o.stderr}")
    summary = {seq: f"{c}/{n}" for seq, (c, n) in tally.items()}
    # A stall past close() is ended by nodes/_teardown.py (exit 0, its stacks printed):
    # clean for launch, but counted here so that a run shows how often it happens.
    stalled = sum("Timeout (" in o.stderr for o in outcomes)
    print(f"{outcomes[0].executable}: clean runs {summary}; stalls ended by the bound {stalled}")
    assert not bad, f"{len(bad)} unclean run(s):\n" + "\n".join(bad[:3])
    return summary


def _spacings(rng: random.Random) -> list[float]:
    return [rng.uniform(0.0, MAX_SPACING) for _ in range(REPETITIONS)]


@pytest.fixture(scope="module")
def publisher() -> Iterator[Child]:
    """A dynamics process publishing the suite's topics in NAMESPACE for the recorder
    and the estimator (started once for the module, ended with the same signals)."""
    child = Child(
        [executable("dynamics"), "--ros-args", "-r", f"__ns:={NAMESPACE}", "-r", "__node:=source"]
    )
    try:
        assert child.wait_for("model,"), child.stderr
        yield child
    finally:
        child.signal_group(signal.SIGINT)
        child.signal(signal.SIGINT)
        assert child.finish() == 0, child.stderr
        assert "Traceback" not in child.stderr


@pytest.mark.slow
def test_dynamics_survives_launch_signals() -> None:
    rng = random.Random(11)
    argv = [executable("dynamics"), "--ros-args", "-r", "__ns:=/shutdown_dynamics"]
    jobs = [
        (lambda seq=seq, s=s: _run("dynamics", argv, "model,", seq, s))
        for seq in SEQUENCES
        for s in _spacings(rng)
    ]
    _check(_in_parallel(jobs))


@pytest.mark.slow
def test_estimator_survives_launch_signals(publisher: Child) -> None:
    rng = random.Random(12)
    argv = [executable("estimator"), "--ros-args", "-r", f"__ns:={NAMESPACE}"]
    jobs = [
        (lambda seq=seq, s=s: _run("estimator", argv, "input damper_state", seq, s))
        for seq in SEQUENCES
        for s in _spacings(rng)
    ]
    _check(_in_parallel(jobs))


@pytest.mark.slow
def test_player_survives_launch_signals(fixtures_dir: Path) -> None:
    rng = random.Random(13)
    bag = fixtures_dir / "talker"
    argv = [
        executable("player"),
        "--ros-args",
        "-r",
        "__ns:=/shutdown_player",
        "-p",
        f"bag:={bag}",
        "-p",
        "loop:=true",
        "-p",
        "topics:=[/topic]",
        "-p",
        "remap:=['/topic:=/shutdown_player/topic']",
    ]
    jobs = [
        (lambda seq=seq, s=s: _run("player", argv, "playing", seq, s))
        for seq in SEQUENCES
        for s in _spacings(rng)
    ]
    _check(_in_parallel(jobs))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "ready"), [("damper", "coupling"), ("host", "waiting for the damper")]
)
def test_later_nodes_survive_launch_signals(name: str, ready: str) -> None:
    # The co-simulation nodes run through the same run_node: they get the same shutdown.
    rng = random.Random(name)
    argv = [executable(name), "--ros-args", "-r", f"__ns:=/shutdown_{name}"]
    jobs = [(lambda s=s: _run(name, argv, ready, "sigint_sigint", s)) for s in _spacings(rng)]
    _check(_in_parallel(jobs))


@pytest.mark.slow
def test_recorder_survives_launch_signals_with_its_bag_complete(
    publisher: Child, tmp_path: Path
) -> None:
    rng = random.Random(14)

    def job(sequence: str, spacing: float, k: int) -> Outcome:
        bag = tmp_path / f"{sequence}_{k}"
        argv = [
            executable("recorder"),
            "--ros-args",
            "-r",
            f"__ns:={NAMESPACE}",
            "-r",
            f"__node:=recorder_{k}",
            "-p",
            f"output:={bag}",
        ]
        # "run info stored": the latched prediction is in the bag, so it holds data.
        return _run("recorder", argv, "run info stored", sequence, spacing, bag)

    jobs = [
        (lambda seq=seq, s=s, k=k: job(seq, s, k))
        for seq in (*SEQUENCES, "third_while_closing")
        for k, s in enumerate(_spacings(rng))
    ]
    outcomes = _in_parallel(jobs)
    _check(outcomes)
    during_close = 0
    for o in outcomes:
        assert o.bag is not None
        match = WRITTEN.search(o.stderr)
        assert match and "bag complete" in o.stderr, o.stderr
        info = bag_info(o.bag, verify=True)  # decompresses every chunk, checks its CRC
        assert info.bag_state == "complete" and not info.truncated and not info.losses
        assert info.message_count == int(match.group(2)) > 0, (info.message_count, o.stderr)
        during_close += "while closing" in o.stderr
    # The third signal is sent once the recorder says it is closing. The node names
    # the signals it received during shutdown, which shows where they landed: one that
    # comes after it has finished is not received at all, so only some runs can show
    # it, but a recorder that closes in milliseconds still gets it in most of them.
    third = [o for o in outcomes if o.sequence == "third_while_closing"]
    landed = sum("SIGTERM while closing" in o.stderr for o in third)
    print(
        f"recorder: a signal arrived while closing the bag in {during_close} of "
        f"{len(outcomes)} runs; the third one in {landed} of {len(third)}"
    )
    assert landed > 0


@pytest.mark.slow
def test_shutdown_benchmark_measures_a_complete_bag(tmp_path: Path) -> None:
    # benchmarks/bench_shutdown.py times the recorder's exit after launch's Ctrl-C;
    # its figures mean something only if the bag it closes holds all that was sent.
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_shutdown.py"
    spec = importlib.util.spec_from_file_location("bench_shutdown", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    result = bench.measure(2.0, tmp_path)
    assert result["bag_complete"]
    assert result["messages_in_bag"] == result["messages_published"] == 20
    assert result["bag_megabytes"] >= 2.0  # incompressible payloads: the size is real
    assert 0 < result["close_seconds"] < result["shutdown_seconds"]


STARTING_REPETITIONS = 5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dynamics", "estimator", "recorder", "player", "damper", "host"])
def test_signals_while_starting_end_it_cleanly(name: str, tmp_path: Path) -> None:
    rng = random.Random(name)

    def job(spacing: float, k: int) -> Outcome:
        argv = [executable(name), "--ros-args", "-r", f"__ns:=/shutdown_starting_{name}"]
        argv += ["-p", f"output:={tmp_path / str(k)}", "-p", f"bag:={tmp_path}"]
        return _run(name, argv, "", "while_starting", spacing)

    spacings = [rng.uniform(0.0, MAX_SPACING) for _ in range(STARTING_REPETITIONS)]
    outcomes = _in_parallel([(lambda s=s, k=k: job(s, k)) for k, s in enumerate(spacings)])
    _check(outcomes)
    for o in outcomes:
        assert "stopped by SIGINT while starting" in o.stderr, o.stderr
    assert not any(tmp_path.iterdir())  # stopped before it started: no bag written


def test_sigusr1_prints_the_stacks_and_the_node_goes_on() -> None:
    # What the report of a node that does not end relies on (Child.finish).
    child = Child([executable("dynamics"), "--ros-args", "-r", "__ns:=/shutdown_stacks"])
    try:
        assert child.wait_for("model,"), child.stderr
        child.signal(signal.SIGUSR1)
        # faulthandler's dump: a header, then the main thread's frames, line by line.
        assert child.wait_for("in run_node"), child.stderr
        assert "(most recent call first)" in child.stderr, child.stderr
        assert child.proc.poll() is None, child.stderr
        child.signal_group(signal.SIGINT)
        assert child.finish() == 0, child.stderr
    finally:
        if child.proc.poll() is None:
            child.proc.kill()
            child.proc.wait()
