"""``nutation-sim sweep``: design curves, t_hat against omega_n/p (or lambda, mu, sigma, p).

Each of the paper's groups (``--frequency-ratio``, ``--damping-ratio``,
``--mass-ratio``, ``--inertia-ratio``) and ``--spin-rate`` takes a fixed value ``X``,
a range ``START:STOP:N`` (N points, linear; ``START:STOP:Nlog`` for geometric
spacing) or a list ``A,B,C``. The grid is the product of all of them; the x axis of
the curves is ``--x`` (default: the frequency ratio when it is swept) and every
combination of the other swept values is one curve, like the paper's Figs. 3-5.

The values come from one vectorised root computation per chunk of points
(:func:`nutation_sim.core.damping_times` of the chunk's
:class:`~nutation_sim.core.DynamicGroups`), never from a loop over points;
``--chunk-size`` bounds the memory and a progress bar goes to stderr when it is a
terminal (``--quiet`` silences it).

Groups are those of the equations: with ``--mount free`` a swept mu, omega_n/p or
lambda is that of the reduced mass (as ``predict`` reports them).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from nutation_sim.cli.predict import add_parameter_arguments, parameters_from_args
from nutation_sim.core.analytic import (
    DynamicGroups,
    approx_damping_time,
    damping_times,
    dynamic_groups,
)
from nutation_sim.core.serialise import finite_or_none
from nutation_sim.errors import NutationSimError, ParameterError

__all__ = ["AXES", "Axis", "SweepResult", "parse_axis", "register", "run", "run_sweep"]

#: Sweepable dest -> (flag, label for plots and columns).
AXES: dict[str, tuple[str, str]] = {
    "spin_rate": ("--spin-rate", "p [rad/s]"),
    "inertia_ratio": ("--inertia-ratio", "sigma = Ix/Iy"),
    "mass_ratio": ("--mass-ratio", "mu = m a^2/Iy"),
    "frequency_ratio": ("--frequency-ratio", "omega_n/p"),
    "damping_ratio": ("--damping-ratio", "lambda"),
}
ORDER = ("spin_rate", "inertia_ratio", "mass_ratio", "frequency_ratio", "damping_ratio")
MAX_POINTS = 200_000_000
MAX_CURVES_PLOTTED = 24
MAX_CURVES_PRINTED = 20


@dataclass(frozen=True)
class Axis:
    """One group's values: a single value or a swept set."""

    name: str
    values: np.ndarray
    text: str

    @property
    def swept(self) -> bool:
        return self.values.size > 1


def parse_axis(name: str, text: str) -> Axis:
    """``X``, ``START:STOP:N``, ``START:STOP:Nlog`` or ``A,B,C`` -> :class:`Axis`."""
    flag = AXES[name][0]
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError("expected START:STOP:N")
            start, stop = float(parts[0]), float(parts[1])
            count_text = parts[2].strip().lower()
            log = count_text.endswith("log")
            count = int(count_text[:-3] if log else count_text)
            if count < 1:
                raise ValueError("N must be at least 1")
            if not (math.isfinite(start) and math.isfinite(stop)):
                raise ValueError("START and STOP must be finite")
            if count > 1 and start == stop:
                raise ValueError("START equals STOP")
            if log:
                if start <= 0 or stop <= 0:
                    raise ValueError("a log range needs START and STOP > 0")
                values = np.geomspace(start, stop, count)
            else:
                values = np.linspace(start, stop, count)
        else:
            values = np.array([float(v) for v in text.split(",")], dtype=float)
    except ValueError as exc:
        raise ParameterError(
            f"{flag} {text!r}: {exc} (give X, START:STOP:N, START:STOP:Nlog or A,B,C)"
        ) from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ParameterError(f"{flag} {text!r}: every value must be finite")
    return Axis(name, values, text)


