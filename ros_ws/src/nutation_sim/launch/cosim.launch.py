"""Co-simulation: the damper as an effector in a host's rigid body, in lockstep.

    ros2 launch nutation_sim cosim.launch.py host:=builtin record:=true bag:=/tmp/cosim1

Starts the ``damper`` and a host (``host``, built in; or ``basilisk_host`` with
host:=basilisk and the Basilisk extra installed), optionally the recorder. The host
owns time (/clock) and holds step 0 until the damper (and, when recording, the
recorder) listen; after ``duration`` simulated seconds it ends. The same as
``nutation-sim cosim``, which also compares the bag. The hub's default mass and the
recorded topics are the package's (``config.shipped.DEFAULT_BODY_MASS``,
``orchestration.cosim.COSIM_TOPICS``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from nutation_sim.config.shipped import DEFAULT_BODY_MASS
from nutation_sim.orchestration.cosim import COSIM_TOPICS


def generate_launch_description() -> LaunchDescription:
    default_params = PathJoinSubstitution(
        [FindPackageShare("nutation_sim"), "config", "spin_table.yaml"]
    )
    namespace = LaunchConfiguration("namespace")
    params = LaunchConfiguration("params")
    host = LaunchConfiguration("host")
    record = LaunchConfiguration("record")
    host_params = [
        params,
        {
            # Floats whatever the user typed ("duration:=0" is a float parameter too).
            "step": ParameterValue(LaunchConfiguration("step"), value_type=float),
            "duration": ParameterValue(LaunchConfiguration("duration"), value_type=float),
            "body.mass": ParameterValue(LaunchConfiguration("body_mass"), value_type=float),
            # The recorder on imu, when recording.
            "wait_for_subscribers": PythonExpression(["1 if '", record, "' == 'true' else 0"]),
        },
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="ROS namespace"),
            DeclareLaunchArgument(
                "params", default_value=default_params, description="Parameter YAML file"
            ),
            DeclareLaunchArgument(
                "host", default_value="builtin", description="Host: builtin or basilisk"
            ),
            DeclareLaunchArgument("step", default_value="0.001", description="Lockstep step [s]"),
            DeclareLaunchArgument(
                "duration", default_value="8.0", description="Simulated time [s]; 0 = no end"
            ),
            DeclareLaunchArgument(
                "body_mass", default_value=str(DEFAULT_BODY_MASS), description="Hub mass [kg]"
            ),
            DeclareLaunchArgument(
                "coupling", default_value="predictor", description="predictor or zoh"
            ),
            DeclareLaunchArgument("record", default_value="false", description="Record a bag"),
            DeclareLaunchArgument(
                "bag", default_value="cosim_run", description="Bag directory to write"
            ),
            Node(
                package="nutation_sim",
                executable="damper",
                name="damper",
                namespace=namespace,
                parameters=[
                    params,
                    {"coupling": LaunchConfiguration("coupling"), "use_sim_time": True},
                ],
                output="screen",
            ),
            Node(
                package="nutation_sim",
                executable="host",
                name="host",
                namespace=namespace,
                parameters=host_params,
                condition=IfCondition(PythonExpression(["'", host, "' == 'builtin'"])),
                output="screen",
            ),
            Node(
                package="nutation_sim",
                executable="basilisk_host",
                name="basilisk_host",
                namespace=namespace,
                parameters=host_params,
                condition=IfCondition(PythonExpression(["'", host, "' == 'basilisk'"])),
                output="screen",
            ),
            Node(
                package="nutation_sim",
                executable="recorder",
                name="recorder",
                namespace=namespace,
                parameters=[
                    params,
                    {
                        "use_sim_time": True,
                        "output": LaunchConfiguration("bag"),
                        "topics": list(COSIM_TOPICS),
                    },
                ],
                condition=IfCondition(record),
                output="screen",
            ),
        ]
    )
