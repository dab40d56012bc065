"""The sliding-mass damper as an effector on a host's rigid body (co-simulation core).

A point mass m on a straight rail fixed in a moving body: the rail passes through
the neutral point r0 with unit direction e (body axes); the mass sits at
rho = r0 + y e and a spring K and a dashpot c pull it back to y = 0. The host owns
the body's motion and tells the effector, at the start t_k of each lockstep step
of length h, its angular velocity w, angular acceleration w' and the
non-gravitational acceleration a_O of the body frame's origin (body axes). The
effector integrates the rail equation over [t_k, t_k + h] with that motion
prescribed and answers with the wrench the slider exerts on the body.

Rail equation (body axes; gravity acts on body and mass alike, so only the
non-gravitational acceleration enters)::

    a_P = a_O + y'' e + 2 y' (w x e) + w' x rho + w x (w x rho)
    m a_P . e = -K y - c y'      =>   y'' = -(K y + c y')/m - e . b,
    b = a_O + w' x rho + w x (w x rho)

(e . (w x e) = 0: the Coriolis force is carried by the rail). The rail exerts on
the mass everything else: the force the slider exerts on the body is
F = -m a_P, and its torque about the body origin is T = rho x F.

Coupling scheme
---------------
* The wrench answered for step k is the *interval average* of (F, T) over
  [t_k, t_k + h]: the integrals of F and T are carried as extra states of the
  rail integration (and end-stop impulses are added to them), so the host,
  applying the average as a constant wrench over its step, receives exactly the
  linear and angular impulse the slider gave: momentum exchange is consistent.
* The body's motion inside the interval is a prediction from what the host has
  sent (``coupling``):

  ``"zoh"``
      zero-order hold of the host's angular acceleration and origin
      acceleration: w(s) = w_k + w'_k s, a_O(s) = a_k. First order: the coupling
      error of every state after a fixed time is O(h).
  ``"predictor"`` (default)
      w(s) is the quadratic through the last three rates w_{k-2}, w_{k-1}, w_k,
      extrapolated over the step (so w' is predicted from the host's rates, not
      from its reported w', which a host computes with the previous step's
      wrench); a_O is read as the average over the last interval (what a host
      that holds the wrench over its step reports: F_{k-1}/M, like Basilisk's
      non-conservative acceleration) and extrapolated linearly from the last two
      values. Second order: O(h^2). The first two steps after a start or reset
      fall back to the zero-order hold.

Stability limit. The part of the wrench proportional to the body's acceleration
is the slider's rigid "added mass" across the rail (along the rail the spring
decouples it): F_perp = -m (a_O + w' x rho)_perp. The host sees it one step late
(explicit coupling), so the accelerations obey x_{k+1} = f - g x_k (zoh) or
x_{k+1} = f - g (2 x_k - x_{k-1}) (predictor), where

    g = m max over unit d perpendicular to e of (1/M + (rho x d) . I^-1 (rho x d))

is the added-mass ratio: m/M plus the largest m |rho x d|^2 / I. The scheme is
stable for g < 1 (zoh) and g < 1/3 (predictor: roots of z^2 + 2 g z - g), for any
step h; the step only enters through the accuracy (and the rail integration,
which is adaptive here). The paper's layout (rho = a x, e = y) gives
g = m/M + m a^2 / Iy: 0.0135 + 0.012 for the spin table at M = 20 kg, 0.2 + mu at
M = 5 m. :func:`added_mass_ratio` computes it for any rail; hosts with g above the
limit need an implicit (iterated) coupling, which this lockstep does not do.

End stops, pinning and restitution follow :mod:`nutation_sim.core.integrator`:
crossings are located on the Dormand-Prince dense output
(:mod:`nutation_sim.core.integrator.stepper`), the rail velocity is reversed with
the coefficient of restitution, a rebound shorter than ``pin_time`` pins the
slider (y = +-L, y' = 0, the contact force solved for) until the stop would have
to pull. Against a prescribed body the impact impulse is -(1 + e) m y' (the
body's recoil reaches the slider through the host's next motion, not inside the
impact); the impulse enters the interval's wrench. A non-finite result holds the
last finite state, flags DIVERGED and answers a zero wrench until
:meth:`RailEffector.reset`: nothing non-finite is ever returned.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from nutation_sim.core.integrator.state import (
    CONTACT_LOWER,
    CONTACT_NONE,
    CONTACT_UPPER,
    STATUS_DIVERGED,
    STATUS_END_STOP,
    STATUS_PINNED,
)
from nutation_sim.core.integrator.stepper import (
    StateFn,
    dense_output,
    dormand_prince_step,
    grow_factor,
    root_finder,
    shrink_factor,
)
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError

__all__ = [
    "COUPLINGS",
    "BodyMotionSample",
    "Coupling",
    "RailEffector",
    "SliderConfig",
    "Wrench",
    "added_mass_ratio",
    "cross",
]

Vector3 = tuple[float, float, float]
Coupling = Literal["zoh", "predictor"]
COUPLINGS: tuple[str, ...] = ("zoh", "predictor")
ZERO3: Vector3 = (0.0, 0.0, 0.0)
# Substeps of the rail integration per lockstep step before it is declared diverged.
_MAX_SUBSTEPS = 20_000


def cross(u: Sequence[float], v: Sequence[float]) -> Vector3:
    """u x v of two 3-vectors, plain floats."""
    return (
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    )


def _dot(u: Sequence[float], v: Sequence[float]) -> float:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _finite_vector(name: str, value: Sequence[float], unit: str) -> Vector3:
    try:
        x, y, z = (float(c) for c in value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be 3 numbers [{unit}], got {value!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ParameterError(f"{name} must be finite, got {[x, y, z]!r} {unit}")
    return (x, y, z)


@dataclass(frozen=True)
class SliderConfig:
    """The slider and its rail, SI units, validated.

    Attributes:
        mass: m [kg]; stiffness: K [N/m]; damping: c [N s/m] (0 allowed);
        travel: end stops at y = +-L [m]; restitution: e of the stops [1];
        pin_time: rebounds shorter than this pin the slider [s];
        position: the rail's neutral point in body axes [m];
        direction: the rail's direction, body axes (normalised here) [1].
    """

    mass: float
    stiffness: float
    damping: float
    travel: float
    position: Vector3 = (0.15, 0.0, 0.0)
    direction: Vector3 = (0.0, 1.0, 0.0)
    restitution: float = 0.5
    pin_time: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("mass", "stiffness", "travel"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"slider.{name} must be finite and positive, got {value!r}")
            object.__setattr__(self, name, value)
        for name, low, high in (
            ("damping", 0.0, math.inf),
            ("restitution", 0.0, 1.0),
            ("pin_time", 0.0, math.inf),
        ):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and low <= value <= high):
                raise ParameterError(f"{name} must be finite and in [{low}, {high}], got {value!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "position", _finite_vector("rail.position", self.position, "m"))
        d = _finite_vector("rail.direction", self.direction, "1")
        norm = math.sqrt(_dot(d, d))
        if not norm > 1e-9:
            raise ParameterError(f"rail.direction must be a non-zero vector, got {list(d)!r}")
        object.__setattr__(self, "direction", (d[0] / norm, d[1] / norm, d[2] / norm))

    @classmethod
    def from_parameters(cls, params: DamperParameters, restitution: float = 0.5) -> SliderConfig:
        """The paper's layout: neutral point (a, 0, 0), rail along body y."""
        return cls(
            mass=params.slider_mass,
            stiffness=params.slider_stiffness,
            damping=params.slider_damping,
            travel=params.slider_travel,
            position=(params.slider_offset, 0.0, 0.0),
            direction=(0.0, 1.0, 0.0),
            restitution=restitution,
        )


