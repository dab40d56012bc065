"""The suite as upstream ros2cli sees it: ``ros2 interface show`` for every message and
service, ``ros2 pkg executables`` for every executable (no ROS graph needed)."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest
from ros2_tools import REPO

MSGS = REPO / "ros_ws" / "src" / "nutation_msgs"
INTERFACES = sorted(
    f"nutation_msgs/{path.parent.name}/{path.stem}"
    for path in (*MSGS.glob("msg/*.msg"), *MSGS.glob("srv/*.srv"))
)


def _ros2(env: dict[str, str], *args: str) -> str:
    done = subprocess.run(
        ["ros2", *args], capture_output=True, text=True, env=env, timeout=60, check=False
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    return done.stdout


def _fields(definition: str) -> list[str]:
    """The field and constant lines of a .msg/.srv text, comments and blanks dropped."""
    lines = (line.split("#", 1)[0].strip() for line in definition.splitlines())
    return [re.sub(r"\s+", " ", line) for line in lines if line and line != "---"]


def test_there_are_interfaces_to_show() -> None:
    assert len(INTERFACES) >= 9, INTERFACES


@pytest.mark.parametrize("name", INTERFACES)
def test_interface_show_gives_every_field(name: str, ros2_tools: dict[str, str]) -> None:
    shown = _ros2(ros2_tools, "interface", "show", name)
    source = (MSGS / name.split("/", 1)[1]).with_suffix("." + name.split("/")[1])
    top_level = [re.sub(r"\s+", " ", line.split("#", 1)[0].strip()) for line in shown.splitlines()]
    for field in _fields(source.read_text(encoding="utf-8")):
        assert field in top_level, (field, shown)
    if name.split("/")[1] == "srv":
        assert "---" in shown.splitlines()


def _console_scripts() -> set[str]:
    tree = ast.parse((REPO / "ros_ws" / "src" / "nutation_sim" / "setup.py").read_text())
    scripts = next(
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and node.value == "console_scripts"
    )
    assert scripts is not None
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and " = " in node.value:
            found.add(node.value.split(" = ", 1)[0])
    return found


def test_pkg_executables_lists_every_console_script(ros2_tools: dict[str, str]) -> None:
    listed = {
        line.split()[1]
        for line in _ros2(ros2_tools, "pkg", "executables", "nutation_sim").splitlines()
        if line.startswith("nutation_sim ")
    }
    assert listed == _console_scripts()
    assert {"dynamics", "estimator", "recorder", "player", "damper", "host"} <= listed


def test_the_launch_files_are_installed_where_ros2_launch_looks(
    ros2_tools: dict[str, str],
) -> None:
    prefix = _ros2(ros2_tools, "pkg", "prefix", "nutation_sim").strip()
    share = Path(prefix) / "share" / "nutation_sim" / "launch"
    expected = {p.name for p in (REPO / "ros_ws/src/nutation_sim/launch").iterdir()}
    assert expected and expected <= {p.name for p in share.iterdir()}
