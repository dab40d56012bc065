"""``nutation-sim fit``: estimate the nutation decay of a recording.

Input is a CSV file whose header names at least ``t,q,r`` (time [s], body rates
[rad/s]; an optional ``p`` column is the spin rate, other columns are ignored), or a
bag (``--bag BAG --topic T``, through ``nutation_sim.bag``; ``--namespace /sc2`` for
one vehicle of a fleet's bag: its DamperState, else Imu, topic, or ``--topic``
resolved in it), read into a
:class:`~nutation_sim.core.telemetry.Telemetry`. The batch fit (matrix
pencil + least squares) is the default; ``--online`` replays the samples through the
EKF and reports when it first converged.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from nutation_sim.core.telemetry import Telemetry
from nutation_sim.errors import BagError, EstimationError, InputFileError
from nutation_sim.estimation import (
    DecayFit,
    OnlineDecayEstimator,
    fit_decay,
    nutation_frequency,
)

REQUIRED_COLUMNS = ("t", "q", "r")
MIN_SAMPLES = 8


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``fit`` subcommand."""
    parser = subparsers.add_parser(
        "fit",
        help="estimate the nutation decay rate and damping time of a recording",
        description="Fit z = q + i r ~ exp((alpha + i Omega) t) to recorded body rates and "
        "report alpha, the nutation frequency and the damping time t_hat = ln(10)/|alpha| "
        "with its 95 %% interval.",
    )
    parser.add_argument(
        "csv", nargs="?", type=Path, help="CSV with a header naming t,q,r [s, rad/s] (p optional)"
    )
    parser.add_argument("--bag", type=Path, help="read a rosbag2 directory instead of a CSV")
    parser.add_argument("--topic", help="body-rate topic in the bag")
    parser.add_argument(
        "--namespace",
        metavar="NS",
        help="the vehicle of a fleet's bag, e.g. /sc2 (default topic: its DamperState, "
        "else Imu; a relative --topic is resolved in it)",
    )
    parser.add_argument("--online", action="store_true", help="replay through the online EKF")
    parser.add_argument(
        "--bridge-gaps",
        action="store_true",
        help="online filter: carry it across a gap longer than a nutation period when it "
        "stays linear, instead of restarting the fit (counted as gaps_bridged)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--start", type=float, help="ignore samples before this time [s]")
    parser.add_argument("--end", type=float, help="ignore samples after this time [s]")
    parser.add_argument(
        "--skip-transient",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="drop this long after the first kept sample (slider transient) [s]",
    )
    parser.add_argument(
        "--modes",
        type=int,
        choices=(1, 2),
        default=1,
        help="batch fit: 1 = nutation only, 2 = nutation plus the slider mode",
    )
    _add_model_arguments(parser)
    parser.set_defaults(func=run)


def _add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """The body, the gyro and the online filter's priors and limits."""
    parser.add_argument(
        "--inertia",
        type=float,
        nargs=3,
        metavar=("IX", "IY", "IZ"),
        help="principal moments [kg m^2]: weights elliptic motion circular and, with a p "
        "column, gives the online filter its prior nutation frequency",
    )
    parser.add_argument(
        "--noise-std", type=float, help="per-axis gyro noise [rad/s] (default: estimated)"
    )
    parser.add_argument(
        "--nutation-frequency", type=float, metavar="OMEGA", help="prior Omega [rad/s]"
    )
    parser.add_argument(
        "--converge-threshold",
        type=float,
        default=0.1,
        metavar="REL_STD",
        help="converged when alpha_std/|alpha| is below this (default 0.1)",
    )
    parser.add_argument(
        "--no-bias",
        dest="bias",
        action="store_false",
        help="do not fit a constant gyro bias per lateral axis (fitted by default; "
        "leave it out only for bias-free truth data)",
    )
    parser.add_argument(
        "--saturation",
        type=float,
        metavar="RATE",
        help="gyro range [rad/s]: samples with |q| or |r| at or above it are left out and counted",
    )
    parser.add_argument(
        "--bias-drift",
        type=float,
        nargs=2,
        metavar=("SIGMA", "TAU"),
        help="online filter: the bias drifts as a Gauss-Markov process of standard "
        "deviation SIGMA [rad/s] and correlation time TAU [s] (default: constant)",
    )


