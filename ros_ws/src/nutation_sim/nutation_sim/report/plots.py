"""Figures of a comparison (matplotlib, Agg backend, PNG files).

* ``rates.png``: q and r with the measured envelope |z| and the predicted ones
  (analytic root of the run's model, the other model, the fit), decaying or, on a
  minor-axis spinner, growing (the title then gives t_grow);
* ``slider.png``: the slider's motion y with its travel limits, the exact linear
  response and the paper's approximate y_max;
* ``spin_axis.png``: the body x axis projected on the inertial plane normal to its
  initial direction: the light spot of the paper's Figs. 7 and 8.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from nutation_sim.report.comparison import Comparison
from nutation_sim.report.geometry import plane_basis

__all__ = ["plane_basis", "plot_comparison", "plot_rates", "plot_slider", "plot_spin_axis"]

DPI = 110


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_rates(c: Comparison, path: Path) -> Path:
    """q, r and their envelopes, linear and logarithmic."""
    tel = c.telemetry
    t = tel.t
    amp = np.hypot(tel.q, tel.r)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    top.plot(t, tel.q, lw=0.7, label="q")
    top.plot(t, tel.r, lw=0.7, label="r")
    tt = c.prediction_time
    tau = tt - c.start
    curves = []
    if c.analytic.nutation_root is not None:
        curves.append((f"predicted ({c.model})", c.analytic.nutation_root.real, "C3", "--"))
    if c.other is not None and c.other.nutation_root is not None:
        curves.append((f"predicted ({c.other.model})", c.other.nutation_root.real, "0.5", ":"))
    for label, alpha, color, style in curves:
        env = c.r0 * np.exp(alpha * tau)
        top.plot(tt, env, color=color, ls=style, lw=1.2, label=f"{label} envelope")
        top.plot(tt, -env, color=color, ls=style, lw=1.2)
        bottom.semilogy(tt, env, color=color, ls=style, lw=1.2, label=label)
    top.axvline(c.start, color="k", lw=0.6, alpha=0.5)
    top.set_ylabel("body rate [rad/s]")
    top.legend(loc="upper right", fontsize=8)
    name = "t_grow" if c.growing else "t_hat"
    measured, predicted = (
        (c.fit.t_grow, c.analytic.t_grow) if c.growing else (c.fit.t_hat, c.analytic.t_hat)
    )
    top.set_title(
        f"{c.model} model{' (nutation grows)' if c.growing else ''}: {name} measured "
        + ("n/a" if measured is None else f"{measured:.3f} s")
        + ", predicted "
        + ("n/a" if predicted is None else f"{predicted:.3f} s")
    )
    positive = amp > 0
    bottom.semilogy(t[positive], amp[positive], color="k", lw=0.8, label="|q + i r| measured")
    fit_t = t[(t >= c.fit_start) & (t <= c.fit_end)]
    if fit_t.size and math.isfinite(c.fit.alpha):
        env = c.fit.amplitude * np.exp(c.fit.alpha * (fit_t - c.fit.time))
        bottom.semilogy(fit_t, env, color="C0", lw=1.5, alpha=0.7, label="fit")
    bottom.axvspan(c.start, c.fit_start, color="0.85", label="slider transient (skipped)")
    level, level_label = (10.0, "10 x r0") if c.growing else (0.1, "10 % of r0")
    if c.growing and amp.size and float(np.max(amp)) < level * c.r0:
        level, level_label = 2.0, "2 x r0 (doubling)"
    bottom.axhline(level * c.r0, color="0.3", lw=0.6, ls="-.", label=level_label)
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("lateral rate [rad/s]")
    bottom.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_slider(c: Comparison, path: Path) -> Path | None:
    """y with the travel limits, the linear response and the approximate y_max."""
    tel = c.telemetry
    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    travel = c.parameters.slider_travel
    if tel.y is not None:
        ax.plot(tel.t, tel.y * 1e3, lw=0.8, label="y measured")
    ax.plot(
        c.prediction_time,
        c.prediction_state[:, 2] * 1e3,
        color="C3",
        ls="--",
        lw=1.0,
        label=f"linear response ({c.model})",
    )
    for sign in (1, -1):
        ax.axhline(sign * travel * 1e3, color="k", lw=1.5, label="end stops" if sign > 0 else None)
        if c.y_max_approx is not None:
            ax.axhline(
                sign * c.y_max_approx * 1e3,
                color="C2",
                ls=":",
                label="paper's y_max approx" if sign > 0 else None,
            )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("slider y [mm]")
    ax.set_title(
        "slider motion" + ("" if tel.y is not None else " (predicted only: no y in topic)")
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_spin_axis(c: Comparison, path: Path) -> Path:
    """The spin-axis trace on the inertial plane, as on the paper's time exposures."""
    tel = c.telemetry
    axis = tel.need("spin_axis")
    u, v = plane_basis(axis[0])
    x = axis @ u * 1e3
    y = axis @ v * 1e3
    i0 = int(np.searchsorted(tel.t, c.start))
    with plt.style.context("dark_background"):
        fig, ax = plt.subplots(figsize=(6.0, 6.0))
        ax.plot(x, y, color="#ffe680", lw=0.7, alpha=0.9, label="spin axis (light spot)")
        ax.plot(x[0], y[0], "o", color="w", ms=4, label="t = 0")
        ax.plot(x[i0], y[i0], "s", color="#ff8080", ms=5, label=f"start of decay ({c.start:g} s)")
        ax.plot(x[-1], y[-1], "x", color="#80ff80", ms=7, label="end")
        for radius, style, label in (
            (c.offset_exact, "--", "exact final offset (x to H)"),
            (c.offset_paper, ":", "paper r0/(p+Omega)"),
        ):
            # A growing nutation's spin axis spirals out: it has no final offset.
            if radius is not None and not c.growing:
                phi = np.linspace(0, 2 * math.pi, 200)
                ax.plot(
                    x[i0] + radius * 1e3 * np.cos(phi),
                    y[i0] + radius * 1e3 * np.sin(phi),
                    ls=style,
                    lw=0.8,
                    color="#80c0ff",
                    label=label,
                )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("inertial plane, first axis [mrad]")
        ax.set_ylabel("inertial plane, second axis [mrad]")
        measured = "n/a" if c.offset_measured is None else f"{c.offset_measured * 1e3:.3f} mrad"
        title = (
            "spin-axis trace; the nutation grows: the cone opens"
            if c.growing
            else f"spin-axis trace; final offset {measured}"
        )
        ax.set_title(title, fontsize=10)
        ax.legend(loc="upper right", fontsize=7)
        fig.tight_layout()
        return _save(fig, path)


def plot_comparison(c: Comparison, directory: Path | str) -> list[Path]:
    """All three figures into ``directory``; returns their paths."""
    out = Path(directory)
    paths = [plot_rates(c, out / "rates.png")]
    slider = plot_slider(c, out / "slider.png")
    if slider is not None:
        paths.append(slider)
    paths.append(plot_spin_axis(c, out / "spin_axis.png"))
    return paths
