"""The ``visualization`` topic of the nodes integrating a body: the paper's time exposure.

Publishes ``visualization`` (visualization_msgs/MarkerArray) at ``visualization.rate``
[Hz] of the wall clock (0: no publisher at all), in the fixed frame
``visualization.frame``, the body's origin at ``visualization.position`` [m]:

  ns "body"      CYLINDER    the body, its length along the spin axis x
  ns "rail"      CUBE        the rail across the top at x = a, from -L to +L
  ns "slider"    SPHERE      the slider at its place y on the rail (when known)
  ns "trace"     LINE_STRIP  the light at 2 a on the spin axis over the last
                             ``visualization.exposure`` [s] of simulation time, one
                             point per output step (thinned above 1000 points)
  ns "momentum"  ARROW       the angular momentum's direction, the centre of the
                             coning circles (when known and not zero)

Every marker is stamped with the simulation time of the newest trace point. The
geometry is :mod:`nutation_sim.suite.visualization`; this module only fills the
messages. A node calls :meth:`MarkerOutput.add` on every output step (cheap: the
trace sample) and the output's own timer publishes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point
from nutation_msgs.msg import SliderState
from rclpy.clock import Clock as RclpyClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from visualization_msgs.msg import Marker, MarkerArray

from nutation_sim.core.cosim import HostPlant
from nutation_sim.core.effector import BodyMotionSample, Wrench
from nutation_sim.nodes._common import STATE_QOS, TolerantPublish
from nutation_sim.suite.visualization import (
    BodyGeometry,
    ExposureSettings,
    ExposureTrace,
    Pose,
    Scene,
    body_pose,
    body_x_axis,
    momentum_direction,
    rail_pose,
    slider_pose,
)

__all__ = [
    "MarkerOutput",
    "TracedPlant",
    "simulator_scene",
]


RGBA = tuple[float, float, float, float]
_STYLE: dict[str, tuple[int, RGBA]] = {
    "body": (Marker.CYLINDER, (0.55, 0.6, 0.7, 0.45)),
    "rail": (Marker.CUBE, (0.25, 0.25, 0.3, 1.0)),
    "slider": (Marker.SPHERE, (1.0, 0.45, 0.1, 1.0)),
    "trace": (Marker.LINE_STRIP, (1.0, 0.95, 0.45, 1.0)),
    "momentum": (Marker.ARROW, (0.2, 0.8, 0.35, 1.0)),
}


def simulator_scene(sim: Any) -> Scene:
    """The scene of a core Simulator: its attitude, slider and angular momentum."""
    state, params = sim.state, sim.params
    return Scene(
        quaternion=state.quaternion,
        geometry=BodyGeometry(params.slider_offset, params.slider_travel),
        slider_y=state.y,
        momentum_body=tuple(sim.derived().angular_momentum_body),
    )


def _new_marker(ns: str) -> Marker:
    kind, (r, g, b, a) = _STYLE[ns]
    marker = Marker(ns=ns, id=0, type=kind, action=Marker.ADD)
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = r, g, b, a
    marker.pose.orientation.w = 1.0
    return marker


def _put_pose(marker: Marker, pose: Pose) -> None:
    p, o = marker.pose.position, marker.pose.orientation
    p.x, p.y, p.z = pose.position
    o.x, o.y, o.z, o.w = pose.orientation


def _put_scale(marker: Marker, x: float, y: float, z: float) -> None:
    marker.scale.x, marker.scale.y, marker.scale.z = x, y, z


class MarkerOutput:
    """The ``visualization`` publisher of a node, its trace and its wall-clock timer.

    Args:
        node: the node (publisher, timer, logger).
        values: the node's parameter values (``visualization.*`` read here).
        stamp: simulation time [s] -> the stamp of the node's messages.
        scene: what :meth:`add`'s ``source`` shows (default: a core Simulator's).
    Raises:
        ParameterError: the ``visualization.*`` values are not valid.
    """

    def __init__(
        self,
        node: Node,
        values: Mapping[str, Any],
        stamp: Callable[[float], TimeMsg],
        scene: Callable[[Any], Scene] = simulator_scene,
    ) -> None:
        self.settings = ExposureSettings.from_values(values)
        self.trace = ExposureTrace(self.settings.exposure)
        self.published = 0  # MarkerArray messages sent
        self._stamp, self._scene = stamp, scene
        self._source: Any = None
        self._t = 0.0
        self._light = 0.0  # the light's distance [m] the trace's points were made with
        self._publish = TolerantPublish(node)
        self._markers = {ns: _new_marker(ns) for ns in _STYLE}
        for marker in self._markers.values():
            marker.header.frame_id = self.settings.frame
        self._msg = MarkerArray()
        self.publisher = None
        if self.settings.enabled:
            self.publisher = node.create_publisher(MarkerArray, "visualization", 10)
            steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
            node.create_timer(self.settings.period, self._on_timer, clock=steady)

    def add(self, t: float, axis: Sequence[float], source: Any) -> None:
        """One output step: the spin axis ``axis`` (unit vector, fixed frame) at time
        ``t`` [s]; ``source`` is what the next message shows (see ``scene``)."""
        if self.publisher is None:
            return
        self._source, self._t = source, t
        if self.trace.due(t):
            self.trace.add(t, axis, self._point(axis[0], axis[1], axis[2]))

    def _point(self, x: float, y: float, z: float) -> Point:
        """The trace's point of axis (x, y, z): the light at the current distance."""
        (ox, oy, oz), k = self.settings.position, self._light
        return Point(x=ox + k * x, y=oy + k * y, z=oz + k * z)

    def _on_timer(self) -> None:
        if self._source is None or self.publisher is None:
            return
        self._msg.markers = self.fill(self._scene(self._source))
        self._publish(self.publisher, self._msg)
        self.published += 1

    def fill(self, scene: Scene) -> list[Marker]:
        """The markers of ``scene`` with the current trace, filled in place."""
        origin, q, g = self.settings.position, scene.quaternion, scene.geometry
        stamp = self._stamp(self._t)
        m = self._markers
        _put_pose(m["body"], body_pose(origin, q))
        _put_scale(m["body"], 2.0 * g.body_radius, 2.0 * g.body_radius, g.body_length)
        _put_pose(m["rail"], rail_pose(origin, q, g.arm))
        _put_scale(m["rail"], g.rail_width, 2.0 * g.travel, g.rail_width)
        trace = m["trace"]
        if g.light_distance != self._light:  # the slider's arm changed: new points
            self._light = g.light_distance
            self.trace.redraw(self._point)
        trace.points = self.trace.drawings
        _put_scale(trace, g.line_width, 0.0, 0.0)
        out = [m["body"], m["rail"], trace]
        if scene.slider_y is not None:
            _put_pose(m["slider"], slider_pose(origin, q, g.arm, scene.slider_y))
            _put_scale(m["slider"], *(g.slider_diameter,) * 3)
            out.append(m["slider"])
        if scene.momentum_body is not None and any(scene.momentum_body):
            arrow = m["momentum"]
            hx, hy, hz = momentum_direction(q, scene.momentum_body)
            length = g.light_distance
            ox, oy, oz = origin
            arrow.points = [
                Point(x=ox, y=oy, z=oz),
                Point(x=ox + length * hx, y=oy + length * hy, z=oz + length * hz),
            ]
            _put_scale(arrow, g.line_width, 4.0 * g.line_width, 8.0 * g.line_width)
            out.append(arrow)
        for marker in out:
            marker.header.stamp = stamp
        return out


