"""Benchmark of the decay estimators against the Cramer-Rao bound.

Measures, on synthetic z = A exp((alpha + i Omega) t) + complex white noise:

- statistical efficiency CRB(alpha) / MSE(alpha) of the online EKF and of the batch
  fit (pencil + least squares), over Monte-Carlo runs for several per-sample SNRs
  (A^2 / E|w|^2) and record lengths, on the same noise for both. Both fit the elliptic
  nutation (two counter-rotating phasors with a common pole); CRB is the circular
  bound (the signal is circular), and ``ell/circ`` the bound of the elliptic model
  over it, the best efficiency a fit of that model can reach;
- the same on an elliptic signal, A exp((alpha + i Omega) t) + 0.3 A
  exp((alpha - i Omega) t) (the paper model's slider makes the nutation elliptic),
  against the elliptic bound;
- the coverage of their reported 95 % t_hat intervals;
- the time to the first converged estimate (alpha_std / |alpha| < 0.1) in nutation
  periods;
- the cost per sample of the online update against a batch refit per sample, measured
  in the same run (a ratio, so that the machine's speed cancels).

Writes out/benchmarks/estimation.json under the repository root and prints a table.
Usage: python benchmarks/bench_estimation.py [--quick] [--runs N] [--seed S]
"""

from __future__ import annotations

import os

# One BLAS thread: the fits are small, and threads only contend on a busy machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "ros_ws" / "src" / "nutation_sim"))

from nutation_sim.estimation import (  # noqa: E402
    OnlineDecayEstimator,
    crb_alpha,
    crb_alpha_elliptic,
    fit_decay,
)

ALPHA, OMEGA, AMPLITUDE, RATE = -0.4, 2.3, 0.05, 100.0
LN10 = math.log(10.0)
PERIOD = 2.0 * math.pi / OMEGA


