"""The suite's bags decode completely in Foxglove's own stack (npm: @mcap/core,
@mcap/support, @foxglove/rosmsg with ros2: true, @foxglove/rosmsg2-serialization),
for each kind of bag the suite writes: `nutation-sim simulate`, the recorder node,
and the demo. Every message is decoded (decoded == written per channel, no bytes
left over) and its values are what was published.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from foxglove_stack import (
    CONFIG,
    Decoded,
    assert_complete,
    assert_same_messages,
    decode,
    foxglove_plain,
    plain,
    write_sim_bag,
)

from nutation_sim.bag import BagReader, read_run_info


def stamp_ns(header: dict[str, Any]) -> int:
    return int(header["stamp"]["sec"]) * 1_000_000_000 + int(header["stamp"]["nanosec"])


def check_suite_values(decoded: Decoded, bag: Path, *, frame_id: str = "body") -> None:
    """Values with a meaning of their own: stamps are the log times, Imu rates are
    the DamperState rates (without noise here), covariances are REP 145's, the
    prediction is the one stored as run info."""
    states = decoded.messages["/damper_state"]
    imus = decoded.messages["/imu"]
    for entry in states + imus:
        message = entry["message"]
        assert stamp_ns(message["header"]) == int(entry["log_time"])
        assert message["header"]["frame_id"] == frame_id
    for state, imu in zip(states, imus, strict=True):
        s, i = state["message"], imu["message"]
        # The ideal gyro samples the truth at its own instants (equal to the state
        # stamps up to rounding), interpolated: equal to the last bits.
        rates = [i["angular_velocity"][k] for k in "xyz"]
        assert rates == pytest.approx([s["p"], s["q"], s["r"]], rel=1e-12, abs=1e-15)
        assert i["orientation"] == s["orientation"]
        assert i["linear_acceleration_covariance"][0] == -1  # not provided (REP 145)
        assert len(i["angular_velocity_covariance"]) == 9
        assert all(math.isfinite(s[k]) for k in ("p", "q", "r", "y", "y_dot"))
    # the coning after the impulse: q and r move, y answers
    assert max(abs(e["message"]["r"]) for e in states) > 0.01
    assert max(abs(e["message"]["y"]) for e in states) > 0.0
    (prediction,) = decoded.messages["/decay_prediction"]
    p = prediction["message"]
    assert len(p["roots_real"]) == len(p["roots_imag"]) == 4
    with BagReader(bag) as reader:
        run = read_run_info(reader)
    assert run is not None and run.prediction is not None
    assert p["t_hat"] == pytest.approx(run.prediction["t_hat"], rel=1e-12)
    assert p["nutation_alpha"] < 0 and p["stable"] is True


def test_simulate_bag_decodes_in_foxglove(node: str, tmp_path: Path) -> None:
    bag = tmp_path / "sim"
    args = ["--params", str(CONFIG / "spin_table.yaml"), "--initial-r", "0"]
    args += ["--impulse", "0.5:0,0,0.12", "--duration", "3", "--out", str(bag), "--json"]
    proc = subprocess.run(
        [sys.executable, "-m", "nutation_sim", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    decoded = decode(bag, node)
    written = assert_complete(decoded, bag)
    assert written == {
        "/damper_state": summary["messages"]["damper_state"],
        "/imu": summary["messages"]["imu"],
        "/decay_prediction": summary["messages"]["decay_prediction"],
    }
    check_suite_values(decoded, bag)
    # the simulated noise-free gyro: the covariance floor the writer states
    imu = decoded.messages["/imu"][0]["message"]
    assert imu["angular_velocity_covariance"][0] == imu["angular_velocity_covariance"][4] > 0
    (prediction,) = decoded.messages["/decay_prediction"]
    assert prediction["message"]["t_hat"] == pytest.approx(summary["t_hat_predicted"], rel=1e-12)
    assert assert_same_messages(decoded, bag) == written


def test_legacy_form_is_what_foxglove_refuses(node: str, tmp_path: Path) -> None:
    """The test can fail: a bag with legacy schemas (``MSG: pkg/msg/Type``) is refused
    by the same stack, with Foxglove's error for a missing definition."""
    from foxglove_stack import LegacyStore

    bag = tmp_path / "legacy"
    write_sim_bag(bag, LegacyStore())
    decoded = decode(bag, node)
    assert not decoded.ok
    assert any(
        "Expected 1 top level type definition for 'std_msgs/Header' but found 0" in e
        for e in decoded.errors
    ), decoded.errors
    assert decoded.decoded_count("/damper_state") == 0


