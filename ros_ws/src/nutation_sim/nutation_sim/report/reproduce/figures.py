"""The reproduction's figures (matplotlib, Agg backend, PNG files) from its numbers.

Each function draws one figure from the values of :mod:`.numbers`, writes it into
the output directory and returns its file name (what the report links to).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from nutation_sim.core.telemetry import Telemetry
from nutation_sim.report.geometry import plane_basis
from nutation_sim.report.reproduce.cases import (
    F_RES,
    IMPULSE_TIME,
    LAMBDA,
    MU_FIGS,
    SIGMA,
    SpinTableCase,
    sci,
)
from nutation_sim.report.reproduce.numbers import (
    TRACE_DURATION,
    DesignCurves,
    FHalf,
    InverseTransforms,
    ModelCurves,
    MuScaling,
    Runs,
    Unstable,
    YMaxRatios,
)

__all__ = [
    "plot_approximations",
    "plot_design_curves",
    "plot_models",
    "plot_mu_scaling",
    "plot_quartic_response",
    "plot_spin_axis_traces",
    "plot_spin_table_rates",
    "plot_unstable",
]

DPI = 110


def _save(fig: Any, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path.name


def plot_quartic_response(out: Path, inv: InverseTransforms, case: SpinTableCase) -> str:
    """``quartic_response.png``: the residue inversion against the integrated equations."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(inv.t, inv.r, label="r, residues of r*/r0")
    ax.plot(inv.t, inv.r_integrated, "--", label="r, integrated linear equations")
    ax.plot(inv.t, inv.q, label="q, residues")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("rate [rad/s]")
    ax.set_title(f"spin-table case, r(0) = {case.r0:g} rad/s: inverse transforms", fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, out / "quartic_response.png")


def plot_approximations(out: Path, fh: FHalf, ratios: YMaxRatios, case: SpinTableCase) -> str:
    """``approximations.png``: F/2's error over omega_n/p, and y_max approx / exact."""
    f = fh.f
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    a1.plot(f[fh.ok], fh.dev * 100, label=f"mu = {sci(MU_FIGS)} (Figs. 3-5)")
    a1.plot(f[fh.ok_t], fh.dev_t * 100, label=f"mu = {sci(case.groups['mass_ratio'])} (spin table)")
    a1.axhline(0, color="k", lw=0.5)
    a1.set_xlabel("omega_n/p")
    a1.set_ylabel("t_hat(F/2) / t_hat(exact) - 1 [%]")
    a1.set_title(f"damping time, sigma {SIGMA}, lambda {LAMBDA}", fontsize=9)
    a1.legend(fontsize=8)
    for label, rows in (("mu 6.46e-4, p 8.79", ratios.figs), ("spin table", ratios.table)):
        a2.semilogy([r[0] for r in rows], [r[1] for r in rows], "o-", label=label)
    a2.axvline(F_RES, color="0.5", ls=":", label="resonance sqrt(1+(sigma-1)^2)")
    a2.axvline(case.groups["frequency_ratio"], color="0.3", ls="--", label="test design point")
    a2.axhline(1, color="k", lw=0.5)
    a2.set_xlabel("omega_n/p")
    a2.set_ylabel("y_max approx / exact linear")
    a2.set_title("slider amplitude", fontsize=9)
    a2.legend(fontsize=8)
    return _save(fig, out / "approximations.png")


def plot_design_curves(out: Path, dc: DesignCurves) -> str:
    """``design_curves.png``: Figs. 3-5 with their optima."""
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for k, (th, (p, f_opt, t_min, _)) in enumerate(zip(dc.t_hat, dc.rows, strict=True)):
        ok = np.isfinite(th)
        ax.semilogy(dc.f[ok], th[ok], color=f"C{k}", label=f"Fig. {3 + k}: p = {p} rad/s")
        ax.plot(f_opt, t_min, "o", color=f"C{k}", mfc="none")
    ax.axvline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("omega_n/p")
    ax.set_ylabel("t_hat [s]")
    ax.set_title(
        f"Figs. 3-5 reproduced: mu = {MU_FIGS}, sigma = {SIGMA} and lambda = {LAMBDA} assumed",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, out / "design_curves.png")


