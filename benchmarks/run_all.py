"""Run every benchmark (benchmarks/bench_*.py) and collect their JSON results.

    make bench                      # all benchmarks, full size
    make bench BENCH_ARGS=--quick   # a short run of each

Each benchmark is a standalone script that accepts ``--quick`` and ``--out DIR``,
prints its table and writes ``DIR/<name>.json``. ``bench_recorder_soak`` records the
suite for 10 minutes (30 s with ``--quick``; ``--minutes`` when run alone). Machines
here are noisy, so every benchmark reports ratios against a baseline measured in the
same run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE.parent / "out" / "benchmarks")
    parser.add_argument("--quick", action="store_true", help="short runs")
    parser.add_argument("only", nargs="*", help="names of benchmarks to run (default: all)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scripts = sorted(HERE.glob("bench_*.py"))
    if args.only:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in args.only]
    failed = []
    for script in scripts:
        print(f"=== {script.stem} ===", flush=True)
        cmd = [sys.executable, str(script), "--out", str(args.out)]
        if args.quick:
            cmd.append("--quick")
        start = time.monotonic()
        code = subprocess.call(cmd)
        print(f"--- {script.stem}: exit {code}, {time.monotonic() - start:.1f} s\n", flush=True)
        if code != 0:
            failed.append(script.stem)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    print(f"results in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
