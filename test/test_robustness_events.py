"""Bad events over real DDS: each refused (or rate-limited) with a one-line reason on
``/wing/event_feedback``, none applied twice, and nothing else changes: the telemetry of a run with
the refused events equals that of a run without them (same accepted blast), sample for sample
(to 1e-9 of the largest value: the blast's τ_start, computed at acceptance, differs in the last
bits).

The event schema's parser has its own property tests in test/test_events.py; here the installed
simulator judges the events it receives.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from helpers import wait_for
from std_msgs.msg import String
from test_robustness_support import CONFIG, Probe, Proc, ros_args

from aeroelastic_ros.nodes import qos

SCHEMA = "aeroelastic_ros/event@1"
T_GOOD = 7.0  # sim s: the accepted blast (after discovery at rate 2)
T_END = 9.0  # sim s compared between the runs


def doc(**fields) -> str:
    return json.dumps({"schema": SCHEMA, **fields})


def blast(eid, **over):
    return doc(**{"id": eid, "kind": "blast", "amplitude": 0.05, "tau_p": 15.0, **over})


# (label, payload, id the feedback names, words of the reason). Sent after the good event.
BAD_EVENTS = [
    ("not JSON", "{not json", None, "not valid JSON"),
    ("JSON but not an object", "[1, 2, 3]", None, "JSON object"),
    ("empty payload", "", None, "not valid JSON"),
    ("wrong schema", json.dumps({"schema": "x@1", "id": "b-schema", "kind": "blast"}),
     "b-schema", "schema"),
    ("unknown field", blast("b-field", colour="red"), "b-field", "unknown field 'colour'"),
    ("unknown kind", doc(id="b-kind", kind="tornado", amplitude=1.0), "b-kind", "kind"),
    ("bad id characters", blast("b id/with spaces"), None, "id"),
    ("id too long", blast("x" * 65), None, "id"),
    ("amplitude a string", blast("b-amp-str", amplitude="1.0"), "b-amp-str", "amplitude"),
    ("amplitude a bool", blast("b-amp-bool", amplitude=True), "b-amp-bool", "amplitude"),
    ("amplitude out of range", blast("b-amp-big", amplitude=1e3), "b-amp-big", "amplitude"),
    ("amplitude NaN literal", blast("b-nan").replace('"amplitude": 0.05', '"amplitude": NaN'),
     None, "not valid JSON"),
    ("amplitude Infinity", blast("b-inf").replace('"amplitude": 0.05', '"amplitude": Infinity'),
     None, "not valid JSON"),
    ("amplitude 1e400", blast("b-1e400").replace('"amplitude": 0.05', '"amplitude": 1e400'),
     "b-1e400", "amplitude"),
    ("tau_p zero", blast("b-taup0", tau_p=0.0), "b-taup0", "tau_p"),
    ("tau_p missing", doc(id="b-taup-miss", kind="blast", amplitude=1.0), "b-taup-miss", "tau_p"),
    ("tau_w on a blast", blast("b-tauw", tau_w=0.5), "b-tauw", "tau_w"),
    ("tau_w out of range", doc(id="b-tauw2", kind="gust_traveling", amplitude=0.1, tau_w=2.0),
     "b-tauw2", "tau_w"),
    ("t_start negative", blast("b-tneg", t_start=-1.0), "b-tneg", "t_start"),
    ("t_start in the past", blast("b-past", t_start=0.001), "b-past", "past"),
    ("t_start too far ahead", blast("b-far", t_start=1e6), "b-far", "max_event_lead_s"),
    ("duplicate id", blast("good-1", t_start=8.0), "good-1", "duplicate"),
    ("payload over 4096 bytes", blast("b-big", pad=None).replace('"pad": null', '"x": "' +
     "y" * 5000 + '"'), None, "larger than"),
    ("deep nesting", "[" * 100000 + "]" * 100000, None, "event"),
]  # fmt: skip
FLOOD = 60  # valid-looking events in the past, sent at once against the 20/s token bucket


def run(tmp_path, env, *, with_bad: bool):
    """One simulator run on paper_section.yaml at rate 2 with the blast 'good-1' at T_GOOD;
    returns (phase by stamp, aero by stamp, feedback list, last simulator status values)."""
    pr = Probe("events_probe")
    pr.subscribe("/wing/phase", PointStamped, qos.TELEMETRY)
    pr.subscribe("/wing/aero_load", WrenchStamped, qos.TELEMETRY)
    pr.subscribe("/wing/event_feedback", String, qos.EVENTS)
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    tag = "-bad" if with_bad else "-ref"
    sim = Proc("simulator", ros_args(CONFIG / "paper_section.yaml", "rate_factor:=2.0"), env,
               tmp_path, tag)  # fmt: skip

    def now():
        m = pr.msgs("/wing/phase")
        return m[-1].header.stamp.sec + 1e-9 * m[-1].header.stamp.nanosec if m else -1.0

    try:
        wait_for(lambda: pr.count("/wing/phase") > 20, 30, "telemetry")
        assert now() < T_GOOD - 0.3, "started too late for the scripted times"
        pr.publish_event(blast("good-1", t_start=T_GOOD))
        wait_for(lambda: any(f["id"] == "good-1" for f in pr.feedback()), 10, "good-1 feedback")
        if with_bad:
            for _, payload, _, _ in BAD_EVENTS:  # under the 20/s limit: each judged on its own
                pr.publish_event(payload)
                time.sleep(0.06)
            wait_for(lambda: len(pr.feedback()) >= 1 + len(BAD_EVENTS), 20, "bad feedback")
            wait_for(lambda: now() > T_GOOD + 0.2, 20, "the blast under way")
            for i in range(FLOOD):  # during the response
                pr.publish_event(blast(f"flood-{i}", t_start=0.0))
            wait_for(
                lambda: len(pr.feedback()) >= 1 + len(BAD_EVENTS) + FLOOD,
                20,
                lambda: (
                    f"flood: {len(pr.feedback())} answers of {1 + len(BAD_EVENTS) + FLOOD}"
                    f"; {[kv for kv in pr.statuses('simulator: integration')[-1].values]}"
                ),
            )
        wait_for(lambda: now() > T_END + 0.1, 30, "the compared window")
        n = len(pr.statuses("simulator: integration"))
        wait_for(lambda: len(pr.statuses("simulator: integration")) > n, 5, "diagnostics")
        status = {kv.key: kv.value for kv in pr.statuses("simulator: integration")[-1].values}

        def by_stamp(topic, get):
            out = {}
            for m in pr.msgs(topic):
                k = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                if k <= T_END * 1e9:
                    out[k] = get(m)
            return out

        phase = by_stamp("/wing/phase", lambda m: (m.point.x, m.point.y, m.point.z))
        aero = by_stamp("/wing/aero_load", lambda m: (m.wrench.force.z, m.wrench.torque.y))
        return phase, aero, pr.feedback(), status
    finally:
        pr.close()
        rc = sim.stop()
        assert rc == 0 and "Traceback" not in sim.err, sim.err[-2000:]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    import os

    tmp = tmp_path_factory.mktemp("events")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    try:
        yield run(tmp, env, with_bad=False), run(tmp, env, with_bad=True)
    finally:
        rclpy.try_shutdown()


def test_each_bad_event_is_refused_with_a_one_line_reason(runs):
    _, (_, _, fb, _) = runs
    assert fb[0]["id"] == "good-1" and fb[0]["accepted"] is True
    got = fb[1 : 1 + len(BAD_EVENTS)]  # one reliable subscription: feedback in sending order
    assert len(got) == len(BAD_EVENTS)
    for (label, _, eid, words), f in zip(BAD_EVENTS, got, strict=True):
        assert f["schema"] == "aeroelastic_ros/event_feedback@1"
        assert f["accepted"] is False, (label, f)
        assert f["id"] == eid, (label, f)
        reason = f["reason"]
        assert "\n" not in reason and words in reason, (label, reason)


def test_a_flood_is_rate_limited_and_nothing_is_applied_twice(runs):
    _, (_, _, fb, status) = runs
    flood = [f for f in fb if str(f["id"]).startswith("flood-")]
    assert len(flood) == FLOOD and not any(f["accepted"] for f in flood)
    limited = [f for f in flood if "rate limit" in f["reason"]]
    assert len(limited) >= 10, [f["reason"] for f in flood][:5]  # 60 at once vs a bucket of 20
    assert all("past" in f["reason"] for f in flood if f not in limited)
    assert [f["accepted"] for f in fb if f["id"] == "good-1"] == [True, False]  # then duplicate
    assert status["events_accepted"] == "1" and status["events_applied"] == "1", status
    assert int(status["events_refused"]) == len(BAD_EVENTS) + FLOOD
    assert status["state"] == "running"


def test_telemetry_with_refused_events_equals_the_run_without(runs):
    (p_ref, a_ref, fb_ref, st_ref), (p_bad, a_bad, fb_bad, _) = runs
    assert fb_ref[0]["tau_start"] == pytest.approx(fb_bad[0]["tau_start"], rel=1e-12)  # ulps
    assert st_ref["events_applied"] == "1"
    common = sorted(set(p_ref) & set(p_bad))
    span = (T_END * 1e9 - common[0]) / 1e6  # ms from the first sample both runs received
    # most samples of both runs (a loaded host's catch-up bursts can overflow the 1000-deep queue)
    assert common[0] < T_GOOD * 1e9 - 5e8 and len(common) > 0.5 * span, (common[0], len(common))
    x_ref, x_bad = np.array([p_ref[k] for k in common]), np.array([p_bad[k] for k in common])
    assert np.isfinite(x_ref).all() and np.isfinite(x_bad).all()
    moved = np.abs(x_ref[:, 0]) > 0
    assert moved.any() and not moved[np.array(common) < T_GOOD * 1e9].any()  # blast at T_GOOD
    scale = max(1.0, float(np.max(np.abs(x_ref))))
    # tau_start = tau + (t_start - t_now) U/b depends on when it was accepted: equal to rounding
    assert float(np.max(np.abs(x_ref - x_bad))) <= 1e-9 * scale
    ca = sorted(set(a_ref) & set(a_bad))
    y_ref, y_bad = np.array([a_ref[k] for k in ca]), np.array([a_bad[k] for k in ca])
    scale = max(1.0, float(np.max(np.abs(y_ref))))
    assert float(np.max(np.abs(y_ref - y_bad))) <= 1e-9 * scale
    assert math.isfinite(scale)