def read_csv_rates(path: Path) -> Telemetry:
    """Telemetry ``t``, ``q``, ``r`` (and ``p`` when the header names it) from a CSV
    file with a header row; raises InputFileError."""
    try:
        handle = path.open(newline="", encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputFileError(f"{path}: cannot open: {exc.strerror or exc}") from None
    with handle:
        try:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise InputFileError(f"{path}: empty file (expected a header naming t,q,r)")
            names = [h.strip().lower() for h in header]
            missing = [c for c in REQUIRED_COLUMNS if c not in names]
            if missing:
                raise InputFileError(
                    f"{path}: missing column(s) {', '.join(missing)} in the header "
                    f"(found: {', '.join(n for n in names if n) or 'none'})"
                )
            wanted = [*REQUIRED_COLUMNS, *(["p"] if "p" in names else [])]
            index = {c: names.index(c) for c in wanted}
            rows: list[list[float]] = []
            for line_no, row in enumerate(reader, start=2):
                if not row or all(not cell.strip() for cell in row):
                    continue
                values = []
                for c in wanted:
                    i = index[c]
                    if i >= len(row):
                        raise InputFileError(f"{path}: line {line_no}: no value for column {c}")
                    try:
                        v = float(row[i])
                    except ValueError:
                        raise InputFileError(
                            f"{path}: line {line_no}: column {c}: {row[i].strip()!r} "
                            "is not a number"
                        ) from None
                    if not math.isfinite(v):
                        raise InputFileError(
                            f"{path}: line {line_no}: column {c} is {row[i].strip()} "
                            "(NaN or infinite)"
                        )
                    values.append(v)
                rows.append(values)
        except UnicodeDecodeError:
            raise InputFileError(f"{path}: not a text (UTF-8) CSV file") from None
        except csv.Error as exc:
            raise InputFileError(f"{path}: malformed CSV: {exc}") from None
    data = np.asarray(rows, dtype=float).reshape(-1, len(wanted))
    t, q, r = data[:, 0], data[:, 1], data[:, 2]
    p = data[:, 3] if "p" in index else None
    _check_time(t, str(path), first_line=2)
    return Telemetry(t=t, q=q, r=r, p=p, topic=str(path), type="csv")


def _check_time(t: np.ndarray, source: str, *, first_line: int | None = None) -> None:
    if t.size < MIN_SAMPLES:
        raise InputFileError(f"{source}: {t.size} samples; at least {MIN_SAMPLES} are needed")
    steps = np.diff(t)
    if (steps <= 0.0).any():
        i = int(np.argmax(steps <= 0.0)) + 1
        where = f"line {i + first_line}" if first_line is not None else f"sample {i}"
        raise InputFileError(
            f"{source}: time is not strictly increasing at {where} "
            f"(t = {t[i]:.9g} after {t[i - 1]:.9g})"
        )


def read_bag_rates(path: Path, topic: str | None, namespace: str | None = None) -> Telemetry:
    """Rates of ``topic`` in the bag at ``path``, of the vehicle in ``namespace``
    when given (:func:`nutation_sim.suite.telemetry.read_rates`).

    The bag reader is imported only here, so that ``fit`` on a CSV file never loads
    the bag layer and works without it.

    Raises:
        BagError: the bag reader cannot be imported (a one-line message), or the
            bag's own errors.
    """
    try:
        from nutation_sim.suite.telemetry import read_rates
    except ImportError as exc:
        raise BagError(
            f"reading bags needs nutation_sim.suite.telemetry, which cannot be imported: {exc}"
        ) from None
    rates = read_rates(path, topic, namespace=namespace)
    _check_time(rates.t, f"{path} [{rates.topic}]")
    return rates


def _vehicles_hint(path: Path) -> str:
    """`` or --namespace NS (it holds ...)`` for a bag of several vehicles, else ''."""
    try:
        from nutation_sim.bag.reader import BagReader
        from nutation_sim.suite.telemetry import vehicle_namespaces

        with BagReader(path) as reader:
            vehicles = vehicle_namespaces(reader.topics)
    except (ImportError, BagError):
        return ""
    if len(vehicles) < 2:
        return ""
    return f" or --namespace NS (it holds {len(vehicles)} vehicles: {', '.join(vehicles)})"


def _window(rates: Telemetry, start: float | None, end: float | None) -> Telemetry:
    kept = rates.window(start, end)
    if kept.samples < MIN_SAMPLES:
        raise EstimationError(
            f"{kept.samples} samples between --start and --end; at least {MIN_SAMPLES} are needed"
        )
    return kept


def _prior_frequency(args: argparse.Namespace, p: np.ndarray | None) -> float | None:
    if args.nutation_frequency is not None:
        return float(args.nutation_frequency)
    if args.inertia is not None and p is not None and p.size:
        return nutation_frequency(float(np.mean(p)), args.inertia)
    return None


def _replay(args: argparse.Namespace, rates: Telemetry) -> tuple[DecayFit, dict[str, Any]]:
    t, p, q, r = rates.t, rates.p, rates.q, rates.r
    drift = (0.0, 0.0) if args.bias_drift is None else tuple(args.bias_drift)
    estimator = OnlineDecayEstimator(
        nutation_frequency=_prior_frequency(args, p),
        inertia=args.inertia,
        noise_std=args.noise_std,
        converge_rel_std=args.converge_threshold,
        skip_transient=args.skip_transient,
        bias=args.bias,
        bias_drift_std=drift[0],
        bias_correlation_time=drift[1] if drift[1] > 0.0 else None,
        saturation=args.saturation,
        bridge_gaps=args.bridge_gaps,
    )
    for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
        estimator.update(ti, qi, ri)
    fit = estimator.estimate()
    first: dict[str, Any] | None = None
    if estimator.first_converged is not None:
        t_conv, n_conv = estimator.first_converged
        elapsed = t_conv - float(t[0])
        first = {
            "time": t_conv,
            "elapsed": elapsed,
            "periods": elapsed * abs(fit.nutation_frequency) / (2.0 * math.pi),
            "samples": n_conv,
        }
    extra = {
        "first_converged": first,
        "out_of_order": estimator.out_of_order,
        "rejected": estimator.rejected,
        "gap_restarts": estimator.gap_restarts,
        "gaps_bridged": estimator.gaps_bridged,
    }
    return fit, extra


def _format_interval(interval: tuple[float, float | None] | None) -> str:
    if interval is None:
        return "none (no damping is consistent with the data)"
    lower, upper = interval
    return f"[{lower:.4g}, {'unbounded' if upper is None else f'{upper:.4g}'}] s"


def _print_text(fit: DecayFit, extra: dict[str, Any] | None) -> None:
    rows = [
        ("method", fit.method),
        ("status", fit.status.name),
        ("alpha", f"{fit.alpha:.6g} 1/s  (std {fit.alpha_std:.3g})"),
        (
            "nutation frequency",
            f"{fit.nutation_frequency:.6g} rad/s  (std {fit.nutation_frequency_std:.3g})",
        ),
        ("t_hat", "none" if fit.t_hat is None else f"{fit.t_hat:.5g} s"),
        ("t_hat 95 % interval", _format_interval(fit.t_hat_interval)),
        ("samples", str(fit.samples)),
        ("converged", "yes" if fit.converged else "no"),
        ("noise std (per axis)", f"{fit.noise_std:.3g} rad/s"),
    ]
    if fit.t_grow is not None:  # a growing nutation: the time to grow tenfold
        rows.insert(6, ("t_grow (to 10 x)", f"{fit.t_grow:.5g} s"))
        rows.insert(7, ("t_grow 95 % interval", _format_interval(fit.t_grow_interval)))
    if fit.bias_q is not None and fit.bias_r is not None:
        rows.append(
            (
                "gyro bias q, r",
                f"{fit.bias_q:.4g}, {fit.bias_r:.4g} rad/s  "
                f"(std {fit.bias_q_std:.2g}, {fit.bias_r_std:.2g})",
            )
        )
    if fit.saturated:
        rows.append(("saturated (left out)", str(fit.saturated)))
    if extra is not None:
        first = extra["first_converged"]
        rows.append(
            (
                "first converged",
                "never"
                if first is None
                else f"t = {first['time']:.4g} s ({first['elapsed']:.4g} s after the first "
                f"sample, {first['periods']:.3g} nutation periods, {first['samples']} samples)",
            )
        )
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")


def run(args: argparse.Namespace) -> int:
    """Run ``fit``; returns the exit code (domain errors propagate to main)."""
    if (args.csv is None) == (args.bag is None):
        raise InputFileError("give either a CSV file or --bag BAG --topic TOPIC")
    if args.bag is not None:
        if not args.topic and args.namespace is None:
            raise InputFileError("--bag needs --topic TOPIC" + _vehicles_hint(args.bag))
        rates = read_bag_rates(args.bag, args.topic or None, args.namespace)
    else:
        rates = read_csv_rates(args.csv)
    rates = _window(rates, args.start, args.end)
    extra: dict[str, Any] | None = None
    if args.online:
        fit, extra = _replay(args, rates)
    else:
        fit = fit_decay(
            rates.t,
            rates.q,
            rates.r,
            inertia=args.inertia,
            skip_transient=args.skip_transient,
            modes=args.modes,
            noise_std=args.noise_std,
            nutation_frequency=_prior_frequency(args, rates.p),
            converge_rel_std=args.converge_threshold,
            bias=args.bias,
            saturation=args.saturation,
        )
    if args.json:
        out = fit.to_dict()
        if extra is not None:
            out.update(extra)
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print_text(fit, extra)
    return 0