@dataclass
class SweepResult:
    """A computed sweep: ``t_hat`` and ``t_hat_approx`` have one axis per group."""

    model: str
    axes: list[Axis]
    x: str
    t_hat: np.ndarray
    t_hat_approx: np.ndarray
    iz_ratio: float
    elapsed: float
    #: Paper-only outputs that do not apply (everywhere or at some points), with why.
    not_applicable: dict[str, str] = field(default_factory=dict)

    @property
    def points(self) -> int:
        return int(self.t_hat.size)

    def curves(self) -> list[tuple[dict[str, float], np.ndarray, np.ndarray]]:
        """(fixed values of the other axes, t_hat along x, approx along x) per curve."""
        xi = [a.name for a in self.axes].index(self.x)
        # Drop the fixed (length-1) axes, then put x last.
        keep = [i for i, a in enumerate(self.axes) if a.swept or i == xi]
        squeeze = tuple(i for i in range(len(self.axes)) if i not in keep)
        th = np.squeeze(self.t_hat, axis=squeeze)
        ta = np.squeeze(self.t_hat_approx, axis=squeeze)
        xk = keep.index(xi)
        moved = np.moveaxis(th, xk, -1)
        moved_a = np.moveaxis(ta, xk, -1)
        others = [a for a in self.axes if a.name != self.x and a.swept]
        out = []
        for index in np.ndindex(*moved.shape[:-1]):
            fixed = {a.name: float(a.values[i]) for a, i in zip(others, index, strict=True)}
            out.append((fixed, moved[index], moved_a[index]))
        return out

    def optima(self) -> list[dict[str, Any]]:
        """The least t_hat of each curve and where it lies (on the grid)."""
        xs = self.axis(self.x).values
        found = []
        for fixed, values, _ in self.curves():
            finite = np.isfinite(values)
            entry: dict[str, Any] = dict(fixed)
            if finite.any():
                i = int(np.argmin(np.where(finite, values, np.inf)))
                entry.update({self.x: float(xs[i]), "t_hat": float(values[i])})
                entry["at_grid_edge"] = bool(i in (0, xs.size - 1))
            else:
                entry.update({self.x: None, "t_hat": None, "at_grid_edge": False})
            found.append(entry)
        return found

    def axis(self, name: str) -> Axis:
        return next(a for a in self.axes if a.name == name)


def _progress(stream: TextIO, done: int, total: int, started: float) -> None:
    width = 30
    filled = int(width * done / total)
    rate = done / max(time.monotonic() - started, 1e-9)
    stream.write(
        f"\rsweep [{'#' * filled}{'.' * (width - filled)}] {100 * done / total:5.1f} % "
        f"{done}/{total} points, {rate:,.0f}/s"
    )
    if done >= total:
        stream.write("\n")
    stream.flush()


def run_sweep(
    axes: list[Axis],
    *,
    model: str,
    x: str,
    iz_ratio: float = 1.0,
    chunk_size: int = 100_000,
    progress: TextIO | None = None,
) -> SweepResult:
    """Evaluate t_hat (exact roots) and the paper's F/2 approximation on the grid.

    ``axes`` must hold every group of :data:`ORDER` (single values for fixed ones);
    ``iz_ratio`` is Iz/Iy [1] and ``model`` 'paper' or 'coupled'. t_hat [s] is inf
    where the design is unstable or undamped; t_hat_approx [s] is nan where the
    paper's F/2 does not apply.

    Raises:
        ParameterError: more than :data:`MAX_POINTS` points, a group out of its range
            or an unknown model.
    """
    shape = tuple(a.values.size for a in axes)
    total = int(np.prod(shape))
    if total > MAX_POINTS:
        raise ParameterError(f"{total} points requested; at most {MAX_POINTS}")
    t_hat = np.empty(total)
    approx = np.empty(total)
    started = time.monotonic()
    for lo in range(0, total, chunk_size):
        hi = min(lo + chunk_size, total)
        index = np.unravel_index(np.arange(lo, hi), shape)
        cols = {a.name: a.values[i] for a, i in zip(axes, index, strict=True)}
        groups = DynamicGroups.of(*[cols[name] for name in ORDER], iz_ratio=iz_ratio, model=model)
        t_hat[lo:hi] = damping_times(groups)
        # The paper's F/2 describes only a major-axis spinner (sigma > 1) with Iz = Iy.
        approx[lo:hi] = np.where(cols["inertia_ratio"] > 1.0, approx_damping_time(groups), math.nan)
        if progress is not None:
            _progress(progress, hi, total, started)
    sigmas = next(a.values for a in axes if a.name == "inertia_ratio")
    not_applicable = _approx_not_applicable(iz_ratio, sigmas)
    if not math.isclose(iz_ratio, 1.0, rel_tol=1e-12):
        approx[:] = math.nan
    return SweepResult(
        model=model,
        axes=axes,
        x=x,
        t_hat=t_hat.reshape(shape),
        t_hat_approx=approx.reshape(shape),
        iz_ratio=iz_ratio,
        elapsed=time.monotonic() - started,
        not_applicable=not_applicable,
    )