@dataclass(frozen=True)
class BodyMotionSample:
    """What the host sends at t_k (nutation_msgs/BodyMotion), body axes, SI.

    Attributes:
        t: t_k [s]; omega: angular velocity [rad/s]; omega_dot: angular
        acceleration [rad/s^2]; accel: non-gravitational acceleration of the body
        origin [m/s^2]; step: t_{k+1} - t_k [s] (> 0).
    """

    t: float
    omega: Vector3
    omega_dot: Vector3
    accel: Vector3
    step: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.t):
            raise ParameterError(f"body motion time must be finite, got {self.t!r} s")
        if not (math.isfinite(self.step) and self.step > 0.0):
            raise ParameterError(f"body motion step must be finite and > 0, got {self.step!r} s")
        _finite_vector("angular_velocity", self.omega, "rad/s")
        _finite_vector("angular_acceleration", self.omega_dot, "rad/s^2")
        _finite_vector("linear_acceleration", self.accel, "m/s^2")


@dataclass(frozen=True)
class Wrench:
    """Force [N] and torque about the body origin [N m] on the body, body axes."""

    force: Vector3 = ZERO3
    torque: Vector3 = ZERO3

    def plus(self, other: Wrench, scale: float = 1.0) -> Wrench:
        """This wrench plus ``scale`` times ``other`` (e.g. an impulse [N s, N m s]
        spread over a step: scale = 1 / step [1/s])."""
        f, t, of, ot = self.force, self.torque, other.force, other.torque
        return Wrench(
            force=(f[0] + scale * of[0], f[1] + scale * of[1], f[2] + scale * of[2]),
            torque=(t[0] + scale * ot[0], t[1] + scale * ot[1], t[2] + scale * ot[2]),
        )


