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
  in the same run (a ratio, so that the machine's speed cancels);
- gyro bias, on a case with alpha = -0.23 /s, 80 Hz, 12 s, white
  noise 1.5 mrad/s per axis: the bias-aware batch fit and EKF on the same runs, with
  a random constant offset on q and r of up to a quarter of the amplitude and
  without one, against the bound with the offset (``crb_alpha_elliptic(bias=True)``),
  and, for comparison, the fits that leave the offset out of the model;
- a table for two real gyro classes (ARW, bias instability as a Gauss-Markov process
  whose Allan floor is the bias stability, turn-on bias, quantization, range; see
  GYRO_CLASSES for which figures were checked against a data sheet and which are
  only typical of the class):
  t_hat error and 95 % coverage of both bias-aware estimators;
- (``--gyro-only``) the bias-aware EKF restarted after a 3 s gap in 16 s of the
  gyro-bias case: efficiency against the bound of the data after the gap and coverage.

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

from nutation_sim.core.gyro import Gyro, GyroSpec  # noqa: E402
from nutation_sim.estimation import (  # noqa: E402
    DecayFit,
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


# The gyro-bias case: a slower decay than ALPHA at a lower rate than RATE.
GYRO_ALPHA, GYRO_RATE, GYRO_DURATION, GYRO_NOISE = -0.23, 80.0, 12.0, 1.5e-3
DEG = math.pi / 180.0
# Allan deviation of a Gauss-Markov process peaks at 0.6178 sigma (tau = 1.89 T): sigma
# is chosen so that this peak equals the datasheet's bias stability (the Allan floor).
GM_PEAK = 0.6178
# Sources (the figures were checked against stored public copies of these documents):
# - ADXRS453: Analog Devices data sheet Rev. B (2011), first page (copies at
#   pdf.datasheet.directory/ba015ac8/analog.com/ADXRS453BEYZ-RL.html and
#   manualmachine.com/datasheet/adxrs453): "+-300 deg/sec angular rate sensing",
#   "16 deg/hour null bias stability", a 16-bit rate word. Its specification table was
#   not reachable: the rate noise density 0.015 deg/s/sqrt(Hz), the null accuracy
#   +-0.4 deg/s and the 80 LSB/(deg/s) sensitivity are typical of the class, not
#   verified against the data sheet.
# - DSP-1760: the angle random walk 0.012 deg/sqrt(h) (<= 0.7 deg/h/sqrt(Hz)) is the
#   data sheet's as quoted in github.com/tim-balloon/TIMflight/issues/77 (EMCORE
#   DS_DSP1760), second hand; the bias instability 0.05 deg/h, the +-490 deg/s range
#   and the +-2 deg/h bias offset are typical of a tactical FOG, not verified against
#   the technical manual (its specification pages were not reachable).
GYRO_CLASSES: dict[str, dict[str, Any]] = {
    "MEMS rate gyro (ADXRS453 class)": {
        # Range and bias stability from the data sheet; ARW, turn-on bias and LSB
        # typical of the class, not verified (see above).
        "arw": 0.015 * DEG,
        "bias_stability": 16.0 * DEG / 3600.0,
        "turn_on": 0.4 * DEG,
        "lsb": DEG / 80.0,
        "range": 300.0 * DEG,
        "source": (
            "Analog Devices ADXRS453 data sheet Rev. B: range, bias stability; "
            "ARW, turn-on bias, LSB typical of the class, not verified"
        ),
    },
    "tactical FOG (KVH DSP-1760 class)": {
        # ARW from the data sheet (second hand); bias instability, range and bias
        # offset typical of the class, not verified (see above). Output as 32-bit
        # floats: LSB taken as the float32 spacing at 16 rad/s, 1.9e-6 rad/s.
        "arw": 0.012 * DEG / 60.0,
        "bias_stability": 0.05 * DEG / 3600.0,
        "turn_on": 2.0 * DEG / 3600.0,
        "lsb": 1.9e-6,
        "range": 490.0 * DEG,
        "source": (
            "DSP-1760 ARW as quoted from its data sheet (tim-balloon/TIMflight#77); "
            "bias instability, range, offset typical of the class, not verified"
        ),
    },
}
BIAS_CORRELATION_TIME = 100.0  # [s], assumed (data sheets give the floor, not T)


def _gyro_case_signal(rng: np.random.Generator, t: np.ndarray) -> np.ndarray:
    phase = rng.uniform(0, 2 * math.pi)
    z: np.ndarray = AMPLITUDE * np.exp(1j * phase + (GYRO_ALPHA + 1j * OMEGA) * t)
    return z


def _gyro_case_covers(interval: tuple[float, float | None] | None) -> bool:
    t_true = LN10 / -GYRO_ALPHA
    if interval is None:
        return False
    lo, hi = interval
    return lo <= t_true and (hi is None or t_true <= hi)


def _ekf(t: np.ndarray, q: np.ndarray, r: np.ndarray, **options: Any) -> DecayFit:
    ekf = OnlineDecayEstimator(**options)
    for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
        ekf.update(ti, qi, ri)
    return ekf.estimate()


def _summary(alphas: list[float], covered: int, bound: float) -> dict[str, Any]:
    a = np.asarray(alphas)
    mse = float(np.mean((a - GYRO_ALPHA) ** 2))
    runs = a.size
    eff = bound / mse
    return {
        "efficiency": eff,
        "efficiency_mc_std": eff * math.sqrt(2.0 / runs),
        "bias_over_sqrt_crb": float(np.mean(a) - GYRO_ALPHA) / math.sqrt(bound),
        "coverage_95": covered / runs,
    }


def bias_efficiency(with_bias: bool, runs: int, seed: int) -> dict[str, Any]:
    """The gyro-bias case, bias-aware batch and EKF (and the fits without the offset)
    on the same runs; efficiency against the bound with the offset (and without)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(GYRO_DURATION * GYRO_RATE)) / GYRO_RATE
    noise_var = 2.0 * GYRO_NOISE**2
    args = {"amplitude": AMPLITUDE, "alpha": GYRO_ALPHA, "omega": OMEGA, "noise_var": noise_var}
    bound = crb_alpha_elliptic(t, **args, bias=True)
    plain_bound = crb_alpha_elliptic(t, **args)
    names = ("batch", "ekf", "batch_no_bias_term", "ekf_no_bias_term")
    alphas: dict[str, list[float]] = {n: [] for n in names}
    covered = dict.fromkeys(names, 0)
    for _ in range(runs):
        z = _gyro_case_signal(rng, t)
        offset = rng.uniform(-0.25, 0.25, 2) * AMPLITUDE if with_bias else np.zeros(2)
        q = z.real + offset[0] + GYRO_NOISE * rng.standard_normal(t.size)
        r = z.imag + offset[1] + GYRO_NOISE * rng.standard_normal(t.size)
        fits = {
            "batch": fit_decay(t, q, r, bias=True),
            "ekf": _ekf(t, q, r, bias=True),
            "batch_no_bias_term": fit_decay(t, q, r),
            "ekf_no_bias_term": _ekf(t, q, r),
        }
        for name, fit in fits.items():
            alphas[name].append(fit.alpha)
            covered[name] += _gyro_case_covers(fit.t_hat_interval)
    row: dict[str, Any] = {
        "case": "random offsets up to A/4" if with_bias else "no offset",
        "runs": runs,
        "sqrt_crb_alpha_with_bias": math.sqrt(bound),
        "crb_with_bias_over_without": bound / plain_bound,
    }
    for name in names:
        ref = bound if name in ("batch", "ekf") else plain_bound
        row[name] = _summary(alphas[name], covered[name], ref)
    return row


# A gap in the gyro-bias case's telemetry: 16 s with no samples from 6 to 9 s, longer
# than a nutation period, so the online fit restarts from the weak signal after it.
GAP_DURATION, GAP = 16.0, (6.0, 9.0)


def gap_restart(runs: int, seed: int) -> dict[str, Any]:
    """The bias-aware EKF restarted after the gap (offsets up to A/4): its efficiency
    against the bound of the data after the gap, and the 95 % coverage of t_hat."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(GAP_DURATION * GYRO_RATE)) / GYRO_RATE
    t = t[(t < GAP[0]) | (t > GAP[1])]
    after = t[t > GAP[1]]
    amplitude = AMPLITUDE * math.exp(GYRO_ALPHA * float(after[0]))
    bound = crb_alpha_elliptic(
        after - after[0],
        amplitude=amplitude,
        alpha=GYRO_ALPHA,
        omega=OMEGA,
        noise_var=2.0 * GYRO_NOISE**2,
        bias=True,
    )
    alphas: list[float] = []
    covered = restarts = 0
    for _ in range(runs):
        z = _gyro_case_signal(rng, t)
        offset = rng.uniform(-0.25, 0.25, 2) * AMPLITUDE
        q = z.real + offset[0] + GYRO_NOISE * rng.standard_normal(t.size)
        r = z.imag + offset[1] + GYRO_NOISE * rng.standard_normal(t.size)
        ekf = OnlineDecayEstimator(bias=True)
        for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
            ekf.update(ti, qi, ri)
        fit = ekf.estimate()
        restarts += ekf.gap_restarts
        alphas.append(fit.alpha)
        covered += _gyro_case_covers(fit.t_hat_interval)
    return {
        "case": f"gap {GAP[0]:g}-{GAP[1]:g} s of {GAP_DURATION:g} s, offsets up to A/4",
        "runs": runs,
        "gap_restarts": restarts,
        "sqrt_crb_alpha_after_gap": math.sqrt(bound),
        "ekf": _summary(alphas, covered, bound),
    }


def _gyro_spec(figures: dict[str, Any], seed: int, rng: np.random.Generator) -> GyroSpec:
    turn_on = rng.uniform(-1.0, 1.0, 3) * figures["turn_on"]
    return GyroSpec(
        angle_random_walk=figures["arw"],
        bias_instability=figures["bias_stability"] / GM_PEAK,
        bias_correlation_time=BIAS_CORRELATION_TIME,
        turn_on_bias=(float(turn_on[0]), float(turn_on[1]), float(turn_on[2])),
        quantization=figures["lsb"],
        saturation=figures["range"],
        rate=GYRO_RATE,
        seed=seed,
    )


def gyro_classes(runs: int, seed: int) -> list[dict[str, Any]]:
    """t_hat error and coverage of both bias-aware estimators per gyro class."""
    rows = []
    t_true = LN10 / -GYRO_ALPHA
    for j, (name, figures) in enumerate(GYRO_CLASSES.items()):
        rng = np.random.default_rng(seed + j)
        errors: dict[str, list[float]] = {"batch": [], "ekf": [], "batch_no_bias_term": []}
        covered = dict.fromkeys(errors, 0)
        for i in range(runs):
            gyro = Gyro(_gyro_spec(figures, seed * 1000 + 100 * j + i, rng))
            times = gyro.schedule(GYRO_DURATION - 0.5 / GYRO_RATE)
            z = _gyro_case_signal(rng, times)
            truth = np.stack([np.full(times.size, 10.0), z.real, z.imag], axis=1)
            out = gyro.measure(times, truth)
            q, r = out.rates[:, 1], out.rates[:, 2]
            fits = {
                "batch": fit_decay(out.t, q, r, bias=True, saturation=figures["range"]),
                "ekf": _ekf(out.t, q, r, bias=True, saturation=figures["range"]),
                "batch_no_bias_term": fit_decay(out.t, q, r),
            }
            for key, fit in fits.items():
                t_hat = math.inf if fit.t_hat is None else fit.t_hat
                errors[key].append(t_hat / t_true - 1.0)
                covered[key] += _gyro_case_covers(fit.t_hat_interval)
        row: dict[str, Any] = {
            "gyro": name,
            "source": figures["source"],
            "runs": runs,
            "white_std_per_sample": figures["arw"] * math.sqrt(GYRO_RATE),
            "figures_si": {k: v for k, v in figures.items() if k != "source"},
        }
        for key, errs in errors.items():
            e = np.asarray(errs)
            row[key] = {
                "t_hat_rel_error_rms": float(np.sqrt(np.mean(e**2))),
                "t_hat_rel_error_mean": float(np.mean(e)),
                "coverage_95": covered[key] / runs,
            }
        rows.append(row)
    return rows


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


def _print_bias(bias_rows: list[dict[str, Any]], class_rows: list[dict[str, Any]]) -> None:
    print(
        f"\ngyro bias: alpha = {GYRO_ALPHA} 1/s, {GYRO_RATE:g} Hz, {GYRO_DURATION:g} s, "
        f"{GYRO_NOISE * 1e3:g} mrad/s per axis; efficiency = CRB / MSE"
    )
    print(f"{'case':>26} | {'estimator':>20} {'eff':>6} {'MC +-':>6} {'cov':>5}")
    for row in bias_rows:
        for name in ("batch", "ekf", "batch_no_bias_term", "ekf_no_bias_term"):
            e = row[name]
            print(
                f"{row['case']:>26} | {name:>20} {e['efficiency']:6.2f} "
                f"{e['efficiency_mc_std']:6.2f} {e['coverage_95']:5.2f}"
            )
    print("(bias-aware rows: CRB with the offset; *_no_bias_term: CRB without it)")
    print(f"\n{'gyro class':>33} | {'estimator':>20} {'t_hat rms err':>13} {'cov':>5}")
    for row in class_rows:
        for name in ("batch", "ekf", "batch_no_bias_term"):
            e = row[name]
            print(
                f"{row['gyro']:>33} | {name:>20} {e['t_hat_rel_error_rms']:13.4f} "
                f"{e['coverage_95']:5.2f}"
            )


def _print_gap(row: dict[str, Any]) -> None:
    e = row["ekf"]
    print(
        f"\nrestarted after a {row['case']}, {row['runs']} runs ({row['gap_restarts']} "
        f"restarts): ekf efficiency {e['efficiency']:.2f} +- {e['efficiency_mc_std']:.2f} "
        f"(CRB of the data after the gap), coverage {e['coverage_95']:.2f}"
    )


def _gyro_sections(runs: int, seed: int) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    bias_rows = [
        bias_efficiency(False, runs, seed + 7000),
        bias_efficiency(True, runs, seed + 7001),
    ]
    return bias_rows, gyro_classes(max(10, runs // 2), seed + 8000)


def _gyro_only(out: Path, runs: int, seed: int) -> int:
    t0 = time.perf_counter()
    bias_rows, class_rows = _gyro_sections(runs, seed)
    gap_row = gap_restart(max(100, runs // 2), seed + 9000)
    result = {
        "benchmark": "estimation_gyro",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gyro_bias": bias_rows,
        "gyro_classes": class_rows,
        "gap_restart": gap_row,
        "elapsed_s": time.perf_counter() - t0,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    _print_bias(bias_rows, class_rows)
    _print_gap(gap_row)
    print(f"wrote {out} ({result['elapsed_s']:.0f} s)")
    return 0


def _arguments() -> argparse.Namespace:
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
    parser.add_argument(
        "--gyro-only",
        action="store_true",
        help="only the gyro-bias sections (writes estimation_gyro.json)",
    )
    args = parser.parse_args()
    if args.out.suffix != ".json":
        args.out = args.out / ("estimation_gyro.json" if args.gyro_only else "estimation.json")
    return args


def _print_efficiency(rows: list[dict[str, Any]], runs: int) -> None:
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


def _print_cost(costs: dict[str, Any]) -> None:
    print(f"online update + estimate: {costs['ekf_update_and_estimate_s'] * 1e6:.1f} us/sample")
    for c in costs["batch_refit"]:
        print(
            f"batch refit at {c['history_samples']:6d} samples: {c['refit_s'] * 1e3:8.2f} ms "
            f"= {c['ratio_to_ekf']:8.0f} x the online cost"
        )


def main() -> int:
    args = _arguments()
    bias_runs = args.runs or (40 if args.quick else 200)
    if args.gyro_only:
        return _gyro_only(args.out, bias_runs, args.seed)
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
    bias_rows, class_rows = _gyro_sections(bias_runs, args.seed)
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
        "gyro_bias": bias_rows,
        "gyro_classes": class_rows,
        "cost": costs,
    }
    result["elapsed_s"] = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")

    _print_efficiency(rows, runs)
    _print_bias(bias_rows, class_rows)
    _print_cost(costs)
    print(f"wrote {args.out} ({result['elapsed_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
