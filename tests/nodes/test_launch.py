"""The suite under ``launch`` itself: Ctrl-C ends every node cleanly.

The launch file is run through launch's own Python API (``LaunchService`` with the
installed ``suite.launch.py``, and ``suite.launch.xml`` where the XML front end is
there) in a child process of its own process group, as ``ros2 launch`` would run it.
Once every node is up, the group gets SIGINT (what a terminal's Ctrl-C does); launch
then forwards its own SIGINT to each node. Every node must finish cleanly ("process
has finished cleanly", not "process has died"), nothing may print a traceback, and
the recorder's bag must be complete.

launch and launch_ros come with a ROS 2 installation (or a source build); they are
not on PyPI (``pip download launch`` fetches an unrelated Flowdas package without
``LaunchService``, and there is no ``launch_ros`` at all; Debian's ``apt-cache search
python3-launch`` has only launchpadlib). Without them the test is skipped with that
reason; the launch files' structure is checked without launch in test_executables.py.
"""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory

from nutation_sim.bag import bag_info

REPETITIONS = 3


def _launch_missing() -> str | None:
    """Why launch's Python API cannot be used here, or None."""
    not_on_pypi = "launch and launch_ros are not on PyPI; they come with a ROS 2 installation"
    try:
        import launch
    except ImportError:
        return f"launch is not importable ({not_on_pypi})"
    if not hasattr(launch, "LaunchService"):
        where = launch.__file__ or f"a namespace package in {list(launch.__path__)}"
        return f"`import launch` finds {where}, not ROS 2's launch ({not_on_pypi})"
    if importlib.util.find_spec("launch_ros") is None:
        return f"launch_ros is not importable ({not_on_pypi})"
    return None


MISSING = _launch_missing()
pytestmark = pytest.mark.skipif(MISSING is not None, reason=MISSING or "")

_RUNNER = textwrap.dedent(
    """
    import sys
    from launch import LaunchDescription, LaunchService
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import AnyLaunchDescriptionSource

    path, namespace, bag = sys.argv[1:4]
    service = LaunchService(argv=[])
    arguments = {"namespace": namespace, "record": "true", "bag": bag}
    include = IncludeLaunchDescription(
        AnyLaunchDescriptionSource(path), launch_arguments=arguments.items()
    )
    service.include_launch_description(LaunchDescription([include]))
    sys.exit(service.run())
    """
)
# What each node prints once it is up (the recorder: once its bag holds the run info).
_READY = ("input damper_state", "run info stored", "model,")


def _launch_and_interrupt(path: Path, namespace: str, bag: Path) -> tuple[int, str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", _RUNNER, str(path), namespace, str(bag)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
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


def _launch_files() -> list[str]:
    files = ["suite.launch.py"]
    if importlib.util.find_spec("launch_xml") is not None:
        files.append("suite.launch.xml")
    return files


@pytest.mark.slow
@pytest.mark.parametrize("repetition", range(REPETITIONS))
@pytest.mark.parametrize("launch_file", _launch_files())
def test_ctrl_c_under_launch_ends_every_node_cleanly(
    launch_file: str, repetition: int, tmp_path: Path
) -> None:
    path = Path(get_package_share_directory("nutation_sim")) / "launch" / launch_file
    bag = tmp_path / "bag"
    code, output = _launch_and_interrupt(path, f"/launch_test_{repetition}", bag)
    assert "Traceback" not in output, output
    assert "process has died" not in output, output
    finished = re.findall(r"\[(\w+)-\d+\]: process has finished cleanly", output)
    assert sorted(finished) == ["dynamics", "estimator", "recorder"], output
    assert code == 0, output
    info = bag_info(bag, verify=True)
    assert info.bag_state == "complete" and not info.truncated and info.message_count > 0