# ------------------------------------------------------------------ recorder
@pytest.mark.ros
def test_recorder_bag_decodes_in_foxglove(node: str, tmp_path: Path) -> None:
    """What a test node publishes, the recorder records and Foxglove decodes: equal
    field by field to the published messages (rclpy's own objects)."""
    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")
    from recorder_run import record_published

    bag = tmp_path / "rec"
    sent = record_published(bag, n=40)
    decoded = decode(bag, node)
    written = assert_complete(decoded, bag)
    assert written == {topic: len(msgs) for topic, msgs in sent.items()}
    for topic, msgs in sent.items():
        got = [foxglove_plain(e["message"]) for e in decoded.messages[topic]]
        assert got == [plain(m) for m in msgs], topic
    # the rates and the slider position, spelled out
    state = decoded.messages["/damper_state"][7]["message"]
    assert (state["p"], state["q"], state["r"], state["y"]) == (18.75, 0.1 * 7, -0.05 * 7, 1e-4 * 7)
    assert stamp_ns(state["header"]) == 7 * 5_000_000 + 1_000_000_000
    imu = decoded.messages["/imu"][3]["message"]
    assert imu["angular_velocity_covariance"] == [2.5e-7, 0, 0, 0, 2.5e-7, 0, 0, 0, 2.5e-7]
    assert imu["orientation_covariance"][0] == -1.0
    prediction = decoded.messages["/decay_prediction"][0]["message"]
    assert prediction["roots_real"] == [-16.0, -3.9, -0.55, -0.55]
    assert prediction["roots_imag"] == [0.0, 0.0, -3.17, 3.17]
    estimate = decoded.messages["/decay_estimate"][-1]["message"]
    assert estimate["method"] == "ekf" and estimate["header"]["frame_id"] == "body"
    assert decoded.messages["/chatter"][5]["message"]["data"] == "nutation 5: ünïcode ✓"
    assert assert_same_messages(decoded, bag) == written


# ------------------------------------------------------------------ demo
@pytest.mark.ros
@pytest.mark.slow
def test_demo_bag_decodes_in_foxglove(
    node: str, demo_run: tuple[Path, subprocess.CompletedProcess[str]]
) -> None:
    out, proc = demo_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    bag = out / "bag"
    decoded = decode(bag, node)
    written = assert_complete(decoded, bag)
    for topic in ("/damper_state", "/imu", "/decay_prediction", "/decay_estimate"):
        assert written[topic] >= 1, topic
    assert written["/damper_state"] >= 8 * 200  # 8 s at 200 Hz
    # the state stamps: every 5 ms of simulation time, none missing (the log time is the
    # recorder's /clock on arrival, not the stamp)
    states = decoded.messages["/damper_state"]
    stamps = [stamp_ns(e["message"]["header"]) for e in states]
    assert [b - a for a, b in itertools.pairwise(stamps)] == [5_000_000] * (len(stamps) - 1)
    # the estimate the demo's own subscriber kept is one of those in the bag, exactly
    seen = json.loads((out / "online_estimate.json").read_text())["online_estimate"]
    keys = ("alpha", "alpha_std", "t_hat", "method", "samples", "status")
    estimates = [e["message"] for e in decoded.messages["/decay_estimate"]]
    assert any(all(e[k] == seen[k] for k in keys) for e in estimates), seen
    imu = decoded.messages["/imu"][-1]["message"]
    sigma2 = imu["angular_velocity_covariance"][0]
    # REP 145 variance of the demo's flight-like gyro (orchestration.demo.DEMO_GYRO): its
    # white noise at 200 Hz, the Gauss-Markov bias's stationary sigma^2 and the
    # quantization's LSB^2 / 12.
    white, bias_instability, lsb = (1e-3 * math.sqrt(200.0)) ** 2, 1.26e-4, 2.18e-4
    assert sigma2 == pytest.approx(white + bias_instability**2 + lsb**2 / 12.0, rel=1e-9)
    assert assert_same_messages(decoded, bag) == written
    # every topic and field the Foxglove layout plots is in this demo bag
    from layout_check import check_paths_in

    assert check_paths_in(decoded.messages) >= 18
