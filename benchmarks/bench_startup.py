"""Start-up time of the node executables and of ``nutation-sim predict``, in one run.

Every path is timed in a fresh interpreter (wall clock, process start to exit),
``--repeat`` times, the paths interleaved (each round runs every path once, in a
rotated order) so that load on the machine hits them all alike; a ratio is the
median over the rounds of the path's time over its baseline's in the same round:

* ``rclpy node``: ``import rclpy; rclpy.init(); rclpy.create_node(...)`` and a clean
  shutdown, a bare node's start (the baseline of the node imports);
* ``import nutation_sim.nodes.<name>`` for each node executable (basilisk_host is
  left out: it imports Basilisk by design);
* ``import numpy`` (the baseline of the command line);
* ``python -m nutation_sim predict --params config/spin_table.yaml``, end to end.

Targets: every node import at most 1.5 times the bare rclpy node, ``predict`` at
most 4 times ``import numpy``. For the path furthest over (or nearest to) its
target, ``python -X importtime`` names the modules that cost the most: cumulative
time per module and self time summed per top-level package.

    python benchmarks/bench_startup.py [--quick] [--repeat N] [--check] [--out DIR]

The verdicts use the wall times; the CPU times (user + system of each process) are
shown beside them, being less disturbed by other load. Needs the sourced workspace
(``source scripts/env.sh``); writes DIR/startup.json; with ``--check`` exits 1 when a
target is missed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
PARAMS = REPO / "ros_ws" / "src" / "nutation_sim" / "config" / "spin_table.yaml"
#: The node executables of setup.py whose import is timed.
NODES = ("dynamics", "estimator", "recorder", "player", "damper", "host")
NODE_TARGET = 1.5  # node import / bare rclpy node start, at most [1]
PREDICT_TARGET = 4.0  # predict end to end / import numpy, at most [1]
RCLPY_NODE = (
    "import rclpy; rclpy.init(); node = rclpy.create_node('bench_startup'); "
    "node.destroy_node(); rclpy.try_shutdown()"
)
TOP = 15  # rows of each importtime table


@dataclass(frozen=True)
class Command:
    """One timed command: ``name`` in the tables, ``argv`` after the interpreter."""

    name: str
    argv: tuple[str, ...]
    baseline: str | None  # the name of the path this one is compared with
    target: float | None  # the most ``time / baseline`` may be [1]


def paths() -> list[Command]:
    """The baselines, the node imports and predict, in the order they are reported."""
    out = [
        Command("rclpy node", ("-c", RCLPY_NODE), None, None),
        Command("import numpy", ("-c", "import numpy"), None, None),
    ]
    out += [
        Command(name, ("-c", f"import nutation_sim.nodes.{name}"), "rclpy node", NODE_TARGET)
        for name in NODES
    ]
    predict = ("-m", "nutation_sim", "predict", "--params", str(PARAMS))
    out.append(Command("predict", predict, "import numpy", PREDICT_TARGET))
    return out


def time_once(argv: Sequence[str]) -> tuple[float, float]:
    """Wall time of one fresh ``python argv...`` to its exit and the CPU time (user +
    system) it used [s]. The CPU time varies less with the machine's load.

    Raises:
        RuntimeError: the command failed.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, *argv], stdin=subprocess.DEVNULL, capture_output=True, text=True
    )
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited with {proc.returncode}:\n{proc.stderr}")
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return elapsed, cpu


def rounds(items: Sequence[Command], repeat: int) -> list[list[Command]]:
    """``repeat`` rounds, each running every path once, the order rotated by one each
    round so that no path always goes first (after a quiet spell) or last."""
    n = len(items)
    return [[items[(r + i) % n] for i in range(n)] for r in range(repeat)]


def measure(
    items: Sequence[Command], repeat: int
) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """Wall and CPU times of every path [s], ``repeat`` each, interleaved; one
    untimed warm-up run of each first (bytecode caches, page cache)."""
    for item in items:
        time_once(item.argv)
    wall: dict[str, list[float]] = {item.name: [] for item in items}
    cpu: dict[str, list[float]] = {item.name: [] for item in items}
    for batch in rounds(items, repeat):
        for item in batch:
            w, c = time_once(item.argv)
            wall[item.name].append(w)
            cpu[item.name].append(c)
    return wall, cpu


def paired_ratio(times: dict[str, list[float]], name: str, baseline: str) -> float:
    """The median over the rounds of ``name``'s time over its baseline's in the same
    round: load that comes and goes between rounds cancels out of each ratio."""
    return statistics.median(t / b for t, b in zip(times[name], times[baseline], strict=True))


def verdicts(
    items: Sequence[Command], wall: dict[str, list[float]], cpu: dict[str, list[float]]
) -> list[dict[str, Any]]:
    """One row per path: median wall and CPU times [ms]; for a path with a target its
    paired wall and CPU ratios to the baseline, and PASS/FAIL on the wall ratio (the
    CPU ratio, less disturbed by other load, helps to read it on a busy machine)."""
    rows = []
    for item in items:
        row: dict[str, Any] = {
            "path": item.name,
            "median_ms": 1e3 * statistics.median(wall[item.name]),
            "cpu_ms": 1e3 * statistics.median(cpu[item.name]),
        }
        if item.baseline is not None and item.target is not None:
            ratio = paired_ratio(wall, item.name, item.baseline)
            row.update(
                baseline=item.baseline,
                ratio=ratio,
                target=item.target,
                verdict="PASS" if ratio <= item.target else "FAIL",
                cpu_ratio=paired_ratio(cpu, item.name, item.baseline),
            )
        rows.append(row)
    return rows


