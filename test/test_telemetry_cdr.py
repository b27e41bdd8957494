"""The simulator's hand-packed telemetry CDR equals what the ROS serializers produce.

Compared against the independent pure-Python encoder of mcap_ros2 (byte for byte; it writes
zero padding like ours, where rclpy leaves padding bytes uninitialised), against rclpy's
deserializer (the exact message back) and over real DDS (a raw publish arrives as the message).
"""

from __future__ import annotations

import math
import time

import pytest
import rclpy
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap_ros2._dynamic import serialize_dynamic
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message

from aeroelastic_ros.bag import definitions
from aeroelastic_ros.core.telemetry import (
    StampCounter,
    TelemetryCDR,
    read_joint_state,
    read_joint_states,
    read_point_stamped,
    read_points,
    read_stamp,
    read_stamps,
)
from aeroelastic_ros.nodes import qos
from aeroelastic_ros.nodes.messages import telemetry_messages

NAMES = [
    "sensor_msgs/JointState",
    "geometry_msgs/PointStamped",
    "geometry_msgs/Vector3Stamped",
    "geometry_msgs/WrenchStamped",
]
ENCODERS = {
    n: serialize_dynamic(n, definitions.full_text(n).decode())[n] for n in NAMES
}  # fmt: skip
CDR = TelemetryCDR()
values = st.floats(allow_nan=False, allow_subnormal=True, width=64)
ROS_CHARS = st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",))  # a CDR
# string ends at its first NUL; a lone surrogate is not UTF-8 (rclpy cannot encode it)


@settings(max_examples=300, deadline=None)
@given(
    sec=st.integers(0, 2**31 - 1),
    nsec=st.integers(0, 999_999_999),
    v=st.lists(values, min_size=9, max_size=9),
)
def test_packed_bytes_equal_the_serializers(sec, nsec, v):
    packed = CDR.pack(sec, nsec, *v)
    msgs = telemetry_messages(Time(sec=sec, nanosec=nsec), *v)
    for name, b, m in zip(NAMES, packed, msgs, strict=True):
        assert b == ENCODERS[name](m), name  # byte for byte, -0.0 and inf included
        assert len(b) == len(serialize_message(m))
        back = deserialize_message(b, type(m))
        assert back == m
        assert serialize_message(back)[:12] == b[:12]  # encapsulation and stamp as rclpy's


def test_padding_is_the_only_difference_from_rclpy():
    """rclpy's bytes differ from ours only in alignment padding (ours zero): at most the
    3 + 1 + 2 + 4 + 4 pad bytes of JointState and the 4 after a 7-character frame id."""
    v = (0.1, -0.2, 3.0, -4.5, 5e-3, -6e3, 1.25, -7.5e4, -0.0)
    packed = CDR.pack(7, 8, *v)
    for b, m, pads in zip(packed, telemetry_messages(Time(sec=7, nanosec=8), *v), (14, 0, 4, 4),
                          strict=True):  # fmt: skip
        ref = serialize_message(m)
        diff = [i for i in range(len(b)) if b[i] != ref[i]]
        assert all(b[i] == 0 for i in diff) and len(diff) <= pads
    msgs = telemetry_messages(Time(sec=7, nanosec=8), *v)
    assert all(deserialize_message(b, type(m)) == m for b, m in zip(packed, msgs, strict=True))


@settings(max_examples=300, deadline=None)
@given(
    sec=st.integers(0, 2**31 - 1),
    nsec=st.integers(0, 999_999_999),
    v=st.lists(values, min_size=9, max_size=9),
    frame=st.text(ROS_CHARS, max_size=12),
    names=st.lists(st.text(ROS_CHARS, max_size=9), max_size=3),
)
def test_the_readers_decode_what_rclpy_serializes(sec, nsec, v, frame, names):
    """read_point_stamped / read_joint_state against rclpy's serializer, for any frame id and
    joint names (other publishers than ours), not only the simulator's own layout."""
    js, ph, n, _ = telemetry_messages(Time(sec=sec, nanosec=nsec), *v)
    ph.header.frame_id = n.header.frame_id = js.header.frame_id = frame
    js.name = names
    js.position, js.velocity, js.effort = v[: len(names)], v[1 : 1 + len(names)], v[2:4]
    stamp = sec * 1_000_000_000 + nsec
    assert read_point_stamped(serialize_message(ph)) == (stamp, v[4], v[5], v[6])
    assert read_point_stamped(serialize_message(n)) == (stamp, 0.0, 0.0, v[6])
    got = read_joint_state(serialize_message(js))
    assert got == (stamp, tuple(names), tuple(js.position), tuple(js.velocity), tuple(v[2:4]))
    for b in CDR.pack(sec, nsec, *v)[:2]:
        assert read_stamp(b) == stamp


