"""The linearisation of one damper design: its matrix, nutation root, t_hat and
the slider frequency that damps fastest.

Each function takes :class:`~nutation_sim.core.params.DamperParameters` and a model
name, derives the groups (:func:`~nutation_sim.core.analytic.groups.dynamic_groups`)
and evaluates the vectorised forms of :mod:`~nutation_sim.core.analytic.roots` at
that one point. Units: rates rad/s, times s, roots 1/s + i rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.core.analytic.groups import LN10, ComplexArray, FloatArray, dynamic_groups
from nutation_sim.core.analytic.roots import damping_times, roots_and_nutation, state_matrix
from nutation_sim.core.params import DamperParameters, Model, check_model
from nutation_sim.errors import ParameterError

__all__ = [
    "ModelComparison",
    "compare_models",
    "damping_time",
    "golden_section_minimum",
    "linear_state_matrix",
    "nutation_root",
    "optimal_omega_n",
    "roots_of",
]


def linear_state_matrix(params: DamperParameters, model: str = "paper") -> FloatArray:
    """4x4 linearised matrix at steady spin for x = (q, r, y, y_dot) in SI [1/s]."""
    g = dynamic_groups(params, model)
    A = state_matrix(g)
    scale = np.array([1.0, 1.0, g.slider_offset, g.slider_offset])
    out: FloatArray = A * scale[:, None] / scale[None, :]
    return out


def roots_of(params: DamperParameters, model: Model) -> tuple[ComplexArray, complex]:
    """(the four roots, the nutation root) of ``model`` for ``params`` [1/s + i rad/s]."""
    roots, nut = roots_and_nutation(dynamic_groups(params, model))
    return roots, complex(nut)


def nutation_root(params: DamperParameters, model: str = "paper") -> complex:
    """The nutation root alpha + i beta of ``model`` [1/s + i rad/s]."""
    return roots_of(params, check_model(model))[1]


def damping_time(params: DamperParameters, model: str = "paper") -> float | None:
    """t_hat = ln(10)/|alpha| [s], or None when the nutation does not decay."""
    alpha = nutation_root(params, model).real
    return LN10 / abs(alpha) if alpha < 0.0 else None


#: 1/phi, the golden section's interval reduction per evaluation [1].
_INVERSE_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def golden_section_minimum(
    f: Callable[[float], float], low: float, high: float, *, xatol: float
) -> float:
    """The minimiser of ``f`` on [low, high], to within ``xatol``, by golden-section
    search: each evaluation shrinks the bracket by 1/phi, keeping the better of its
    two interior points. Needs ``f`` unimodal on the bracket (the caller brackets the
    minimum of a scan first).

    Raises:
        ParameterError: an empty bracket or a non-positive tolerance.
    """
    if not (low < high and xatol > 0.0):
        raise ParameterError(f"need low < high and xatol > 0, got [{low}, {high}], {xatol}")
    a, b = low, high
    c, d = b - _INVERSE_GOLDEN * (b - a), a + _INVERSE_GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    while b - a > xatol:
        if fc <= fd:  # the minimum lies in [a, d]
            b, d, fd = d, c, fc
            c = b - _INVERSE_GOLDEN * (b - a)
            fc = f(c)
        else:  # in [c, b]
            a, c, fc = c, d, fd
            d = a + _INVERSE_GOLDEN * (b - a)
            fd = f(d)
    return c if fc <= fd else d


def optimal_omega_n(
    params: DamperParameters,
    model: str = "paper",
    *,
    upper_ratio: float = 3.0,
    points: int = 600,
) -> float | None:
    """The slider natural frequency sqrt(K/m_eff) that minimises t_hat [rad/s].

    A vectorised scan of omega_n/p over (lower, ``upper_ratio``], the lower end just
    above p (or at the stability bound), then a bounded scalar minimisation around
    the best scan point. None if no omega_n in the range gives a stable decay.
    """
    checked = check_model(model)
    g = dynamic_groups(params, checked)
    p, sigma, mu = float(g.spin_rate), float(g.inertia_ratio), float(g.mass_ratio)
    lower = 1.0
    omega = p * (sigma - 1.0)
    if checked == "paper" and omega > mu * p:
        # c0 > 0  <=>  (omega_n/p)^2 > Omega / (Omega - mu p): the slider mode's bound.
        lower = math.sqrt(omega / (omega - mu * p))
    lower *= 1.0 + 1e-9
    upper = max(upper_ratio, 2.0 * math.hypot(1.0, sigma - 1.0))
    ratios = np.geomspace(lower, upper, points)

    def grid(f: ArrayLike) -> FloatArray:
        return damping_times(g.replace(frequency_ratio=f))

    values = grid(ratios)
    finite = np.isfinite(values)
    if not np.any(finite):
        return None
    best = int(np.argmin(np.where(finite, values, np.inf)))
    lo = ratios[max(best - 1, 0)]
    hi = ratios[min(best + 1, points - 1)]

    def objective(f: float) -> float:
        value = float(grid(f))
        return value if math.isfinite(value) else 1e300

    x = golden_section_minimum(objective, float(lo), float(hi), xatol=float(1e-10 * hi))
    f_best = x if objective(x) <= values[best] else ratios[best]
    return float(f_best * p)


@dataclass(frozen=True)
class ModelComparison:
    """Nutation roots of both models for one parameter set.

    Attributes: paper_root, coupled_root [1/s + i rad/s]; decay_ratio =
    alpha_coupled/alpha_paper [1]; frequency_ratio = beta_coupled/beta_paper [1].
    """

    paper_root: complex
    coupled_root: complex
    decay_ratio: float
    frequency_ratio: float


def compare_models(params: DamperParameters) -> ModelComparison:
    """How the coupled model's nutation root differs from the paper's."""
    paper = nutation_root(params, "paper")
    coupled = nutation_root(params, "coupled")
    return ModelComparison(paper, coupled, coupled.real / paper.real, coupled.imag / paper.imag)
