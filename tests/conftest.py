"""Shared test set-up.

ROS 2 isolation: every test session gets its own ROS_DOMAIN_ID and keeps DDS
discovery on this host, so parallel runs (and other sessions on the machine) never
see each other's topics. It must be set before rclpy is initialised.

Signals: a shell script that starts the suite in the background (``.ci/run ... &``)
hands it SIGINT ignored, and every process a test starts would inherit that, so a
test that sends SIGINT to a command (as Ctrl-C would) would find it deaf. The test
session therefore takes SIGINT back to Python's default before anything starts.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
FIXTURES = REPO_ROOT.parent / "shared" / "fixtures" / "rosbag2"


def _domain_id() -> int:
    """This test process's ROS domain: ids 1..50 (the demo uses 51..100) keep the DDS
    ports inside the range Linux leaves free of ephemeral ports. Under pytest-xdist
    each worker takes its own slice of that range, chosen by the controller's pid, so
    that workers of one session never share a domain and two sessions rarely do."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if not worker.startswith("gw"):
        return 1 + os.getpid() % 50
    count = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    slots = max(1, 50 // count)
    return 1 + (int(worker[2:]) % count) * slots + os.getppid() % slots


if "NUTATION_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["NUTATION_TEST_DOMAIN_ID"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(_domain_id())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)

if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)  # children get SIG_DFL

# Tests import the package from the source tree when the workspace is not sourced.
_src = REPO_ROOT / "ros_ws" / "src" / "nutation_sim"
if str(_src) not in sys.path:
    try:
        import nutation_sim  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(_src))
# The studies (studies/, beside the package) import as ``studies.<name>``.
if str(REPO_ROOT) not in sys.path:
    sys.path.append(str(REPO_ROOT))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    if not FIXTURES.is_dir():
        message = f"rosbag2 fixtures not found at {FIXTURES}"
        if in_ci():
            # On a stranger's clone the fixtures may be absent; in CI they must be there.
            pytest.fail(f"{message} (CI={os.environ.get('CI')}: the fixtures are required in CI)")
        pytest.skip(message)
    return FIXTURES


def in_ci() -> bool:
    """True when running under CI (CI set to anything but empty, 0 or false)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``), every ROS test runs on one worker,
    one at a time as in a serial run: they start node processes and time them on the
    graph, so two of them at once would compete for the machine's two cores. The
    ROS-free tests share the other worker."""
    for item in items:
        if item.get_closest_marker("ros") is not None:
            item.add_marker(pytest.mark.xdist_group("ros"))


@pytest.fixture(scope="session")
def demo_run(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """One run of ``nutation-sim demo --duration 8`` (the nodes as processes, a bag,
    the comparison) shared by the tests that read its output: (its --out directory,
    the finished process)."""
    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")
    out = tmp_path_factory.mktemp("demo_run") / "demo"
    proc = subprocess.run(
        [sys.executable, "-m", "nutation_sim", "demo", "--out", str(out), "--duration", "8"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    return out, proc
