"""Launch the dynamics node alone.

ros2 launch nutation_sim dynamics.launch.py params:=/path/to/case.yaml namespace:=sc1
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    default_params = PathJoinSubstitution(
        [FindPackageShare("nutation_sim"), "config", "spin_table.yaml"]
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="ROS namespace"),
            DeclareLaunchArgument(
                "params", default_value=default_params, description="Parameter YAML file"
            ),
            DeclareLaunchArgument(
                "use_sim_time", default_value="false", description="Follow /clock"
            ),
            Node(
                package="nutation_sim",
                executable="dynamics",
                name="dynamics",
                namespace=LaunchConfiguration("namespace"),
                parameters=[
                    LaunchConfiguration("params"),
                    {"use_sim_time": LaunchConfiguration("use_sim_time")},
                ],
                output="screen",
                emulate_tty=True,
            ),
        ]
    )
