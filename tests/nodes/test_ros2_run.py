"""Every console script through the real ``ros2 run nutation_sim <executable>``.

Each node executable is started by upstream ``ros2 run`` (installed by ``make
ros2-tools``) in a process group of its own, as a terminal runs it, and must reach
its ready line; then it gets SIGINT, either to the whole group (a terminal's Ctrl-C:
``ros2 run`` and the node both get it) or to ``ros2 run`` alone (``kill -INT``, or a
launch that started ``ros2 run``: ros2run forwards it to the node). Either way the
node must end cleanly ("stopped by SIGINT"), ``ros2 run`` exit with 0,
nothing print a traceback, and the recorder's bag be complete with what it logged.
``nutation-sim`` goes through ``ros2 run`` too. ``basilisk_host`` runs when Basilisk
is importable; without it, it is left out with the reason printed (a failure with
``NUTATION_BASILISK=required``).
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from ros2_tools import READY, REPO, WRITTEN, Ros2Process, ros2_ok

from nutation_sim.bag import bag_info

sys.path.insert(0, str(REPO / "tests" / "cosim"))
from basilisk_support import require_basilisk  # beside the Basilisk tests

#: How the signal reaches the node: ``group`` is a terminal's Ctrl-C, ``forwarded``
#: goes to ``ros2 run`` alone, which passes it on.
HOW = ("group", "forwarded")
NAMESPACE = "/ros2_run"


def _arguments(name: str, how: str, tmp: Path, fixtures: Path) -> list[str]:
    """The ``--ros-args`` that let ``name`` start on its own (its namespace, a bag)."""
    args = ["--ros-args", "-r", f"__ns:={NAMESPACE}_{name}_{how}"]
    if name == "recorder":
        # Beside the test's own dynamics (NAMESPACE_source), so that it records.
        args = ["--ros-args", "-r", f"__ns:={NAMESPACE}_source", "-r", f"__node:=recorder_{how}"]
        args += ["-p", f"output:={tmp / how}"]
    elif name == "player":
        bag = fixtures / "talker"
        args += ["-p", f"bag:={bag}", "-p", "loop:=true", "-p", "topics:=[/topic]"]
        args += ["-p", f"remap:=['/topic:={NAMESPACE}_player_{how}/topic']"]
    return args


def _start(
    name: str, how: str, env: dict[str, str], tmp: Path, fixtures: Path, ready: str
) -> Ros2Process:
    """``ros2 run nutation_sim NAME``, once it has logged its ready line."""
    argv = ["ros2", "run", "nutation_sim", name, *_arguments(name, how, tmp, fixtures)]
    run = Ros2Process(argv, env)
    if not run.wait_for(lambda out: ready in out, 120.0):
        run.kill()
        raise AssertionError(f"{name}: {ready!r} never logged\n{run.output}")
    return run


def _interrupt(run: Ros2Process, how: str) -> tuple[int, str]:
    """SIGINT as ``how`` says; (the exit code of ``ros2 run``, its output)."""
    if how == "group":
        code = run.interrupt(60.0)
    else:
        os.kill(run.proc.pid, signal.SIGINT)  # ros2 run alone
        code = run.finish(60.0)
    return code, run.output


def _check(code: int, output: str) -> None:
    assert "Traceback" not in output, output
    # "while starting" when the signal came between the ready line, the constructor's
    # last, and the spin loop: the same clean end.
    assert re.search(r"stopped by SIGINT while (running|starting)", output), output
    assert code == 0, output


NODES = ["dynamics", "estimator", "recorder", "player", "damper", "host", "basilisk_host"]
#: The signal's path through ros2run is the same for every executable: the forwarded
#: one goes to these (the recorder, whose bag must come out complete, among them).
FORWARDED = ("dynamics", "recorder")


@pytest.mark.slow
def test_ros2_run_starts_every_node_and_sigint_ends_it_cleanly(
    ros2_tools: dict[str, str], fixtures_dir: Path, tmp_path: Path
) -> None:
    names = list(NODES)
    try:
        require_basilisk()
    except pytest.skip.Exception as exc:
        names.remove("basilisk_host")
        print(f"basilisk_host not run: {exc}")
    ready = dict(READY, recorder="run info stored")  # it has recorded the prediction
    jobs = [(name, "group") for name in names] + [(name, "forwarded") for name in FORWARDED]
    recorders = [job for job in jobs if job[0] == "recorder"]
    others = [job for job in jobs if job[0] != "recorder"]
    runs: dict[tuple[str, str], Ros2Process] = {}

    def start(job: tuple[str, str]) -> Ros2Process:
        return _start(*job, ros2_tools, tmp_path, fixtures_dir, ready[job[0]])

    # What the recorders record: a dynamics of its own, through ros2 run as well. These
    # start one after the other, the rest together once the recorders record (Fast DDS
    # participants created at the same instant can miss each other for good).
    source = ["ros2", "run", "nutation_sim", "dynamics", "--ros-args"]
    source += ["-r", f"__ns:={NAMESPACE}_source", "-r", "__node:=source"]
    with Ros2Process(source, ros2_tools) as publisher:
        assert publisher.wait_for(lambda out: READY["dynamics"] in out, 120.0), publisher.output
        try:
            for job in recorders:
                runs[job] = start(job)
            with ThreadPoolExecutor(max_workers=len(jobs)) as pool:
                runs.update(zip(others, pool.map(start, others), strict=True))
                ended = pool.map(lambda job: _interrupt(runs[job], job[1]), runs)
                outcomes = dict(zip(runs, ended, strict=True))
        finally:
            for run in runs.values():
                run.kill()
        assert publisher.interrupt(60.0) == 0, publisher.output
    for code, output in outcomes.values():
        _check(code, output)
    for job in recorders:
        output = outcomes[job][1]
        written = WRITTEN.search(output)
        assert written, output
        info = bag_info(tmp_path / job[1], verify=True)
        assert info.bag_state == "complete" and not info.truncated and not info.losses
        assert info.message_count == int(written.group(2)) > 0
    tally = {how: sum(1 for job in outcomes if job[1] == how) for how in HOW}
    print(f"ros2 run, clean runs by SIGINT: {tally} of {len(jobs)} ({len(names)} executables)")


def test_ros2_run_nutation_sim_predict(ros2_tools: dict[str, str]) -> None:
    argv = ["run", "nutation_sim", "nutation-sim", "predict", "--json"]
    argv += ["--spin-rate", "18.85", "--inertia-ratio", "1.5", "--mass-ratio", "1.35e-2"]
    argv += ["--frequency-ratio", "1.1", "--damping-ratio", "0.5"]
    answer = json.loads(ros2_ok(ros2_tools, *argv))
    # The README's example case (the paper's spin table): t_hat = 5.11 s.
    assert answer["regime"] == "decay" and answer["t_hat"] == pytest.approx(5.111, abs=1e-3)
