"""The analytic prediction of one run, :class:`Prediction`, and its serialisations
(nutation_msgs/DecayPrediction fields, JSON-ready dict).

The nutation root alpha + i beta sets the regime (:data:`REGIMES`): ``decay`` (alpha <
0: t_hat = ln 10/|alpha|, the free satellite, sigma > 1), ``growth`` (alpha > 0: t_grow =
ln 10/alpha and the doubling time ln 2/alpha, a minor-axis spinner such as the stack
before separation, sigma < 1), ``not_driven`` (the rigid body's nutation frequency is
exactly 0, the paper's sigma = 1: the lateral rate stands still in the body, the slider
is not driven and nothing decays or grows), ``neutral`` (alpha within round-off of 0,
e.g. an undamped slider) and ``non_oscillatory`` (the nutation pair has split into
real roots; see ``roots``).

Units: rates rad/s, times s, lengths m, angles rad, roots 1/s + i rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from nutation_sim.core.analytic.approximations import (
    approx_damping_factor,
    approx_damping_time,
    approx_growth_time,
    paper_applicable,
    y_max_approx,
)
from nutation_sim.core.analytic.design import damping_time, optimal_omega_n, roots_of
from nutation_sim.core.analytic.groups import LN10, dynamic_groups
from nutation_sim.core.analytic.response import final_offset_angle
from nutation_sim.core.analytic.roots import reference_frequency
from nutation_sim.core.params import MODEL_IDS, DamperParameters, Model
from nutation_sim.errors import ParameterError

__all__ = ["LN2", "REGIMES", "REGIME_IDS", "Prediction", "Regime", "predict", "regime_note"]

#: ln(2), for the doubling time.
LN2 = math.log(2.0)

Regime = Literal["decay", "growth", "not_driven", "neutral", "non_oscillatory"]
REGIMES: tuple[str, ...] = ("decay", "growth", "not_driven", "neutral", "non_oscillatory")
#: nutation_msgs/DecayPrediction REGIME_* ids.
REGIME_IDS: dict[str, int] = {name: i for i, name in enumerate(REGIMES)}
#: |alpha| / |root| at or below which the nutation counts as neither decaying nor growing.
NEUTRAL_TOLERANCE = 1e-12

_NOTES: dict[str, str] = {
    "decay": "the nutation decays (t_hat to 10 %)",
    "growth": "the nutation grows (t_grow to 10 times): an energy sink on a minor-axis "
    "spinner destabilises it",
    "not_driven": "the rigid body's nutation frequency is 0 (sigma = 1 for the paper's "
    "model): the lateral rate stands still in the body, the damper is not driven, "
    "nothing decays or grows",
    "neutral": "the nutation root lies on the imaginary axis: it neither decays nor grows",
    "non_oscillatory": "no oscillatory nutation root: the nutation pair is real (see the roots)",
}


def regime_note(regime: str) -> str:
    """One line saying what ``regime`` means for the nutation."""
    return _NOTES[regime]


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
        regime: one of :data:`REGIMES` (module docstring).
        growth_rate: alpha of a growing nutation root [1/s]; None unless ``growth``.
        t_grow: ln(10)/alpha, the time for the lateral rates to grow tenfold [s];
            None unless ``growth``.
        doubling_time: ln(2)/alpha [s]; None unless ``growth``.
        damping_factor_approx: the paper's F/2 [1/s], positive when it predicts decay,
            negative (growth at -F/2) for sigma < 1, 0 at sigma = 1; None where the
            paper's model does not describe the body.
        t_grow_approx: ln(10)/(-F/2) [s]; None unless F/2 < 0.
        t_grow_paper: the paper model's t_grow for the same parameters [s] (coupled
            predictions only).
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
    regime: Regime = "decay"
    growth_rate: float | None = None
    t_grow: float | None = None
    doubling_time: float | None = None
    damping_factor_approx: float | None = None
    t_grow_approx: float | None = None
    t_grow_paper: float | None = None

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
            "regime": REGIME_IDS[self.regime],
            "has_t_grow": self.t_grow is not None and math.isfinite(self.t_grow),
            "t_grow": _finite_or_zero(self.t_grow),
            "doubling_time": _finite_or_zero(self.doubling_time),
            "t_grow_approx": _finite_or_zero(self.t_grow_approx),
            "parameters": self.parameters.to_message_fields(),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: complex numbers as [re, im], parameters by field name."""
        out: dict[str, Any] = {
            "model": self.model,
            "regime": self.regime,
            "regime_note": regime_note(self.regime),
            "roots": [[z.real, z.imag] for z in self.roots],
            "nutation_root": _pair(self.nutation_root),
            "stable": self.stable,
            "t_hat": self.t_hat,
            "t_hat_approx": self.t_hat_approx,
            "growth_rate": self.growth_rate,
            "t_grow": self.t_grow,
            "doubling_time": self.doubling_time,
            "damping_factor_approx": self.damping_factor_approx,
            "t_grow_approx": self.t_grow_approx,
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
            out["t_grow_paper"] = self.t_grow_paper
            out["growth_ratio_to_paper"] = (
                None
                if self.t_grow_paper is None or self.t_grow is None
                else self.t_grow_paper / self.t_grow
            )
        return out


def _check_initial_r(initial_r: float | None) -> None:
    if initial_r is not None and (
        isinstance(initial_r, bool) or not math.isfinite(float(initial_r))
    ):
        raise ParameterError(f"initial_r must be a finite number [rad/s], got {initial_r!r}")


@dataclass(frozen=True)
class _PaperTerms:
    """The paper's closed forms for one design; each None where it does not exist."""

    half_f: float | None = None  # F/2 [1/s]
    t_hat_approx: float | None = None  # ln 10/(F/2) [s]
    t_grow_approx: float | None = None  # ln 10/(-F/2) [s]
    y_max: float | None = None  # slider amplitude at lateral rate r0 [m]
    offset: float | None = None  # r0/(p + Omega) [rad]


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _paper_terms(params: DamperParameters, initial_r: float | None) -> _PaperTerms:
    """The paper's formulas (F/2, the times from it, y_max, r0/(p + Omega))."""
    g = dynamic_groups(params, "paper")
    half_f = _finite(float(approx_damping_factor(g)))
    t_hat_approx = _finite(float(approx_damping_time(g)))
    t_grow_approx = _finite(float(approx_growth_time(g)))
    if initial_r is None:
        return _PaperTerms(half_f, t_hat_approx, t_grow_approx)
    y_max = y_max_approx(params, float(initial_r))
    offset = abs(float(initial_r)) / float(g.spin_rate + g.nutation_frequency)
    return _PaperTerms(half_f, t_hat_approx, t_grow_approx, y_max, offset)


def _regime(nut: complex | None, reference: float) -> Regime:
    """The regime of a nutation root (module docstring); ``reference`` is the model's
    rigid-body nutation frequency [rad/s]."""
    if reference == 0.0:
        return "not_driven"
    if nut is None:
        return "non_oscillatory"
    if abs(nut.real) <= NEUTRAL_TOLERANCE * abs(nut):
        return "neutral"
    return "decay" if nut.real < 0.0 else "growth"


def _growth_times(
    regime: Regime, nut: complex | None
) -> tuple[float | None, float | None, float | None]:
    """(alpha [1/s], t_grow [s], doubling time [s]) of a growing root, else Nones."""
    if regime != "growth" or nut is None:
        return None, None, None
    alpha = float(nut.real)
    return alpha, LN10 / alpha, LN2 / alpha


def _paper_growth_time(params: DamperParameters) -> float | None:
    """The paper model's t_grow for ``params`` [s]; None unless it grows."""
    _, nut = roots_of(params, "paper")
    if math.isnan(nut.real) or nut.real <= 0.0:
        return None
    return LN10 / nut.real


def predict(
    params: DamperParameters, model: str = "paper", initial_r: float | None = None
) -> Prediction:
    """The analytic prediction of ``model`` for ``params`` (and r0 [rad/s] if given),
    for any inertia ratio: a decaying, growing or undriven nutation (:data:`REGIMES`).

    Raises:
        ParameterError: ``model`` does not accept ``params``, or ``initial_r`` is
            not a finite number.
    """
    checked = params.check_for_model(model)
    _check_initial_r(initial_r)
    roots, nut = roots_of(params, checked)
    reference = float(reference_frequency(dynamic_groups(params, checked)))
    nut_or_none: complex | None = None if math.isnan(nut.real) else nut
    regime = _regime(nut_or_none, reference)
    t_hat = LN10 / abs(nut.real) if regime == "decay" else None
    growth_rate, t_grow, doubling = _growth_times(regime, nut_or_none)
    paper_ok = checked == "paper" or paper_applicable(params)
    terms = _paper_terms(params, initial_r) if paper_ok else _PaperTerms()
    coupled_vs_paper = checked == "coupled" and paper_ok
    return Prediction(
        model=checked,
        roots=tuple(complex(z) for z in roots),
        nutation_root=nut_or_none,
        stable=bool(np.all(roots.real < 0.0)),
        t_hat=t_hat,
        t_hat_approx=terms.t_hat_approx,
        initial_r=None if initial_r is None else float(initial_r),
        y_max_approx=terms.y_max,
        omega_n_optimal=optimal_omega_n(params, checked),
        spin_axis_offset=terms.offset,
        final_offset_angle=(
            None if initial_r is None else final_offset_angle(params, float(initial_r), checked)
        ),
        parameters=params,
        t_hat_paper=damping_time(params, "paper") if coupled_vs_paper else None,
        nutation_frequency=_nutation_frequency(params, nut_or_none),
        regime=regime,
        growth_rate=growth_rate,
        t_grow=t_grow,
        doubling_time=doubling,
        damping_factor_approx=terms.half_f,
        t_grow_approx=terms.t_grow_approx,
        t_grow_paper=_paper_growth_time(params) if coupled_vs_paper else None,
    )


def _nutation_frequency(params: DamperParameters, nut: complex | None) -> float:
    """The prediction's rigid-body nutation frequency [rad/s]: Omega = p (sigma - 1)
    for an axisymmetric body (Iz = Iy). For any other body that formula does not
    hold, and it is the imaginary part of the model's own nutation root (0, unknown,
    when there is none), which DecayPrediction carries for every body."""
    if math.isclose(params.iz, params.inertia_transverse, rel_tol=1e-12):
        return params.nutation_frequency
    return 0.0 if nut is None else float(nut.imag)