def _approx_not_applicable(iz_ratio: float, sigmas: np.ndarray) -> dict[str, str]:
    """Where the paper's F/2 (``t_hat_approx``) does not apply, and why."""
    if not math.isclose(iz_ratio, 1.0, rel_tol=1e-12):
        return {
            "t_hat_approx": f"not applicable everywhere: Iz/Iy = {iz_ratio:.6g}, and the "
            "paper's model assumes Iz = Iy"
        }
    if np.any(sigmas <= 1.0):
        return {
            "t_hat_approx": "not applicable where sigma = Ix/Iy <= 1 (the paper's model needs "
            "spin about the major axis)"
        }
    return {}


# ---------------------------------------------------------------------------------
# Outputs


def result_json(result: SweepResult) -> dict[str, Any]:
    """JSON form; t_hat nested by axis in ORDER, null where not finite (inf: unstable)."""
    return {
        "model": result.model,
        "x": result.x,
        "axes": {a.name: a.values.tolist() for a in result.axes},
        "order": [a.name for a in result.axes],
        "iz_ratio": result.iz_ratio,
        "points": result.points,
        "elapsed": result.elapsed,
        "unstable_or_undamped": int(np.count_nonzero(np.isinf(result.t_hat))),
        "t_hat": finite_or_none(result.t_hat.tolist()),
        "t_hat_approx": finite_or_none(result.t_hat_approx.tolist()),
        "not_applicable": dict(result.not_applicable),
        "optima": result.optima(),
        "units": {"t_hat": "s", "spin_rate": "rad/s"},
    }


def write_csv(result: SweepResult, stream: TextIO) -> None:
    """One row per point: the five groups, t_hat [s], t_hat_approx [s] (inf = unstable;
    n/a where the paper's F/2 does not apply, see ``SweepResult.not_applicable``)."""
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow([*ORDER, "t_hat", "t_hat_approx"])
    shape = result.t_hat.shape
    grids = np.meshgrid(*[a.values for a in result.axes], indexing="ij")
    flat = [g.reshape(-1) for g in grids]
    th = result.t_hat.reshape(-1)
    ta = result.t_hat_approx.reshape(-1)
    del shape
    for i in range(th.size):
        approx = "n/a" if math.isnan(ta[i]) else f"{ta[i]:.12g}"
        writer.writerow([f"{c[i]:.12g}" for c in flat] + [f"{th[i]:.12g}", approx])


