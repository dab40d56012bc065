"""The suite under the real ``ros2 launch``: Ctrl-C ends every node cleanly.

``ros2 launch nutation_sim suite.launch.py`` (and ``suite.launch.xml``) runs with
upstream ros2cli and launch, installed offline by ``make ros2-tools`` from the
bundle in ``../shared/vendor/ros2-tools`` (they are not on PyPI), in a process group
of its own. Once every node is up, the group gets SIGINT (what a terminal's Ctrl-C
does); launch then sends its own SIGINT to each node. Every node must finish cleanly
("process has finished cleanly", not "process has died"), nothing may print a
traceback, and the recorder's bag must be complete. Without the tools the tests skip
with the reason; under CI, with the bundle present, they fail instead.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from ros2_tools import TOOLS_ENV

from nutation_sim.bag import bag_info

REPETITIONS = 3
pytestmark = pytest.mark.usefixtures("ros2_tools")

# What each node prints once it is up (the recorder: once its bag holds the run info).
_READY = ("input damper_state", "run info stored", "model,")


def _launch_and_interrupt(launch_file: str, namespace: str, bag: Path) -> tuple[int, str]:
    """``ros2 launch nutation_sim LAUNCH_FILE`` with the suite recording, in a process
    group of its own as a terminal runs it; once every node is up, SIGINT to the group
    (a terminal's Ctrl-C). Returns (ros2 launch's exit code, its output)."""
    argv = ["ros2", "launch", "nutation_sim", launch_file]
    argv += [f"namespace:={namespace}", "record:=true", f"bag:={bag}"]
    proc = subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=TOOLS_ENV,
        start_new_session=True,  # launch and its nodes in one group, as in a terminal
    )
    lines: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            text = "".join(lines)
            if all(marker in text for marker in _READY):
                ready.set()
        ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert ready.wait(90.0), "".join(lines)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C; launch then SIGINTs each node
        code = proc.wait(timeout=60.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    reader.join(timeout=5.0)
    return code, "".join(lines)


@pytest.mark.slow
@pytest.mark.parametrize("repetition", range(REPETITIONS))
@pytest.mark.parametrize("launch_file", ["suite.launch.py", "suite.launch.xml"])
def test_ctrl_c_under_launch_ends_every_node_cleanly(
    launch_file: str, repetition: int, tmp_path: Path
) -> None:
    assert (Path(get_package_share_directory("nutation_sim")) / "launch" / launch_file).is_file()
    bag = tmp_path / "bag"
    code, output = _launch_and_interrupt(launch_file, f"/launch_test_{repetition}", bag)
    assert "Traceback" not in output, output
    assert "process has died" not in output, output
    finished = re.findall(r"\[(\w+)-\d+\]: process has finished cleanly", output)
    assert sorted(finished) == ["dynamics", "estimator", "recorder"], output
    assert code == 0, output
    info = bag_info(bag, verify=True)
    assert info.bag_state == "complete" and not info.truncated and info.message_count > 0
