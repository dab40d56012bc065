"""Estimators of the nutation decay from body rates (numpy and scipy only, no rclpy).

- :func:`fit_decay`: batch fit (matrix pencil seed, nonlinear least squares).
- :class:`OnlineDecayEstimator`: EKF on the elliptic nutation [w1, w2, alpha, Omega]
  (two counter-rotating phasors with a common pole), one sample at a time; the
  filter itself (state, exact propagation, update) is
  :mod:`~nutation_sim.estimation.phasor_filter`.
- :mod:`~nutation_sim.estimation.crb`: the Cramer-Rao bounds they are measured against.
- :class:`DecayFit`: the result, mirroring ``nutation_msgs/msg/DecayEstimate``.
"""

from __future__ import annotations

from nutation_sim.estimation.batch import fit_decay
from nutation_sim.estimation.crb import (
    crb_alpha,
    crb_alpha_elliptic,
    crb_alpha_limit,
    crb_alpha_times,
    crb_elliptic,
    crb_omega,
    crb_t_grow,
    crb_t_hat,
    fisher_information,
)
from nutation_sim.estimation.detection import detection_statistic, detection_threshold
from nutation_sim.estimation.lateral import axis_ratio, lateral_signal, nutation_frequency
from nutation_sim.estimation.online import OnlineDecayEstimator
from nutation_sim.estimation.pencil import matrix_pencil
from nutation_sim.estimation.result import (
    DecayFit,
    FitStatus,
    damping_time,
    damping_time_interval,
    damping_time_std,
    growth_time,
    growth_time_interval,
)

__all__ = [
    "DecayFit",
    "FitStatus",
    "OnlineDecayEstimator",
    "axis_ratio",
    "crb_alpha",
    "crb_alpha_elliptic",
    "crb_alpha_limit",
    "crb_alpha_times",
    "crb_elliptic",
    "crb_omega",
    "crb_t_grow",
    "crb_t_hat",
    "damping_time",
    "damping_time_interval",
    "damping_time_std",
    "detection_statistic",
    "detection_threshold",
    "fisher_information",
    "fit_decay",
    "growth_time",
    "growth_time_interval",
    "lateral_signal",
    "matrix_pencil",
    "nutation_frequency",
]
