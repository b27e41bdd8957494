"""The QoS profiles of docs/interfaces.md in one place (the topic names: :mod:`..topics`).

``TOPIC_QOS`` maps each topic to its publisher profile (REP 2003: telemetry reliable, latched
state transient_local). Subscriber profiles: :data:`TELEMETRY_IN` for consumers that must get
every sample (the monitor, recorder and bridge, which drain their queue in bulk, see
:mod:`aeroelastic_ros.nodes.base`), :data:`SENSOR` for those that may lag.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = [
    "AERO_LOAD", "CLOCK", "CLOCK_TOPIC", "CONFIG", "DIAGNOSTICS", "DIAGNOSTICS_TOPIC", "ESTIMATE",
    "EVENTS", "EVENTS_TOPIC", "FEEDBACK", "GUST", "JOINT_STATES", "LATCHED", "LOAD_FACTOR",
    "MARKERS", "PHASE", "SECTION_MARKERS",
    "PREDICTION", "SENSOR", "TELEMETRY", "TELEMETRY_IN", "TELEMETRY_TOPICS", "TOPIC_QOS",
    "profile",
]  # fmt: skip

from ..topics import (  # noqa: E402  the names, re-exported beside their profiles
    AERO_LOAD,
    CONFIG,
    ESTIMATE,
    FEEDBACK,
    GUST,
    JOINT_STATES,
    LOAD_FACTOR,
    PHASE,
    PREDICTION,
    SECTION_MARKERS,
)
from ..topics import CLOCK as CLOCK_TOPIC  # noqa: E402
from ..topics import DIAGNOSTICS as DIAGNOSTICS_TOPIC  # noqa: E402
from ..topics import EVENTS as EVENTS_TOPIC  # noqa: E402
from ..topics import TELEMETRY as TELEMETRY_TOPICS  # noqa: E402


def profile(
    depth: int, reliable: bool = True, latched: bool = False, keep_all: bool = False, **policies
) -> QoSProfile:
    """A profile by its four choices, plus any other policy by name (``deadline``, ``lifespan``,
    ``liveliness``...: the recorder and replay rebuild recorded profiles with it)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        **policies,
    )


TELEMETRY = profile(1000)
"""wing/joint_states, wing/phase, wing/load_factor, wing/aero_load (and wing/gust): reliable,
volatile, 1000."""
TELEMETRY_IN = profile(4000)
"""Subscriber side for every-sample consumers: reliable, 4000 deep (4 s at 1 kHz: a consumer at
normal priority beside two CPU hogs was once more than 1 s late to take its queue)."""
LATCHED = profile(1, latched=True)
"""wing/config, wing/flutter_prediction: reliable, transient_local, keep_last 1."""
EVENTS = profile(100)
"""wing/events, wing/event_feedback, wing/flutter_estimate: reliable, volatile, 100."""
EVENTS_IN = profile(1000)
"""The simulator's side of wing/events: deep, drained in bulk, so a flood is counted, not lost."""
DIAGNOSTICS = profile(10)
"""/diagnostics: reliable, volatile, keep_last 10."""
DIAGNOSTICS_IN = profile(500)
"""A listener of /diagnostics from several nodes (the bridge takes it every 0.25 s)."""
CLOCK = profile(1, reliable=False)
"""/clock: best effort, keep_last 1."""
MARKERS = profile(1)
"""wing/section_markers: reliable (RViz's default subscription is reliable), volatile, keep_last 1:
a viewer wants the newest section only."""
SENSOR = qos_profile_sensor_data
"""Subscriber side for consumers that may lag (best effort)."""

TOPIC_QOS: dict[str, QoSProfile] = {
    JOINT_STATES: TELEMETRY,
    PHASE: TELEMETRY,
    LOAD_FACTOR: TELEMETRY,
    AERO_LOAD: TELEMETRY,
    GUST: TELEMETRY,
    CONFIG: LATCHED,
    EVENTS_TOPIC: EVENTS,
    FEEDBACK: EVENTS,
    ESTIMATE: EVENTS,
    PREDICTION: LATCHED,
    DIAGNOSTICS_TOPIC: DIAGNOSTICS,
    CLOCK_TOPIC: CLOCK,
    SECTION_MARKERS: MARKERS,
}
