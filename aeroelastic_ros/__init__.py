"""aeroelastic_ros: real-time aeroelastic response and flutter of swept wings for ROS 2."""

__version__ = "0.1.0"
