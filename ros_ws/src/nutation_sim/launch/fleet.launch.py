"""A fleet of spacecraft in one graph, on one clock.

    ros2 launch nutation_sim fleet.launch.py vehicles:=3 record:=true bag:=/tmp/fleet1

Starts the spacecraft /sc1 .. /scN (vehicles:=N), each with its ``dynamics`` and its
``estimator``; with effector:=true each has the ``damper`` effector on a built-in
``host`` instead of ``dynamics`` (the estimator then reads the host's imu). All of
them follow one clock (the estimators, dampers, recorder and following dynamics
nodes with use_sim_time):

clock:=internal  /sc1 owns time: its dynamics publishes /clock (clock_mode "publish",
                 paced by time_scale), or with effector:=true its host does (the
                 lockstep). Every other vehicle follows that /clock: a dynamics node
                 in clock_mode "external" integrates exactly to each tick and
                 publishes one state stamped with it; a host in clock_mode "external"
                 steps until it reaches each tick.
clock:=external  nothing here publishes /clock: a host simulation in the same graph
                 owns it (``ros2 launch nutation_sim cosim.launch.py``, ticking at its
                 step; a simulator of your own) and every vehicle, /sc1 too, follows
                 it as above: one dynamics state per tick.

Parameters, later ones winning: params:= (the common part, default
config/spin_table.yaml, given to every node), fleet:= (per-vehicle sections, default
config/fleet.yaml: ``/sc2/dynamics:`` reaches one node, ``/sc2/*:`` every node of
sc2), then what this file sets itself (the clock modes, ``wait_for_subscribers``,
``max_steps_per_tick`` (:data:`MAX_BURST`), the hosts' ``step`` and ``duration``,
``visualization.position``: vehicle i at y = (i - 1) spacing [m], side by side).

record:=true records every vehicle into one bag (bag:=DIR) with one ``recorder`` at
the root namespace (the topics of :data:`FLEET_TOPICS` under every /sc<i>);
``nutation-sim compare BAG --namespace /sc2`` then compares one vehicle.
"""

from __future__ import annotations

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

#: What the recorder records of every vehicle (relative to its namespace).
FLEET_TOPICS = (
    "damper_state",
    "imu",
    "decay_prediction",
    "decay_estimate",
    "external_torque",
    "slider_state",
)
#: Output steps the clock's owner integrates per timer tick at most: a larger backlog
#: (the machine stalled) is dropped, not sent as a burst of ticks that would fill the
#: followers' /clock queue (1000 ticks) and leave holes in their output.
MAX_BURST = 50
#: The namespace of vehicle i (1-based).
PREFIX = "sc"
CLOCKS = ("internal", "external")


def _flag(context: LaunchContext, name: str) -> bool:
    text = LaunchConfiguration(name).perform(context).strip().lower()
    if text not in ("true", "false"):
        raise RuntimeError(f"{name}:={text}: expected true or false")
    return text == "true"


def _number(context: LaunchContext, name: str, low: float) -> float:
    text = LaunchConfiguration(name).perform(context)
    try:
        value = float(text)
    except ValueError:
        raise RuntimeError(f"{name}:={text}: expected a number") from None
    if not value >= low or value == float("inf"):
        raise RuntimeError(f"{name}:={text}: expected a finite number >= {low:g}")
    return value


def _count(context: LaunchContext) -> int:
    text = LaunchConfiguration("vehicles").perform(context).strip()
    if not text.isdigit() or int(text) < 1:
        raise RuntimeError(f"vehicles:={text}: expected a whole number >= 1")
    return int(text)


