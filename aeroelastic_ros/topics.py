"""The topic names of docs/interfaces.md (ROS-free; their QoS is in :mod:`.nodes.qos`).

Names are **relative** (``wing/phase``), so a namespace moves a whole wing
(``--ros-args -r __ns:=/left`` gives ``/left/wing/phase``); ``/diagnostics`` and ``/clock`` are
absolute, as ROS tools expect them (a launch with a namespace remaps ``/clock`` to the wing's own,
see aeroelastic_ros/launcher.py).
"""

JOINT_STATES = "wing/joint_states"
PHASE = "wing/phase"
LOAD_FACTOR = "wing/load_factor"
AERO_LOAD = "wing/aero_load"
CONFIG = "wing/config"
EVENTS = "wing/events"
FEEDBACK = "wing/event_feedback"
ESTIMATE = "wing/flutter_estimate"
PREDICTION = "wing/flutter_prediction"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"
SECTION_MARKERS = "wing/section_markers"
TELEMETRY = (JOINT_STATES, PHASE, LOAD_FACTOR, AERO_LOAD)
"""The four 1 kHz topics of every sample, in the order the simulator publishes them."""
RECORDED = (*TELEMETRY, CONFIG, EVENTS, FEEDBACK, ESTIMATE, PREDICTION, DIAGNOSTICS, CLOCK)
"""What the recorder records by default: every topic (``/clock`` too, 10 a second: the bag
holds the sim time of its log times)."""
GUST = "wing/gust"
"""The vertical gust velocity w_g (m/s, up) at the reference strip, every sample while the
simulator's turbulence is not 'none' (geometry_msgs/Vector3Stamped, z)."""
RECORDED = (*RECORDED, GUST)
