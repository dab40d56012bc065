"""Design curves across the sign change of sigma - 1: t_hat where the nutation decays
(the free satellite, sigma > 1), t_grow where it grows (the stack before separation,
sigma < 1), for the paper's Figs. 3-5 spin rates, and their figure.

A damper tuned for the free satellite (omega_n / p, lambda fixed) is carried across
sigma: the curves show how slowly it destabilises the stack compared with how fast it
damps the satellite. Vectorised over (spin rate, sigma) through
:class:`~nutation_sim.core.analytic.DynamicGroups`. Units: rates rad/s, times s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.analytic import DynamicGroups, damping_times
from nutation_sim.core.analytic.roots import growth_times
from nutation_sim.core.params import MODELS

__all__ = ["DesignCurves", "design_curves", "plot_design_curves"]

FloatArray = NDArray[np.float64]
#: The paper's Figs. 3-5 spin rates [rad/s].
FIGURE_SPIN_RATES = (8.79, 11.3, 18.8)
#: Their mass ratio m a^2 / Iy [1].
FIGURE_MASS_RATIO = 6.46e-4


@dataclass(frozen=True)
class DesignCurves:
    """t_hat and t_grow over (spin rate, sigma) for one model.

    Attributes:
        model: 'paper' or 'coupled'.
        spin_rates: p [rad/s], shape (P,); sigmas: Ix/Iy [1], shape (S,).
        t_hat: damping time to 10 % [s], shape (P, S); nan where it does not decay.
        t_grow: time to grow tenfold [s], shape (P, S); nan where it does not grow.
        mass_ratio, frequency_ratio, damping_ratio: the fixed groups [1].
    """

    model: str
    spin_rates: FloatArray
    sigmas: FloatArray
    t_hat: FloatArray
    t_grow: FloatArray
    mass_ratio: float
    frequency_ratio: float
    damping_ratio: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: nan as None."""

        def rows(a: FloatArray) -> list[list[float | None]]:
            return [[float(v) if np.isfinite(v) else None for v in row] for row in a]

        return {
            "model": self.model,
            "spin_rates": self.spin_rates.tolist(),
            "sigmas": self.sigmas.tolist(),
            "t_hat": rows(self.t_hat),
            "t_grow": rows(self.t_grow),
            "mass_ratio": self.mass_ratio,
            "frequency_ratio": self.frequency_ratio,
            "damping_ratio": self.damping_ratio,
        }


def design_curves(
    model: str,
    sigmas: FloatArray,
    *,
    spin_rates: tuple[float, ...] = FIGURE_SPIN_RATES,
    mass_ratio: float = FIGURE_MASS_RATIO,
    frequency_ratio: float = 1.1,
    damping_ratio: float = 0.5,
) -> DesignCurves:
    """t_hat (decay) and t_grow (growth) of ``model`` over spin rates x ``sigmas``.

    Where the nutation decays but another root does not (the slider mode), t_hat is
    nan: the damper there is unusable, not slow.
    """
    p = np.asarray(spin_rates, dtype=np.float64)[:, None]
    s = np.asarray(sigmas, dtype=np.float64)[None, :]
    groups = DynamicGroups.of(p, s, mass_ratio, frequency_ratio, damping_ratio, model=model)
    t_hat = damping_times(groups)
    t_grow = growth_times(groups)
    return DesignCurves(
        model=model,
        spin_rates=p[:, 0].copy(),
        sigmas=s[0].copy(),
        t_hat=np.where(np.isfinite(t_hat), t_hat, np.nan),
        t_grow=np.where(np.isfinite(t_grow), t_grow, np.nan),
        mass_ratio=mass_ratio,
        frequency_ratio=frequency_ratio,
        damping_ratio=damping_ratio,
    )


def plot_design_curves(curves: list[DesignCurves], path: Path) -> Path:
    """One panel per model: t_hat (solid) and t_grow (dashed) against sigma, log time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(6.0 * len(curves), 4.6), sharey=True)
    for ax, c in zip(np.atleast_1d(axes), curves, strict=True):
        for k, p in enumerate(c.spin_rates):
            color = f"C{k}"
            ax.semilogy(c.sigmas, c.t_hat[k], color=color, lw=1.5, label=f"t_hat, p = {p:g} rad/s")
            ax.semilogy(
                c.sigmas, c.t_grow[k], color=color, lw=1.5, ls="--", label=f"t_grow, p = {p:g}"
            )
        ax.axvline(1.0, color="k", lw=0.7, alpha=0.6)
        # Both times diverge at sigma = 1, where the damper is not driven.
        ax.set_ylim(10.0, 1e5)
        ax.set_xlabel("inertia ratio sigma = Ix / Iy [1]")
        ax.set_title(
            f"{c.model} model: mu = {c.mass_ratio:g}, omega_n/p = {c.frequency_ratio:g}, "
            f"lambda = {c.damping_ratio:g}",
            fontsize=9,
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.text(0.32, 0.03, "stack: grows", transform=ax.get_xaxis_transform(), fontsize=8)
        ax.text(
            1.05, 0.03, "free satellite: decays", transform=ax.get_xaxis_transform(), fontsize=8
        )
    first = np.atleast_1d(axes)[0]
    first.set_ylabel("time to 10 % (t_hat) or to 10 x (t_grow) [s]")
    first.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def all_models(sigmas: FloatArray, **groups: Any) -> list[DesignCurves]:
    """:func:`design_curves` for every model."""
    return [design_curves(model, sigmas, **groups) for model in MODELS]
