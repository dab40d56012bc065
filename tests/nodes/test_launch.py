"""Every launch file under the real ``ros2 launch``: up, seen by ``ros2 topic``, and
ended by Ctrl-C with every node finished cleanly.

``ros2 launch nutation_sim <file>`` (Python and XML: ``suite``, ``dynamics``,
``cosim``) runs with upstream ros2cli and launch, installed offline by ``make
ros2-tools`` from the bundle in ``../shared/vendor/ros2-tools`` (they are not on
PyPI), in a process group of its own, as a terminal runs it. Two sequences:

* ``running``: once every node has logged its ready line, ``ros2 topic list``,
  ``ros2 topic echo --once`` and ``ros2 topic hz`` (no daemon, a discovery time
  long enough for a loaded 2-core machine) see the launch's topics with finite
  values at the expected rate; then the group gets SIGINT (a terminal's Ctrl-C),
  and launch sends its own SIGINT to each node;
* ``starting``: SIGINT to the group as soon as every process has its entry point's
  signal handlers in (``/proc/<pid>/status``), while it is still importing.

Either way every process must finish cleanly ("process has finished cleanly", not
"process has died"), ``ros2 launch`` exit with 0, nothing print a traceback, and a
recorder's bag be complete and hold exactly the messages the recorder logged that it
wrote (``starting``: no bag at all). Without the tools the tests skip with the
reason; under CI, with the bundle present, they fail instead.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from ros2_tools import (
    SPIN_TIME,
    WRITTEN,
    Ros2Process,
    finished_cleanly,
    process_ready,
    ros2,
    sigterm_caught,
    started_processes,
    wait_until,
)

from nutation_sim.bag import bag_info

#: Runs of the suite's launch files that only start and stop it (besides the one
#: that queries it): the Ctrl-C path is timing-dependent, so it runs more than once.
SUITE_REPETITIONS = 1


@dataclass(frozen=True)
class Case:
    """One launch file's expectations. Topic names are relative to the namespace
    unless absolute; ``{bag}`` in an argument is the run's bag path."""

    stem: str
    arguments: tuple[str, ...]
    processes: tuple[str, ...]  # executables launch starts, sorted
    topics: tuple[str, ...]  # published while it runs
    echo: str  # topic for ``ros2 topic echo --once``
    echo_field: str  # a field of that message that must be there
    hz: str  # topic for ``ros2 topic hz``
    rate: tuple[float, float]  # expected rate of ``hz`` [Hz]
    up: tuple[str, ...] = ()  # lines that must be logged, beyond each node's ready line

    @property
    def records(self) -> bool:
        return "recorder" in self.processes


CASES = {
    "suite": Case(
        "suite",
        ("record:=true", "bag:={bag}"),
        ("dynamics", "estimator", "recorder"),
        ("damper_state", "imu", "decay_prediction", "decay_estimate", "/clock"),
        "decay_estimate",
        "t_hat_lower",
        "damper_state",
        (50.0, 200.0),  # publish_rate 100 Hz at time_scale 1
        ("run info stored",),
    ),
    "dynamics": Case(
        "dynamics",
        (),
        ("dynamics",),
        ("damper_state", "imu", "decay_prediction", "external_torque"),
        "damper_state",
        "nutation_angle",
        "imu",
        (50.0, 200.0),
    ),
    "cosim": Case(
        "cosim",
        # duration 0 (written as an integer: the launch file makes it the host's
        # float parameter): the lockstep runs until Ctrl-C.
        ("host:=builtin", "record:=true", "bag:={bag}", "duration:=0"),
        ("damper", "host", "recorder"),
        ("body_motion", "damper_wrench", "slider_state", "imu", "decay_prediction", "/clock"),
        "slider_state",
        "position",
        "body_motion",
        (1.0, 1e6),  # as fast as the two processes answer each other
        ("lockstep starts", "run info stored"),
    ),
}
FORMATS = ("py", "xml")


def _full(namespace: str, topic: str) -> str:
    return topic if topic.startswith("/") else f"{namespace}/{topic}"


def _start(case: Case, fmt: str, namespace: str, bag: Path, env: dict[str, str]) -> Ros2Process:
    launch_file = f"{case.stem}.launch.{fmt}"
    assert (Path(get_package_share_directory("nutation_sim")) / "launch" / launch_file).is_file()
    arguments = [a.format(bag=bag) for a in case.arguments]
    argv = ["ros2", "launch", "nutation_sim", launch_file, f"namespace:={namespace}", *arguments]
    return Ros2Process(argv, env)


def _all_started(case: Case) -> Callable[[str], bool]:
    def check(output: str) -> bool:
        names = sorted(label.rsplit("-", 1)[0] for label in started_processes(output))
        return names == list(case.processes) or "process has died" in output

    return check


def _all_up(case: Case) -> Callable[[str], bool]:
    def check(output: str) -> bool:
        labels = started_processes(output)
        if "process has died" in output:
            return True  # the checks after say what went wrong
        return (
            len(labels) == len(case.processes)
            and all(process_ready(output, label) for label in labels)
            and all(marker in output for marker in case.up)
        )

    return check


def _finite_numbers(value: Any) -> Iterator[float]:
    if isinstance(value, dict):
        for item in value.values():
            yield from _finite_numbers(item)
    elif isinstance(value, list):
        for item in value:
            yield from _finite_numbers(item)
    elif isinstance(value, float):
        yield value