def _signal(
    rng: np.random.Generator, snr_db: float, n: int, ratio: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / RATE
    noise_var = AMPLITUDE**2 / 10 ** (snr_db / 10)
    sg = math.sqrt(noise_var / 2)
    z = AMPLITUDE * np.exp(1j * rng.uniform(0, 2 * math.pi) + (ALPHA + 1j * OMEGA) * t)
    if ratio:
        phase = rng.uniform(0, 2 * math.pi)
        z = z + ratio * AMPLITUDE * np.exp(1j * phase + (ALPHA - 1j * OMEGA) * t)
    return t, z + sg * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


def _covers(interval: tuple[float, float | None] | None) -> bool:
    t_true = LN10 / -ALPHA
    if interval is None:
        return False
    lo, hi = interval
    return lo <= t_true and (hi is None or t_true <= hi)


def efficiency(
    snr_db: float, duration: float, runs: int, seed: int, ratio: float = 0.0
) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    n = round(duration * RATE)
    noise_var = AMPLITUDE**2 / 10 ** (snr_db / 10)
    circular = crb_alpha(
        amplitude=AMPLITUDE, alpha=ALPHA, noise_var=noise_var, dt=1 / RATE, samples=n
    )
    # The phases of the two phasors barely matter; the bound is taken at 0 and 0.
    elliptic = crb_alpha_elliptic(
        np.arange(n) / RATE,
        amplitude=AMPLITUDE,
        alpha=ALPHA,
        omega=OMEGA,
        noise_var=noise_var,
        counter_amplitude=ratio * AMPLITUDE,
    )
    bound = circular if ratio == 0.0 else elliptic
    est: dict[str, list[float]] = {"ekf": [], "batch": []}
    std: dict[str, list[float]] = {"ekf": [], "batch": []}
    cover = {"ekf": 0, "batch": 0}
    first: list[float] = []
    for _ in range(runs):
        t, z = _signal(rng, snr_db, n, ratio)
        ekf = OnlineDecayEstimator()
        for ti, qi, ri in zip(t.tolist(), z.real.tolist(), z.imag.tolist(), strict=True):
            ekf.update(ti, qi, ri)
        fits = {"ekf": ekf.estimate(), "batch": fit_decay(t, z.real, z.imag)}
        for name, fit in fits.items():
            est[name].append(fit.alpha)
            std[name].append(fit.alpha_std)
            cover[name] += _covers(fit.t_hat_interval)
        first.append(math.nan if ekf.first_converged is None else ekf.first_converged[0] / PERIOD)
    row: dict[str, Any] = {
        "counter_ratio": ratio,
        "bound": "circular" if ratio == 0.0 else "elliptic",
        "elliptic_over_circular_crb": elliptic / circular,
        "snr_db": snr_db,
        "duration_s": duration,
        "time_constants": duration * -ALPHA,
        "samples": n,
        "runs": runs,
        "sqrt_crb_alpha": math.sqrt(bound),
    }
    for name in ("ekf", "batch"):
        a = np.asarray(est[name])
        mse = float(np.mean((a - ALPHA) ** 2))
        eff = bound / mse
        row[name] = {
            "efficiency": eff,
            "efficiency_mc_std": eff * math.sqrt(2.0 / runs),
            "spread_over_sqrt_crb": math.sqrt(mse / bound),
            "bias_over_sqrt_crb": float(np.mean(a) - ALPHA) / math.sqrt(bound),
            "reported_std_over_sqrt_crb": float(np.median(std[name])) / math.sqrt(bound),
            "coverage_95": cover[name] / runs,
        }
    f = np.asarray(first)
    row["ekf"]["converged_fraction"] = float(np.mean(np.isfinite(f)))
    row["ekf"]["first_converged_periods_median"] = (
        float(np.nanmedian(f)) if np.isfinite(f).any() else None
    )
    return row


def cost(histories: list[int], seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    n_max = max(histories)
    t, z = _signal(rng, 30.0, max(n_max, 6000))
    q, r, tl = z.real.tolist(), z.imag.tolist(), t.tolist()
    ekf = OnlineDecayEstimator()
    for i in range(1000):
        ekf.update(tl[i], q[i], r[i])
    reps = 5000
    start = time.perf_counter()
    for i in range(1000, 1000 + reps):
        ekf.update(tl[i], q[i], r[i])
        ekf.estimate()
    per_sample = (time.perf_counter() - start) / reps
    out: dict[str, Any] = {"ekf_update_and_estimate_s": per_sample, "batch_refit": []}
    for n in histories:
        k = max(3, min(30, int(2e5 / n)))
        start = time.perf_counter()
        for _ in range(k):
            fit_decay(t[:n], z.real[:n], z.imag[:n])
        refit = (time.perf_counter() - start) / k
        out["batch_refit"].append(
            {"history_samples": n, "refit_s": refit, "ratio_to_ekf": refit / per_sample}
        )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases and runs")
    parser.add_argument("--runs", type=int, help="Monte-Carlo runs per case (default 200)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--out",
        type=Path,
        default=REPO / "out" / "benchmarks",
        help="directory for estimation.json (or a .json file path)",
    )
    args = parser.parse_args()
    if args.out.suffix != ".json":
        args.out = args.out / "estimation.json"
    if args.quick:
        snrs, durations, runs, histories = [10.0, 30.0], [2.0, 5.0], args.runs or 50, [250, 1000]
        ellipse_snrs = [20.0]
    else:
        snrs, durations, runs = [0.0, 10.0, 20.0, 30.0], [2.0, 5.0, 10.0], args.runs or 200
        histories = [250, 1000, 4000, 16000]
        ellipse_snrs = [10.0, 20.0, 30.0]
    t0 = time.perf_counter()
    rows = []
    for i, snr in enumerate(snrs):
        for j, duration in enumerate(durations):
            rows.append(efficiency(snr, duration, runs, args.seed + 100 * i + j))
    for i, snr in enumerate(ellipse_snrs):
        rows.append(efficiency(snr, 5.0, runs, args.seed + 5000 + i, ratio=0.3))
    costs = cost(histories, args.seed + 999)
    result = {
        "benchmark": "estimation",
        "alpha": ALPHA,
        "nutation_frequency": OMEGA,
        "amplitude": AMPLITUDE,
        "rate_hz": RATE,
        "converge_rel_std": 0.1,
        "quick": bool(args.quick),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "elapsed_s": 0.0,
        "efficiency": rows,
        "cost": costs,
    }
    result["elapsed_s"] = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")

    print(f"alpha = {ALPHA} 1/s, Omega = {OMEGA} rad/s, {RATE:g} Hz, {runs} runs per case")
    print(
        f"{'b2/b1':>5} {'SNR dB':>6} {'T s':>5} {'N':>5} {'ell/circ':>8} | {'EKF eff':>7} "
        f"{'cov':>5} {'conv T_nut':>10} | {'batch eff':>9} {'cov':>5} | {'MC +-':>5}"
    )
    for row in rows:
        e, b = row["ekf"], row["batch"]
        conv = e["first_converged_periods_median"]
        conv_s = "never" if conv is None else f"{conv:.2f}"
        print(
            f"{row['counter_ratio']:5.1f} {row['snr_db']:6.0f} {row['duration_s']:5.0f} "
            f"{row['samples']:5d} {row['elliptic_over_circular_crb']:8.2f} | "
            f"{e['efficiency']:7.2f} {e['coverage_95']:5.2f} {conv_s:>10} | "
            f"{b['efficiency']:9.2f} {b['coverage_95']:5.2f} | {e['efficiency_mc_std']:5.2f}"
        )
    print("efficiency = CRB / MSE: circular CRB for b2/b1 = 0, elliptic CRB otherwise")
    print(f"online update + estimate: {costs['ekf_update_and_estimate_s'] * 1e6:.1f} us/sample")
    for c in costs["batch_refit"]:
        print(
            f"batch refit at {c['history_samples']:6d} samples: {c['refit_s'] * 1e3:8.2f} ms "
            f"= {c['ratio_to_ekf']:8.0f} x the online cost"
        )
    print(f"wrote {args.out} ({result['elapsed_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
