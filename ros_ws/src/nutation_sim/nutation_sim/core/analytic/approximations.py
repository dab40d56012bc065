"""The paper's closed-form approximations: decay factor, slider amplitude, spin-axis
displacement, and when the paper's model applies at all.

These hold for the paper's model (Iz = Iy); :func:`paper_not_applicable` says why they
do not describe a body. The equations, and so F/2, hold for any sigma: F/2 changes sign
with sigma - 1, and for a minor-axis spinner (sigma < 1) -F/2 approximates the growth
rate of the nutation. Units: rates rad/s, times s, lengths m, angles rad.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nutation_sim.core.analytic.groups import LN10, DynamicGroups, FloatArray, dynamic_groups
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError

__all__ = [
    "approx_damping_factor",
    "approx_damping_time",
    "approx_growth_time",
    "paper_applicable",
    "paper_not_applicable",
    "spin_axis_displacement",
    "y_max_approx",
]


def approx_damping_factor(groups: DynamicGroups) -> FloatArray:
    """The paper's approximate F/2 [1/s] (r ~ r0 exp(-F t/2) cos Omega t) over the
    groups' broadcast shape:

    F/2 = mu lambda w sigma (sigma-1) [1 + (sigma-1)^2]
          / {[f^2 - 1 - (sigma-1)^2]^2 + 4 lambda^2 f^2 (sigma-1)^2},  f = w/p.

    The paper's formula whatever ``groups.model`` (``iz_ratio`` does not enter it);
    negative for sigma < 1 (the nutation grows at -F/2), 0 at sigma = 1; nan or inf
    where the denominator vanishes.
    """
    p, sigma, mu, f, lam, _ = groups.broadcast()
    s1 = sigma - 1.0
    num = mu * lam * f * p * sigma * s1 * (1.0 + s1**2)
    den = (f**2 - 1.0 - s1**2) ** 2 + 4.0 * lam**2 * f**2 * s1**2
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = num / den
    return out


def approx_damping_time(groups: DynamicGroups) -> FloatArray:
    """t_hat_approx = ln(10) / (F/2) [s] of :func:`approx_damping_factor`; inf where
    F/2 <= 0."""
    half_f = approx_damping_factor(groups)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = np.where(half_f > 0.0, LN10 / half_f, np.inf)
    return out


def approx_growth_time(groups: DynamicGroups) -> FloatArray:
    """t_grow_approx = ln(10) / (-F/2) [s], the paper's formula for a growing nutation
    (F/2 < 0, sigma < 1); inf where F/2 >= 0."""
    half_f = approx_damping_factor(groups)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = np.where(half_f < 0.0, LN10 / -half_f, np.inf)
    return out


def y_max_approx(params: DamperParameters, initial_r: float) -> float | None:
    """The paper's y_max ~ r0 a (p + Omega)/(2 lambda omega_n |Omega|) [m]: the slider
    amplitude while the lateral rate is r0 (for a growing nutation it grows with it);
    None if lambda = 0 or Omega = 0."""
    g = dynamic_groups(params, "paper")
    p = float(g.spin_rate)
    omega = float(g.nutation_frequency)
    denom = 2.0 * float(g.damping_ratio) * float(g.omega_n) * abs(omega)
    if denom == 0.0:
        return None
    return abs(initial_r) * g.slider_offset * (p + omega) / denom


def spin_axis_displacement(
    params: DamperParameters, t: ArrayLike, initial_r: float, *, decay_rate: float | None = None
) -> NDArray[np.complex128]:
    """The paper's delta = theta + i psi = r0/(p + Omega) {exp[-F t/2 + i (p + Omega) t] - 1}.

    Args:
        t: times [s]; initial_r: r0 [rad/s].
        decay_rate: F/2 [1/s]; default the paper's approximate F/2 (pass -alpha for
            the exact nutation root instead).
    Returns: complex displacement [rad].
    """
    g = dynamic_groups(params, "paper")
    p, omega = float(g.spin_rate), float(g.nutation_frequency)
    if decay_rate is None:
        decay_rate = float(approx_damping_factor(g))
    times = np.asarray(t, dtype=np.float64)
    out: NDArray[np.complex128] = (initial_r / (p + omega)) * (
        np.exp((-decay_rate + 1j * (p + omega)) * times) - 1.0
    )
    return out


def paper_not_applicable(params: DamperParameters) -> str | None:
    """Why the paper's model (and every formula derived from it: the quartic, F/2,
    y_max, r0/(p + Omega)) does not describe ``params`` (Iz != Iy); None when it does."""
    try:
        params.check_for_model("paper")
    except ParameterError as exc:
        return str(exc)
    return None


def paper_applicable(params: DamperParameters) -> bool:
    """Whether the paper's model describes ``params`` (:func:`paper_not_applicable`)."""
    return paper_not_applicable(params) is None
