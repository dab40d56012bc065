"""Launch the whole suite: dynamics, estimator and (optionally) the recorder.

    ros2 launch nutation_sim suite.launch.py params:=case.yaml record:=true bag:=/tmp/run1

The dynamics node publishes /clock (clock_mode "publish") and the other nodes use
simulation time, so the suite can run faster than real time (time_scale).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    default_params = PathJoinSubstitution(
        [FindPackageShare("nutation_sim"), "config", "spin_table.yaml"]
    )
    namespace = LaunchConfiguration("namespace")
    params = LaunchConfiguration("params")
    sim_time = {"use_sim_time": True}
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="ROS namespace"),
            DeclareLaunchArgument(
                "params", default_value=default_params, description="Parameter YAML file"
            ),
            DeclareLaunchArgument(
                "time_scale", default_value="1.0", description="Simulation s per wall s"
            ),
            DeclareLaunchArgument("record", default_value="false", description="Record a bag"),
            DeclareLaunchArgument(
                "bag", default_value="nutation_run", description="Bag directory to write"
            ),
            Node(
                package="nutation_sim",
                executable="dynamics",
                name="dynamics",
                namespace=namespace,
                parameters=[
                    params,
                    {"clock_mode": "publish", "time_scale": LaunchConfiguration("time_scale")},
                ],
                output="screen",
            ),
            Node(
                package="nutation_sim",
                executable="estimator",
                name="estimator",
                namespace=namespace,
                parameters=[params, sim_time],
                output="screen",
            ),
            Node(
                package="nutation_sim",
                executable="recorder",
                name="recorder",
                namespace=namespace,
                parameters=[params, sim_time, {"output": LaunchConfiguration("bag")}],
                condition=IfCondition(LaunchConfiguration("record")),
                output="screen",
            ),
        ]
    )
