"""The satellite on its parent vehicle before separation: the paper's second requirement.

"The damper must not appreciably disturb the motion of the parent or launch vehicle
prior to separation of the satellite when the moment of inertia ratio may be
unfavorable." Until separation the satellite and its upper stage spin as one body,
usually prolate (sigma = Ix/Iy < 1), and the satellite's damper, an energy sink, makes
that body's nutation grow. :class:`Stack` describes the stack phase (inertias, the
damper's arm from the stack's centre of mass, spin rate, time to separation, the
lateral rate spin-up leaves); :func:`stack_parameters` puts the satellite's damper on
that body; :func:`predict_stack` reports the growth and the nutation angle at
separation, from the linear theory and from a nonlinear run.

All SI: inertias kg m^2, lengths m, masses kg, rates rad/s, times s, angles rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.analytic import (
    Prediction,
    final_offset_angle,
    linear_state_matrix,
    predict,
)
from nutation_sim.core.integrator import STATUS_DIVERGED, InitialState, simulate
from nutation_sim.core.models import nutation_angle
from nutation_sim.core.params import MOUNTS, DamperParameters, Model, Mount, check_model
from nutation_sim.errors import ParameterError

__all__ = ["Stack", "StackPrediction", "predict_stack", "stack_parameters"]

FloatArray = NDArray[np.float64]

#: Output rate of the nonlinear run [Hz]: well above the inertial coning frequency
#: sigma p / (2 pi) of any stack spinning at a few cps.
SAMPLE_RATE = 50.0
#: Longest stack phase :func:`predict_stack` integrates [s].
MAX_SEPARATION_TIME = 10_800.0


def _positive(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"stack {name} must be a number [{unit}], got {value!r}")
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ParameterError(f"stack {name} must be finite and positive [{unit}], got {value!r}")
    return number


@dataclass(frozen=True, kw_only=True)
class Stack:
    """The stack phase: the satellite with its damper riding on the parent vehicle.

    Attributes:
        inertia_spin: Ix of the stack (upper stage plus satellite, without the
            slider) about the stack's centre of mass [kg m^2].
        inertia_transverse: Iy of the stack about its centre of mass [kg m^2].
        inertia_transverse_z: Iz [kg m^2]; None means Iz = Iy.
        slider_offset: a, the damper's arm: from the stack's centre of mass along
            +x to the slider's neutral point [m].
        separation_time: from the end of spin-up to separation [s].
        lateral_rate: the lateral body rate spin-up leaves, r(0) [rad/s].
        spin_rate: p of the stack [rad/s]; None means the satellite's.
        mass: M, the stack's mass without the slider [kg]; needed for ``mount='free'``.
        mount: ``'free'`` (the stack in flight) or ``'pivot'`` (on a test stand).
        model: ``'coupled'`` or ``'paper'``.
    """

    inertia_spin: float
    inertia_transverse: float
    inertia_transverse_z: float | None = None
    slider_offset: float
    separation_time: float
    lateral_rate: float
    spin_rate: float | None = None
    mass: float | None = None
    mount: Mount = "free"
    model: Model = "coupled"

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        for name, unit in (
            ("inertia_spin", "kg m^2"),
            ("inertia_transverse", "kg m^2"),
            ("slider_offset", "m"),
            ("separation_time", "s"),
        ):
            put(name, _positive(name, getattr(self, name), unit))
        if self.separation_time > MAX_SEPARATION_TIME:
            raise ParameterError(
                f"stack separation_time {self.separation_time!r} s exceeds "
                f"{MAX_SEPARATION_TIME:g} s"
            )
        rate = self.lateral_rate
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not math.isfinite(rate):
            raise ParameterError(
                f"stack lateral_rate must be a finite number [rad/s], got {rate!r}"
            )
        put("lateral_rate", float(rate))
        for name, unit in (
            ("inertia_transverse_z", "kg m^2"),
            ("spin_rate", "rad/s"),
            ("mass", "kg"),
        ):
            if getattr(self, name) is not None:
                put(name, _positive(name, getattr(self, name), unit))
        if self.mount not in MOUNTS:
            raise ParameterError(f"stack mount must be 'pivot' or 'free', got {self.mount!r}")
        if self.mount == "free" and self.mass is None:
            raise ParameterError("stack mount 'free' needs mass (the stack's mass M in kg)")
        put("model", check_model(self.model))


def stack_parameters(stack: Stack, satellite: DamperParameters) -> DamperParameters:
    """The satellite's damper (slider mass, spring, damping, travel) on the stack's
    body: the stack's inertias, arm, spin rate, mount and mass.

    Raises:
        ParameterError: the combination is not a valid body (e.g. inertias that
            break the triangle inequality) or the model refuses it.
    """
    params = satellite.replace(
        inertia_spin=stack.inertia_spin,
        inertia_transverse=stack.inertia_transverse,
        inertia_transverse_z=stack.inertia_transverse_z,
        slider_offset=stack.slider_offset,
        spin_rate=satellite.spin_rate if stack.spin_rate is None else stack.spin_rate,
        mount=stack.mount,
        body_mass=stack.mass if stack.mount == "free" else None,
    )
    params.check_for_model(stack.model)
    return params


@dataclass(frozen=True)
class StackPrediction:
    """Growth on the stack and the nutation at separation, linear and nonlinear.

    Attributes:
        stack: the description; parameters: the damper on the stack's body.
        prediction: the linear prediction (regime, growth rate, t_grow, ...).
        initial_angle: nutation angle at the end of spin-up, body x to H [rad].
        growth_factor: exp(alpha t_sep) of the lateral rate [1] (< 1 when it decays,
            1 when the damper is not driven).
        rate_factor_linear: |q + i r| at separation over r0 in the exact linear
            response [1] (the nutation mode's share of r0 times exp(alpha t_sep), plus
            what is left of the slider's modes).
        angle_linear: the nutation angle at separation of the linearised model's
            state (body x to H) [rad].
        slider_amplitude_linear: the paper's slider amplitude at separation,
            y_max(r0) rate_factor_linear [m]; None where y_max does not exist.
        angle_nonlinear: nutation angle at separation of the nonlinear run [rad].
        angle_nonlinear_max: largest nutation angle of that run [rad].
        slider_max: largest |y| of that run [m].
        end_stop_contacts: end-stop impacts in that run [1].
        sample_rate: its output rate [Hz].
        diverged_at: when the run failed (the integrator found no finite step: the
            paper's model, which keeps only the slider's spring and friction, does not
            survive a large nutation) [s]; None when it reached separation. After it
            the run's state, and so its angles, are held at the last finite value.
    """

    stack: Stack
    parameters: DamperParameters
    prediction: Prediction
    initial_angle: float
    growth_factor: float
    rate_factor_linear: float
    angle_linear: float
    slider_amplitude_linear: float | None
    angle_nonlinear: float
    angle_nonlinear_max: float
    slider_max: float
    end_stop_contacts: int
    sample_rate: float
    diverged_at: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the stack's figures, then the linear prediction under
        ``prediction``."""
        return {
            "model": self.prediction.model,
            "regime": self.prediction.regime,
            "separation_time": self.stack.separation_time,
            "lateral_rate": self.stack.lateral_rate,
            "growth_rate": self.prediction.growth_rate,
            "t_grow": self.prediction.t_grow,
            "doubling_time": self.prediction.doubling_time,
            "separation_over_t_grow": (
                None
                if self.prediction.t_grow is None
                else self.stack.separation_time / self.prediction.t_grow
            ),
            "growth_factor": self.growth_factor,
            "rate_factor_linear": self.rate_factor_linear,
            "initial_angle": self.initial_angle,
            "angle_linear": self.angle_linear,
            "slider_amplitude_linear": self.slider_amplitude_linear,
            "angle_nonlinear": self.angle_nonlinear,
            "angle_nonlinear_max": self.angle_nonlinear_max,
            "slider_max": self.slider_max,
            "slider_travel": self.parameters.slider_travel,
            "end_stop_contacts": self.end_stop_contacts,
            "sample_rate": self.sample_rate,
            "diverged_at": self.diverged_at,
            "prediction": self.prediction.to_dict(),
        }


def _growth_factor(prediction: Prediction, duration: float) -> float:
    """exp(alpha t) of the nutation root [1]; 1 when there is none or it is undriven."""
    root = prediction.nutation_root
    if prediction.regime == "not_driven" or root is None:
        return 1.0
    return math.exp(min(root.real * duration, 700.0))


def _linear_state(params: DamperParameters, stack: Stack) -> FloatArray:
    """(q, r, y, y') at separation of the linearised model after r(0) = r0
    [rad/s, rad/s, m, m/s]: expm(A t_sep) applied to the start."""
    from scipy.linalg import expm

    A = linear_state_matrix(params, stack.model)
    start = np.array([0.0, stack.lateral_rate, 0.0, 0.0])
    out: FloatArray = expm(A * stack.separation_time) @ start
    return out


def predict_stack(
    stack: Stack, satellite: DamperParameters, *, sample_rate: float = SAMPLE_RATE
) -> StackPrediction:
    """The stack's linear prediction and a nonlinear run from spin-up to separation.

    The run starts at steady spin with r = ``stack.lateral_rate`` and the slider at
    rest, and integrates ``stack.model`` (end stops included) to
    ``stack.separation_time``; a run that fails is reported (``diverged_at``), not
    raised. The linear angle is that of the linearised model's
    state at separation, from the same start.

    Raises:
        ParameterError: invalid stack, satellite or combination.
    """
    params = stack_parameters(stack, satellite)
    r0 = stack.lateral_rate
    prediction = predict(params, stack.model, r0)
    theta0 = final_offset_angle(params, r0, stack.model)
    factor = _growth_factor(prediction, stack.separation_time)
    state = _linear_state(params, stack)
    rate_factor, angle_linear = factor, math.atan(math.tan(theta0) * factor)
    if np.all(np.isfinite(state)):  # else a growth beyond float range: saturate
        q, r, y, y_dot = (float(v) for v in state)
        linear = [params.spin_rate, q, r, y, y_dot, 0.0, 0.0, 0.0, 1.0]
        rate_factor = math.hypot(q, r) / abs(r0) if r0 != 0.0 else 1.0
        angle_linear = nutation_angle(linear, params, stack.model)
    y_max = prediction.y_max_approx
    run = simulate(
        params,
        stack.model,
        InitialState(r=r0),
        duration=stack.separation_time,
        rate=sample_rate,
        on_failure="flag",
    )
    diverged = np.flatnonzero(np.asarray(run.need("status")) & STATUS_DIVERGED)
    angles = np.asarray(run.need("nutation_angle"), dtype=np.float64)
    slider = np.asarray(run.need("y"), dtype=np.float64)
    contacts = run.need("contact_count")
    return StackPrediction(
        stack=stack,
        parameters=params,
        prediction=prediction,
        initial_angle=theta0,
        growth_factor=factor,
        rate_factor_linear=rate_factor,
        angle_linear=angle_linear,
        slider_amplitude_linear=None if y_max is None else y_max * rate_factor,
        angle_nonlinear=float(angles[-1]),
        angle_nonlinear_max=float(np.max(angles)),
        slider_max=float(np.max(np.abs(slider))),
        end_stop_contacts=int(contacts[-1]),
        sample_rate=float(sample_rate),
        diverged_at=float(run.t[diverged[0]]) if diverged.size else None,
    )