def parse_importtime(stderr: str) -> list[tuple[str, int, int, int]]:
    """``-X importtime`` lines as (module, self [us], cumulative [us], depth), depth 0
    for a module imported at the top level."""
    out = []
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "[us]" in line:
            continue
        fields = line.removeprefix("import time:").split("|")
        if len(fields) != 3:
            continue
        name = fields[2].rstrip()
        depth = (len(name) - len(name.lstrip())) // 2
        out.append((name.strip(), int(fields[0]), int(fields[1]), depth))
    return out


def total_us(rows: Sequence[tuple[str, int, int, int]]) -> int:
    """The whole import time of a run [us]: the sum of its top-level imports."""
    return sum(cum for _, _, cum, depth in rows if depth == 0)


def top_cumulative(rows: Sequence[tuple[str, int, int, int]], exclude: str) -> list[Any]:
    """The :data:`TOP` modules of largest cumulative import time, ``exclude`` (the
    path's own module and its parents) left out: (module, cumulative [ms], depth)."""
    skip = {exclude.rsplit(".", i)[0] for i in range(exclude.count(".") + 1)}
    ranked = sorted((r for r in rows if r[0] not in skip), key=lambda r: -r[2])
    return [(name, cum / 1e3, depth) for name, _, cum, depth in ranked[:TOP]]


def by_package(rows: Sequence[tuple[str, int, int, int]]) -> list[tuple[str, float]]:
    """Self import time summed per top-level package [ms], largest first."""
    totals: dict[str, int] = {}
    for name, self_us, _, _ in rows:
        key = name.split(".")[0]
        totals[key] = totals.get(key, 0) + self_us
    ranked = sorted(totals.items(), key=lambda kv: -kv[1])
    return [(name, us / 1e3) for name, us in ranked[:TOP]]


def worst(rows: Sequence[dict[str, Any]]) -> str:
    """The path with the largest ratio relative to its target."""
    checked = [r for r in rows if "ratio" in r]
    return str(max(checked, key=lambda r: r["ratio"] / r["target"])["path"])


def import_profile(item: Command, runs: int = 3) -> dict[str, Any]:
    """``python -X importtime`` of one path: the two tables of the module docstring,
    from the quickest of ``runs`` runs (the one least disturbed by other load)."""
    best: list[tuple[str, int, int, int]] = []
    for _ in range(runs):
        proc = subprocess.run(
            [sys.executable, "-X", "importtime", *item.argv],
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
        )
        rows = parse_importtime(proc.stderr)
        if not best or total_us(rows) < total_us(best):
            best = rows
    rows = best
    own = item.argv[1].removeprefix("import ") if item.argv[0] == "-c" else "nutation_sim"
    return {
        "path": item.name,
        "top_cumulative": [
            {"module": m, "cumulative_ms": c, "depth": d} for m, c, d in top_cumulative(rows, own)
        ],
        "self_by_package": [{"package": p, "self_ms": s} for p, s in by_package(rows)],
    }


def print_tables(rows: Sequence[dict[str, Any]], profile: dict[str, Any], repeat: int) -> None:
    print(f"start-up, median of {repeat} fresh processes each (ratios: to the baseline):")
    head = f"{'path':<14} {'wall':>7} {'ratio':>6} {'target':>6} {'cpu':>7} {'ratio':>6}"
    print(f"  {head}  verdict  baseline")
    for r in rows:
        line = f"  {r['path']:<14} {r['median_ms']:4.0f} ms"
        if "ratio" in r:
            line += (
                f" {r['ratio']:6.2f} {r['target']:6.2f} {r['cpu_ms']:4.0f} ms {r['cpu_ratio']:6.2f}"
            )
            line += f"  {r['verdict']:<7}  {r['baseline']}"
        else:
            line += f" {'':13} {r['cpu_ms']:4.0f} ms"
        print(line)
    print(f"\nslowest against its target: {profile['path']}; import time, cumulative:")
    for entry in profile["top_cumulative"]:
        indent = "  " * min(entry["depth"], 6)
        print(f"  {entry['cumulative_ms']:8.1f} ms  {indent}{entry['module']}")
    print("self time per top-level package:")
    for entry in profile["self_by_package"]:
        print(f"  {entry['self_ms']:8.1f} ms  {entry['package']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 runs of each path")
    parser.add_argument("--repeat", type=int, default=9, help="runs of each path")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 when a target is missed (default: 0)"
    )
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks", help="DIR")
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_DOMAIN_ID", str(51 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    repeat = 3 if args.quick else max(1, args.repeat)
    items = paths()
    times, cpu = measure(items, repeat)
    rows = verdicts(items, times, cpu)
    slowest = worst(rows)
    profile = import_profile(next(item for item in items if item.name == slowest))
    print_tables(rows, profile, repeat)
    passed = all(r.get("verdict", "PASS") == "PASS" for r in rows)
    result = {
        "repeat": repeat,
        "paths": rows,
        "times_s": times,
        "cpu_s": cpu,
        "targets": {
            "node_import_over_rclpy_node": NODE_TARGET,
            "predict_over_numpy": PREDICT_TARGET,
        },
        "passed": passed,
        "import_profile": profile,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "startup.json").write_text(json.dumps(result, indent=2) + "\n")
    return 1 if args.check and not passed else 0


if __name__ == "__main__":
    sys.exit(main())
