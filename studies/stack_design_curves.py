"""Design curves across the sign change: t_hat where the nutation decays, t_grow where it
grows, against sigma = Ix/Iy from 0.3 to 1.9, for the paper's Figs. 3-5 spin rates
(p = 8.79, 11.3, 18.8 rad/s, mu = 6.46e-4; omega_n/p = 1.1 and lambda = 0.5 as the
shipped fig*.yaml assume), both models.

    python -m studies.stack_design_curves [--png docs/stack_design_curves.png] [--json FILE]

prints a table at a few sigmas and writes the figure and the curves.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros_ws" / "src" / "nutation_sim"))

from nutation_sim.report.stack_curves import all_models, plot_design_curves  # noqa: E402

#: sigma grid: 0.3 .. 1.9 [1].
SIGMAS = np.linspace(0.3, 1.9, 321)
TABLE_SIGMAS = (0.3, 0.5, 0.8, 0.95, 1.05, 1.2, 1.5, 1.9)


def _cell(t_hat: float, t_grow: float) -> str:
    if math.isfinite(t_hat):
        return f"t_hat {t_hat:8.4g}"
    if math.isfinite(t_grow):
        return f"t_grow {t_grow:7.4g}"
    return f"{'none':>14s}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--png", type=Path, default=ROOT / "docs" / "stack_design_curves.png")
    parser.add_argument(
        "--json", type=Path, default=ROOT / "out" / "studies" / "stack_design_curves.json"
    )
    args = parser.parse_args()
    curves = all_models(SIGMAS)
    plot_design_curves(curves, args.png)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps([c.to_dict() for c in curves], indent=1) + "\n")
    for c in curves:
        print(f"{c.model} model [s]")
        print("sigma  " + "  ".join(f"p = {p:5.2f} rad/s".rjust(14) for p in c.spin_rates))
        for sigma in TABLE_SIGMAS:
            j = int(np.argmin(np.abs(c.sigmas - sigma)))
            cells = [_cell(c.t_hat[k, j], c.t_grow[k, j]) for k in range(c.spin_rates.size)]
            print(f"{c.sigmas[j]:5.2f}  " + "  ".join(cells))
    print(f"wrote {args.png} and {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
