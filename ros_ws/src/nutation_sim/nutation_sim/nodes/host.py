"""The ``host`` node: the built-in co-simulation host, a rigid body without the slider.

A thin shell: :class:`nutation_sim.core.rigid_body.RigidBody` (the hub: Euler's
equations and the attitude, with the damper's wrench held over each step) driven
by :class:`nutation_sim.nodes.lockstep.LockstepHost`, which owns time and runs the
lockstep protocol with the ``damper`` node (see ``nutation_msgs/BodyMotion``).

Publishes ``/clock``, ``body_motion`` (nutation_msgs/BodyMotion), ``imu``
(sensor_msgs/Imu, truth: attitude and rates, noise off) and ``decay_prediction``
(transient local: the coupled free-floating model's prediction for this hub with
the slider of the same parameter file, so a recorded bag carries what ``compare``
needs); subscribes ``damper_wrench`` and ``external_torque``; services
``apply_impulse`` and ``reset``.

Parameters: the dynamics node's file (``spin_rate``, ``inertia.spin``,
``inertia.transverse``, ``inertia.transverse_z``, ``body.mass``, ``initial.q``,
``initial.r``; the hub alone, about its own centre of mass); ``slider.*`` are read
for the prediction and the 3D view only; ``step`` [s], ``duration`` [s] (0 = until stopped),
``wrench_timeout`` [s, wall], ``frame_id``, ``external_torque.hold`` [s],
``external_torque.max`` [N m], ``max_impulse`` [N m s], ``wait_for_subscribers``
(hold step 0 until ``imu`` has that many matched subscriptions), ``clock_mode``
(``publish``: the host owns /clock; ``external``: it follows /clock, a fleet on one
time, see :mod:`nutation_sim.nodes.lockstep`). All read-only: the lockstep does not
change its plant under way.

The 3D view, as the dynamics node's (:mod:`nutation_sim.nodes._markers`):
``visualization`` (visualization_msgs/MarkerArray) at ``visualization.rate`` [Hz,
wall clock; 0 = off], the hub, the rail and the slider at the place the damper's
``slider_state`` reports, and the spin axis over the last ``visualization.exposure``
[s]; ``visualization.frame`` and ``visualization.position`` [m] place it.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from nutation_msgs.msg import DecayPrediction
from rclpy.clock import Clock as RclpyClock
from rclpy.clock_type import ClockType
from rclpy.node import Node

from nutation_sim.config.paramfile import PHYSICS_KEYS, hub_inertia, parameters_from_mapping
from nutation_sim.core import predict
from nutation_sim.core.cosim import HostPlant
from nutation_sim.core.params import DamperParameters
from nutation_sim.core.rigid_body import RigidBody
from nutation_sim.errors import NutationSimError, ParameterError
from nutation_sim.nodes._common import LATCHED, prediction_to_msg, run_node, time_msg
from nutation_sim.nodes._markers import MarkerOutput, TracedPlant
from nutation_sim.nodes._parameters import NodeParameters, Param
from nutation_sim.nodes._tables import HOST_PARAMETERS, VISUALIZATION_PARAMETERS
from nutation_sim.nodes.lockstep import LockstepHost
from nutation_sim.suite.visualization import BodyGeometry

__all__ = ["HOST_PARAMETERS", "HostNode", "declare_host_parameters", "main"]


def declare_host_parameters(node: Node, extra: tuple[Param, ...] = ()) -> dict[str, Any]:
    """Declare the host parameters (and a host's own ``extra`` ones) and return
    their values; shared by every host node. Keep the returned dict, not the
    NodeParameters: all of them are read-only."""
    config = NodeParameters(node, HOST_PARAMETERS + extra)
    return dict(config.values)


def system_parameters(values: Mapping[str, Any]) -> DamperParameters:
    """Hub and slider as the suite's free-floating DamperParameters, the coupled
    model's (raises ParameterError with the reason)."""
    mapping = {k: values[k] for k in PHYSICS_KEYS if k in values}
    params, _, _ = parameters_from_mapping({**mapping, "model": "coupled", "mount": "free"})
    return params


def start_lockstep(
    node: Node, plant: HostPlant, values: Mapping[str, Any], *, step: float
) -> LockstepHost:
    """The lockstep protocol for ``plant`` with a host node's declared ``values``
    (:func:`declare_host_parameters`); the node ends its spin loop half a second
    (steady time) after the run's last step, so its last messages reach subscribers."""

    def end_soon() -> None:
        def end() -> None:
            timer.cancel()
            node.context.try_shutdown()

        timer = node.create_timer(0.5, end, clock=RclpyClock(clock_type=ClockType.STEADY_TIME))

    return LockstepHost(
        node,
        plant,
        step=step,
        duration=values["duration"],
        wrench_timeout=values["wrench_timeout"],
        frame_id=values["frame_id"],
        external_torque_hold=values["external_torque.hold"],
        max_impulse=values["max_impulse"],
        max_torque=values["external_torque.max"],
        on_finish=end_soon,
        wait_for_subscribers=values["wait_for_subscribers"],
        follow_clock=values.get("clock_mode") == "external",
    )


def publish_prediction(node: Node, values: dict[str, Any]) -> None:
    """Latch the coupled free-floating prediction on ``decay_prediction``."""
    pub = node.create_publisher(DecayPrediction, "decay_prediction", LATCHED)
    try:
        params = system_parameters(values)
        r0 = math.hypot(values["initial.q"], values["initial.r"])
        pred = predict(params, model="coupled", initial_r=r0 if r0 > 0.0 else None)
    except NutationSimError as exc:
        node.get_logger().warn(f"no analytic prediction for these parameters: {exc}")
        return
    pub.publish(prediction_to_msg(pred, time_msg(0.0), values["frame_id"]))
    node._prediction_pub = pub  # type: ignore[attr-defined]  # keep it alive


class HostNode(Node):
    """The built-in host (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("host", **kwargs)
        values = declare_host_parameters(self, VISUALIZATION_PARAMETERS)
        inertia = hub_inertia(values)
        iz = inertia[2]
        for big, s1, s2 in ((inertia[0], inertia[1], iz), (inertia[1], inertia[0], iz)):
            if big > (s1 + s2) * (1.0 + 1e-12):
                raise ParameterError(f"inertia {list(inertia)} kg m^2: no rigid body has these")
        plant = RigidBody(
            inertia,
            values["body.mass"],
            (values["spin_rate"], values["initial.q"], values["initial.r"]),
        )
        self.markers = MarkerOutput(self, values, time_msg, scene=TracedPlant.scene)
        geometry = BodyGeometry(values["slider.offset"], values["slider.travel"])
        traced = TracedPlant(self, plant, self.markers, geometry)
        self.lockstep = start_lockstep(self, traced, values, step=values["step"])
        publish_prediction(self, values)
        self.get_logger().info(
            f"hub I = {list(inertia)} kg m^2, M = {values['body.mass']:g} kg, "
            f"step {values['step']:g} s; waiting for the damper"
        )


def main(args: Sequence[str] | None = None) -> int:
    return run_node(HostNode, args)


if __name__ == "__main__":
    sys.exit(main())
