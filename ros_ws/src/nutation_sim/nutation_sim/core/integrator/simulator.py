"""The stepping simulator a node drives: one model, end stops, impulses and torques.

:class:`Simulator` integrates from an initial state to any later time on demand
(``advance`` to each publish time, :meth:`Simulator.derived` for the state's energy,
momentum and spin axis). The step is the plain-float Dormand-Prince pair of
:mod:`~nutation_sim.core.integrator.stepper`; it adapts and persists across
``advance`` calls, is only clipped to land exactly on ``t_end``, and the derivative
is re-evaluated only after a discontinuity (torque change, impulse, impact).
``benchmarks/bench_integrator.py`` compares it with scipy's ``RK45`` and
``solve_ivp`` on the same kernel.

End stops (|y| = L): crossings are located on the dense output (Brent), the slider's
rail velocity is reversed with the coefficient of restitution through the model's
own impulse response (the reaction on the body is included, so the coupled model
keeps |H|), and contacts are counted. When the slider would rebound for less than
``pin_time`` before striking again (a Zeno sequence of ever smaller bounces, e.g.
omega_n < p drives it out to the stop), it is pinned: y = +-L, y' = 0, the contact
force is solved for, and it is released when that force would have to pull.

Failures: a step that produces a non-finite number, or a step size that collapses,
is a failure. With ``on_failure='raise'`` (offline use) :class:`IntegrationError` is
raised; with ``'flag'`` (a node) the last finite state is held, DIVERGED is set and
later calls return it unchanged until :meth:`Simulator.reset`. Either way no
non-finite state is ever returned.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.core.gyro import origin_acceleration as gyro_origin_acceleration
from nutation_sim.core.integrator.state import (
    CONTACT_LOWER,
    CONTACT_NONE,
    CONTACT_UPPER,
    STATUS_DIVERGED,
    STATUS_END_STOP,
    STATUS_INPUT_REJECTED,
    STATUS_PINNED,
    STATUS_TORQUE_ACTIVE,
    Derived,
    InitialState,
    SimState,
    Vector3,
)
from nutation_sim.core.integrator.stepper import (
    MIN_FACTOR,
    autonomous_step,
    dense_output,
    grow_factor,
    root_finder,
    shrink_factor,
)
from nutation_sim.core.models import (
    Derivative,
    ModelConstants,
    _energy,
    _momentum,
    angular_impulse_response,
    derivative_kernel,
    model_constants,
    rail_impulse_response,
)
from nutation_sim.core.params import DamperParameters, Model
from nutation_sim.errors import IntegrationError, ParameterError

__all__ = ["OnFailure", "Simulator"]

OnFailure = Literal["raise", "flag"]


def _check_vector(name: str, value: ArrayLike, limit: float, unit: str) -> Vector3:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be 3 numbers [{unit}], got {value!r}") from exc
    if arr.shape != (3,):
        raise ParameterError(f"{name} must be 3 numbers [{unit}], got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()!r} {unit}")
    magnitude = float(np.linalg.norm(arr))
    if magnitude > limit:
        raise ParameterError(
            f"{name} magnitude {magnitude:.6g} {unit} exceeds the plausibility limit "
            f"{limit:.6g} {unit}"
        )
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _body_x_inertial(qx: float, qy: float, qz: float, qw: float) -> Vector3:
    """Body x axis in the inertial frame: the first column of the rotation matrix
    of the body->inertial quaternion (x, y, z, w) [1]."""
    return (
        1.0 - 2.0 * (qy * qy + qz * qz),
        2.0 * (qx * qy + qz * qw),
        2.0 * (qx * qz - qy * qw),
    )


def _angle3(u: Sequence[float], v: Sequence[float]) -> float:
    """Angle between two 3-vectors [rad] (atan2 form, accurate near 0), plain floats."""
    cx = u[1] * v[2] - u[2] * v[1]
    cy = u[2] * v[0] - u[0] * v[2]
    cz = u[0] * v[1] - u[1] * v[0]
    return math.atan2(
        math.sqrt(cx * cx + cy * cy + cz * cz), u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    )


class Simulator:
    """Integrates one model from an initial state, on demand, to any later time.

    Args:
        params: the physical parameters.
        model: ``'paper'`` or ``'coupled'``.
        initial: initial conditions (default: steady spin at ``params.spin_rate``).
        rtol, atol: tolerances of the local error control [1, state units].
        restitution: coefficient of restitution e of the end stops, 0 <= e <= 1.
        pin_time: a rebound shorter than this is treated as resting on the stop [s].
        on_failure: ``'raise'`` (IntegrationError) or ``'flag'`` (hold + DIVERGED).
        max_torque: torques above this magnitude are rejected [N m]; default
            1000 Ix p, a torque changing the spin by 1000 p per second.
        max_impulse: angular impulses above this are rejected [N m s]; default
            100 Ix p.
        max_step: upper bound of the internal step [s].
    """

    def __init__(
        self,
        params: DamperParameters,
        model: str = "paper",
        initial: InitialState | None = None,
        *,
        rtol: float = 1e-9,
        atol: float = 1e-12,
        restitution: float = 0.5,
        pin_time: float = 1e-6,
        on_failure: OnFailure = "raise",
        max_torque: float | None = None,
        max_impulse: float | None = None,
        max_step: float = math.inf,
    ) -> None:
        self.params = params
        self.constants: ModelConstants = model_constants(params, model)
        self.model: Model = self.constants.model
        self.initial = InitialState() if initial is None else initial
        for name, value, low in (("rtol", rtol, 1e-14), ("atol", atol, 0.0)):
            if not (math.isfinite(value) and value > low):
                raise ParameterError(f"{name} must be finite and > {low}, got {value!r}")
        if not (0.0 <= restitution <= 1.0):
            raise ParameterError(f"restitution must be in [0, 1], got {restitution!r}")
        if not (pin_time >= 0.0 and math.isfinite(pin_time)):
            raise ParameterError(f"pin_time must be finite and >= 0 s, got {pin_time!r}")
        if on_failure not in ("raise", "flag"):
            raise ParameterError(f"on_failure must be 'raise' or 'flag', got {on_failure!r}")
        if not max_step > 0.0:
            raise ParameterError(f"max_step must be positive, got {max_step!r}")
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.restitution = float(restitution)
        self.pin_time = float(pin_time)
        self.on_failure: OnFailure = on_failure
        self.max_step = float(max_step)
        self._brentq = root_finder()
        h_scale = params.inertia_spin * params.spin_rate
        self.max_torque = 1000.0 * h_scale if max_torque is None else float(max_torque)
        self.max_impulse = 100.0 * h_scale if max_impulse is None else float(max_impulse)
        if abs(self.initial.y) > params.slider_travel:
            raise ParameterError(
                f"initial.y = {self.initial.y!r} m is outside the end stops "
                f"+-{params.slider_travel!r} m"
            )
        self._kernel = derivative_kernel(self.model)
        self.reset()

    # -- public API ----------------------------------------------------------------

    def reset(self) -> SimState:
        """Back to the initial state at t = 0; clears counters and flags."""
        self._t = 0.0
        self._x: list[float] = self.initial.as_vector(self.params.spin_rate)
        self._torque: Vector3 = (0.0, 0.0, 0.0)
        self._f: Sequence[float] | None = None
        self._h = self._initial_step()
        self._pinned = 0  # 0 free, +1 upper stop, -1 lower stop
        self._contact_count = 0
        self._latched = 0
        self._diverged = False
        self._x0_axis = _body_x_inertial(*self._x[5:9])
        self._steps = 0
        self._maybe_pin_at_rest()
        return self.state

    @property
    def t(self) -> float:
        """Current simulation time [s]."""
        return self._t

    @property
    def steps(self) -> int:
        """Accepted integration steps since construction or reset."""
        return self._steps

    @property
    def state(self) -> SimState:
        """The current state (see :class:`SimState`)."""
        x = self._x
        status = self._latched
        if self._pinned:
            status |= STATUS_PINNED
        if self._diverged:
            status |= STATUS_DIVERGED
        if any(self._torque):
            status |= STATUS_TORQUE_ACTIVE
        return SimState(
            t=self._t,
            p=x[0],
            q=x[1],
            r=x[2],
            y=x[3],
            y_dot=x[4],
            quaternion=(x[5], x[6], x[7], x[8]),
            contact=self._contact(),
            contact_count=self._contact_count,
            status=status,
        )

    def rate_derivative(self) -> Vector3:
        """d(p, q, r)/dt of the current state [rad/s^2] (the accelerometer's Euler term)."""
        d = self._deriv(self._x)
        return (d[0], d[1], d[2])

    def origin_acceleration(self) -> Vector3:
        """Inertial acceleration of the body origin [m/s^2], body axes, at the current
        state: 0 on a pivot, the reaction to the slider when free-floating
        (:func:`nutation_sim.core.gyro.origin_acceleration`)."""
        a = gyro_origin_acceleration(self._x, self._deriv(self._x), self.params)
        return (float(a[0]), float(a[1]), float(a[2]))

    def derived(self) -> Derived:
        """Energy, angular momentum, nutation angle and spin axis of the current state."""
        x = self._x
        h = _momentum(x, self.constants)
        # Plain floats on this per-message path: numpy's per-call overhead on
        # 3-vectors exceeds the cost of an integration step.
        spin_axis = _body_x_inertial(x[5], x[6], x[7], x[8])
        return Derived(
            energy=_energy(x, self.constants),
            angular_momentum=math.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2),
            angular_momentum_body=h,
            nutation_angle=math.atan2(math.hypot(h[1], h[2]), h[0]),
            spin_axis=spin_axis,
            spin_axis_offset=_angle3(spin_axis, self._x0_axis),
            external_torque=self._torque,
        )

    def advance(self, t_end: float, torque: ArrayLike = (0.0, 0.0, 0.0)) -> SimState:
        """Integrate to exactly ``t_end`` [s] with ``torque`` [N m, body axes] held
        constant; return the state at ``t_end``.

        Flags END_STOP / INPUT_REJECTED describe what happened since the previous
        call. Raises ParameterError for a non-finite or backwards ``t_end`` or a bad
        torque (and then flags INPUT_REJECTED on the next state).
        """
        self._latched = 0
        try:
            t_end = float(t_end)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"t_end must be a number [s], got {t_end!r}") from exc
        if not math.isfinite(t_end) or t_end < self._t:
            self._latched |= STATUS_INPUT_REJECTED
            raise ParameterError(
                f"t_end must be finite and not before the current time {self._t!r} s, got {t_end!r}"
            )
        try:
            new_torque = _check_vector("torque", torque, self.max_torque, "N m")
        except ParameterError:
            self._latched |= STATUS_INPUT_REJECTED
            raise
        if self._diverged:
            return self.state
        if new_torque != self._torque:
            self._torque = new_torque
            self._f = None  # the derivative jumps with the torque
            if self._pinned:
                self._release_if_pulling()
        try:
            self._integrate_to(t_end)
        except IntegrationError:
            if self.on_failure == "raise":
                self._diverged = True
                raise
            self._diverged = True
        return self.state

    def apply_impulse(self, angular_impulse_body: ArrayLike) -> SimState:
        """Apply an instantaneous angular impulse [N m s, body axes] to the body.

        The rates change through the model's inertia: I dw = J for "paper" (with
        dy' = -a dr, the slider staying put in inertial space), M [dw; dy'] = [J; 0]
        for "coupled". Returns the state just after. Raises ParameterError for a
        non-finite or implausibly large impulse.
        """
        try:
            impulse = _check_vector(
                "angular impulse", angular_impulse_body, self.max_impulse, "N m s"
            )
        except ParameterError:
            self._latched |= STATUS_INPUT_REJECTED
            raise
        if self._diverged:
            return self.state
        dp, dq, dr, dyd = angular_impulse_response(self._x, self.constants, impulse)
        x = self._x
        x[0] += dp
        x[1] += dq
        x[2] += dr
        x[4] += dyd
        self._f = None
        if self._pinned:
            side = self._pinned
            if side * x[4] > 0.0:
                # The stop takes the part of the impulse that pushes the slider into it.
                self._stop_impulse(restitution=0.0)
            self._release_if_pulling()
        return self.state

    # -- internals -----------------------------------------------------------------

    def _initial_step(self) -> float:
        params = self.params
        fastest = max(
            abs(params.spin_rate) * max(1.0, params.inertia_ratio),
            math.sqrt(self.constants.k / self.constants.m),
            1e-9,
        )
        return min(0.02 / fastest, self.max_step)

    def _contact(self) -> int:
        if self._pinned:
            return CONTACT_UPPER if self._pinned > 0 else CONTACT_LOWER
        y, travel = self._x[3], self.constants.travel
        if y >= travel * (1.0 - 1e-12):
            return CONTACT_UPPER
        if y <= -travel * (1.0 - 1e-12):
            return CONTACT_LOWER
        return CONTACT_NONE

    def _deriv(self, x: Sequence[float]) -> Derivative:
        nx, ny, nz = self._torque
        d = self._kernel(x, self.constants, nx, ny, nz)
        if not self._pinned:
            return d
        # Pinned: add the contact force along the rail that keeps y'' = 0.
        du = rail_impulse_response(x, self.constants)
        lam = -d[4] / du[3]
        return (
            d[0] + du[0] * lam,
            d[1] + du[1] * lam,
            d[2] + du[2] * lam,
            0.0,
            0.0,
            d[5],
            d[6],
            d[7],
            d[8],
        )

    def _free_slider_accel(self, x: Sequence[float]) -> float:
        nx, ny, nz = self._torque
        return self._kernel(x, self.constants, nx, ny, nz)[4]

    def _integrate_to(self, t_end: float) -> None:
        travel = self.constants.travel
        rejections = 0
        while self._t < t_end:
            if self._f is None:
                self._f = self._deriv(self._x)
                if not self._pinned and self._impact_pending():
                    continue
            remaining = t_end - self._t
            h = min(self._h, remaining, self.max_step)
            # Land exactly on t_end rather than a round-off short of it.
            last = h >= remaining * (1.0 - 1e-12)
            if last:
                h = remaining
            x_new, f_new, ks, err = autonomous_step(
                self._deriv, self._x, self._f, h, self.rtol, self.atol
            )
            finite = math.isfinite(err) and all(math.isfinite(v) for v in x_new)
            if not finite or err > 1.0:
                factor = MIN_FACTOR if not finite else shrink_factor(err)
                self._h = h * factor
                rejections += 1
                if self._h < 1e-14 * max(1.0, abs(self._t)) or rejections > 200:
                    raise IntegrationError(
                        f"{self.model} model: step size collapsed at t = {self._t!r} s "
                        f"(last error norm {err!r}); the state is held at its last finite "
                        "value"
                    )
                continue
            rejections = 0
            factor = grow_factor(err)
            # A step clipped to land on t_end says nothing about the natural step.
            if not last or h >= self._h:
                self._h = min(h * factor, self.max_step)
            t_new = t_end if last else self._t + h
            if self._pinned:
                if self._pinned * self._free_slider_accel(x_new) <= 0.0:
                    self._release_within(ks, h, t_new, x_new)
                    continue
                self._accept(t_new, x_new, f_new)
                continue
            if abs(x_new[3]) > travel:
                self._impact_within(ks, h)
                continue
            self._accept(t_new, x_new, f_new)

    def _accept(self, t_new: float, x_new: list[float], f_new: Sequence[float]) -> None:
        # Project the quaternion back to unit norm: the drift is at the tolerance
        # level and rotation formulas assume a unit quaternion.
        norm = math.sqrt(x_new[5] ** 2 + x_new[6] ** 2 + x_new[7] ** 2 + x_new[8] ** 2)
        for j in range(5, 9):
            x_new[j] /= norm
        self._t = t_new
        self._x = x_new
        # f_new belongs to the unnormalised quaternion; the difference is at the
        # tolerance level, and re-evaluating would cost a seventh of every step.
        self._f = f_new
        self._steps += 1

    def _impact_within(self, ks: list[Sequence[float]], h: float) -> None:
        """The step crossed a stop: move to the crossing and apply the impact."""
        at = dense_output(self._x, ks, h)
        travel = self.constants.travel
        side = 1 if at(1.0)[3] > 0 else -1

        def gap(theta: float) -> float:
            return side * at(theta)[3] - travel

        theta = (
            self._brentq(gap, 0.0, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)
            if gap(0.0) < 0.0
            else 0.0
        )
        x_hit = at(theta)
        x_hit[3] = side * travel
        self._accept(self._t + theta * h, x_hit, self._deriv(x_hit))
        self._f = None
        self._impact(side)

    def _impact_pending(self) -> bool:
        """At a stop and moving outwards (e.g. after an impulse): impact now."""
        x = self._x
        travel = self.constants.travel
        side = 1 if x[3] > 0 else -1
        if side * x[3] >= travel * (1.0 - 1e-12) and side * x[4] > 0.0:
            x[3] = side * travel
            self._impact(side)
            return True
        return False

    def _stop_impulse(self, restitution: float) -> None:
        """Impulse along the rail that sets y' to -e y', reaction on the body included."""
        x = self._x
        du = rail_impulse_response(x, self.constants)
        impulse = -(1.0 + restitution) * x[4] / du[3]
        x[0] += du[0] * impulse
        x[1] += du[1] * impulse
        x[2] += du[2] * impulse
        x[4] = -restitution * x[4]
        self._f = None

    def _impact(self, side: int) -> None:
        self._stop_impulse(self.restitution)
        self._contact_count += 1
        self._latched |= STATUS_END_STOP
        self._maybe_pin(side)

    def _maybe_pin(self, side: int) -> None:
        x = self._x
        accel = self._free_slider_accel(x)
        if side * accel <= 0.0:
            return  # the slider is pulled away from the stop: free flight
        # Ballistic rebound time 2 v / a: shorter than pin_time means a Zeno chatter.
        if 2.0 * abs(x[4]) < self.pin_time * side * accel:
            x[4] = 0.0
            self._stop_impulse(0.0)
            self._pinned = side

    def _maybe_pin_at_rest(self) -> None:
        x = self._x
        travel = self.constants.travel
        if abs(x[3]) >= travel * (1.0 - 1e-12):
            side = 1 if x[3] > 0 else -1
            x[3] = side * travel
            if side * x[4] >= 0.0:
                self._stop_impulse(0.0)
                if side * self._free_slider_accel(x) > 0.0:
                    self._pinned = side

    def _release_if_pulling(self) -> None:
        if self._pinned * self._free_slider_accel(self._x) <= 0.0:
            self._pinned = 0
            self._f = None

    def _release_within(
        self, ks: list[Sequence[float]], h: float, t_new: float, x_new: list[float]
    ) -> None:
        """The contact force changed sign during a pinned step: release there."""
        at = dense_output(self._x, ks, h)
        side = self._pinned

        def push(theta: float) -> float:
            return side * self._free_slider_accel(at(theta))

        theta = 0.0 if push(0.0) <= 0.0 else float(self._brentq(push, 0.0, 1.0, xtol=1e-14))
        x_rel = at(theta)
        x_rel[3] = side * self.constants.travel
        x_rel[4] = 0.0
        t_rel = t_new if theta >= 1.0 else self._t + theta * h
        self._accept(t_rel, x_rel, self._deriv(x_rel))
        self._pinned = 0
        self._f = None
