"""``nutation-sim cosim`` end to end (host and damper as processes, a bag, compare),
its bad-input errors, and the launch files' nodes."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")

from _cosim_helpers import cosim_then_compare, run_cli

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_cosim_records_a_bag_that_compare_reads(tmp_path: Path) -> None:
    bag = tmp_path / "cosim1"
    summary, _ = cosim_then_compare(bag, "builtin", momentum_drift=1e-7)
    # The coupling's own t_hat error is 1e-6 here (the fit's dominates, see the helper).
    slider = summary["slider"]
    assert slider["resets"] == 0
    assert 0.0 < slider["y_max"] < 0.025
    info = run_cli("bag", "info", str(bag), "--json", timeout=120.0)
    topics = {t["name"]: t["message_count"] for t in json.loads(info.stdout)["topics"]}
    assert topics["/slider_state"] >= 3000 and topics["/damper_wrench"] >= 3000
    assert topics["/decay_prediction"] >= 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration", "nan"], "--duration"),
        (["--rate", "-5"], "--rate"),
        (["--params", "/nonexistent.yaml"], "not found"),
        (["--body-mass", "0"], "--body-mass"),
        ([], "--out"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str, tmp_path: Path) -> None:
    extra = [] if not argv or argv[0] != "--duration" else ["--out", str(tmp_path / "b")]
    proc = run_cli("cosim", *argv, *extra, timeout=60.0)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_existing_bag_is_refused(tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    proc = run_cli("cosim", "--out", str(tmp_path / "taken"), timeout=60.0)
    assert proc.returncode == 2 and "exists" in proc.stderr


@pytest.mark.parametrize(
    ("exe", "args", "message"),
    [
        ("host", ["-p", "step:=nan"], "step"),
        ("host", ["-p", "inertia.spin:=2.0"], "rigid body"),
        ("damper", ["-p", "rail.direction:=[0.0, 0.0, 0.0]"], "rail.direction"),
        ("damper", ["-p", "coupling:=implicit"], "coupling"),
    ],
)
def test_bad_node_parameters_are_one_line_and_exit_2(
    exe: str, args: list[str], message: str
) -> None:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim" / exe
    proc = subprocess.run(
        [str(path), "--ros-args", *args], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
