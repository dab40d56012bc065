"""The start-up benchmark's bookkeeping: interleaved rounds, ratios and verdicts, and
the ``-X importtime`` tables (no processes started)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_startup.py"

IMPORTTIME = """\
import time: self [us] | cumulative | imported package
import time:       100 |        100 |   _io
import time:       300 |        300 |     numpy._core
import time:       200 |        500 |   numpy
import time:        50 |        50 |     nutation_sim.errors
import time:        10 |        60 |   nutation_sim
import time:        40 |       600 | nutation_sim.nodes
some other line a module printed
import time:        25 |       625 | nutation_sim.nodes.dynamics
"""


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_startup", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def test_rounds_run_every_path_once_each_in_a_rotated_order(bench: ModuleType) -> None:
    items = bench.paths()
    batches = bench.rounds(items, 4)
    assert len(batches) == 4
    for batch in batches:
        assert sorted(c.name for c in batch) == sorted(c.name for c in items)
    assert len({batch[0].name for batch in batches}) == 4


def test_every_node_and_predict_have_a_baseline_and_target(bench: ModuleType) -> None:
    items = {c.name: c for c in bench.paths()}
    for name in bench.NODES:
        assert items[name].baseline == "rclpy node"
        assert items[name].target == bench.NODE_TARGET
    assert items["predict"].baseline == "import numpy"
    assert items["predict"].target == bench.PREDICT_TARGET
    assert "basilisk_host" not in items


def test_verdicts_pair_each_round_with_its_baseline(bench: ModuleType) -> None:
    items = bench.paths()
    wall = {c.name: [1.0, 2.0, 1.0] for c in items}
    wall["rclpy node"] = [0.5, 1.0, 0.5]  # the second round ran at half speed
    wall["import numpy"] = [0.25, 0.5, 0.25]
    wall["dynamics"] = [0.75, 1.5, 0.75]  # 1.5 x in every round: on the target passes
    wall["estimator"] = [0.76, 1.52, 0.76]
    cpu = {name: [0.1, 0.1, 0.1] for name in wall}
    rows = {r["path"]: r for r in bench.verdicts(items, wall, cpu)}
    assert "ratio" not in rows["rclpy node"]
    assert rows["rclpy node"]["median_ms"] == pytest.approx(500.0)
    assert rows["dynamics"]["ratio"] == pytest.approx(1.5)
    assert rows["dynamics"]["verdict"] == "PASS"
    assert rows["estimator"]["verdict"] == "FAIL"
    assert rows["predict"]["ratio"] == pytest.approx(4.0)
    assert rows["predict"]["cpu_ratio"] == pytest.approx(1.0)
    assert rows["predict"]["median_ms"] == pytest.approx(1000.0)
    assert bench.worst(list(rows.values())) in {"recorder", "player", "damper", "host"}


def test_importtime_tables(bench: ModuleType) -> None:
    rows = bench.parse_importtime(IMPORTTIME)
    assert rows[0] == ("_io", 100, 100, 1)
    assert ("nutation_sim.nodes.dynamics", 25, 625, 0) in rows
    assert len(rows) == 7
    assert bench.total_us(rows) == 1225
    top = bench.top_cumulative(rows, "nutation_sim.nodes.dynamics")
    # the module itself and its parent packages are left out
    assert [name for name, _, _ in top] == ["numpy", "numpy._core", "_io", "nutation_sim.errors"]
    assert top[0][1] == pytest.approx(0.5)
    packages = dict(bench.by_package(rows))
    assert packages["numpy"] == pytest.approx(0.5)
    assert packages["nutation_sim"] == pytest.approx(0.125)
