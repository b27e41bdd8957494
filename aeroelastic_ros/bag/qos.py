"""``offered_qos_profiles`` channel metadata: written as rosbag2 jazzy does, read back for replay.

rosbag2 stores ``YAML::Dump`` of a sequence of QoS maps (metadata version 9: policies as their
string names, durations as ``{sec, nsec}``). :func:`profiles_to_yaml` emits the same block YAML.
"""

import yaml
from rclpy.duration import Duration, Infinite
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ..nodes import qos

# rosbag2's player default offer: rclcpp::QoS(10), reliable, volatile.
FALLBACK_DEPTH = 10
# Depth used when the recorded depth is unknown (DDS discovery does not carry history).
REPLAY_DEPTH = 1000
_INFINITE_NS = Infinite.nanoseconds


def _duration_lines(name: str, duration: Duration) -> list[str]:
    ns = duration.nanoseconds
    return [f"  {name}:", f"    sec: {ns // 1_000_000_000}", f"    nsec: {ns % 1_000_000_000}"]


def profile_to_lines(qos: QoSProfile) -> list[str]:
    """One QoS map as yaml-cpp writes it inside a block sequence (keys in rosbag2's order)."""
    lines = [
        f"- history: {qos.history.short_key}",
        f"  depth: {int(qos.depth)}",
        f"  reliability: {qos.reliability.short_key}",
        f"  durability: {qos.durability.short_key}",
    ]
    lines += _duration_lines("deadline", qos.deadline)
    lines += _duration_lines("lifespan", qos.lifespan)
    lines.append(f"  liveliness: {qos.liveliness.short_key}")
    lines += _duration_lines("liveliness_lease_duration", qos.liveliness_lease_duration)
    avoid = "true" if qos.avoid_ros_namespace_conventions else "false"
    lines.append(f"  avoid_ros_namespace_conventions: {avoid}")
    return lines


def profiles_to_yaml(profiles: list[QoSProfile]) -> str:
    """``YAML::Dump`` of the offered profiles (``[]`` when there are none, no final newline)."""
    if not profiles:
        return "[]"
    return "\n".join(line for qos in profiles for line in profile_to_lines(qos))


def _policy(enum, value, default):
    if isinstance(value, int) and not isinstance(value, bool):  # metadata version <= 8
        try:
            return enum(value)
        except ValueError:
            return default
    for member in enum:
        if member.short_key == str(value):
            return member
    return default


def _duration(node) -> Duration:
    if not isinstance(node, dict):
        return Duration()
    ns = int(node.get("sec", 0)) * 1_000_000_000 + int(node.get("nsec", 0))
    # Foxy-era "infinite" spellings (rosbag2_storage qos.cpp) and anything larger are infinite.
    if ns >= _INFINITE_NS or (node.get("sec"), node.get("nsec")) in (
        (0x7FFFFFFF, 0xFFFFFFFF),
        (0x7FFFFFFF, 0x7FFFFFFF),
    ):
        return Infinite
    return Duration(nanoseconds=ns)


def parse_profiles(text: str) -> list[dict]:
    """The recorded profiles as a list of maps; malformed or missing metadata gives ``[]``."""
    if not text or not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    if not isinstance(data, list):
        return []
    return [p for p in data if isinstance(p, dict)]


def _effectively_same(profiles: list[dict]) -> bool:
    keys = ("reliability", "durability", "deadline", "liveliness", "liveliness_lease_duration")
    first = {k: profiles[0].get(k) for k in keys}
    return all({k: p.get(k) for k in keys} == first for p in profiles[1:])


def replay_qos(metadata_yaml: str) -> QoSProfile:
    """The QoS to offer on replay, after rosbag2's ``adapt_offer_to_recorded_offers``.

    No (or mixed) recorded profiles: reliable, volatile, keep_last 10. Otherwise the recorded
    policies; the depth is the recorded one if known, else 1 for transient_local (latched last
    value) and :data:`REPLAY_DEPTH` for volatile topics, so a reliable 1 kHz replay is not
    thinned by a briefly lagging subscriber (rosbag2 would use 10).
    """
    profiles = parse_profiles(metadata_yaml)
    if not profiles or not _effectively_same(profiles):
        return qos.profile(FALLBACK_DEPTH)
    p = profiles[0]
    reliability = _policy(ReliabilityPolicy, p.get("reliability"), ReliabilityPolicy.RELIABLE)
    durability = _policy(DurabilityPolicy, p.get("durability"), DurabilityPolicy.VOLATILE)
    if reliability not in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT):
        reliability = ReliabilityPolicy.RELIABLE
    if durability not in (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL):
        durability = DurabilityPolicy.VOLATILE
    history = _policy(HistoryPolicy, p.get("history"), HistoryPolicy.UNKNOWN)
    try:
        depth = int(p.get("depth", 0))
    except (TypeError, ValueError):
        depth = 0
    if history != HistoryPolicy.KEEP_LAST or depth <= 0:
        depth = 1 if durability == DurabilityPolicy.TRANSIENT_LOCAL else REPLAY_DEPTH
    liveliness = _policy(LivelinessPolicy, p.get("liveliness"), LivelinessPolicy.SYSTEM_DEFAULT)
    if liveliness not in (LivelinessPolicy.AUTOMATIC, LivelinessPolicy.MANUAL_BY_TOPIC):
        liveliness = LivelinessPolicy.SYSTEM_DEFAULT
    return qos.profile(
        depth,
        reliability == ReliabilityPolicy.RELIABLE,
        durability == DurabilityPolicy.TRANSIENT_LOCAL,
        deadline=_duration(p.get("deadline")),
        lifespan=_duration(p.get("lifespan")),
        liveliness=liveliness,
        liveliness_lease_duration=_duration(p.get("liveliness_lease_duration")),
        avoid_ros_namespace_conventions=bool(p.get("avoid_ros_namespace_conventions", False)),
    )


def subscription_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """What the recorder requests, after rosbag2's ``adapt_request_to_offers``, with a deep
    keep_last history: reliable only if every publisher is, transient_local likewise."""
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return qos.profile(depth, reliable, latched)
