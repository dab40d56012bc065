"""The parameter tables of the simulation nodes: ``dynamics``, ``damper`` and the hosts.

Every physical default is read from the shipped ``config/spin_table.yaml``
(:func:`nutation_sim.nodes._parameters.shipped_defaults`), the hub's mass from
:data:`nutation_sim.config.shipped.DEFAULT_BODY_MASS`: the values live in ``config/``
only. Each description states the unit in brackets (``[1]`` for a pure number).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rclpy.parameter import Parameter

from nutation_sim.config.shipped import DEFAULT_BODY_MASS
from nutation_sim.core.effector import COUPLINGS
from nutation_sim.core.schedule import CLOCK_MODES
from nutation_sim.nodes._imu import IMU_PARAMETERS
from nutation_sim.nodes._parameters import Param, shipped_defaults

__all__ = [
    "DAMPER_PARAMETERS",
    "DYNAMICS_PARAMETERS",
    "HOST_PARAMETERS",
    "INITIAL_NAMES",
    "PHYSICS_NAMES",
    "VISUALIZATION_PARAMETERS",
    "dynamics_system_mapping",
]

Row = tuple[str, Any, str, float, float]


def _rows(rows: Sequence[Row], *, read_only: bool = False) -> tuple[Param, ...]:
    return tuple(
        Param(name, default, text, range=(low, high), read_only=read_only)
        for name, default, text, low, high in rows
    )


def _shipped(name: str) -> float:
    return float(shipped_defaults()[name])


# Setting one of these changes the running dynamics at once: the integration carries
# on from the current state.
_PHYSICS: tuple[Row, ...] = (
    ("inertia.spin", _shipped("inertia.spin"),
     "Ix, moment of inertia about the spin axis x [kg m^2]", 1e-9, 1e9),
    ("inertia.transverse", _shipped("inertia.transverse"),
     "Iy, moment of inertia about body y [kg m^2]", 1e-9, 1e9),
    ("inertia.transverse_z", 0.0,
     "Iz about body z [kg m^2]; 0 means equal to Iy (coupled model only)", 0.0, 1e9),
    ("slider.mass", _shipped("slider.mass"), "m, slider mass [kg]", 1e-12, 1e6),
    ("slider.offset", _shipped("slider.offset"),
     "a, offset of the slider's rail along x [m]", 1e-9, 1e3),
    ("slider.stiffness", _shipped("slider.stiffness"), "K, spring constant [N/m]", 1e-12, 1e12),
    ("slider.damping", _shipped("slider.damping"),
     "c, viscous damping coefficient [N s/m]", 0.0, 1e12),
    ("slider.travel", _shipped("slider.travel"), "L, end stops at y = +-L [m]", 1e-9, 1e3),
    ("body.mass", DEFAULT_BODY_MASS, "M, body mass for mount 'free' [kg]", 1e-9, 1e12),
)  # fmt: skip
# Applied at start and on reset.
_INITIAL: tuple[Row, ...] = (
    ("initial.q", 0.0, "q at t = 0 and after reset [rad/s]", -1e4, 1e4),
    ("initial.r", 0.0, "r at t = 0 and after reset [rad/s]", -1e4, 1e4),
    ("initial.y", 0.0, "slider position at t = 0 and after reset [m]", -1e3, 1e3),
    ("initial.y_dot", 0.0, "slider velocity at t = 0 and after reset [m/s]", -1e6, 1e6),
)
#: The 3D view (nodes._markers) of the dynamics and host nodes; read-only: they fix the
#: publisher and its timer.
VISUALIZATION_PARAMETERS: tuple[Param, ...] = (
    Param("visualization.rate", 20.0, "Marker output rate on the wall clock; 0 = no markers "
          "[Hz]", range=(0.0, 1000.0), read_only=True),
    Param("visualization.exposure", 5.0, "Length of the spin-axis trace, the paper's time "
          "exposure [s of simulation time]", range=(1e-3, 3600.0), read_only=True),
    Param("visualization.frame", "world", "Fixed frame of the markers", read_only=True),
    Param("visualization.position", [0.0, 0.0, 0.0], "Place of the body's origin in the fixed "
          "frame, x, y, z (fleet vehicles side by side) [m]", range=(-1e6, 1e6),
          read_only=True),
)  # fmt: skip
#: The dynamics node's physical parameters and its initial state.
PHYSICS_NAMES = frozenset(row[0] for row in _PHYSICS)
INITIAL_NAMES = frozenset(row[0] for row in _INITIAL)

DYNAMICS_PARAMETERS: tuple[Param, ...] = (
    Param("model", "paper", "Equations integrated.", choices=("paper", "coupled"), read_only=True),
    Param("mount", "pivot", "Body mounting.", choices=("pivot", "free"), read_only=True),
    *_rows(
        [("spin_rate", _shipped("spin_rate"),
          "p, spin rate about x at start and reset [rad/s]", 1e-6, 1e5)],
        read_only=True,
    ),
    *_rows(_PHYSICS),
    *_rows(_INITIAL),
    *_rows([("publish_rate", 100.0, "Output rate in simulation time [Hz]", 1e-3, 1e5)],
           read_only=True),
    Param("paused", False, "Hold simulation time (no stepping, no messages) while true; lets a "
          "larger simulation bring every node up before time starts"),
    *_rows([("wait_for_subscribers", 0, "Hold time until damper_state has this many matched "
             "subscriptions, so a recorder started alongside misses nothing [1]", 0, 1000)]),
    *_rows([("time_scale", 1.0,
             "Simulation seconds per wall second; 0 runs as fast as possible [1]", 0.0, 1e6)]),
    Param("clock_mode", "internal", "Time source.", choices=CLOCK_MODES, read_only=True),
    Param("frame_id", "body", "frame_id of the published messages", read_only=True),
    *_rows([("seed", 0, "Seed of the gyro noise generator [1]", 0, 2**31 - 1)], read_only=True),
    *_rows([
        ("external_torque.hold", 0.1,
         "How long a received torque is applied [s of simulation time]", 0.0, 1e6),
        ("external_torque.max", 1e3,
         "Largest accepted torque magnitude; larger ones are rejected [N m]", 0.0, 1e9),
        ("max_impulse", 1e3, "Largest accepted angular impulse magnitude [N m s]", 0.0, 1e9),
        ("max_steps_per_tick", 10000,
         "Output steps integrated per timer tick at most (bounds the catch-up) [1]", 1, 10**7),
    ]),
    *IMU_PARAMETERS,
    *VISUALIZATION_PARAMETERS,
)  # fmt: skip


def dynamics_system_mapping(values: Mapping[str, Any]) -> dict[str, Any]:
    """The dynamics node's values that describe the system, for
    :func:`nutation_sim.config.paramfile.parameters_from_mapping` (``body.mass``,
    declared with a default, only with mount ``free``)."""
    names = PHYSICS_NAMES | INITIAL_NAMES | {"model", "mount", "spin_rate"}
    mapping = {k: v for k, v in values.items() if k in names}
    if mapping.get("mount") != "free":
        mapping.pop("body.mass", None)
    return mapping


DAMPER_PARAMETERS: tuple[Param, ...] = (
    *_rows([
        ("slider.mass", _shipped("slider.mass"), "m, slider mass [kg]", 1e-12, 1e6),
        ("slider.offset", _shipped("slider.offset"),
         "a, default rail position along body x [m]", -1e3, 1e3),
        ("slider.stiffness", _shipped("slider.stiffness"),
         "K, spring constant [N/m]", 1e-12, 1e12),
        ("slider.damping", _shipped("slider.damping"), "c, viscous damping [N s/m]", 0.0, 1e12),
        ("slider.travel", _shipped("slider.travel"),
         "L, end stops at +-L along the rail [m]", 1e-9, 1e3),
        ("slider.restitution", 0.5,
         "coefficient of restitution of the end stops [1]", 0.0, 1.0),
    ], read_only=True),
    Param("rail.position", Parameter.Type.DOUBLE_ARRAY,
          "rail neutral point, body axes, 3 floats [m]; unset = (slider.offset, 0, 0)",
          read_only=True),
    Param("rail.direction", [0.0, 1.0, 0.0],
          "rail direction, body axes, 3 floats, normalised [1]", read_only=True),
    Param("coupling", "predictor", "Coupling scheme.", choices=COUPLINGS, read_only=True),
    *_rows([
        ("initial.y", 0.0, "slider position at start and after a reset [m]", -1e3, 1e3),
        ("initial.y_dot", 0.0, "slider velocity at start and after a reset [m/s]", -1e6, 1e6),
        ("step", 1e-3, "interval used when body_motion says step 0 [s]", 1e-9, 1e3),
        ("max_impulse", 10.0, "largest accepted slider impulse magnitude [N s]", 0.0, 1e9),
    ], read_only=True),
)  # fmt: skip

#: Every host node's parameters: the hub (about its own centre of mass), the
#: lockstep, and the slider's for the decay prediction only. All read-only.
HOST_PARAMETERS: tuple[Param, ...] = (
    *_rows([
        ("spin_rate", _shipped("spin_rate"), "p, spin rate about x at start [rad/s]", 1e-6, 1e5),
        ("inertia.spin", _shipped("inertia.spin"),
         "Ix of the hub alone, about its centre of mass [kg m^2]", 1e-9, 1e9),
        ("inertia.transverse", _shipped("inertia.transverse"),
         "Iy of the hub alone [kg m^2]", 1e-9, 1e9),
        ("inertia.transverse_z", 0.0,
         "Iz of the hub alone [kg m^2]; 0 = equal to Iy", 0.0, 1e9),
        ("body.mass", DEFAULT_BODY_MASS, "M, the hub's mass [kg]", 1e-9, 1e12),
        ("initial.q", 0.0, "q at t = 0 [rad/s]", -1e4, 1e4),
        ("initial.r", 0.0, "r at t = 0 [rad/s]", -1e4, 1e4),
        ("step", 1e-3, "lockstep interval h [s]", 1e-6, 10.0),
        ("duration", 0.0, "simulation time to run [s]; 0 = until stopped", 0.0, 1e9),
        ("wrench_timeout", 1.0, "wall time to wait for the damper's wrench [s]", 1e-3, 3600.0),
        ("external_torque.hold", 0.1, "how long a received torque is applied [s]", 0.0, 1e6),
        ("external_torque.max", 1e3, "largest accepted torque [N m]", 0.0, 1e9),
        ("max_impulse", 1e3, "largest accepted angular impulse [N m s]", 0.0, 1e9),
        ("slider.mass", _shipped("slider.mass"),
         "slider mass, for the prediction only [kg]", 1e-12, 1e6),
        ("slider.offset", _shipped("slider.offset"),
         "rail offset along x, for the prediction only [m]", 1e-9, 1e3),
        ("slider.stiffness", _shipped("slider.stiffness"),
         "K, for the prediction only [N/m]", 1e-12, 1e12),
        ("slider.damping", _shipped("slider.damping"),
         "c, for the prediction only [N s/m]", 0.0, 1e12),
        ("slider.travel", _shipped("slider.travel"), "L, for the prediction only [m]", 1e-9, 1e3),
    ], read_only=True),
    Param("frame_id", "body", "frame_id of the published messages", read_only=True),
    Param("clock_mode", "publish", "Time: publish /clock, or follow an external /clock "
          "(a fleet on one time).", choices=("publish", "external"), read_only=True),
    *_rows([("wait_for_subscribers", 0, "hold step 0 until imu has this many matched "
             "subscriptions (a recorder) [1]", 0, 1000)], read_only=True),
)  # fmt: skip
