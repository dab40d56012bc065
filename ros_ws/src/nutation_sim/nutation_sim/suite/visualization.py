"""The geometry of the suite's 3D view: the paper's time exposure of the spin axis.

The paper verified its damper with 5-second time exposures of a light on the spin
axis of a spin table (Figs. 7 and 8): after an impulse the axis cones about the
angular momentum, in circles of about 1/3 s, which the damper shrinks to a point
in about 6 s. :class:`ExposureTrace` keeps the same picture: the tip of the body's
x axis over the last ``exposure`` seconds of simulation time. Its angular radius
about the angular momentum is the nutation angle.

:class:`BodyGeometry` sizes the body, the rail and the slider from the slider's
arm ``a`` and travel ``L``, and the pose functions place them in a fixed frame from
the attitude (a quaternion body -> inertial, x, y, z, w) and the slider's position.
Nothing here imports rclpy: the node side (:mod:`nutation_sim.nodes._markers`) turns
these numbers into visualization_msgs markers. Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.attitude import angle_between, multiply, rotate
from nutation_sim.errors import ParameterError

__all__ = [
    "MAX_TRACE_POINTS",
    "BodyGeometry",
    "ExposureSettings",
    "ExposureTrace",
    "Pose",
    "Scene",
    "angular_radii",
    "body_pose",
    "body_x_axis",
    "momentum_direction",
    "rail_pose",
    "slider_pose",
    "trace_tips",
]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: Points a trace keeps at most: a faster output rate is thinned to one point per
#: ``exposure / MAX_TRACE_POINTS`` of simulation time (5 ms for 5 s, some 55
#: points per coning circle), so a marker stays small at any publish rate.
MAX_TRACE_POINTS = 1000
#: Rotation taking a marker's own z axis (a cylinder's or an arrow's length) to the
#: body's x axis: +90 degrees about y.
_Z_TO_X: Quat = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))


def _vec3(value: Any, name: str, unit: str) -> Vec3:
    try:
        items = [float(v) for v in value]
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be 3 numbers [{unit}], got {value!r}") from exc
    if len(items) != 3 or not all(math.isfinite(v) for v in items):
        raise ParameterError(f"{name} must be 3 finite numbers [{unit}], got {value!r}")
    return items[0], items[1], items[2]


@dataclass(frozen=True)
class ExposureSettings:
    """The ``visualization.*`` parameters of a node.

    Attributes:
        rate: marker output rate on the wall clock [Hz]; 0 = no markers.
        exposure: length of the spin-axis trace [s of simulation time].
        frame: the fixed frame the markers are given in.
        position: where the body's origin sits in that frame [m] (fleet vehicles
            side by side).
    """

    rate: float
    exposure: float
    frame: str
    position: Vec3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate >= 0.0):
            raise ParameterError(
                f"visualization.rate must be finite and >= 0 [Hz], got {self.rate!r}"
            )
        if not (math.isfinite(self.exposure) and self.exposure > 0.0):
            raise ParameterError(
                f"visualization.exposure must be finite and > 0 [s], got {self.exposure!r}"
            )
        if not self.frame.strip() or self.frame != self.frame.strip():
            raise ParameterError(
                f"visualization.frame must be a frame id without blanks, got {self.frame!r}"
            )
        _vec3(self.position, "visualization.position", "m")

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ExposureSettings:
        """The settings of a node's parameter values (ParameterError with the reason)."""
        position = values["visualization.position"]
        return cls(
            rate=float(values["visualization.rate"]),
            exposure=float(values["visualization.exposure"]),
            frame=str(values["visualization.frame"]),
            position=_vec3(position, "visualization.position", "m"),
        )

    @property
    def enabled(self) -> bool:
        """True when markers are published at all (rate > 0)."""
        return self.rate > 0.0

    @property
    def period(self) -> float:
        """Wall-clock interval between marker messages [s] (only when enabled)."""
        return 1.0 / self.rate


