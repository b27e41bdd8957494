"""ROS 2 launch file: the five aeroelastic_ros nodes with the package's default parameters.

    ros2 launch aeroelastic_ros demo.launch.py [config:=/path/to/params.yaml]

Without a ROS install, ``aeroelastic-ros run CONFIG`` does the same (aeroelastic_ros/launcher.py).
The simulator publishes /clock; every other node follows it (use_sim_time).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from aeroelastic_ros.launcher import FASTDDS_LOCALHOST
from launch import LaunchDescription

NODES = ("simulator", "pulse_injector", "flutter_monitor", "recorder", "rerun_bridge")


def generate_launch_description():
    default = os.path.join(get_package_share_directory("aeroelastic_ros"), "config", "default.yaml")
    config = LaunchConfiguration("config")
    discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # this host only
    actions = [
        DeclareLaunchArgument("config", default_value=default, description="parameter file"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", discovery),
    ]
    if discovery == "LOCALHOST":  # Fast DDS's sockets on 127.0.0.1 too (docs/security.md)
        profile = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_LOCALHOST))
        actions.append(SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", profile))
    for name in NODES:
        if name == "simulator":  # sim time holds at 0 until the other nodes hear /clock
            params = [config, {"wait_for_clock_nodes": len(NODES) - 1}]
        else:
            params = [config, {"use_sim_time": True}]
        actions.append(
            Node(
                package="aeroelastic_ros",
                executable=name,
                name=name,
                output="screen",
                emulate_tty=True,
                parameters=params,
            )
        )
    return LaunchDescription(actions)
