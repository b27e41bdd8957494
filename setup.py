"""ament_python package definition for aeroelastic_ros."""

from glob import glob

from setuptools import find_packages, setup

package_name = "aeroelastic_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["fastdds_localhost.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    extras_require={"cluster": ["dask[distributed]>=2024.1"]},  # campaign --scheduler (Dask)
    zip_safe=True,
    maintainer="aeroelastic_ros developers",
    maintainer_email="aeroelastic-ros@example.com",
    description="Real-time aeroelastic response and flutter of swept wings for ROS 2.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "aeroelastic-ros = aeroelastic_ros.cli:main",
            "simulator = aeroelastic_ros.nodes.entry:simulator",
            "pulse_injector = aeroelastic_ros.nodes.entry:pulse_injector",
            "flutter_monitor = aeroelastic_ros.nodes.entry:flutter_monitor",
            "recorder = aeroelastic_ros.nodes.entry:recorder",
            "rerun_bridge = aeroelastic_ros.nodes.entry:rerun_bridge",
        ],
    },
)
