"""The ``basilisk_host`` node: a Basilisk spacecraft hub as the co-simulation host.

A thin rclpy shell: :class:`nutation_sim.hosts.basilisk.BasiliskPlant` (a Basilisk
``spacecraft.Spacecraft`` hub, the body without the slider, with ``extForceTorque``
applying the damper's wrench; ROS-free) driven by the shared
:class:`nutation_sim.nodes.lockstep.LockstepHost`, which owns time and runs the
lockstep protocol with the ``damper`` node (see ``nutation_msgs/BodyMotion``).

Topics, services and parameters are the built-in ``host`` node's (the dynamics
node's parameter file: ``spin_rate``, ``inertia.*``, ``body.mass``, ``initial.q``,
``initial.r``; ``step`` [s], ``duration`` [s], ``wrench_timeout`` [s, wall], ...),
plus ``acceleration`` (``corrected``, ``basilisk`` or ``held``: how the angular
acceleration and the origin's acceleration at t_k are read from Basilisk's
``scStateOutMsg``, see :meth:`nutation_sim.hosts.basilisk.BasiliskHub.lockstep_motion`).
Basilisk's RK4 integrates each lockstep step in one step of its task.

Needs the Basilisk extra (``make setup BASILISK=1``); without it the node ends
with a one-line error and exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from rclpy.node import Node

from nutation_sim.config.paramfile import hub_inertia
from nutation_sim.hosts.basilisk import ACCELERATIONS, BasiliskPlant, HubSpec, basilisk_version
from nutation_sim.nodes._common import run_node
from nutation_sim.nodes._parameters import Param
from nutation_sim.nodes.host import declare_host_parameters, publish_prediction, start_lockstep

__all__ = ["BasiliskHostNode", "main"]

BASILISK_PARAMETERS: tuple[Param, ...] = (
    Param(
        "acceleration",
        "corrected",
        "how the motion at t_k is read from Basilisk's scStateOutMsg",
        choices=ACCELERATIONS,
        read_only=True,
    ),
)


class BasiliskHostNode(Node):
    """The Basilisk host (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("basilisk_host", **kwargs)
        values = declare_host_parameters(self, BASILISK_PARAMETERS)
        spec = HubSpec(
            mass=values["body.mass"],
            inertia=hub_inertia(values),
            omega=(values["spin_rate"], values["initial.q"], values["initial.r"]),
        )
        plant = BasiliskPlant(spec, values["step"], values["acceleration"])
        self.lockstep = start_lockstep(self, plant, values, step=plant.hub.step)
        publish_prediction(self, values)
        self.get_logger().info(
            f"Basilisk {basilisk_version()} hub I = {list(spec.inertia)} kg m^2, "
            f"M = {spec.mass:g} kg, step {plant.hub.step:g} s, acceleration "
            f"{values['acceleration']}; waiting for the damper"
        )


def main(args: Sequence[str] | None = None) -> int:
    return run_node(BasiliskHostNode, args)


if __name__ == "__main__":
    sys.exit(main())