def added_mass_ratio(
    config: SliderConfig, inertia: Sequence[float], body_mass: float | None
) -> float:
    """g of the module docstring: the slider's rigid added mass across its rail
    relative to the body's, at the neutral point [1]; ``body_mass`` None for a
    body whose origin is held (no translation)."""
    rho, e = config.position, config.direction
    # Two unit vectors perpendicular to the rail.
    trial = (1.0, 0.0, 0.0) if abs(e[0]) < 0.9 else (0.0, 1.0, 0.0)
    d1 = cross(e, trial)
    n1 = math.sqrt(_dot(d1, d1))
    d1 = (d1[0] / n1, d1[1] / n1, d1[2] / n1)
    d2 = cross(e, d1)
    inv = [1.0 / float(v) for v in inertia]
    trans = 0.0 if body_mass is None else 1.0 / body_mass

    def compliance(u: Vector3, v: Vector3) -> float:
        ru, rv = cross(rho, u), cross(rho, v)
        return trans * _dot(u, v) + sum(ru[i] * inv[i] * rv[i] for i in range(3))

    c11, c12, c22 = compliance(d1, d1), compliance(d1, d2), compliance(d2, d2)
    largest = 0.5 * (c11 + c22) + math.sqrt(0.25 * (c11 - c22) ** 2 + c12 * c12)
    return config.mass * largest


# ---------------------------------------------------------------------------------
# The effector


@dataclass(frozen=True)
class _Kinematics:
    """Prescribed motion over one interval, polynomials in local time s [s]:
    w(s) = w0 + w1 s + w2 s^2, a_O(s) = a0 + a1 s (body axes, SI)."""

    w0: Vector3
    w1: Vector3
    w2: Vector3
    a0: Vector3
    a1: Vector3

    def at(self, s: float) -> tuple[Vector3, Vector3, Vector3]:
        w0, w1, w2, a0, a1 = self.w0, self.w1, self.w2, self.a0, self.a1
        w = (w0[0] + s * (w1[0] + s * w2[0]), w0[1] + s * (w1[1] + s * w2[1]),
             w0[2] + s * (w1[2] + s * w2[2]))  # fmt: skip
        wd = (w1[0] + 2 * s * w2[0], w1[1] + 2 * s * w2[1], w1[2] + 2 * s * w2[2])
        a = (a0[0] + s * a1[0], a0[1] + s * a1[1], a0[2] + s * a1[2])
        return w, wd, a