class TracedPlant:
    """A host's plant that feeds a :class:`MarkerOutput` after every step and reset,
    and the slider's place from the damper's ``slider_state`` (the rail along body y
    at ``slider.offset``). Everything else is the wrapped plant's
    (:class:`nutation_sim.core.cosim.HostPlant`). Give the output
    ``scene=TracedPlant.scene``."""

    def __init__(
        self, node: Node, plant: HostPlant, markers: MarkerOutput, geometry: BodyGeometry
    ) -> None:
        self.plant = plant
        self.markers = markers
        self.geometry = geometry
        self.slider_y: float | None = None
        if markers.publisher is not None:
            node.create_subscription(SliderState, "slider_state", self._on_slider, STATE_QOS)
        self._record()

    def _on_slider(self, msg: SliderState) -> None:
        self.slider_y = float(msg.position)

    def _record(self) -> None:
        self.markers.add(self.plant.t, body_x_axis(self.plant.quaternion), self)

    def scene(self) -> Scene:
        """What the host's markers show: the hub and, once known, the slider."""
        return Scene(self.plant.quaternion, self.geometry, slider_y=self.slider_y)

    @property
    def t(self) -> float:
        """The plant's time t_k [s] (the lockstep reads it)."""
        return self.plant.t

    @t.setter
    def t(self, value: float) -> None:
        self.plant.t = value

    @property
    def omega(self) -> tuple[float, float, float]:
        return self.plant.omega

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        return self.plant.quaternion

    def motion(self, step: float) -> BodyMotionSample:
        return self.plant.motion(step)

    def advance(
        self, step: float, wrench: Wrench, external_torque: tuple[float, float, float] = (0.0,) * 3
    ) -> None:
        self.plant.advance(step, wrench, external_torque)
        self._record()

    def apply_impulse(self, impulse: tuple[float, float, float]) -> None:
        self.plant.apply_impulse(impulse)

    def reset(self) -> None:
        self.plant.reset()
        self.slider_y = None
        self._record()