class ExposureTrace:
    """The body's x axis (a unit vector, inertial axes) over the last ``exposure``
    seconds of simulation time, one sample per output step.

    :meth:`add` is called on every output step, so it does the least: append, and
    drop what left the window. A sample closer than ``exposure / max_points`` to the
    last kept one is skipped (:meth:`due` says whether it would be kept); time going
    back (a reset, a replay looping) starts the trace over. Each sample may carry a
    ``drawing``, what the caller draws for it (a node keeps its point message there,
    made once per sample instead of once per message).

    Args:
        exposure: window length [s]; positive.
        max_points: most samples kept [1]; at least 2.
    """

    def __init__(self, exposure: float, *, max_points: int = MAX_TRACE_POINTS) -> None:
        if not (math.isfinite(exposure) and exposure > 0.0):
            raise ParameterError(f"exposure must be finite and > 0 [s], got {exposure!r}")
        if max_points < 2:
            raise ParameterError(f"max_points must be at least 2, got {max_points!r}")
        self.exposure = float(exposure)
        self.max_points = int(max_points)
        # Thinning with a relative slack, so that steps of exactly the spacing are kept
        # despite the rounding of their times.
        self._spacing = self.exposure / self.max_points * (1.0 - 1e-9)
        self._samples: deque[tuple[float, float, float, float, Any]] = deque()

    def __len__(self) -> int:
        return len(self._samples)

    def clear(self) -> None:
        """Forget every sample."""
        self._samples.clear()

    def due(self, t: float) -> bool:
        """Whether :meth:`add` at time ``t`` [s] keeps a sample (not thinned out)."""
        samples = self._samples
        return not samples or t < samples[-1][0] or t - samples[-1][0] >= self._spacing

    def add(self, t: float, axis: Sequence[float], drawing: Any = None) -> None:
        """Add the axis direction ``axis`` (3 floats, inertial) at time ``t`` [s]
        (and what is drawn for it), unless thinned out."""
        samples = self._samples
        if samples:
            last = samples[-1][0]
            if t < last:
                samples.clear()
            elif t - last < self._spacing:
                return
        samples.append((t, axis[0], axis[1], axis[2], drawing))
        start = t - self.exposure * (1.0 + 1e-12)
        while samples[0][0] < start:
            samples.popleft()

    @property
    def times(self) -> list[float]:
        """The samples' times [s], oldest first."""
        return [s[0] for s in self._samples]

    @property
    def axes(self) -> list[Vec3]:
        """The samples' unit vectors, oldest first."""
        return [(s[1], s[2], s[3]) for s in self._samples]

    @property
    def drawings(self) -> list[Any]:
        """What is drawn for each sample, oldest first."""
        return [s[4] for s in self._samples]

    def redraw(self, draw: Callable[[float, float, float], Any]) -> None:
        """Replace every sample's drawing by ``draw(x, y, z)`` of its axis."""
        self._samples = deque((t, x, y, z, draw(x, y, z)) for t, x, y, z, _ in self._samples)

    def tips(self, origin: Sequence[float], length: float) -> list[Vec3]:
        """Where the light at ``length`` [m] along the axis was: ``origin`` +
        ``length`` * axis [m], oldest first."""
        ox, oy, oz = (float(v) for v in origin)
        return [
            (ox + length * x, oy + length * y, oz + length * z) for _, x, y, z, _ in self._samples
        ]


@dataclass(frozen=True)
class BodyGeometry:
    """Sizes of the 3D view [m], scaled from the slider's arm and travel so both
    are visible: a table of radius ``a`` and height ``a`` centred on the pivot, the
    rail across its top at x = ``a`` from -L to +L, a ball of diameter L / 2, and
    the light on the spin axis at ``2 a`` (where the trace is drawn).

    Attributes:
        arm: a, the rail's offset along body x [m].
        travel: L, the end stops at +-L along body y [m].
    """

    arm: float
    travel: float

    def __post_init__(self) -> None:
        for name, value in (("arm", self.arm), ("travel", self.travel)):
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} must be finite and > 0 [m], got {value!r}")

    @property
    def body_radius(self) -> float:
        """Radius of the body's cylinder [m]."""
        return self.arm

    @property
    def body_length(self) -> float:
        """Length of the body's cylinder along x [m]."""
        return self.arm

    @property
    def rail_width(self) -> float:
        """Thickness of the rail's bar [m]."""
        return 0.2 * self.travel

    @property
    def slider_diameter(self) -> float:
        """Diameter of the slider's ball [m]."""
        return 0.5 * self.travel

    @property
    def light_distance(self) -> float:
        """Distance of the light (the trace) from the origin along body x [m]."""
        return 2.0 * self.arm

    @property
    def line_width(self) -> float:
        """Width of the trace's line [m]."""
        return 0.04 * self.travel