def plot_sweep(result: SweepResult, path: Path, *, approx: bool = False) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = result.axis(result.x).values
    fig, ax = plt.subplots(figsize=(8.0, 5.0))
    curves = result.curves()
    optima = result.optima()
    for k, ((fixed, values, approx_values), opt) in enumerate(
        zip(curves[:MAX_CURVES_PLOTTED], optima, strict=False)
    ):
        label = ", ".join(f"{AXES[n][1].split(' ')[0]}={v:.4g}" for n, v in fixed.items())
        finite = np.isfinite(values)
        color = f"C{k % 10}"
        ax.plot(xs[finite], values[finite], color=color, lw=1.3, label=label or None)
        if approx:
            ok = np.isfinite(approx_values)
            ax.plot(xs[ok], approx_values[ok], color=color, lw=0.8, ls="--")
        if opt["t_hat"] is not None:
            ax.plot(opt[result.x], opt["t_hat"], "o", color=color, ms=6, mfc="none")
            ax.annotate(
                f"min {opt['t_hat']:.3g} s at {opt[result.x]:.4g}",
                (opt[result.x], opt["t_hat"]),
                textcoords="offset points",
                xytext=(6, -12),
                fontsize=7,
                color=color,
            )
    ax.set_yscale("log")
    ax.set_xlabel(AXES[result.x][1])
    ax.set_ylabel("t_hat, time to damp to 10 % [s]")
    title = f"{result.model} model, exact roots"
    if approx:
        title += " (dashed: the paper's F/2" + (
            ", not applicable here)" if result.not_applicable else ")"
        )
    fixed_all = [a for a in result.axes if not a.swept]
    if fixed_all:
        title += "\n" + ", ".join(f"{AXES[a.name][1]} = {a.values[0]:.4g}" for a in fixed_all)
    ax.set_title(title, fontsize=9)
    if any(fixed for fixed, _, _ in curves):
        ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------
# CLI


def register(subparsers: Any) -> None:
    """Add the ``sweep`` subcommand."""
    parser = subparsers.add_parser(
        "sweep",
        help="design curves: t_hat against omega_n/p, lambda, mu, sigma or p",
        description="Vectorised damping times over a grid of the paper's groups; "
        "CSV, JSON and PNG output with each curve's optimum marked.",
    )
    add_parameter_arguments(parser)
    for action in parser._actions:
        if action.dest in AXES:
            action.type = str
            action.metavar = "X|START:STOP:N"
            action.help = f"{action.help}; a range START:STOP:N[log] or a list A,B,C sweeps it"
    out = parser.add_argument_group("sweep")
    out.add_argument("--x", choices=list(AXES), help="x axis of the curves (default: see above)")
    out.add_argument("--csv", type=Path, metavar="FILE", help="write every point as CSV")
    out.add_argument("--json", metavar="FILE", help="write the result as JSON ('-': stdout)")
    out.add_argument("--png", type=Path, metavar="FILE", help="plot the curves")
    out.add_argument(
        "--out", type=Path, metavar="DIR", help="write DIR/sweep.csv, sweep.json, sweep.png"
    )
    out.add_argument("--approx", action="store_true", help="also plot the paper's F/2 curves")
    out.add_argument(
        "--chunk-size", type=int, default=100_000, metavar="N", help="points per chunk (100000)"
    )
    out.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def _axes_from_args(args: argparse.Namespace) -> tuple[list[Axis], argparse.Namespace]:
    axes: dict[str, Axis] = {}
    plain = argparse.Namespace(**vars(args))
    for name in AXES:
        text = getattr(args, name)
        if text is None:
            continue
        axis = parse_axis(name, text)
        axes[name] = axis
        setattr(plain, name, float(axis.values[0]))
    # Validate the ends of every swept range as a physical parameter set.
    base_params, model, _, _ = parameters_from_args(plain)
    for axis in axes.values():
        if not axis.swept:
            continue
        for value in (float(np.min(axis.values)), float(np.max(axis.values))):
            probe = argparse.Namespace(**vars(plain))
            setattr(probe, axis.name, value)
            try:
                parameters_from_args(probe)
            except NutationSimError as exc:
                raise ParameterError(
                    f"{AXES[axis.name][0]} {axis.text}: at {value:g}: {exc}"
                ) from None
    g = dynamic_groups(base_params, model)
    base = {
        "spin_rate": g.spin_rate,
        "inertia_ratio": g.inertia_ratio,
        "mass_ratio": g.mass_ratio,
        "frequency_ratio": g.frequency_ratio,
        "damping_ratio": g.damping_ratio,
    }
    ordered = [
        axes[name] if name in axes and axes[name].swept else Axis(name, np.array([base[name]]), "")
        for name in ORDER
    ]
    plain.model_resolved = model
    plain.iz_ratio = g.iz_ratio
    return ordered, plain


