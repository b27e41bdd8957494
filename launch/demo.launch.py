"""ROS 2 launch file: the aeroelastic_ros nodes of one wing.

    ros2 launch aeroelastic_ros demo.launch.py [config:=FILE] [namespace:=NS]
        [viewer:=spawn|serve|save|none] [use_sim_time:=true|false] [rate_factor:=R] [bag:=DIR]

The nodes, their parameters, namespace and remappings come from aeroelastic_ros/bringup.py, as
for ``aeroelastic-ros run`` (same arguments: ``--namespace``, ``--viewer``, ...). The simulator
publishes the clock (``/clock``, or ``<namespace>/clock`` for a namespaced wing) and holds sim
time at 0 until the other nodes are matched; they follow it (``use_sim_time``). A bad argument
stops the launch with one line naming it.
"""

import os
import sys

from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from aeroelastic_ros import bringup
from aeroelastic_ros.launcher import FASTDDS_LOCALHOST
from launch import LaunchDescription


def _nodes(context):
    """The nodes of :func:`aeroelastic_ros.bringup.plan` for the launch arguments."""
    opts = bringup.options(
        **{name: LaunchConfiguration(name).perform(context) for name in bringup.ARGUMENTS}
    )
    config = [opts.config] if opts.config else []
    return [
        Node(
            package="aeroelastic_ros",
            executable=node.name,
            name=node.name,
            namespace=node.namespace or "/",  # "/": the dict's section names the node exactly
            output="screen",
            emulate_tty=True,
            parameters=[*config, node.params],
            remappings=node.remaps,
        )
        for node in bringup.plan(opts)
    ]


def generate_launch_description():
    discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # this host only
    actions = [
        DeclareLaunchArgument(
            name,
            default_value=bringup.default_config() if default is None else default,
            description=text,
        )
        for name, (default, text) in bringup.ARGUMENTS.items()
    ]
    actions.append(SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", discovery))
    if discovery == "LOCALHOST":  # Fast DDS's sockets on 127.0.0.1 too (docs/security.md)
        profile = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_LOCALHOST))
        actions.append(SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", profile))
    if not sys.stdout.isatty() and "RCUTILS_COLORIZED_OUTPUT" not in os.environ:
        # emulate_tty keeps the nodes' lines unbuffered, and makes rcutils colour them: no
        # colour codes in a log redirected to a file or pipe
        actions.append(SetEnvironmentVariable("RCUTILS_COLORIZED_OUTPUT", "0"))
    actions.append(OpaqueFunction(function=_nodes))
    return LaunchDescription(actions)