def plot_mu_scaling(out: Path, ms: MuScaling) -> str:
    """``mu_scaling.png``: t_hat mu, normalised, over mu."""
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    ax.semilogx(ms.mus, ms.product / ms.product[0], label="t_hat mu, normalised")
    ax.axvline(ms.table_mu, color="0.5", ls=":", label="spin table mu")
    ax.axvline(MU_FIGS, color="0.7", ls="--", label="Figs. 3-5 mu")
    ax.set_xlabel("mu = m a^2 / I_y")
    ax.set_ylabel("t_hat * mu / (its mu -> 0 value)")
    ax.set_title("omega_n/p = 1.1, p = 8.79 rad/s", fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, out / "mu_scaling.png")


def plot_unstable(out: Path, un: Unstable, case: SpinTableCase) -> str:
    """``unstable.png``: the slider at omega_n/p = 0.9 (both models) and at the table's."""
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.plot(un.bad.t, un.bad.need("y") * 1e3, label="omega_n/p = 0.9 (paper model)")
    ax.plot(
        un.bad_coupled.t,
        un.bad_coupled.need("y") * 1e3,
        "--",
        label="omega_n/p = 0.9 (coupled model)",
    )
    ax.plot(
        un.good.t,
        un.good.need("y") * 1e3,
        label=f"omega_n/p = {case.groups['frequency_ratio']:.3g}",
    )
    for s in (1, -1):
        ax.axhline(s * un.travel * 1e3, color="k", lw=1.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("slider y [mm]")
    ax.set_title(
        f"spin table, r(0) = {un.r0} rad/s, end stops at +-{un.travel * 1e3:g} mm", fontsize=9
    )
    ax.legend(fontsize=8)
    return _save(fig, out / "unstable.png")


def plot_spin_axis_traces(out: Path, traces: tuple[Telemetry, Telemetry]) -> str:
    """``spin_axis_traces.png``: the light spot with the damper and without (Figs. 7, 8)."""
    with plt.style.context("dark_background"):
        fig, axes = plt.subplots(1, 2, figsize=(10, 5))
        for ax, tr, title in (
            (axes[0], traces[0], "with damper (Fig. 7)"),
            (axes[1], traces[1], "without damper (Fig. 8)"),
        ):
            axis = tr.need("spin_axis")
            u, v = plane_basis(axis[0])
            ax.plot(axis @ u * 1e3, axis @ v * 1e3, color="#ffe680", lw=0.8)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(
                f"{title}: {TRACE_DURATION:g} s exposure, impulse at {IMPULSE_TIME:g} s", fontsize=9
            )
            ax.set_xlabel("mrad")
            ax.set_ylabel("mrad")
        return _save(fig, out / "spin_axis_traces.png")


def plot_spin_table_rates(out: Path, runs: Runs, case: SpinTableCase) -> str:
    """``spin_table.png``: |q + i r| of both models against their predicted envelopes."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for model, (tr, comp) in runs.items():
        ax.semilogy(tr.t, np.hypot(tr.q, tr.r), lw=0.8, label=f"|q + i r|, {model} model")
        nut = comp.analytic.nutation_root
        if nut is not None:
            tt = tr.t[tr.t >= IMPULSE_TIME]
            ax.semilogy(
                tt,
                comp.r0 * np.exp(nut.real * (tt - IMPULSE_TIME)),
                "--",
                lw=1,
                label=f"predicted, {model}",
            )
    ax.axhline(0.1 * case.r0, color="0.4", ls=":", label="10 %")
    ax.axvline(IMPULSE_TIME + 6.0, color="0.6", ls="-.", label="6 s after the impulse")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("lateral rate [rad/s]")
    ax.set_ylim(1e-4, 1)
    g = case.groups
    ax.set_title(
        f"spin table: {g['spin_rate'] / (2 * np.pi):g} cps, mu {sci(g['mass_ratio'])}, "
        f"omega_n/p {g['frequency_ratio']:.3g}, lambda {g['damping_ratio']:.3g} "
        f"(sigma {g['inertia_ratio']:.3g} assumed)",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    return _save(fig, out / "spin_table.png")


def plot_models(out: Path, mc: ModelCurves) -> str:
    """``models.png``: decay rate coupled / paper over sigma, per mu, with first order."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for mu, ratio in zip(mc.mus, mc.ratios, strict=True):
        ax.plot(mc.sigmas, ratio, label=f"mu = {mu:g}")
    ax.plot(mc.sigmas, mc.first_order, "k--", lw=1, label="1 + 2(sigma-1)/(1+(sigma-1)^2)")
    ax.set_xlabel("sigma = Ix/Iy")
    ax.set_ylabel("decay rate, coupled / paper")
    ax.set_title(f"omega_n/p = 1.1, lambda = {LAMBDA}", fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, out / "models.png")
