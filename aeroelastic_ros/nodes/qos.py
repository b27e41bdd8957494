"""The QoS profiles of docs/interfaces.md, one place for every node (publisher side unless noted).

``TOPIC_QOS`` maps each topic of the contract to its publisher profile; consumers that may lag
subscribe to telemetry with :data:`SENSOR` (best effort, REP 2003), the recorder with the
publisher's profile so nothing is lost.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)


def _profile(depth: int, reliable: bool = True, latched: bool = False) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


TELEMETRY = _profile(1000)
"""/wing/joint_states, /wing/phase, /wing/load_factor, /wing/aero_load: reliable, volatile, 1000."""
LATCHED = _profile(1, latched=True)
"""/wing/config, /wing/flutter_prediction: reliable, transient_local, keep_last 1."""
EVENTS = _profile(100)
"""/wing/events, /wing/event_feedback, /wing/flutter_estimate: reliable, volatile, 100."""
DIAGNOSTICS = _profile(10)
"""/diagnostics: reliable, volatile, keep_last 10."""
CLOCK = _profile(1, reliable=False)
"""/clock: best effort, keep_last 1."""
SENSOR = qos_profile_sensor_data
"""Subscriber side for consumers that may lag (best effort)."""

TOPIC_QOS: dict[str, QoSProfile] = {
    "/wing/joint_states": TELEMETRY,
    "/wing/phase": TELEMETRY,
    "/wing/load_factor": TELEMETRY,
    "/wing/aero_load": TELEMETRY,
    "/wing/config": LATCHED,
    "/wing/events": EVENTS,
    "/wing/event_feedback": EVENTS,
    "/wing/flutter_estimate": EVENTS,
    "/wing/flutter_prediction": LATCHED,
    "/diagnostics": DIAGNOSTICS,
    "/clock": CLOCK,
}