@dataclass(frozen=True)
class Scene:
    """What a 3D view shows of one body at one instant.

    Attributes:
        quaternion: attitude, body -> fixed frame (x, y, z, w) [1].
        geometry: the sizes.
        slider_y: the slider's place on the rail [m]; None when not known.
        momentum_body: the angular momentum, body axes [N m s]; None when not known.
    """

    quaternion: Quat
    geometry: BodyGeometry
    slider_y: float | None = None
    momentum_body: Vec3 | None = None


@dataclass(frozen=True)
class Pose:
    """A position [m] and an orientation (x, y, z, w) [1] in the fixed frame."""

    position: Vec3
    orientation: Quat


def _quat(q: Sequence[float] | NDArray[np.float64]) -> Quat:
    return float(q[0]), float(q[1]), float(q[2]), float(q[3])


def _place(origin: Sequence[float], quaternion: Sequence[float], body: Sequence[float]) -> Vec3:
    v = rotate(quaternion, body)
    return (
        float(origin[0]) + float(v[0]),
        float(origin[1]) + float(v[1]),
        float(origin[2]) + float(v[2]),
    )


def body_pose(origin: Sequence[float], quaternion: Sequence[float]) -> Pose:
    """The body's cylinder: centred on ``origin`` [m], its length (a marker's own
    z axis) along the body's x axis."""
    o = (float(origin[0]), float(origin[1]), float(origin[2]))
    return Pose(o, _quat(multiply(quaternion, _Z_TO_X)))


def rail_pose(origin: Sequence[float], quaternion: Sequence[float], arm: float) -> Pose:
    """The rail's bar: centred at body (a, 0, 0), oriented as the body (its length
    is the marker's y scale, along body y)."""
    return Pose(_place(origin, quaternion, (arm, 0.0, 0.0)), _quat(quaternion))


def slider_pose(origin: Sequence[float], quaternion: Sequence[float], arm: float, y: float) -> Pose:
    """The slider's ball at body (a, y, 0) [m]."""
    return Pose(_place(origin, quaternion, (arm, y, 0.0)), _quat(quaternion))


def body_x_axis(quaternion: Sequence[float]) -> Vec3:
    """The body's x axis in the fixed frame for a unit quaternion (x, y, z, w): the
    first column of its rotation matrix, in plain floats (called every step)."""
    x, y, z, w = quaternion
    return 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)


def momentum_direction(quaternion: Sequence[float], momentum_body: Sequence[float]) -> Vec3:
    """Unit vector of the angular momentum in the fixed frame, from H in body axes
    [N m s]; ParameterError for a zero or non-finite H."""
    h = [float(v) for v in momentum_body]
    norm = math.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2)
    if not (math.isfinite(norm) and norm > 0.0):
        raise ParameterError(f"angular momentum {h!r} N m s has no direction")
    v = rotate(quaternion, [c / norm for c in h])
    return float(v[0]), float(v[1]), float(v[2])


def trace_tips(trace: ExposureTrace, origin: Sequence[float], geometry: BodyGeometry) -> list[Vec3]:
    """The trace's points in the fixed frame: the light at ``geometry.light_distance``."""
    return trace.tips(origin, geometry.light_distance)


def angular_radii(
    points: Sequence[Sequence[float]], origin: Sequence[float], direction: Sequence[float]
) -> list[float]:
    """Angle [rad] of each point seen from ``origin`` away from ``direction``: the
    angular radius of a coning trace about the angular momentum, which is the
    nutation angle."""
    o = [float(v) for v in origin]
    return [angle_between([p[0] - o[0], p[1] - o[1], p[2] - o[2]], direction) for p in points]
