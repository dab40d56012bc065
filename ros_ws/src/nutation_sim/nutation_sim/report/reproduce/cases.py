"""The cases the reproduction checks: the design curves of Figs. 3-5 and the spin table.

The design curves' mu and p are the paper's own numbers; it gives neither sigma nor
their lambda, so both are assumed here. The spin-table test is read from the shipped
``config/spin_table.yaml`` (sigma assumed there too).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.shipped import shipped_config
from nutation_sim.core.params import DamperParameters

__all__ = [
    "F_RES",
    "IMPULSE_TIME",
    "LAMBDA",
    "MU_FIGS",
    "P_FIGS",
    "SIGMA",
    "SpinTableCase",
    "sci",
    "spin_table_case",
]

#: sigma = Ix/Iy [1] of the design curves: assumed, not in the paper.
SIGMA = 1.2
#: Damping ratio lambda [1] of Figs. 3-5: assumed, the test damper's value.
LAMBDA = 0.5
#: mu = m a^2 / I_y [1] of Figs. 3-5.
MU_FIGS = 6.46e-4
#: Spin rates p of Figs. 3, 4 and 5 [rad/s].
P_FIGS = (8.79, 11.3, 18.8)
#: omega_n/p of the slider resonance, sqrt(1 + (sigma - 1)^2) [1].
F_RES = math.sqrt(1.0 + (SIGMA - 1.0) ** 2)
#: Time of the spin-table impulse [s].
IMPULSE_TIME = 1.0

#: The paper's groups, the arguments of :meth:`DamperParameters.from_groups`.
_GROUPS = ("spin_rate", "inertia_ratio", "mass_ratio", "frequency_ratio", "damping_ratio")


@dataclass(frozen=True)
class SpinTableCase:
    """The paper's spin-table test as ``config/spin_table.yaml`` ships it.

    Attributes:
        params: the file's parameters (SI units, pivot mount).
        r0: the lateral rate the impulse gives, the file's initial r [rad/s].
    """

    params: DamperParameters
    r0: float

    @property
    def groups(self) -> dict[str, float]:
        """The paper's groups of :attr:`params` (see :meth:`DamperParameters.to_groups`)."""
        return self.params.to_groups()

    @property
    def impulse(self) -> tuple[float, float, float]:
        """The angular impulse about body z that gives r0, I_y r0 [N m s]."""
        return (0.0, 0.0, self.params.inertia_transverse * self.r0)

    def with_groups(self, **changes: float) -> DamperParameters:
        """The table with some of the paper's groups changed, at the same scale
        (I_y, a, travel and mount kept)."""
        groups = self.groups
        values = {name: groups[name] for name in _GROUPS}
        values.update(changes)
        P = self.params
        return DamperParameters.from_groups(
            **values,
            inertia_transverse=P.inertia_transverse,
            slider_offset=P.slider_offset,
            slider_travel=P.slider_travel,
            mount=P.mount,
        )


@functools.cache
def spin_table_case() -> SpinTableCase:
    """The spin-table test from the shipped ``config/spin_table.yaml``.

    Raises:
        ParameterError: the file is missing or invalid.
    """
    params, _, initial = load_parameters(shipped_config())
    return SpinTableCase(params=params, r0=initial.r)


def sci(x: float) -> str:
    """``x`` in the paper's short scientific notation, three digits: 0.0135 -> '1.35e-2'."""
    mantissa, exponent = f"{x:.2e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"
