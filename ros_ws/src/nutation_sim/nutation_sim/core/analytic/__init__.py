"""Analytic predictions of the nutation decay: the paper's quartic and its offspring.

* :mod:`~nutation_sim.core.analytic.groups`: :class:`DynamicGroups`, the
  dimensionless groups (sigma, mu, omega_n/p, lambda, Iz/Iy) and the model they
  enter, for one design or a broadcast grid of designs.
* :mod:`~nutation_sim.core.analytic.roots`: the linearised state matrices, the
  paper's quartic, their roots and t_hat, vectorised over groups.
* :mod:`~nutation_sim.core.analytic.design`: the same for one
  :class:`~nutation_sim.core.params.DamperParameters` design, and the omega_n
  that damps fastest.
* :mod:`~nutation_sim.core.analytic.approximations`: the paper's closed forms
  (F/2, y_max, the spin-axis displacement) and when they apply.
* :mod:`~nutation_sim.core.analytic.response`: the exact linear response and the
  final spin-axis offset.
* :mod:`~nutation_sim.core.analytic.prediction`: :func:`predict` and
  :class:`Prediction`, with its message and JSON forms.

The nutation root is the root with positive imaginary part nearest i Omega in the
complex plane (see :func:`nutation_roots` for why not "imaginary part nearest
Omega" alone). To first order in mu the coupled model's nutation decay rate is the
paper's times 1 + 2 (sigma - 1)/(1 + (sigma - 1)^2), whatever omega_n and lambda:
the slider's Coriolis force 2 m p y', which the paper leaves out, adds a moment
about y that is in phase with the nutation. A free-floating mount enters through
the reduced mass m_eff: mu, omega_n and lambda are then those of m_eff.

Units: rates and frequencies rad/s, times s, roots 1/s (real) and rad/s (imaginary).
"""

from nutation_sim.core.analytic.approximations import (
    approx_damping_factor,
    approx_damping_time,
    paper_not_applicable,
    spin_axis_displacement,
    y_max_approx,
)
from nutation_sim.core.analytic.design import (
    ModelComparison,
    compare_models,
    damping_time,
    linear_state_matrix,
    nutation_root,
    optimal_omega_n,
)
from nutation_sim.core.analytic.groups import LN10, DynamicGroups, dynamic_groups
from nutation_sim.core.analytic.prediction import Prediction, predict
from nutation_sim.core.analytic.response import (
    LinearResponse,
    final_offset_angle,
    linear_response,
    spin_axis_final_offset_linear,
)
from nutation_sim.core.analytic.roots import (
    damping_times,
    linear_roots,
    nutation_roots,
    quartic_coefficients,
    state_matrix,
)

__all__ = [
    "LN10",
    "DynamicGroups",
    "LinearResponse",
    "ModelComparison",
    "Prediction",
    "approx_damping_factor",
    "approx_damping_time",
    "compare_models",
    "damping_time",
    "damping_times",
    "dynamic_groups",
    "final_offset_angle",
    "linear_response",
    "linear_roots",
    "linear_state_matrix",
    "nutation_root",
    "nutation_roots",
    "optimal_omega_n",
    "paper_not_applicable",
    "predict",
    "quartic_coefficients",
    "spin_axis_displacement",
    "spin_axis_final_offset_linear",
    "state_matrix",
    "y_max_approx",
]
