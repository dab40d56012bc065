"""The simulation's state records: initial conditions, a state snapshot, the
quantities derived from it, and the contact and status codes of
nutation_msgs/DamperState.

Units: rates rad/s, slider displacement m and velocity m/s, quaternions
body->inertial (x, y, z, w) [1], energy J, angular momentum N m s, torque N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.attitude import IDENTITY, normalise
from nutation_sim.errors import ParameterError

__all__ = [
    "CONTACT_LOWER",
    "CONTACT_NONE",
    "CONTACT_UPPER",
    "STATUS_DIVERGED",
    "STATUS_END_STOP",
    "STATUS_INPUT_REJECTED",
    "STATUS_OK",
    "STATUS_PINNED",
    "STATUS_TORQUE_ACTIVE",
    "Derived",
    "InitialState",
    "Quaternion",
    "SimState",
    "Vector3",
]

# Mirrors nutation_msgs/DamperState.
CONTACT_NONE = 0
CONTACT_LOWER = 1
CONTACT_UPPER = 2
STATUS_OK = 0
STATUS_END_STOP = 1
STATUS_PINNED = 2
STATUS_DIVERGED = 4
STATUS_INPUT_REJECTED = 8
STATUS_TORQUE_ACTIVE = 16

FloatArray = NDArray[np.float64]
Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


@dataclass(frozen=True)
class InitialState:
    """Initial conditions; rates in rad/s, slider in m and m/s.

    Attributes:
        q, r: transverse body rates [rad/s].
        y, y_dot: slider displacement [m] and velocity [m/s].
        p: spin rate [rad/s]; None means the parameters' ``spin_rate``.
        attitude: body->inertial quaternion (x, y, z, w) [1]; identity by default.

    Raises:
        ParameterError: a value that is not a finite number.
    """

    q: float = 0.0
    r: float = 0.0
    y: float = 0.0
    y_dot: float = 0.0
    p: float | None = None
    attitude: tuple[float, float, float, float] = IDENTITY

    def __post_init__(self) -> None:
        for name in ("q", "r", "y", "y_dot", "p"):
            value = getattr(self, name)
            if value is None and name == "p":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ParameterError(f"initial.{name} must be a number, got {value!r}")
            if not math.isfinite(float(value)):
                raise ParameterError(f"initial.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        quat = normalise(self.attitude)
        object.__setattr__(self, "attitude", tuple(float(c) for c in quat))

    def as_vector(self, spin_rate: float) -> list[float]:
        """The 9-component state [p, q, r, y, y_dot, qx, qy, qz, qw]."""
        p = spin_rate if self.p is None else self.p
        return [p, self.q, self.r, self.y, self.y_dot, *self.attitude]


@dataclass(frozen=True)
class SimState:
    """Snapshot of the simulation, mirroring nutation_msgs/DamperState.

    Attributes:
        t: simulation time [s]; p, q, r: body rates [rad/s]; y [m], y_dot [m/s];
        quaternion: body->inertial (x, y, z, w) [1]; contact: CONTACT_*;
        contact_count: end-stop impacts since start or reset; status: STATUS_* bits.
    """

    t: float
    p: float
    q: float
    r: float
    y: float
    y_dot: float
    quaternion: Quaternion
    contact: int
    contact_count: int
    status: int

    @property
    def rates(self) -> Vector3:
        """(p, q, r) [rad/s]."""
        return (self.p, self.q, self.r)

    def as_array(self) -> FloatArray:
        """[p, q, r, y, y_dot, qx, qy, qz, qw]."""
        return np.array([self.p, self.q, self.r, self.y, self.y_dot, *self.quaternion])


@dataclass(frozen=True)
class Derived:
    """Quantities derived from one state (DamperState's fields beyond the state).

    Attributes:
        energy: T + V [J]; angular_momentum: |H| [N m s]; angular_momentum_body: H
        in body axes [N m s]; nutation_angle: body x to H [rad]; spin_axis: body x
        in the inertial frame [1]; spin_axis_offset: angle from body x at t = 0
        [rad]; external_torque: torque being applied, body axes [N m].
    """

    energy: float
    angular_momentum: float
    angular_momentum_body: Vector3
    nutation_angle: float
    spin_axis: Vector3
    spin_axis_offset: float
    external_torque: Vector3
