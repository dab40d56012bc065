"""The host's rigid body without the slider: the built-in co-simulation host's plant.

State: angular velocity w (body axes) [rad/s] and the attitude quaternion
(body -> inertial, scalar last) [1]. Euler's equations I w' + w x I w = T with the
hub's principal inertia I (about its own centre of mass, the body origin, without
the slider, as the suite's ``inertia.*``), and a constant wrench over each lockstep
step (the effector's interval average plus any external torque). The origin is the
hub's centre of mass, so its non-gravitational acceleration is F / M. Integration:
adaptive Dormand-Prince 5(4) steps
(:func:`nutation_sim.core.integrator.stepper.dormand_prince_step`) to exactly the
end of each step.

What the host reports at t_k (:meth:`RigidBody.motion`): w(t_k), the derivative
w'(t_k) with the wrench held over the step that just ended (the host cannot know
the next one yet), and a_O = F_{k-1} / M, which is also the average over that
step: the effector's predictor reads it so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from nutation_sim.core.attitude import IDENTITY, normalise
from nutation_sim.core.effector import (
    ZERO3,
    BodyMotionSample,
    Vector3,
    Wrench,
)
from nutation_sim.core.integrator.stepper import dormand_prince_step, grow_factor, shrink_factor
from nutation_sim.errors import IntegrationError, ParameterError

__all__ = ["RigidBody"]


class RigidBody:
    """A free rigid body driven by a held wrench, stepped to exact times.

    Args:
        inertia: principal moments (Ix, Iy, Iz) about the origin [kg m^2].
        mass: M [kg].
        omega: initial angular velocity, body axes [rad/s].
        attitude: initial quaternion (x, y, z, w) [1].
        rtol, atol: local error control [1, rad/s].
    """

    def __init__(
        self,
        inertia: Sequence[float],
        mass: float,
        omega: Sequence[float],
        attitude: Sequence[float] = IDENTITY,
        *,
        rtol: float = 1e-11,
        atol: float = 1e-14,
    ) -> None:
        values = [float(v) for v in inertia]
        if len(values) != 3 or not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ParameterError(
                f"inertia must be 3 positive finite values [kg m^2], got {values!r}"
            )
        if not (math.isfinite(mass) and mass > 0.0):
            raise ParameterError(f"body mass must be finite and positive, got {mass!r} kg")
        w = [float(v) for v in omega]
        if len(w) != 3 or not all(math.isfinite(v) for v in w):
            raise ParameterError(f"initial angular velocity must be 3 finite values, got {w!r}")
        self.inertia: Vector3 = (values[0], values[1], values[2])
        self.mass = float(mass)
        self.rtol, self.atol = float(rtol), float(atol)
        self._initial = (w, [float(c) for c in normalise(attitude)])
        self.reset()

    def reset(self) -> None:
        """Back to the initial state at t = 0, no wrench held."""
        w, q = self._initial
        self.t = 0.0
        self._x: list[float] = [*w, *q]
        self._wrench = Wrench()
        self._external: Vector3 = ZERO3
        self._h: float | None = None
        self.steps = 0

    @property
    def omega(self) -> Vector3:
        """Angular velocity, body axes [rad/s]."""
        return (self._x[0], self._x[1], self._x[2])

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """Attitude, body -> inertial (x, y, z, w) [1]."""
        return (self._x[3], self._x[4], self._x[5], self._x[6])

    def _torque(self) -> Vector3:
        t, e = self._wrench.torque, self._external
        return (t[0] + e[0], t[1] + e[1], t[2] + e[2])

    def omega_dot(self) -> Vector3:
        """w' at the current time with the held wrench [rad/s^2]."""
        d = self._rhs(self._torque())(0.0, self._x)
        return (d[0], d[1], d[2])

    def motion(self, step: float) -> BodyMotionSample:
        """What the host sends for the step [t, t + step] (see the module docstring)."""
        f = self._wrench.force
        m = self.mass
        return BodyMotionSample(
            t=self.t,
            omega=self.omega,
            omega_dot=self.omega_dot(),
            accel=(f[0] / m, f[1] / m, f[2] / m),
            step=step,
        )

    def apply_impulse(self, impulse: Sequence[float]) -> None:
        """An angular impulse on the body, body axes [N m s]: w changes by I^-1 J."""
        j = [float(v) for v in impulse]
        if len(j) != 3 or not all(math.isfinite(v) for v in j):
            raise ParameterError(f"impulse must be 3 finite values [N m s], got {j!r}")
        for i in range(3):
            self._x[i] += j[i] / self.inertia[i]

    def advance(self, step: float, wrench: Wrench, external_torque: Vector3 = ZERO3) -> None:
        """Integrate over [t, t + step] [s] with ``wrench`` (and an external torque,
        body axes [N m]) held constant."""
        if not (math.isfinite(step) and step > 0.0):
            raise ParameterError(f"step must be finite and positive, got {step!r} s")
        self._wrench = wrench
        self._external = external_torque
        f = self._rhs(self._torque())
        s, x = 0.0, self._x
        h = (
            self._h
            if self._h is not None
            else min(step, 0.01 / max(1e-9, math.sqrt(sum(v * v for v in x[:3]))))
        )
        rejections = 0
        while s < step:
            remaining = step - s
            last = h >= remaining * (1.0 - 1e-12)
            hh = remaining if last else h
            x_new, err, _ = dormand_prince_step(f, s, x, f(s, x), hh)
            total = 0.0
            for j, (a, b) in enumerate(zip(x, x_new, strict=True)):
                scale = self.atol + self.rtol * max(abs(a), abs(b), 1.0 if j >= 3 else 0.0)
                total += (err[j] / scale) ** 2
            norm = math.sqrt(total / len(x))
            if not (math.isfinite(norm) and all(math.isfinite(v) for v in x_new)) or norm > 1.0:
                h = hh * shrink_factor(norm)
                rejections += 1
                if rejections > 200:
                    raise IntegrationError(f"rigid body: step size collapsed at t = {self.t!r} s")
                continue
            rejections = 0
            factor = grow_factor(norm)
            if not last or hh >= h:
                h = hh * factor
            s = step if last else s + hh
            x = x_new
        qn = math.sqrt(sum(v * v for v in x[3:7]))
        self._x = [*x[:3], *(v / qn for v in x[3:7])]
        self._h = h
        self.t += step
        self.steps += 1

    def _rhs(self, torque: Vector3) -> Callable[[float, list[float]], list[float]]:
        ix, iy, iz = self.inertia
        nx, ny, nz = torque

        def f(_s: float, x: list[float]) -> list[float]:
            p, q, r, qx, qy, qz, qw = x
            return [
                (nx - (iz - iy) * q * r) / ix,
                (ny - (ix - iz) * r * p) / iy,
                (nz - (iy - ix) * p * q) / iz,
                0.5 * (qw * p + qy * r - qz * q),
                0.5 * (qw * q + qz * p - qx * r),
                0.5 * (qw * r + qx * q - qy * p),
                -0.5 * (qx * p + qy * q + qz * r),
            ]

        return f
