"""Reference parameter sets of the core tests (imported by the tests and conftest)."""

from __future__ import annotations

import math
from pathlib import Path

from nutation_sim.core import DamperParameters

CONFIG_DIR = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim" / "config"

#: Spin table: p = 3 cps, mu = 1.35e-2, omega_n/p = 1.1, lambda = 0.5, sigma = 1.2 (assumed).
SPIN_TABLE_GROUPS = {
    "spin_rate": 6.0 * math.pi,
    "inertia_ratio": 1.2,
    "mass_ratio": 1.35e-2,
    "frequency_ratio": 1.1,
    "damping_ratio": 0.5,
}


def spin_table() -> DamperParameters:
    return DamperParameters.from_groups(
        **SPIN_TABLE_GROUPS, inertia_transverse=0.4, slider_offset=0.15, slider_travel=0.025
    )


def figure_case(spin_rate: float, frequency_ratio: float = 1.1) -> DamperParameters:
    """Figs. 3-5: mu = 6.46e-4 at the given p; sigma = 1.2 and lambda = 0.5 assumed."""
    return DamperParameters.from_groups(
        spin_rate=spin_rate,
        inertia_ratio=1.2,
        mass_ratio=6.46e-4,
        frequency_ratio=frequency_ratio,
        damping_ratio=0.5,
        inertia_transverse=100.0,
        slider_offset=0.5,
    )


def lively(**changes: float) -> DamperParameters:
    """A strongly coupled case (mu = 0.05, sigma = 1.8) that makes every term count."""
    params = DamperParameters.from_groups(
        spin_rate=10.0,
        inertia_ratio=1.8,
        mass_ratio=0.05,
        frequency_ratio=1.3,
        damping_ratio=0.2,
        inertia_transverse=2.0,
        slider_offset=0.3,
        slider_travel=0.5,
    )
    return params.replace(**changes) if changes else params
