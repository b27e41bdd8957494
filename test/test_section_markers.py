"""wing/section_markers over real DDS: the simulator draws the section (chord line, elastic axis,
centre of gravity) for Foxglove and RViz at a viewer's rate, not the 1 kHz of the telemetry, and
every marker sits where the sample of the same stamp puts it (h and α of wing/joint_states).
"""

from __future__ import annotations

import math
import os

import pytest
from helpers import wait_for
from test_robustness_support import Probe, Proc

from aeroelastic_ros.core.section_markers import section_points
from aeroelastic_ros.model import make_wing


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_markers_follow_the_section(tmp_path):
    import rclpy
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray

    from aeroelastic_ros.nodes import qos

    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    pr = Probe("markers")
    try:
        pr.subscribe("/wing/section_markers", MarkerArray, qos.MARKERS)
        pr.subscribe("/wing/joint_states", JointState, qos.TELEMETRY_IN)
        sim = Proc("simulator", [], env, tmp_path)
        wait_for(lambda: pr.count("/wing/section_markers") > 3 or sim.poll() is not None, 120,
                 "the first markers")  # fmt: skip
        assert sim.poll() is None, sim.err[-2000:]
        pr.event(id="markers-1", kind="blast", amplitude=0.02, tau_p=15.0)  # the section moves
        start = pr.count("/wing/section_markers")
        wait_for(lambda: pr.count("/wing/section_markers") - start > 90, 60, "3 s of markers")
        assert sim.stop() == 0, sim.err[-2000:]
    finally:
        pr.close()
        rclpy.try_shutdown()
    arrays, states = pr.msgs("/wing/section_markers"), pr.msgs("/wing/joint_states")
    assert 0 < len(arrays) < len(states) / 10, (len(arrays), len(states))  # not 1 kHz
    by_stamp = {_ns(m.header.stamp): m for m in states}
    wing = make_wing({})
    moved, matched = 0.0, 0
    for arr in arrays:
        chord, ea, cg = arr.markers
        assert [m.id for m in arr.markers] == [0, 1, 2] and chord.type == Marker.LINE_STRIP
        assert {m.header.frame_id for m in arr.markers} == {"wing"}
        le, te = chord.points
        moved = max(moved, abs(math.atan2(le.z - te.z, le.x - te.x)))  # the pitch drawn
        js = by_stamp.get(_ns(chord.header.stamp))
        if js is None:  # a sample this probe missed (a Python subscriber at 1 kHz under load)
            continue
        matched += 1
        h, alpha = js.position
        want = section_points(wing.b, wing.a, wing.x_alpha, h, alpha)
        got = {
            "leading_edge": (chord.points[0].x, chord.points[0].z),
            "trailing_edge": (chord.points[1].x, chord.points[1].z),
            "elastic_axis": (ea.pose.position.x, ea.pose.position.z),
            "cg": (cg.pose.position.x, cg.pose.position.z),
        }
        for key, (x, z) in got.items():
            assert math.isfinite(x) and math.isfinite(z), (key, x, z)
            assert (x, z) == pytest.approx(want[key], abs=1e-12), (key, x, z, want[key])
        # the chord line has the chord's length and the slope of alpha
        (lx, lz), (tx, tz) = got["leading_edge"], got["trailing_edge"]
        assert math.hypot(lx - tx, lz - tz) == pytest.approx(2 * wing.b, rel=1e-12)
        assert math.atan2(lz - tz, lx - tx) == pytest.approx(alpha, abs=1e-12)
    # some markers compared with their sample, and the blast seen in the pitch they draw
    assert matched >= 5 and moved > 1e-3, (matched, len(arrays), moved)
