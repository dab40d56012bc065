"""The analytic prediction of one run, :class:`Prediction`, and its serialisations
(nutation_msgs/DecayPrediction fields, JSON-ready dict).

Units: rates rad/s, times s, lengths m, angles rad, roots 1/s + i rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nutation_sim.core.analytic.approximations import (
    approx_damping_time,
    paper_applicable,
    y_max_approx,
)
from nutation_sim.core.analytic.design import damping_time, optimal_omega_n, roots_of
from nutation_sim.core.analytic.groups import LN10, dynamic_groups
from nutation_sim.core.analytic.response import final_offset_angle
from nutation_sim.core.params import MODEL_IDS, DamperParameters, Model
from nutation_sim.errors import ParameterError

__all__ = ["Prediction", "predict"]


def _pair(z: complex | None) -> list[float] | None:
    return None if z is None else [z.real, z.imag]


def _finite_or_zero(value: float | None) -> float:
    return float(value) if value is not None and math.isfinite(value) else 0.0


@dataclass(frozen=True)
class Prediction:
    """Analytic decay prediction; mirrors nutation_msgs/DecayPrediction.

    Attributes:
        model: 'paper' or 'coupled'.
        roots: characteristic roots [1/s + i rad/s].
        nutation_root: the nutation root alpha + i beta, or None if none oscillates.
        stable: every root has a negative real part.
        t_hat: ln(10)/|alpha| [s]; None when the nutation does not decay.
        t_hat_approx: ln(10)/(F/2) from the paper's formula [s]; None if F/2 <= 0.
        initial_r: r0 [rad/s] or None.
        y_max_approx: the paper's slider amplitude for r0 [m]; None without r0.
        omega_n_optimal: sqrt(K/m_eff) minimising t_hat [rad/s]; None if not found.
        spin_axis_offset: r0/(p + Omega) [rad]; None without r0.
        final_offset_angle: angle between body x and H at the start [rad]; None without r0.
        parameters: the parameters this prediction is for.
        t_hat_paper: the paper model's t_hat for the same parameters [s] (coupled
            predictions only; None otherwise or when not applicable).
        nutation_frequency: the rigid-body nutation frequency [rad/s] (see
            :func:`predict`).
    """

    model: Model
    roots: tuple[complex, ...]
    nutation_root: complex | None
    stable: bool
    t_hat: float | None
    t_hat_approx: float | None
    initial_r: float | None
    y_max_approx: float | None
    omega_n_optimal: float | None
    spin_axis_offset: float | None
    final_offset_angle: float | None
    parameters: DamperParameters
    t_hat_paper: float | None = None
    nutation_frequency: float = field(default=0.0)

    def to_message_fields(self) -> dict[str, Any]:
        """The fields of nutation_msgs/DecayPrediction except its header, with
        ``parameters`` as DamperParameters message fields. A message cannot carry
        None and must never carry NaN: absent values are 0 with their flag false."""
        nut = self.nutation_root
        return {
            "model": MODEL_IDS[self.model],
            "roots_real": [float(z.real) for z in self.roots],
            "roots_imag": [float(z.imag) for z in self.roots],
            "nutation_alpha": 0.0 if nut is None else float(nut.real),
            "nutation_frequency": 0.0 if nut is None else float(nut.imag),
            "stable": bool(self.stable),
            "has_t_hat": self.t_hat is not None and math.isfinite(self.t_hat),
            "t_hat": _finite_or_zero(self.t_hat),
            "t_hat_approx": _finite_or_zero(self.t_hat_approx),
            "initial_r": _finite_or_zero(self.initial_r),
            "y_max_approx": _finite_or_zero(self.y_max_approx),
            "omega_n_optimal": _finite_or_zero(self.omega_n_optimal),
            "spin_axis_offset": _finite_or_zero(self.spin_axis_offset),
            "parameters": self.parameters.to_message_fields(),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: complex numbers as [re, im], parameters by field name."""
        out: dict[str, Any] = {
            "model": self.model,
            "roots": [[z.real, z.imag] for z in self.roots],
            "nutation_root": _pair(self.nutation_root),
            "stable": self.stable,
            "t_hat": self.t_hat,
            "t_hat_approx": self.t_hat_approx,
            "initial_r": self.initial_r,
            "y_max_approx": self.y_max_approx,
            "omega_n_optimal": self.omega_n_optimal,
            "frequency_ratio_optimal": (
                None
                if self.omega_n_optimal is None
                else self.omega_n_optimal / self.parameters.spin_rate
            ),
            "spin_axis_offset": self.spin_axis_offset,
            "final_offset_angle": self.final_offset_angle,
            "nutation_frequency": self.nutation_frequency,
            "parameters": self.parameters.to_fields(),
            "groups": self.parameters.to_groups(),
        }
        if self.model == "coupled":
            out["t_hat_paper"] = self.t_hat_paper
            out["decay_ratio_to_paper"] = (
                None
                if self.t_hat_paper is None or self.t_hat is None
                else self.t_hat_paper / self.t_hat
            )
        return out