def test_stamp_counter_counts_gaps_repeats_and_restarts():
    c = StampCounter(dt_ns=1_000_000)
    for k in [0, 1, 2, 5, 5, 6, 10]:
        c.add(k * 1_000_000)
    assert (c.received, c.missing, c.repeated, c.restarts) == (7, 5, 1, 0)
    c.add(0)  # a restarted stream
    assert c.restarts == 1 and c.missing == 5
    assert c.lost_fraction == 5 / 13 <= 1.0
    # 500 received over a gap of 10^6 samples: the fraction stays below 1
    c = StampCounter(dt_ns=1)
    for k in range(500):
        c.add(k * 1000)
    assert 0.99 < c.lost_fraction < 1.0


@pytest.fixture
def ctx():
    c = rclpy.Context()
    rclpy.init(context=c)
    yield c
    rclpy.try_shutdown(context=c)


def test_raw_publish_arrives_as_the_message(ctx):
    """rclpy publishes the bytes as they are; a typed subscriber gets the equal message."""
    node = rclpy.create_node("cdr_probe", context=ctx)
    v = [float(i) for i in range(1, 10)]
    msgs = telemetry_messages(Time(sec=3, nanosec=4), *v)
    packed = CDR.pack(3, 4, *v)
    topics = [f"/cdr_test/t{i}" for i in range(4)]
    got = {t: [] for t in topics}
    pubs = []
    for t, m in zip(topics, msgs, strict=True):
        node.create_subscription(type(m), t, got[t].append, qos.TELEMETRY)
        pubs.append(node.create_publisher(type(m), t, qos.TELEMETRY))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    end = time.monotonic() + 10
    while time.monotonic() < end and not all(p.get_subscription_count() for p in pubs):
        ex.spin_once(timeout_sec=0.05)
    for p, b in zip(pubs, packed, strict=True):
        p.publish(b)
    while time.monotonic() < end and not all(got.values()):
        ex.spin_once(timeout_sec=0.05)
    assert [got[t] for t in topics] == [[m] for m in msgs]
    ex.shutdown()
    node.destroy_node()


@settings(max_examples=100, deadline=None)
@given(
    rows=st.lists(st.tuples(st.integers(0, 10**6), st.lists(values, min_size=9, max_size=9)),
                  min_size=1, max_size=40),
    foreign=st.lists(st.text(ROS_CHARS, max_size=5), max_size=3),
)  # fmt: skip
def test_batch_readers_equal_the_one_by_one_readers(rows, foreign):
    """read_points / read_joint_states / read_stamps / StampCounter.add_many give what the
    per-message readers give, for the simulator's fixed layout and for a batch mixed with a
    foreign publisher's (other frame id and joint names: the one-by-one fallback)."""
    batches = [[CDR.pack(ms // 1000, (ms % 1000) * 10**6, *v) for ms, v in rows]]
    js, ph, _, _ = telemetry_messages(Time(sec=1, nanosec=2), *rows[0][1])
    ph.header.frame_id, js.name = "other", foreign
    js.position = js.velocity = js.effort = [float(i) for i in range(len(foreign))]
    batches.append([*batches[0][:2], (serialize_message(js), serialize_message(ph))])
    for batch in batches:
        b_js, b_ph = [b[0] for b in batch], [b[1] for b in batch]
        t, v = read_points(b_ph)
        ref = [read_point_stamped(b) for b in b_ph]
        assert t.tolist() == [r[0] for r in ref] and v.tolist() == [list(r[1:]) for r in ref]
        assert read_stamps(b_js).tolist() == t.tolist()
        t2, alpha, eff = read_joint_states(b_js)
        for k, b in enumerate(b_js):
            _, names, pos, _, e = read_joint_state(b)
            ip = names.index("pitch") if "pitch" in names else 1
            ih = names.index("plunge") if "plunge" in names else 0
            want = pos[ip] if len(pos) > ip else math.nan
            assert alpha[k] == want or (math.isnan(want) and math.isnan(alpha[k]))
            if len(e) > max(ih, ip):
                assert eff[k].tolist() == [e[ih], e[ip]]
        one, many = StampCounter(1_000_000), StampCounter(1_000_000)
        for s in t.tolist():
            one.add(s)
        many.add_many(t[: len(t) // 2])
        many.add_many(t[len(t) // 2 :])
        assert one.as_dict() == many.as_dict()
