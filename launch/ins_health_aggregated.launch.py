"""The ins_health node and a diagnostic_aggregator that groups its /diagnostics as
config/analyzers.yaml says (ins_health_aggregated.launch.xml is the same in XML).

    ros2 launch ins_health ins_health_aggregated.launch.py params_file:=my_ins.yaml

config/analyzers.yaml expects the node name ins_health: with another node_name, give an
analyzers file of your own (analyzers_file).
"""

import importlib.util
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

# ins_health.launch.py beside this file: its arguments and its node, not a copy of them.
_spec = importlib.util.spec_from_file_location(
    "ins_health_single_launch", os.path.join(os.path.dirname(os.path.abspath(__file__)), "ins_health.launch.py")
)
single = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(single)


def arguments():
    """The node's arguments and the aggregator's parameters file."""
    return [
        *single.arguments(),
        DeclareLaunchArgument(
            "analyzers_file",
            default_value=PathJoinSubstitution([FindPackageShare("ins_health"), "config", "analyzers.yaml"]),
            description="diagnostic_aggregator parameters (analyzers) for the node's statuses",
        ),
    ]


def generate_launch_description():
    aggregator = Node(
        package="diagnostic_aggregator",
        executable="aggregator_node",
        # aggregator_node's parameters are those of the node named analyzers.
        name="analyzers",
        output="screen",
        parameters=[
            LaunchConfiguration("analyzers_file"),
            {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)},
        ],
    )
    return LaunchDescription([*arguments(), single.node(), aggregator])