def _query_topics(case: Case, namespace: str, env: dict[str, str]) -> dict[str, Any]:
    """``ros2 topic list``, ``echo --once`` and ``hz`` at once on the running launch;
    returns what each found (the rate [Hz], the echoed message)."""
    found: dict[str, Any] = {}
    errors: list[str] = []

    def topic_list() -> None:
        wanted = {_full(namespace, t) for t in case.topics}

        def listed() -> bool:
            done = ros2(env, "topic", "list", "--no-daemon", "--spin-time", SPIN_TIME)
            found["list"] = set(done.stdout.split())
            return done.returncode == 0 and wanted <= found["list"]

        wait_until(listed, 60.0, f"ros2 topic list shows {sorted(wanted)}")

    def echo() -> None:
        topic = _full(namespace, case.echo)
        argv = ["topic", "echo", "--once", "--no-daemon", "--spin-time", SPIN_TIME]
        done = ros2(env, *argv, "--timeout", "60", topic, timeout=90.0)
        assert done.returncode == 0, done.stdout + done.stderr
        found["echo"] = yaml.safe_load(done.stdout.split("\n---", 1)[0])

    def hz() -> None:
        topic = _full(namespace, case.hz)
        argv = ["ros2", "topic", "hz", "--spin-time", SPIN_TIME, "--window", "100", topic]
        with Ros2Process(argv, env) as proc:
            rate = re.compile(r"average rate: ([0-9.]+)")
            assert proc.wait_for(lambda out: len(rate.findall(out)) >= 2, 60.0), proc.output
            found["hz"] = float(rate.findall(proc.output)[-1])
            assert proc.interrupt(30.0) == 0, proc.output

    def guarded(job: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                job()
            except BaseException as exc:  # reported by the test's thread
                errors.append(f"{job.__name__}: {exc}")

        return run

    threads = [threading.Thread(target=guarded(job)) for job in (topic_list, echo, hz)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors, "\n".join(errors)
    return found


def _check_topics(case: Case, found: dict[str, Any]) -> None:
    message = found["echo"]
    assert isinstance(message, dict) and case.echo_field in message, message
    numbers = list(_finite_numbers(message))
    assert numbers and all(math.isfinite(x) for x in numbers), message
    low, high = case.rate
    assert low < found["hz"] < high, (case.hz, found["hz"])


def _check_ended(case: Case, code: int, output: str, bag: Path, sequence: str) -> None:
    assert "Traceback" not in output, output
    assert "process has died" not in output, output
    assert finished_cleanly(output) == list(case.processes), output
    assert code == 0, output
    if sequence == "starting":
        # Each one stopped while importing: no node was created, no bag opened.
        assert output.count("stopped by SIGINT while starting") == len(case.processes), output
        assert not bag.exists(), output
    elif case.records:
        written = WRITTEN.search(output)
        assert written, output
        info = bag_info(bag, verify=True)  # decompresses every chunk, checks its CRC
        assert info.bag_state == "complete" and not info.truncated and not info.losses
        assert info.message_count == int(written.group(2)) > 0, (info.message_count, output)


def _run(case: Case, fmt: str, sequence: str, run: str, env: dict[str, str], tmp: Path) -> str:
    """One launch, stopped by Ctrl-C at the sequence's moment; returns its output."""
    namespace = f"/launch_{case.stem}_{fmt}_{sequence}_{run}"
    bag = tmp / "bag"
    with _start(case, fmt, namespace, bag, env) as launch:
        if sequence == "starting":
            assert launch.wait_for(_all_started(case), 60.0), launch.output
            pids = started_processes(launch.output).values()
            wait_until(lambda: all(sigterm_caught(pid) for pid in pids), 30.0, "handlers in")
            assert not any(
                process_ready(launch.output, label) for label in started_processes(launch.output)
            ), f"a node was up before its Ctrl-C during start-up:\n{launch.output}"
        else:
            assert launch.wait_for(_all_up(case), 120.0), launch.output
            assert "process has died" not in launch.output, launch.output
            if run == "0":
                _check_topics(case, _query_topics(case, namespace, env))
        code = launch.interrupt(60.0)
        output = launch.output
    _check_ended(case, code, output, bag, sequence)
    return output


RUNS = (
    [
        pytest.param(stem, fmt, "running", "0", id=f"{stem}.{fmt}-running")
        for stem in CASES
        for fmt in FORMATS
    ]
    + [
        pytest.param("suite", fmt, "running", str(k), id=f"suite.{fmt}-running-again{k}")
        for fmt in FORMATS
        for k in range(1, 1 + SUITE_REPETITIONS)
    ]
    + [
        pytest.param(stem, fmt, "starting", "0", id=f"{stem}.{fmt}-starting")
        for stem in CASES
        for fmt in FORMATS
    ]
)


@pytest.mark.slow
@pytest.mark.parametrize(("stem", "fmt", "sequence", "run"), RUNS)
def test_ctrl_c_under_launch_ends_every_node_cleanly(
    stem: str, fmt: str, sequence: str, run: str, ros2_tools: dict[str, str], tmp_path: Path
) -> None:
    output = _run(CASES[stem], fmt, sequence, run, ros2_tools, tmp_path)
    print(f"{stem}.launch.{fmt} {sequence}: {len(finished_cleanly(output))} processes clean")


#: Launch files driven by another test: the fleet (tests/nodes/test_fleet.py, under
#: ``ros2 launch`` too) and the per-vehicle file it includes.
ELSEWHERE = {"fleet", "fleet_vehicle"}


def test_every_launch_file_is_driven_here_or_by_the_fleet_test() -> None:
    launch_dir = Path(__file__).resolve().parents[2] / "ros_ws/src/nutation_sim/launch"
    stems = {path.name.split(".launch.", 1)[0] for path in launch_dir.glob("*.launch.*")}
    assert stems - ELSEWHERE == set(CASES), sorted(stems)
    for stem in CASES:
        assert {f"{stem}.launch.{fmt}" for fmt in FORMATS} <= {p.name for p in launch_dir.iterdir()}
