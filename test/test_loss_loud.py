"""Loss is loud (issue 21), over real DDS: a publisher in this process sends the telemetry at
1 kHz stamps and leaves some stamps out, so every consumer (recorder, flutter_monitor,
rerun_bridge) sees a real gap. Each one's ``<node>: input`` status is OK while nothing is lost,
WARN from the first lost sample (with the count), ERROR past 1 % (aeroelastic_ros.core.loss),
and its console says what was lost, on at most one line a second.
"""

from __future__ import annotations

import math
import os
import re
import time

import pytest
from helpers import wait_for
from test_robustness_support import Probe, Proc

from aeroelastic_ros.contracts import config_document
from aeroelastic_ros.model import make_wing

CONSUMERS = ("recorder", "flutter_monitor", "rerun_bridge")
T0_NS = 1000 * 10**9
DT_NS = 1_000_000


def _level(st) -> int:
    return st.level[0] if isinstance(st.level, bytes) else int(st.level)


def _values(st) -> dict:
    return {kv.key: kv.value for kv in st.values}


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from aeroelastic_ros.nodes import qos

    tmp = tmp_path_factory.mktemp("loss")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    pr = Probe("loss")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS_IN)
    node = pr.node
    pubs = {
        "config": node.create_publisher(String, "/wing/config", qos.LATCHED),
        "phase": node.create_publisher(PointStamped, "/wing/phase", qos.TELEMETRY),
        "joint": node.create_publisher(JointState, "/wing/joint_states", qos.TELEMETRY),
    }
    wing = make_wing({})
    pubs["config"].publish(String(data=config_document(wing, T0_NS * 1e-9, dt=DT_NS * 1e-9)))
    args = {
        "recorder": ["-p", f"output:={tmp / 'bag'}"],
        "flutter_monitor": [],
        "rerun_bridge": ["-p", "mode:=save", "-p", f"rrd_path:={tmp / 'x.rrd'}"],
    }
    procs = {n: Proc(n, ["--ros-args", *a], env, tmp / "logs", cwd=tmp) for n, a in args.items()}

    def send(ks, topics=("phase", "joint")):
        """Samples k (stamps T0 + k dt) in bursts of 10 every 10 ms, as the simulator paces."""
        ks = list(ks)
        for i in range(0, len(ks), 10):
            for k in ks[i : i + 10]:
                ns = T0_NS + k * DT_NS
                sec, nsec = divmod(ns, 10**9)
                a = 0.01 * math.sin(0.02 * k)
                if "phase" in topics:
                    m = PointStamped()
                    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                    m.point.x, m.point.y, m.point.z = 5 * a, 0.1 * a, a
                    pubs["phase"].publish(m)
                if "joint" in topics:
                    j = JointState(name=["plunge", "pitch"], position=[4 * a, a],
                                   velocity=[0.0, 0.0], effort=[0.0, 0.0])  # fmt: skip
                    j.header.stamp.sec, j.header.stamp.nanosec = sec, nsec
                    pubs["joint"].publish(j)
            time.sleep(0.01)

    try:
        yield pr, procs, send
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        pr.close()
        rclpy.try_shutdown()


def _input(pr, node):
    got = pr.statuses(f"{node}: input")
    return got[-1] if got else None


def _wait_inputs(pr, procs, cond, what, timeout=60):
    def ok():
        errs = {n: p.err[-2000:] for n, p in procs.items()}
        assert all(p.poll() is None for p in procs.values()), errs
        sts = {n: _input(pr, n) for n in CONSUMERS}
        return all(s is not None and cond(n, s) for n, s in sts.items()) and sts

    return wait_for(ok, timeout, lambda: f"{what}: " + str({n: (_input(pr, n) and (
        _input(pr, n).level, _input(pr, n).message)) for n in CONSUMERS}))  # fmt: skip


def _phase(st, key):
    return int(_values(st)[f"/wing/phase_{key}"])


def test_loss_is_warn_at_the_first_sample_and_error_past_one_percent(rig):
    pr, procs, send = rig
    # every consumer up and subscribed (the recorder discovers topics every 0.5 s)
    _wait_inputs(pr, procs, lambda n, s: True, "the three input statuses", 120)
    wait_for(lambda: any("/wing/phase" in _values(s).get("topics", "") and "/wing/config" in
                         _values(s).get("topics", "") for s in pr.statuses("recorder: bag")),
             60, "the recorder's subscriptions")  # fmt: skip
    time.sleep(1.0)
    # 1. 2000 samples, none left out: OK, nothing said
    send(range(2000))
    sts = _wait_inputs(pr, procs, lambda n, s: _phase(s, "received") >= 2000, "2000 samples")
    for n, s in sts.items():
        assert _level(s) == 0 and s.message == "no sample lost" and _phase(s, "lost") == 0, (n, s)
    assert not any("lost samples" in p.err for p in procs.values())
    # 2. three stamps of /wing/phase left out: WARN, "3 samples lost", one console line each
    send(range(2003, 4000), ("phase",))
    send(range(2000, 4000), ("joint",))
    sts = _wait_inputs(pr, procs, lambda n, s: _phase(s, "received") >= 3997, "the first gap")
    for n, s in sts.items():
        assert _level(s) == 1 and _phase(s, "lost") == 3, (n, s.message, _values(s))
        assert s.message.startswith("3 samples lost ("), (n, s.message)
    for n in CONSUMERS:
        wait_for(lambda n=n: "lost samples since the last report: /wing/phase 3" in
                 procs[n].err, 10, f"{n}'s console line")  # fmt: skip
    rec = pr.statuses("recorder: bag")[-1]
    assert _level(rec) == 1 and "3 samples lost" in rec.message, rec.message
    # 3. 100 stamps of both left out (2 % in all): ERROR, and the console names both topics
    send(range(4100, 5000))
    sts = _wait_inputs(pr, procs, lambda n, s: _phase(s, "received") >= 4897, "the second gap")
    for n, s in sts.items():
        assert _level(s) == 2 and _phase(s, "lost") == 103, (n, s.message, _values(s))
    for n in ("recorder", "rerun_bridge"):  # the monitor counts /wing/phase only (sweep_pitch 0)
        wait_for(lambda n=n: re.search(r"/wing/phase 100, /wing/joint_states 100|"
                                       r"/wing/joint_states 100, /wing/phase 100", procs[n].err),
                 10, f"{n}'s second line")  # fmt: skip
    lines = {n: [ln for ln in procs[n].err.splitlines() if "lost samples" in ln]
             for n in CONSUMERS}  # fmt: skip
    assert all(len(v) == 2 for v in lines.values()), lines
    # the bridge's and the recorder's own statuses say it too
    assert _level(pr.statuses("rerun_bridge: logging")[-1]) == 2
    assert _level(pr.statuses("recorder: bag")[-1]) == 2
    for p in procs.values():
        assert p.stop() == 0, p.err[-2000:]
