"""Upstream ros2cli and launch for the tests: where ``make ros2-tools`` installs them,
the environment that uses them, and a fixture that skips without them (or fails in CI,
where the bundle is there to install them)."""

from __future__ import annotations

import os
import subprocess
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
    if TOOLS_ENV is not None:
        return TOOLS_ENV
    in_ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    if in_ci and VENDOR.is_dir():
        pytest.fail(f"{MISSING}; CI installs them with `make ros2-tools`")
    pytest.skip(MISSING)
