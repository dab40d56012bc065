"""The recorder benchmarks' bookkeeping: one real recorder trial whose own loss count
must equal the recorder's, the zero-loss rate as a minimum over runs, the count
mismatch that fails the benchmark, and the soak's per-topic check of what was
published against the bag and the recorder's summary."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

HERE = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str) -> ModuleType:
    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    return _load("bench_recorder")


@pytest.fixture(scope="module")
def soak() -> ModuleType:
    return _load("bench_recorder_soak")


def _trial(run: int, rate: float, lost: int, counted: int | None = None) -> dict[str, object]:
    t: dict[str, object] = {"run": run, "rate": rate, "kind": "recorder", "lost": lost}
    t["recorder_counted_lost"] = lost if counted is None else counted
    return t


def test_zero_loss_rate_is_the_minimum_over_runs_and_mismatches_are_named(
    bench: ModuleType,
) -> None:
    trials = []
    for run, losses in enumerate(((0, 0, 3), (0, 5, 9))):
        for rate, lost in zip((1000.0, 4000.0, 10000.0), losses, strict=True):
            trials.append(_trial(run, rate, lost))
            trials.append({**_trial(run, rate, 0), "kind": "bare"})
    trials[-2]["recorder_counted_lost"] = 0  # run 1 at 10 kHz: a loss the recorder missed
    summary = bench._summary(trials, 2)
    assert summary["recorder_zero_loss_rate_per_run"] == [4000.0, 1000.0]
    assert summary["recorder_zero_loss_rate"] == 1000.0
    assert summary["bare_zero_loss_rate"] == 10000.0
    assert summary["count_mismatches"] == [
        {"run": 1, "rate": 10000.0, "lost": 9, "recorder_counted_lost": 0}
    ]


@pytest.mark.ros
@pytest.mark.slow
def test_a_recorder_trial_counts_its_losses_as_the_bench_does(
    bench: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    t = bench.trial("recorder", 1000.0, 0.3, tmp_path, bench.QUEUE_DEPTH)
    assert t["published"] == 300 and t["all_acked"]
    assert t["lost"] == t["published"] - t["written"] == t["recorder_counted_lost"]
    assert t["recorder_unchecked"] == 0  # the publisher started after the match
    assert not (tmp_path / "recorder_1000").exists()  # the bag is removed


def test_soak_checks_every_published_topic_against_bag_and_summary(
    soak: ModuleType, tmp_path: Path
) -> None:
    log = tmp_path / "recorder.log"
    log.write_text(
        "[INFO] [1.0] [soak.recorder]: bag /tmp/b: 9 of 9 received messages written, 1 lost\n"
        "  /soak/damper_state (nutation_msgs/msg/DamperState): received 5, written 5, lost 0 "
        "(sequence gaps 0, ...)\n"
        "  /soak/burst (nutation_msgs/msg/DamperState): received 4, written 4, lost 1 "
        "(sequence gaps 1, ...)\n"
    )
    counted = soak._recorder_counts(log)
    assert counted["/soak/burst"] == {"received": 4, "written": 4, "lost": 1}
    rows = soak._check(
        {"/soak/damper_state": 5, "/soak/burst": 5},
        {"/soak/damper_state": 5, "/soak/burst": 4},
        counted,
    )
    assert rows == [
        {
            "topic": "/soak/burst",
            "published": 5,
            "in_bag": 4,
            "lost": 1,
            "recorder_counted_lost": 1,
        },
        {
            "topic": "/soak/damper_state",
            "published": 5,
            "in_bag": 5,
            "lost": 0,
            "recorder_counted_lost": 0,
        },
    ]
