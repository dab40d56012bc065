"""Every ``ros2 ...`` command line of the README, run as written.

The lines are read from README.md itself, so that the README cannot drift from what
works: every line of a fenced code block that starts with ``ros2 `` (a line ending
in a backslash continues on the next), and every inline code span that is a whole
``ros2`` command (three words or more: ``ros2 launch`` alone names the tool). Each
runs through bash (``$(ros2 pkg prefix ...)`` as in a shell) with the upstream tools
on the path, in a temporary working directory. The only substitutions, explicit in
:data:`SUBSTITUTIONS`: scratch paths under ``/tmp/`` go to the test's own temporary
directory, and the README's placeholders (``FILE``: a parameter file) become real
files.

* ``ros2 launch`` and ``ros2 run`` of a node run until every process they started
  has logged its ready line, then get a terminal's Ctrl-C (SIGINT to the process
  group): every process must finish cleanly, the command exit with 0, nothing print
  a traceback, and a recorder's bag be complete with the count it logged.
* The other commands (``ros2 param``, ``ros2 topic``, ...) run to their end while the
  README's suite launch is up, with a ``ros2`` daemon of this test domain that has
  seen the suite's nodes, and must exit with 0 and print something.
"""

from __future__ import annotations

import re
import shlex
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from ros2_tools import (
    READY,
    REPO,
    WRITTEN,
    Ros2Process,
    finished_cleanly,
    ros2_daemon,
    started_processes,
    wait_for_nodes,
)

from nutation_sim.bag import bag_info
from nutation_sim.config.shipped import shipped_config

sys.path.insert(0, str(REPO / "tests" / "cosim"))
from basilisk_support import require_basilisk  # beside the Basilisk tests

pytestmark = pytest.mark.slow
README = REPO / "README.md"
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
INLINE = re.compile(r"`(ros2 [^`]+)`")
#: (pattern, replacement, why): the test's only changes to a README line.
SUBSTITUTIONS = (
    (r"(?<![\w/])/tmp/", "{tmp}/", "scratch paths go to the test's temporary directory"),
    (r"\bFILE\b", "{params}", "FILE stands for a parameter file: the shipped spin table"),
)


def readme_commands(text: str) -> list[str]:
    """The ``ros2`` command lines of a README: fenced ones first, then inline ones,
    each once, in the order they appear."""
    found: list[str] = []
    for block in FENCE.findall(text):
        joined = re.sub(r"\\\n\s*", " ", block)
        found += [line.strip() for line in joined.splitlines() if line.strip().startswith("ros2 ")]
    for span in INLINE.findall(text):
        command = " ".join(span.split())
        if len(command.split()) >= 3:
            found.append(command)
    return list(dict.fromkeys(found))


COMMANDS = readme_commands(README.read_text(encoding="utf-8"))


def _substituted(command: str, tmp: Path) -> str:
    for pattern, replacement, _why in SUBSTITUTIONS:
        value = replacement.format(tmp=tmp, params=shipped_config())
        command = re.sub(pattern, lambda _m, value=value: value, command)
    return command


def _long_running(command: str) -> bool:
    words = shlex.split(command.split("#", 1)[0]) if "$(" not in command else command.split()
    verb = words[1:2]
    if verb == ["launch"]:
        return True
    if verb == ["run"]:
        return len(words) > 3 and words[3] in READY
    return words[1:3] in (["topic", "hz"], ["topic", "echo"]) and "--once" not in words


def _up(output: str) -> bool:
    """Every process the command started has logged its ready line (``ros2 run``:
    the node's own lines are not prefixed)."""
    labels = started_processes(output)
    if not labels:  # ros2 run: the node's ready line
        return any(marker in output for marker in READY.values())
    for label in labels:
        marker = READY.get(label.rsplit("-", 1)[0], "")
        lines = [line for line in output.splitlines() if line.startswith(f"[{label}] ")]
        if not any(marker in line for line in lines):
            return False
    return True


def _check_ended(command: str, code: int, output: str) -> None:
    assert "Traceback" not in output, output
    assert "process has died" not in output, output
    assert code == 0, f"{command}: exit {code}\n{output}"
    labels = started_processes(output)
    if labels:
        expected = sorted(label.rsplit("-", 1)[0] for label in labels)
        assert finished_cleanly(output) == expected, output
    else:
        assert "stopped by SIGINT" in output, output
    for match in WRITTEN.finditer(output):
        info = bag_info(match.group(1), verify=True)
        assert info.bag_state == "complete" and not info.truncated and not info.losses
        assert info.message_count == int(match.group(2)), (info.message_count, output)


@pytest.fixture(scope="module")
def daemon() -> Iterator[dict[str, str]]:
    with ros2_daemon() as env:
        yield env


def test_the_readme_has_ros2_commands() -> None:
    assert any(c.startswith("ros2 launch nutation_sim suite.launch") for c in COMMANDS), COMMANDS
    assert len(COMMANDS) >= 4, COMMANDS


QUERIES = [c for c in COMMANDS if not _long_running(c)]
SUITE = next(c for c in COMMANDS if c.startswith("ros2 launch nutation_sim suite.launch"))
LONG_RUNNING = [c for c in COMMANDS if _long_running(c)]


def _queries(env: dict[str, str], tmp: Path) -> list[tuple[str, int, str]]:
    """Every query line run to its end: (the line, its exit code, its output)."""
    wait_for_nodes(env, ["/dynamics", "/estimator"])  # the daemon has seen the suite
    results = []
    for command in QUERIES:
        query = _substituted(command, tmp)
        with Ros2Process(["bash", "-c", query], env, cwd=tmp) as run:
            results.append((query, run.finish(90.0), run.output))
    return results


@pytest.mark.parametrize(
    "command",
    LONG_RUNNING,
    ids=[" ".join(c.split()[:4]) + f" #{k}" for k, c in enumerate(LONG_RUNNING)],
)
def test_readme_command_runs_as_written(
    command: str, daemon: dict[str, str], tmp_path: Path
) -> None:
    """A long-running command, up and then Ctrl-C; the README's suite launch also
    serves the query commands while it is up."""
    if "basilisk" in command:
        require_basilisk()
    line = _substituted(command, tmp_path)
    results = []
    with Ros2Process(["bash", "-c", line], daemon, cwd=tmp_path) as run:
        assert run.wait_for(_up, 120.0), f"{line}\n{run.output}"
        assert "process has died" not in run.output, run.output
        if command == SUITE:
            results = _queries(daemon, tmp_path)
        code = run.interrupt(60.0)
        output = run.output
    _check_ended(line, code, output)
    for query, query_code, query_output in results:
        assert query_code == 0, (query, query_output)
        assert "Traceback" not in query_output and query_output.strip(), (query, query_output)
    print(f"README, run as written: {line}" + "".join(f"; while up: {q}" for q, _, _ in results))