def run(args: argparse.Namespace) -> int:
    """Run the sweep and write its outputs; returns the exit code."""
    if args.chunk_size < 1:
        raise ParameterError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    axes, resolved = _axes_from_args(args)
    swept = [a.name for a in axes if a.swept]
    if not swept:
        raise ParameterError(
            "nothing to sweep: give a range START:STOP:N (or a list) to one of "
            + ", ".join(flag for flag, _ in AXES.values())
        )
    x = args.x or ("frequency_ratio" if "frequency_ratio" in swept else swept[0])
    if x not in swept:
        raise ParameterError(f"--x {x}: that group is not swept (swept: {', '.join(swept)})")
    points = int(np.prod([a.values.size for a in axes]))
    # A bar only when it has something to show: several chunks, on a terminal.
    show = (not args.quiet) and sys.stderr.isatty() and points > args.chunk_size
    result = run_sweep(
        axes,
        model=resolved.model_resolved,
        x=x,
        iz_ratio=resolved.iz_ratio,
        chunk_size=args.chunk_size,
        progress=sys.stderr if show else None,
    )
    csv_path, json_path, png_path = args.csv, args.json, args.png
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        csv_path = csv_path or args.out / "sweep.csv"
        json_path = json_path or str(args.out / "sweep.json")
        png_path = png_path or args.out / "sweep.png"
    written: list[str] = []
    if csv_path is not None:
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        with csv_path.open("w", encoding="utf-8", newline="") as handle:
            write_csv(result, handle)
        written.append(str(csv_path))
    if json_path is not None:
        text = json.dumps(result_json(result), allow_nan=False)
        if json_path == "-":
            print(text)
            return 0
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n", encoding="utf-8")
        written.append(str(path))
    if png_path is not None:
        plot_sweep(result, png_path, approx=args.approx)
        written.append(str(png_path))
    print(_summary(result, written))
    return 0


def _summary(result: SweepResult, written: list[str]) -> str:
    buf = io.StringIO()
    xs = result.axis(result.x).values
    buf.write(
        f"{result.model} model: {result.points} points ({result.elapsed:.3g} s, "
        f"{result.points / max(result.elapsed, 1e-9):,.0f} points/s); x = {result.x} "
        f"{xs[0]:.6g} .. {xs[-1]:.6g} ({xs.size} values)\n"
    )
    fixed = [a for a in result.axes if not a.swept]
    buf.write("fixed: " + ", ".join(f"{a.name} {a.values[0]:.6g}" for a in fixed) + "\n")
    optima = result.optima()
    for opt in optima[:MAX_CURVES_PRINTED]:
        label = ", ".join(
            f"{k} {v:.6g}" for k, v in opt.items() if k not in (result.x, "t_hat", "at_grid_edge")
        )
        if opt["t_hat"] is None:
            buf.write(f"  {label or 'curve'}: no stable decay on the grid\n")
            continue
        edge = " (at the grid's edge: widen the range)" if opt["at_grid_edge"] else ""
        buf.write(
            f"  {label + ': ' if label else ''}least t_hat {opt['t_hat']:.6g} s at "
            f"{result.x} = {opt[result.x]:.6g}{edge}\n"
        )
    if len(optima) > MAX_CURVES_PRINTED:
        buf.write(f"  ... and {len(optima) - MAX_CURVES_PRINTED} more curves (see the JSON)\n")
    for name, why in result.not_applicable.items():
        buf.write(f"{name}: {why}\n")
    for path in written:
        buf.write(f"wrote {path}\n")
    return buf.getvalue().rstrip("\n")
