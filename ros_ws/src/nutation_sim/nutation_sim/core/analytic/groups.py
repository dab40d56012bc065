"""The dimensionless groups of the linearised damper equations, as one value type.

Every analytic result depends on the parameters only through these groups and the
model whose equations they enter. :class:`DynamicGroups` carries them for one
design (floats) or for a grid of designs (numpy arrays that broadcast together);
:func:`dynamic_groups` derives them from :class:`DamperParameters`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nutation_sim.core.models import model_constants
from nutation_sim.core.params import DamperParameters, Model, check_model
from nutation_sim.errors import ParameterError

__all__ = ["LN10", "ComplexArray", "DynamicGroups", "FloatArray", "GroupValue", "dynamic_groups"]

#: ln(10); the paper rounds it to 2.3.
LN10 = math.log(10.0)

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
#: One group's value: a float for one design, an array for a grid of designs.
GroupValue = float | FloatArray

# Group name -> (lowest allowed value, whether the bound itself is allowed).
_BOUNDS: dict[str, tuple[float, bool]] = {
    "spin_rate": (-math.inf, True),
    "inertia_ratio": (0.0, False),
    "mass_ratio": (0.0, True),
    "frequency_ratio": (0.0, True),
    "damping_ratio": (0.0, True),
    "iz_ratio": (0.0, False),
}


def _group_value(name: str, value: ArrayLike) -> GroupValue:
    """``value`` as a float (scalar) or a float64 array; ParameterError if it is not
    real, not finite or below the group's bound."""
    if isinstance(value, bool) or np.iscomplexobj(value):
        raise ParameterError(f"{name} must be real numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be real numbers, got {value!r}") from exc
    low, inclusive = _BOUNDS[name]
    ok = np.isfinite(arr) & ((arr >= low) if inclusive else (arr > low))
    if not np.all(ok):
        bad = arr.reshape(-1)[~ok.reshape(-1)][0]
        relation = ">=" if inclusive else ">"
        raise ParameterError(f"{name} must be finite and {relation} {low:g}, got {bad!r}")
    return float(arr) if arr.ndim == 0 else arr


@dataclass(frozen=True)
class DynamicGroups:
    """The groups the linear equations contain, and the model they enter.

    Each group is a float or a numpy array; arrays broadcast together, so one
    instance can stand for a whole sweep. ``mass_ratio``, ``frequency_ratio`` and
    ``damping_ratio`` are those of the effective slider mass m_eff (the reduced mass
    on a free-floating mount), which is what the equations contain.

    Attributes:
        spin_rate: p [rad/s], finite.
        inertia_ratio: sigma = Ix/Iy [1], > 0.
        mass_ratio: mu = m_eff a^2 / Iy [1], >= 0.
        frequency_ratio: omega_n/p with omega_n = sqrt(K/m_eff) [1], >= 0.
        damping_ratio: lambda = c / (2 sqrt(K m_eff)) [1], >= 0.
        iz_ratio: Iz/Iy [1], > 0; the paper's model assumes 1 and ignores it.
        model: 'paper' (the published quartic) or 'coupled' (the linearised
            coupled model).
        slider_offset: a [m], > 0, to turn the scaled slider coordinate
            eta = y/a into metres; nan when only the dimensionless groups are known.

    Raises:
        ParameterError: a group that is not real and finite, or out of its range;
            an unknown model.
    """

    spin_rate: GroupValue
    inertia_ratio: GroupValue
    mass_ratio: GroupValue
    frequency_ratio: GroupValue
    damping_ratio: GroupValue
    iz_ratio: GroupValue = 1.0
    model: Model = "paper"
    slider_offset: float = math.nan

    def __post_init__(self) -> None:
        for name in _BOUNDS:
            object.__setattr__(self, name, _group_value(name, getattr(self, name)))
        object.__setattr__(self, "model", check_model(self.model))
        offset = self.slider_offset
        if isinstance(offset, bool) or not isinstance(offset, (int, float, np.floating)):
            raise ParameterError(f"slider_offset must be a number [m], got {offset!r}")
        if not (math.isnan(offset) or (math.isfinite(offset) and offset > 0.0)):
            raise ParameterError(f"slider_offset must be finite and > 0 m, got {offset!r}")
        object.__setattr__(self, "slider_offset", float(offset))

    @classmethod
    def of(
        cls,
        spin_rate: ArrayLike,
        inertia_ratio: ArrayLike,
        mass_ratio: ArrayLike,
        frequency_ratio: ArrayLike,
        damping_ratio: ArrayLike,
        *,
        iz_ratio: ArrayLike = 1.0,
        model: str = "paper",
        slider_offset: float = math.nan,
    ) -> DynamicGroups:
        """The groups from numbers or anything numpy turns into float arrays.

        Raises:
            ParameterError: as for the constructor.
        """
        return cls(
            _group_value("spin_rate", spin_rate),
            _group_value("inertia_ratio", inertia_ratio),
            _group_value("mass_ratio", mass_ratio),
            _group_value("frequency_ratio", frequency_ratio),
            _group_value("damping_ratio", damping_ratio),
            _group_value("iz_ratio", iz_ratio),
            check_model(model),
            slider_offset,
        )

    @property
    def omega_n(self) -> GroupValue:
        """sqrt(K/m_eff) = (omega_n/p) p [rad/s]."""
        return self.frequency_ratio * self.spin_rate

    @property
    def nutation_frequency(self) -> GroupValue:
        """Omega = p (sigma - 1) [rad/s], the paper's rigid-body nutation frequency."""
        return self.spin_rate * (self.inertia_ratio - 1.0)

    def broadcast(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(p, sigma, mu, omega_n/p, lambda, Iz/Iy) as float64 arrays of one shape."""
        p, sigma, mu, f, lam, kappa = (
            np.asarray(v, dtype=np.float64)
            for v in np.broadcast_arrays(
                self.spin_rate,
                self.inertia_ratio,
                self.mass_ratio,
                self.frequency_ratio,
                self.damping_ratio,
                self.iz_ratio,
            )
        )
        return p, sigma, mu, f, lam, kappa

    def replace(self, **changes: Any) -> DynamicGroups:
        """A copy with ``changes`` applied (e.g. a grid of ``frequency_ratio``),
        validated again."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ParameterError(f"unknown group(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)


def dynamic_groups(params: DamperParameters, model: str = "paper") -> DynamicGroups:
    """The groups of ``params`` as seen by ``model`` (reduced mass when free-floating).

    Raises:
        ParameterError: ``model`` is unknown or does not accept ``params``.
    """
    C = model_constants(params, model)
    omega_n = math.sqrt(C.k / C.m)
    return DynamicGroups(
        spin_rate=params.spin_rate,
        inertia_ratio=C.ix / C.iy,
        mass_ratio=C.m * C.a**2 / C.iy,
        frequency_ratio=omega_n / params.spin_rate,
        damping_ratio=C.c / (2.0 * math.sqrt(C.k * C.m)),
        iz_ratio=C.iz / C.iy,
        model=C.model,
        slider_offset=C.a,
    )
