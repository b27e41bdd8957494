"""The telemetry of one sample as rclpy message objects (docs/interfaces.md).

The simulator publishes the same content as CDR bytes (:mod:`aeroelastic_ros.core.telemetry`);
these objects are the reference the bytes are checked against, and what a tool that wants
messages rather than bytes builds.
"""

from __future__ import annotations

from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState

__all__ = ["telemetry_messages"]


def telemetry_messages(stamp, h, alpha, h_dot, alpha_rate, xi, xi_dot, N, lift, moment):
    """(JointState, PointStamped, Vector3Stamped, WrenchStamped) of one sample."""
    js = JointState(name=["plunge", "pitch"], position=[h, alpha], velocity=[h_dot, alpha_rate])
    js.effort = [-lift, moment]
    js.header.stamp = stamp
    ph = PointStamped()
    ph.header.stamp, ph.header.frame_id = stamp, "phase_space"
    ph.point.x, ph.point.y, ph.point.z = xi, xi_dot, N
    n = Vector3Stamped()
    n.header.stamp, n.header.frame_id = stamp, "wing_ea"
    n.vector.z = N
    a = WrenchStamped()
    a.header.stamp, a.header.frame_id = stamp, "wing_ea"
    a.wrench.force.z, a.wrench.torque.y = lift, -moment
    return js, ph, n, a
