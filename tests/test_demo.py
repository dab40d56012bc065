"""The README's main job, end to end: the suite as processes, a bag, the comparison."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_demo_runs_the_suite_records_and_compares(
    demo_run: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    out, proc = demo_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    comparison = json.loads((out / "comparison.json").read_text())
    # The batch fit of the recorded bag against the exact roots of the quartic.
    assert comparison["analytic"]["model"] == "paper"
    assert abs(comparison["relative_error"]) < 0.01
    online = json.loads((out / "online_estimate.json").read_text())["online_estimate"]
    assert online["t_hat"] is not None
    assert abs(online["relative_error"]) < 0.05
    imu = json.loads((out / "comparison_imu.json").read_text())
    lo, hi = imu["measured"]["t_hat_interval"]
    assert lo <= comparison["analytic"]["t_hat"] <= hi
    assert (out / "report.md").stat().st_size > 0
    for name in ("rates", "slider", "spin_axis"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    info = subprocess.run(
        [sys.executable, "-m", "nutation_sim", "bag", "info", str(out / "bag"), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert info.returncode == 0, info.stderr
    topics = {t["name"]: t["message_count"] for t in json.loads(info.stdout)["topics"]}
    assert topics["/decay_prediction"] >= 1
    assert topics["/decay_estimate"] >= 1
    # The whole run is in the bag, without a gap: every 5 ms state from t = 0 to
    # past the end (8 s).
    from nutation_sim.suite import read_body_rates

    t, _, _, _ = read_body_rates(out / "bag", "/damper_state")
    assert t[0] == pytest.approx(0.005, abs=1e-9)
    assert t[-1] >= 8.0
    assert np.allclose(np.diff(t), 0.005, atol=1e-6), "states missing from the bag"