class RailEffector:
    """The slider on its rail, stepped by a host's motion; see the module docstring.

    Args:
        config: slider and rail.
        coupling: ``'predictor'`` (second order) or ``'zoh'`` (first order).
        initial_y, initial_y_dot: state at t = 0 and after reset [m, m/s].
        rtol, atol: local error control of the rail integration [1, m and m/s].
    """

    def __init__(
        self,
        config: SliderConfig,
        coupling: str = "predictor",
        initial_y: float = 0.0,
        initial_y_dot: float = 0.0,
        *,
        rtol: float = 1e-10,
        atol: float = 1e-13,
    ) -> None:
        if coupling not in COUPLINGS:
            raise ParameterError(
                f"coupling must be one of {', '.join(COUPLINGS)}; got {coupling!r}"
            )
        if not (math.isfinite(initial_y) and abs(initial_y) <= config.travel):
            raise ParameterError(
                f"initial.y = {initial_y!r} m must be finite and within +-{config.travel!r} m"
            )
        if not math.isfinite(initial_y_dot):
            raise ParameterError(f"initial.y_dot must be finite, got {initial_y_dot!r}")
        if not (math.isfinite(rtol) and rtol > 1e-14 and math.isfinite(atol) and atol > 0.0):
            raise ParameterError(f"bad tolerances rtol={rtol!r}, atol={atol!r}")
        self.config = config
        self.coupling: Coupling = coupling  # type: ignore[assignment]
        self.initial = (float(initial_y), float(initial_y_dot))
        self.rtol, self.atol = float(rtol), float(atol)
        self._brentq = root_finder()
        self.reset()

    # -- public API ----------------------------------------------------------------

    def reset(self) -> None:
        """Back to the initial slider state; the motion history is forgotten."""
        self.y, self.y_dot = self.initial
        self.t: float | None = None  # time the slider state belongs to [s]
        self._history: list[BodyMotionSample] = []
        self._pinned = 0
        self._h_sub: float | None = None
        self.contact_count = 0
        self.diverged = False
        self._latched = 0
        self.last_kinematics: _Kinematics | None = None

    @property
    def contact(self) -> int:
        """CONTACT_NONE / CONTACT_LOWER / CONTACT_UPPER, as DamperState."""
        if self._pinned:
            return CONTACT_UPPER if self._pinned > 0 else CONTACT_LOWER
        travel = self.config.travel
        if self.y >= travel * (1.0 - 1e-12):
            return CONTACT_UPPER
        if self.y <= -travel * (1.0 - 1e-12):
            return CONTACT_LOWER
        return CONTACT_NONE

    @property
    def status(self) -> int:
        """STATUS_* bits of the core integrator: END_STOP (an impact during the last
        step), PINNED, DIVERGED."""
        status = self._latched
        if self._pinned:
            status |= STATUS_PINNED
        if self.diverged:
            status |= STATUS_DIVERGED
        return status

    def answer(self, motion: BodyMotionSample) -> Wrench:
        """Integrate over [motion.t, motion.t + motion.step] with the motion
        prescribed; return the interval-average wrench on the body.

        The slider's state must belong to ``motion.t`` (the end of the previous
        answer) or the effector must be fresh; a gap is bridged with
        :meth:`bridge` first by the caller, and a time before the current one is
        an error (the caller resets).
        """
        if self.t is not None and abs(motion.t - self.t) > 1e-9 * max(1.0, abs(motion.t)):
            raise ParameterError(
                f"body motion at t = {motion.t!r} s but the slider is at t = {self.t!r} s"
            )
        self._latched = 0
        kin = self._kinematics(motion)
        self._remember(motion)
        if self.diverged:
            self.t = motion.t + motion.step
            return Wrench()
        impulse = self._integrate(kin, motion.step)
        self.t = motion.t + motion.step
        if impulse is None:
            return Wrench()
        h = motion.step
        return Wrench(
            force=(impulse[0] / h, impulse[1] / h, impulse[2] / h),
            torque=(impulse[3] / h, impulse[4] / h, impulse[5] / h),
        )

    def bridge(self, t_to: float) -> None:
        """Carry the slider from its time to ``t_to`` [s] with the last motion held
        and extrapolated (a host message was missed); the wrench of the gap is
        not answered to anyone. The predictor's history starts over."""
        if self.t is None or t_to <= self.t or not self._history:
            return
        last = self._history[-1]
        kin = self._kinematics(last) if self.last_kinematics is None else self.last_kinematics
        # Shift the held prediction to start at the slider's time.
        offset = self.t - last.t
        w, wd, a = kin.at(offset)
        held = _Kinematics(w0=w, w1=wd, w2=kin.w2, a0=a, a1=kin.a1)
        if not self.diverged:
            self._integrate(held, t_to - self.t)
        self.t = t_to
        self._history.clear()

    def apply_impulse(self, impulse: float) -> Wrench:
        """An impulse along the rail on the slider [N s]: y' changes by P/m. Returns
        the reaction impulse on the body (N s and N m s about the origin, body
        axes); the caller adds it to what it sends the host."""
        if not math.isfinite(impulse):
            raise ParameterError(f"slider impulse must be finite, got {impulse!r} N s")
        cfg = self.config
        self.y_dot += impulse / cfg.mass
        if self._pinned and self._pinned * impulse < 0.0:
            self._pinned = 0
        e = cfg.direction
        force = (-impulse * e[0], -impulse * e[1], -impulse * e[2])
        return Wrench(force=force, torque=cross(self._rho(self.y), force))

    # -- prescribed motion ---------------------------------------------------------

    def _remember(self, motion: BodyMotionSample) -> None:
        self._history.append(motion)
        if len(self._history) > 3:
            del self._history[0]

    def _kinematics(self, motion: BodyMotionSample) -> _Kinematics:
        """The motion over [t_k, t_k + h] from this and the stored samples."""
        hist = [m for m in self._history if m.t < motion.t]
        if self.coupling == "zoh" or len(hist) < 2:
            kin = _Kinematics(motion.omega, motion.omega_dot, ZERO3, motion.accel, ZERO3)
        else:
            m2, m1 = hist[-2], hist[-1]
            h1, h0 = motion.t - m1.t, m1.t - m2.t
            w1c: list[float] = []
            w2c: list[float] = []
            a0c: list[float] = []
            a1c: list[float] = []
            for i in range(3):
                d1 = (motion.omega[i] - m1.omega[i]) / h1
                d0 = (m1.omega[i] - m2.omega[i]) / h0
                dd = (d1 - d0) / (h1 + h0)
                w1c.append(d1 + dd * h1)
                w2c.append(dd)
                # a_k is the average over [t_{k-1}, t_k], centred at t_k - h1/2.
                slope = (motion.accel[i] - m1.accel[i]) / (0.5 * (h1 + h0))
                a0c.append(motion.accel[i] + slope * 0.5 * h1)
                a1c.append(slope)
            kin = _Kinematics(
                motion.omega,
                (w1c[0], w1c[1], w1c[2]),
                (w2c[0], w2c[1], w2c[2]),
                (a0c[0], a0c[1], a0c[2]),
                (a1c[0], a1c[1], a1c[2]),
            )
        self.last_kinematics = kin
        return kin

    # -- rail dynamics -------------------------------------------------------------

    def _rho(self, y: float) -> Vector3:
        r0, e = self.config.position, self.config.direction
        return (r0[0] + y * e[0], r0[1] + y * e[1], r0[2] + y * e[2])

    def _frame_accel(self, kin: _Kinematics, s: float, y: float) -> tuple[Vector3, Vector3]:
        """(b, w) at local time s: b = a_O + w' x rho + w x (w x rho) [m/s^2]."""
        w, wd, a = kin.at(s)
        rho = self._rho(y)
        wr = cross(w, rho)
        ww = cross(w, wr)
        tan = cross(wd, rho)
        return (a[0] + tan[0] + ww[0], a[1] + tan[1] + ww[1], a[2] + tan[2] + ww[2]), w

    def _free_accel(self, kin: _Kinematics, s: float, y: float, yd: float) -> float:
        cfg = self.config
        b, _ = self._frame_accel(kin, s, y)
        return -(cfg.stiffness * y + cfg.damping * yd) / cfg.mass - _dot(cfg.direction, b)

    def _rhs(self, kin: _Kinematics, pinned: bool) -> StateFn:
        cfg = self.config
        m, e = cfg.mass, cfg.direction

        def f(s: float, x: list[float]) -> list[float]:
            y, yd = x[0], x[1]
            b, w = self._frame_accel(kin, s, y)
            if pinned:
                ydd, yd = 0.0, 0.0
            else:
                ydd = -(cfg.stiffness * y + cfg.damping * yd) / m - _dot(e, b)
            we = cross(w, e)
            force = [-m * (b[i] + 2.0 * yd * we[i] + ydd * e[i]) for i in range(3)]
            torque = cross(self._rho(y), force)
            return [yd, ydd, force[0], force[1], force[2], torque[0], torque[1], torque[2]]

        return f

    def _integrate(self, kin: _Kinematics, h: float) -> list[float] | None:
        """Integrate the rail over [0, h] of local time; returns the six impulse
        integrals (N s, N m s) or None after a failure (then DIVERGED)."""
        x = [self.y, self.y_dot, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        s = 0.0
        sub = self._h_sub if self._h_sub is not None else self._initial_substep(kin)
        rejections = 0
        substeps = 0
        while s < h:
            substeps += 1
            if substeps > _MAX_SUBSTEPS:
                self.diverged = True  # runaway motion: a hang is worse than a flag
                return None
            pinned = self._pinned != 0
            f = self._rhs(kin, pinned)
            remaining = h - s
            step = min(sub, remaining)
            last = step >= remaining * (1.0 - 1e-12)
            if last:
                step = remaining
            f0 = f(s, x)
            x_new, err, ks = dormand_prince_step(f, s, x, f0, step)
            norm = self._error_norm(x, x_new, err)
            if not (math.isfinite(norm) and all(math.isfinite(v) for v in x_new)) or norm > 1.0:
                sub = step * shrink_factor(norm)
                rejections += 1
                if rejections > 200 or sub < 1e-15 * max(1.0, h):
                    self.diverged = True
                    return None
                continue
            rejections = 0
            factor = grow_factor(norm)
            if not last or step >= sub:
                sub = step * factor
            if pinned:
                side = self._pinned
                if side * self._free_accel(kin, s + step, x[0], 0.0) <= 0.0:
                    s, x = self._release(kin, s, step, x)
                    continue
            elif abs(x_new[0]) > self.config.travel:
                s, x = self._impact_within(kin, s, step, x, ks)
                continue
            s, x = (h if last else s + step), x_new
        self._h_sub = sub
        self.y, self.y_dot = x[0], x[1]
        return x[2:]

    def _error_norm(self, x: list[float], x_new: list[float], err: list[float]) -> float:
        # Error control on the slider's state only: the impulse integrals follow it.
        total = 0.0
        for j in (0, 1):
            scale = self.atol + self.rtol * max(abs(x[j]), abs(x_new[j]), self.config.travel)
            total += (err[j] / scale) ** 2
        return math.sqrt(0.5 * total)

    def _initial_substep(self, kin: _Kinematics) -> float:
        cfg = self.config
        w = kin.w0
        fastest = max(math.sqrt(cfg.stiffness / cfg.mass), math.sqrt(_dot(w, w)), 1e-9)
        return 0.02 / fastest

    def _impact_within(
        self, kin: _Kinematics, s: float, step: float, x: list[float], ks: list[list[float]]
    ) -> tuple[float, list[float]]:
        """The substep crossed a stop: move to the crossing and apply the impact."""
        at = dense_output(x, ks, step)
        travel = self.config.travel
        side = 1 if at(1.0)[0] > 0 else -1

        def gap(theta: float) -> float:
            return side * at(theta)[0] - travel

        theta = (
            float(self._brentq(gap, 0.0, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps))
            if gap(0.0) < 0.0
            else 0.0
        )
        x_hit = at(theta)
        x_hit[0] = side * travel
        s_hit = s + theta * step
        self._impact(kin, s_hit, x_hit, side)
        return s_hit, x_hit

    def _impact(self, kin: _Kinematics, s: float, x: list[float], side: int) -> None:
        """Reverse the rail velocity with restitution; maybe pin. The impulse on the
        slider (along e) reacts on the body and is added to the integrals."""
        cfg = self.config
        impulse = -(1.0 + cfg.restitution) * cfg.mass * x[1]
        x[1] = -cfg.restitution * x[1]
        accel = self._free_accel(kin, s, x[0], x[1])
        if side * accel > 0.0 and 2.0 * abs(x[1]) < cfg.pin_time * side * accel:
            impulse += -cfg.mass * x[1]
            x[1] = 0.0
            self._pinned = side
        self._add_impulse(x, impulse)
        self.contact_count += 1
        self._latched |= STATUS_END_STOP

    def _add_impulse(self, x: list[float], impulse: float) -> None:
        e = self.config.direction
        force = (-impulse * e[0], -impulse * e[1], -impulse * e[2])
        torque = cross(self._rho(x[0]), force)
        for i in range(3):
            x[2 + i] += force[i]
            x[5 + i] += torque[i]

    def _release(
        self, kin: _Kinematics, s: float, step: float, x: list[float]
    ) -> tuple[float, list[float]]:
        """The stop would have to pull during this pinned substep (from state x at
        s): integrate pinned up to where the free acceleration changes sign, and
        release the slider there."""
        side = self._pinned
        y = side * self.config.travel

        def push(sl: float) -> float:
            return side * self._free_accel(kin, sl, y, 0.0)

        s_rel = s if push(s) <= 0.0 else float(self._brentq(push, s, s + step, xtol=1e-15))
        x_rel = [y, 0.0, *x[2:]]
        if s_rel > s:
            f = self._rhs(kin, True)
            x_rel, _, _ = dormand_prince_step(f, s, x_rel, f(s, x_rel), s_rel - s)
            x_rel[0], x_rel[1] = y, 0.0
        self._pinned = 0
        return s_rel, x_rel
