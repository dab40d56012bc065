"""The estimators on a growing nutation: efficiency against the Cramer-Rao bound and the
coverage of their 95 % intervals, for a minor-axis spinner (sigma < 1, the satellite on
its upper stage before separation).

Two kinds of case, each over Monte-Carlo runs, the online EKF and the batch fit (pencil +
least squares) on the same noise:

- synthetic: z = A exp((alpha + i Omega) t) (+ 0.3 A exp((alpha - i Omega) t), elliptic)
  plus complex white noise, alpha = +0.25 1/s, Omega = 4.07 rad/s (the spin-table slider
  on a body of sigma = 0.8), A the amplitude at the start; SNR = A^2 / E|w|^2 per sample
  at the start (the signal then gains exp(2 alpha T)). Efficiency = CRB(alpha) / MSE,
  the circular bound for a circular signal, the elliptic one otherwise
  (:func:`~nutation_sim.estimation.crb_alpha_times`, ``crb_alpha_elliptic``);
  coverage = how often the reported 95 % t_grow interval holds ln(10)/alpha.
- simulated: the spin table's slider on sigma = 0.8 (both models), a nonlinear run from
  r0 = 0.05 rad/s, white gyro noise per axis added; the truth is the model's predicted
  growth (the nutation root), so the coverage tests the fit against the prediction.
  Reported: spread and bias over the reported standard deviation, coverage.

    python -m studies.growth_estimation [--quick] [--runs N] [--seed S] [--out FILE]

writes out/studies/growth_estimation.json and prints the tables.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros_ws" / "src" / "nutation_sim"))

from nutation_sim.config.paramfile import load_parameters  # noqa: E402
from nutation_sim.config.shipped import shipped_config  # noqa: E402
from nutation_sim.core import InitialState, predict, simulate  # noqa: E402
from nutation_sim.estimation import (  # noqa: E402
    DecayFit,
    OnlineDecayEstimator,
    crb_alpha_elliptic,
    crb_alpha_times,
    fit_decay,
)

ALPHA, OMEGA, AMPLITUDE, RATE = 0.25, 4.07, 0.05, 100.0  # [1/s, rad/s, rad/s, Hz]
LN10 = math.log(10.0)
#: Inertia ratio of the simulated cases [1] (Ix = SIGMA Iy on the spin table's slider).
SIGMA = 0.8
INITIAL_R = 0.05  # [rad/s]
SKIP = 1.0  # slider transient left out of the simulated fits [s]
ESTIMATORS = ("ekf", "batch")


def _covers(interval: tuple[float, float | None] | None, alpha: float) -> bool:
    """Whether a 95 % t_grow interval holds ln(10)/alpha."""
    if interval is None:
        return False
    lo, hi = interval
    truth = LN10 / alpha
    return lo <= truth and (hi is None or truth <= hi)


def _fits(t: np.ndarray, q: np.ndarray, r: np.ndarray, skip: float) -> dict[str, DecayFit]:
    ekf = OnlineDecayEstimator(skip_transient=skip)
    for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
        ekf.update(ti, qi, ri)
    return {"ekf": ekf.estimate(), "batch": fit_decay(t, q, r, skip_transient=skip)}


def _summary(
    alphas: list[float], stds: list[float], covered: int, truth: float, bound: float | None
) -> dict[str, Any]:
    a = np.asarray(alphas)
    runs = a.size
    mse = float(np.mean((a - truth) ** 2))
    median_std = float(np.median(stds))
    out: dict[str, Any] = {
        "alpha_mean": float(np.mean(a)),
        "bias_over_reported_std": float(np.mean(a) - truth) / median_std,
        "spread_over_reported_std": math.sqrt(mse) / median_std,
        "coverage_95": covered / runs,
        "coverage_mc_std": math.sqrt(0.95 * 0.05 / runs),
    }
    if bound is not None:
        out["efficiency"] = bound / mse
        out["efficiency_mc_std"] = bound / mse * math.sqrt(2.0 / runs)
        out["reported_std_over_sqrt_crb"] = median_std / math.sqrt(bound)
    return out


def _monte_carlo(
    make: Any, runs: int, truth: float, bound: float | None, skip: float
) -> dict[str, Any]:
    """Fit ``runs`` noisy records from ``make(k) -> (t, q, r)`` with both estimators."""
    alphas: dict[str, list[float]] = {name: [] for name in ESTIMATORS}
    stds: dict[str, list[float]] = {name: [] for name in ESTIMATORS}
    covered = dict.fromkeys(ESTIMATORS, 0)
    growing = dict.fromkeys(ESTIMATORS, 0)
    for k in range(runs):
        t, q, r = make(k)
        for name, fit in _fits(t, q, r, skip).items():
            alphas[name].append(fit.alpha)
            stds[name].append(fit.alpha_std)
            covered[name] += _covers(fit.t_grow_interval, truth)
            growing[name] += fit.status.name == "GROWING"
    out = {
        name: _summary(alphas[name], stds[name], covered[name], truth, bound) for name in ESTIMATORS
    }
    for name in ESTIMATORS:
        out[name]["growing_fraction"] = growing[name] / runs
    return out


def synthetic(snr_db: float, duration: float, ratio: float, runs: int, seed: int) -> dict[str, Any]:
    """One synthetic case (module docstring)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration * RATE)) / RATE
    noise_var = AMPLITUDE**2 / 10 ** (snr_db / 10)
    sg = math.sqrt(noise_var / 2.0)
    if ratio == 0.0:
        bound = crb_alpha_times(t, amplitude=AMPLITUDE, alpha=ALPHA, noise_var=noise_var)
    else:
        bound = crb_alpha_elliptic(
            t,
            amplitude=AMPLITUDE,
            alpha=ALPHA,
            omega=OMEGA,
            noise_var=noise_var,
            counter_amplitude=ratio * AMPLITUDE,
        )

    def make(_: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e1 = np.exp((ALPHA + 1j * OMEGA) * t)
        z = AMPLITUDE * np.exp(1j * rng.uniform(0, 2 * math.pi)) * e1
        z += ratio * AMPLITUDE * np.exp(1j * rng.uniform(0, 2 * math.pi)) * e1.conj()
        return (
            t,
            z.real + sg * rng.standard_normal(t.size),
            z.imag + sg * rng.standard_normal(t.size),
        )

    row: dict[str, Any] = {
        "kind": "synthetic",
        "counter_ratio": ratio,
        "snr_db_at_start": snr_db,
        "duration_s": duration,
        "e_foldings": ALPHA * duration,
        "samples": t.size,
        "runs": runs,
        "sqrt_crb_alpha": math.sqrt(bound),
    }
    row.update(_monte_carlo(make, runs, ALPHA, bound, 0.0))
    return row


def simulated(
    model: str, noise_std: float, duration: float, runs: int, seed: int
) -> dict[str, Any]:
    """A nonlinear run of the spin table's slider on sigma = SIGMA, gyro noise added."""
    base, _, _ = load_parameters(shipped_config())
    params = base.replace(inertia_spin=SIGMA * base.inertia_transverse)
    pred = predict(params, model, INITIAL_R)
    assert pred.growth_rate is not None
    run = simulate(params, model, InitialState(r=INITIAL_R), duration=duration, rate=RATE)
    rng = np.random.default_rng(seed)

    def make(_: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = run.q + noise_std * rng.standard_normal(run.t.size)
        r = run.r + noise_std * rng.standard_normal(run.t.size)
        return run.t, q, r

    row: dict[str, Any] = {
        "kind": "simulated",
        "model": model,
        "inertia_ratio": SIGMA,
        "initial_r": INITIAL_R,
        "gyro_noise_std": noise_std,
        "duration_s": duration,
        "skip_transient_s": SKIP,
        "runs": runs,
        "alpha_predicted": pred.growth_rate,
        "t_grow_predicted": pred.t_grow,
    }
    row.update(_monte_carlo(make, runs, pred.growth_rate, None, SKIP))
    return row


def _print(rows: list[dict[str, Any]]) -> None:
    print(f"synthetic: alpha = +{ALPHA} 1/s, Omega = {OMEGA} rad/s, {RATE:g} Hz")
    print(
        f"{'b2/b1':>5} {'SNR0 dB':>7} {'T s':>4} | {'EKF eff':>7} {'cov':>5} | "
        f"{'batch eff':>9} {'cov':>5} | {'MC +-':>5}"
    )
    for row in rows:
        if row["kind"] != "synthetic":
            continue
        e, b = row["ekf"], row["batch"]
        print(
            f"{row['counter_ratio']:5.1f} {row['snr_db_at_start']:7.0f} {row['duration_s']:4.0f} | "
            f"{e['efficiency']:7.2f} {e['coverage_95']:5.2f} | {b['efficiency']:9.2f} "
            f"{b['coverage_95']:5.2f} | {e['efficiency_mc_std']:5.2f}"
        )
    print(f"simulated: sigma = {SIGMA}, r0 = {INITIAL_R} rad/s; truth = the predicted growth")
    print(
        f"{'model':>7} {'alpha pred':>10} | {'EKF spread/std':>14} {'cov':>5} | "
        f"{'batch spread/std':>16} {'cov':>5}"
    )
    for row in rows:
        if row["kind"] != "simulated":
            continue
        e, b = row["ekf"], row["batch"]
        print(
            f"{row['model']:>7} {row['alpha_predicted']:10.5f} | "
            f"{e['spread_over_reported_std']:14.2f} {e['coverage_95']:5.2f} | "
            f"{b['spread_over_reported_std']:16.2f} {b['coverage_95']:5.2f}"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs")
    parser.add_argument("--runs", type=int, help="Monte-Carlo runs per case (default 100)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "out" / "studies" / "growth_estimation.json"
    )
    args = parser.parse_args()
    runs = args.runs or (20 if args.quick else 100)
    t0 = time.perf_counter()
    rows = [
        synthetic(20.0, 4.0, 0.0, runs, args.seed),
        synthetic(10.0, 8.0, 0.0, runs, args.seed + 1),
        synthetic(20.0, 6.0, 0.3, runs, args.seed + 2),
    ]
    rows += [
        simulated(model, 2e-3, 6.0, runs, args.seed + 10 + i)
        for i, model in enumerate(("paper", "coupled"))
    ]
    result = {
        "study": "growth_estimation",
        "runs": runs,
        "converge_rel_std": 0.1,
        "elapsed_s": time.perf_counter() - t0,
        "cases": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    _print(rows)
    print(f"wrote {args.out} ({result['elapsed_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
