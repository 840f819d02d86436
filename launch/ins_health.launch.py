"""The ins_health node (Python launch; ins_health.launch.xml is the same in XML).

    ros2 launch ins_health ins_health.launch.py params_file:=my_ins.yaml namespace:=/rig

The default parameters file is the installed config/ins_health.yaml: its error model,
coupled, needs the unit's latitude (position_topic or site_latitude_deg), so give a file
of your own that sets one of them (`ins-health params > my_ins.yaml`).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def arguments():
    """The launch arguments, as the XML file declares them."""
    share = FindPackageShare("ins_health")
    return [
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([share, "config", "ins_health.yaml"]),
            description="ROS 2 parameters file of the node (every parameter: ins-health params)",
        ),
        DeclareLaunchArgument(
            "namespace",
            default_value="",
            description="Namespace of the node and of its relative topics",
        ),
        DeclareLaunchArgument(
            "node_name",
            default_value="ins_health",
            description="Node name (also the prefix of its /diagnostics status names)",
        ),
        DeclareLaunchArgument(
            "use_sim_time",
            default_value="false",
            description="Take the time from /clock (true) or the system clock",
        ),
        DeclareLaunchArgument(
            "log_level",
            default_value="info",
            description="Log level: debug, info, warn, error or fatal",
        ),
    ]


def node():
    """The node, configured by the arguments."""
    return Node(
        package="ins_health",
        executable="ins_health",
        name=LaunchConfiguration("node_name"),
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[
            LaunchConfiguration("params_file"),
            {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)},
        ],
        ros_arguments=["--log-level", LaunchConfiguration("log_level")],
    )


def generate_launch_description():
    return LaunchDescription([*arguments(), node()])