def _vehicle(context: LaunchContext, i: int, *, owner: bool, record: bool) -> list[Node]:
    """The nodes of vehicle ``i``; ``owner``: it publishes the fleet's /clock."""
    namespace = f"/{PREFIX}{i}"
    files = [LaunchConfiguration("params"), LaunchConfiguration("fleet")]
    effector = _flag(context, "effector")
    waits = 1 + int(record)  # the estimator, and the recorder
    place = {"visualization.position": [0.0, (i - 1) * _number(context, "spacing", 0.0), 0.0]}
    time = {"use_sim_time": True}
    estimator = {**time, "input": "imu"} if effector else time
    nodes = [
        Node(
            package="nutation_sim",
            executable="estimator",
            name="estimator",
            namespace=namespace,
            parameters=[*files, estimator],
            output="screen",
        )
    ]
    if not effector:
        own = {"clock_mode": "publish", "time_scale": _number(context, "time_scale", 0.0)}
        clock = own if owner else {**time, "clock_mode": "external"}
        dynamics = {
            **clock,
            **place,
            "wait_for_subscribers": waits,
            "max_steps_per_tick": MAX_BURST,
        }
        return [
            Node(
                package="nutation_sim",
                executable="dynamics",
                name="dynamics",
                namespace=namespace,
                parameters=[*files, dynamics],
                output="screen",
            ),
            *nodes,
        ]
    host = {
        **place,
        "clock_mode": "publish" if owner else "external",
        "step": _number(context, "step", 1e-6),
        "duration": _number(context, "duration", 0.0),
        "wait_for_subscribers": waits,
    }
    return [
        Node(
            package="nutation_sim",
            executable="host",
            name="host",
            namespace=namespace,
            parameters=[*files, host],
            output="screen",
        ),
        Node(
            package="nutation_sim",
            executable="damper",
            name="damper",
            namespace=namespace,
            parameters=[*files, time],
            output="screen",
        ),
        *nodes,
    ]


def _fleet(context: LaunchContext) -> list[Node]:
    count = _count(context)
    clock = LaunchConfiguration("clock").perform(context)
    if clock not in CLOCKS:
        raise RuntimeError(f"clock:={clock}: expected {' or '.join(CLOCKS)}")
    record = _flag(context, "record")
    nodes: list[Node] = []
    for i in range(1, count + 1):
        nodes += _vehicle(context, i, owner=clock == "internal" and i == 1, record=record)
    if record:
        regex = f"^/{PREFIX}[0-9]+/({'|'.join(FLEET_TOPICS)})$"
        nodes.append(
            Node(
                package="nutation_sim",
                executable="recorder",
                name="recorder",
                parameters=[
                    LaunchConfiguration("params"),
                    {"use_sim_time": True, "output": LaunchConfiguration("bag"), "regex": regex},
                ],
                output="screen",
            )
        )
    return nodes


def generate_launch_description() -> LaunchDescription:
    share = FindPackageShare("nutation_sim")
    return LaunchDescription(
        [
            DeclareLaunchArgument("vehicles", default_value="3", description="Spacecraft [1]"),
            DeclareLaunchArgument(
                "clock", default_value="internal", description="internal or external"
            ),
            DeclareLaunchArgument(
                "effector", default_value="false", description="Damper effector on a host"
            ),
            DeclareLaunchArgument(
                "params",
                default_value=PathJoinSubstitution([share, "config", "spin_table.yaml"]),
                description="Common parameter YAML file",
            ),
            DeclareLaunchArgument(
                "fleet",
                default_value=PathJoinSubstitution([share, "config", "fleet.yaml"]),
                description="Per-vehicle parameter YAML file (/sc2/dynamics: sections)",
            ),
            DeclareLaunchArgument(
                "time_scale", default_value="1.0", description="Simulation s per wall s"
            ),
            DeclareLaunchArgument(
                "step", default_value="0.001", description="Hosts' lockstep step [s]"
            ),
            DeclareLaunchArgument(
                "duration", default_value="0.0", description="Hosts' run [s]; 0 = no end"
            ),
            DeclareLaunchArgument(
                "spacing", default_value="1.0", description="Vehicles apart in the 3D view [m]"
            ),
            DeclareLaunchArgument("record", default_value="false", description="Record a bag"),
            DeclareLaunchArgument(
                "bag", default_value="fleet_run", description="Bag directory to write"
            ),
            OpaqueFunction(function=_fleet),
        ]
    )