def _check_initial_r(initial_r: float | None) -> None:
    if initial_r is not None and (
        isinstance(initial_r, bool) or not math.isfinite(float(initial_r))
    ):
        raise ParameterError(f"initial_r must be a finite number [rad/s], got {initial_r!r}")


def _paper_terms(
    params: DamperParameters, initial_r: float | None
) -> tuple[float | None, float | None, float | None]:
    """(t_hat_approx [s], y_max_approx [m], r0/(p + Omega) [rad]) from the paper's
    formulas; each None where it does not exist."""
    g = dynamic_groups(params, "paper")
    approx = float(approx_damping_time(g))
    if initial_r is None:
        return (approx if math.isfinite(approx) else None), None, None
    y_max = y_max_approx(params, float(initial_r))
    offset = abs(float(initial_r)) / float(g.spin_rate + g.nutation_frequency)
    return (approx if math.isfinite(approx) else None), y_max, offset


def predict(
    params: DamperParameters, model: str = "paper", initial_r: float | None = None
) -> Prediction:
    """The analytic prediction of ``model`` for ``params`` (and r0 [rad/s] if given).

    Raises:
        ParameterError: ``model`` does not accept ``params``, or ``initial_r`` is
            not a finite number.
    """
    checked = params.check_for_model(model)
    _check_initial_r(initial_r)
    roots, nut = roots_of(params, checked)
    nut_or_none: complex | None = None if math.isnan(nut.real) else nut
    t_hat = LN10 / abs(nut.real) if nut_or_none is not None and nut.real < 0.0 else None
    paper_ok = checked == "paper" or paper_applicable(params)
    t_hat_approx, y_max, offset = _paper_terms(params, initial_r) if paper_ok else (None,) * 3
    t_hat_paper = damping_time(params, "paper") if checked == "coupled" and paper_ok else None
    return Prediction(
        model=checked,
        roots=tuple(complex(z) for z in roots),
        nutation_root=nut_or_none,
        stable=bool(np.all(roots.real < 0.0)),
        t_hat=t_hat,
        t_hat_approx=t_hat_approx,
        initial_r=None if initial_r is None else float(initial_r),
        y_max_approx=y_max,
        omega_n_optimal=optimal_omega_n(params, checked),
        spin_axis_offset=offset,
        final_offset_angle=(
            None if initial_r is None else final_offset_angle(params, float(initial_r), checked)
        ),
        parameters=params,
        t_hat_paper=t_hat_paper,
        nutation_frequency=_nutation_frequency(params, nut_or_none),
    )


def _nutation_frequency(params: DamperParameters, nut: complex | None) -> float:
    """The prediction's rigid-body nutation frequency [rad/s]: Omega = p (sigma - 1)
    for an axisymmetric body (Iz = Iy). For any other body that formula does not
    hold, and it is the imaginary part of the model's own nutation root (0, unknown,
    when there is none), which DecayPrediction carries for every body."""
    if math.isclose(params.iz, params.inertia_transverse, rel_tol=1e-12):
        return params.nutation_frequency
    return 0.0 if nut is None else float(nut.imag)
