"""ROS 2 nodes: thin shells around :mod:`aeroelastic_ros.model`."""
