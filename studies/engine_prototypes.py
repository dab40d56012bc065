"""Prototype kernels of the campaign-engine candidates, timed on one machine.

Run by :mod:`studies.campaign_engines` in the interpreter that has the candidate's
library (numba, or jax with diffrax; a scratch virtual environment, never the
project's), on the inputs it writes (``--inputs FILE.npz``: the constants and
initial states of B runs of the paper model). Imports only numpy and the
candidate, so it runs outside the project's environment. Prints one JSON object:

- ``kernel_us``: the paper model's derivative, per run per evaluation [us];
- ``integrate_ms``: one run from 0 to the duration, adaptive Dormand-Prince 5(4)
  steps landing on the output grid, end-stop impacts located on the dense output
  (bisection) with restitution [ms per run]; jax/diffrax stops at the first impact
  (its events terminate a solve; each impact would need a new solve);
- ``fit_ms``: one Gauss-Newton iteration of the decay fit (10 parameters, the
  residuals, the Jacobian, the normal equations and their solve) [ms per run];
- ``compile_s``: the first call of each kernel minus a later one [s].

Times are CPU seconds of the process (jax's threads included), the steadier
figure on a shared machine.

    python studies/engine_prototypes.py numba --inputs runs.npz
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

# Dormand-Prince 5(4) (scipy's RK45) and its quartic dense output.
A = np.zeros((7, 7))
A[1, :1] = [1 / 5]
A[2, :2] = [3 / 40, 9 / 40]
A[3, :3] = [44 / 45, -56 / 15, 32 / 9]
A[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
A[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
A[6, :6] = [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
P = np.array(
    [
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)


def timed(fun: Callable[[], Any], repeat: int = 3) -> tuple[float, float]:
    """(first call, best later call) in CPU seconds of this process: on a machine
    shared with other jobs, wall time measures the scheduler's shares."""
    t0 = time.process_time()
    fun()
    first = time.process_time() - t0
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fun()
        best = min(best, time.process_time() - t0)
    return first, best


def fit_records(b: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """B synthetic records (tau, z) of two damped modes and a start theta (B, 10)."""
    rng = np.random.default_rng(1)
    tau = np.tile(np.arange(n) / 50.0, (b, 1))
    theta = np.zeros((b, 10))
    theta[:, 0] = 0.3 + 0.1 * rng.random(b)
    theta[:, 2] = 0.02
    theta[:, 4] = -0.5 - 0.1 * rng.random(b)
    theta[:, 5] = 3.77
    theta[:, 6] = 0.05
    theta[:, 8] = -8.0
    theta[:, 9] = 20.0
    w1 = theta[:, 0, None] * np.exp((theta[:, 4, None] + 1j * theta[:, 5, None]) * tau)
    w2 = theta[:, 2, None] * np.exp((theta[:, 4, None] - 1j * theta[:, 5, None]) * tau)
    ex = theta[:, 6, None] * np.exp((theta[:, 8, None] + 1j * theta[:, 9, None]) * tau)
    return tau, w1 + w2 + ex, theta * (1.0 + 1e-3 * rng.standard_normal(theta.shape))


def run_numba(inputs: dict[str, np.ndarray]) -> dict[str, Any]:
    import numba  # type: ignore[import-not-found]

    from studies.engine_numba import fit_iteration, integrate_all, kernel_all

    c, x0, h0, times = inputs["constants"], inputs["x0"], inputs["h0"], inputs["times"]
    b = x0.shape[0]
    out: dict[str, Any] = {"candidate": f"numba {numba.__version__}", "runs": b}
    f0, f1 = timed(lambda: kernel_all(c, x0, 1000))
    out["kernel_us"] = f1 / (b * 1000) * 1e6
    g0, g1 = timed(lambda: integrate_all(c, x0, h0, times, A, E, P, float(inputs["rtol"]), 0.5))
    out["integrate_ms"] = g1 / b * 1e3
    tau, z, theta = fit_records(b, times.size)
    k0, k1 = timed(lambda: fit_iteration(theta, tau, z))
    out["fit_ms"] = k1 / b * 1e3
    out["compile_s"] = (f0 - f1) + (g0 - g1) + (k0 - k1)
    return out


def run_jax(inputs: dict[str, np.ndarray]) -> dict[str, Any]:
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false")
    import jax  # type: ignore[import-not-found]

    jax.config.update("jax_enable_x64", True)
    from studies.engine_jax import fit_iteration, integrate_to_first_event, kernel_all

    c, x0, times = inputs["constants"], inputs["x0"], inputs["times"]
    b = x0.shape[0]
    out: dict[str, Any] = {"candidate": f"jax {jax.__version__} + diffrax", "runs": b}
    f0, f1 = timed(lambda: kernel_all(c, x0))
    out["kernel_us"] = f1 / b * 1e6
    g0, g1 = timed(lambda: integrate_to_first_event(c, x0, times, float(inputs["rtol"])), 1)
    out["integrate_ms"] = g1 / b * 1e3
    tau, z, theta = fit_records(b, times.size)
    k0, k1 = timed(lambda: fit_iteration(theta, tau, z))
    out["fit_ms"] = k1 / b * 1e3
    out["compile_s"] = (f0 - f1) + (g0 - g1) + (k0 - k1)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("candidate", choices=("numba", "jax"))
    parser.add_argument("--inputs", required=True)
    args = parser.parse_args(argv)
    with np.load(args.inputs) as data:
        inputs = {k: data[k] for k in data.files}
    result = run_numba(inputs) if args.candidate == "numba" else run_jax(inputs)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
