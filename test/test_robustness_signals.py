"""SIGINT and SIGTERM to every node while the whole system runs: each exits 0 with no traceback
in its stderr, the recorder's bag is finished (summary readable) and the bridge's .rrd written.
"""

from __future__ import annotations

import os
import signal

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from test_robustness_support import CONFIG, NODES, Probe, Proc, node_missing, ros_args, wait_for

from aeroelastic_ros.nodes import qos

STATUS = {
    "simulator": "simulator: integration",
    "pulse_injector": "pulse_injector: events",
    "flutter_monitor": "flutter_monitor: phase space",
    "recorder": "recorder: bag",
    "rerun_bridge": "rerun_bridge: logging",
}


@pytest.fixture(scope="module", autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_every_node_stops_cleanly_on_a_signal(sig, tmp_path):
    from mcap.reader import make_reader

    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    bag, rrd = tmp_path / "run.mcap", tmp_path / "run.rrd"
    extra = {
        "simulator": ["rate_factor:=2.0"],
        "recorder": [f"output:={bag}"],
        "rerun_bridge": ["mode:=save", f"rrd_path:={rrd}"],
        "pulse_injector": ["use_sim_time:=true"],
        "flutter_monitor": ["use_sim_time:=true"],
    }
    pr = Probe("signals_probe")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    procs = {}
    try:
        for n in NODES:
            if not node_missing(n):
                procs[n] = Proc(n, ros_args(CONFIG / "default.yaml", *extra[n]), env, tmp_path)
        for n, p in procs.items():
            wait_for(lambda n=n, p=p: pr.statuses(STATUS[n]) or p.poll() is not None, 60,
                     f"{n} running")  # fmt: skip
            assert p.poll() is None, f"{n} exited early: {p.err[-1500:]}"
        wait_for(lambda: "recording /wing/joint_states" in procs["recorder"].err, 20, "recording")
    finally:
        pr.close()
        codes = {n: p.stop(sig) for n, p in procs.items()}
    errs = {n: p.err for n, p in procs.items()}
    assert codes == dict.fromkeys(procs, 0), {n: (c, errs[n][-800:]) for n, c in codes.items()}
    for n, err in errs.items():
        assert "Traceback" not in err and "Error" not in err.replace("[ERROR]", ""), (
            n,
            err[-2000:],
        )
    with open(bag, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    topics = {c.topic for c in summary.channels.values()}
    assert {"/wing/joint_states", "/wing/config"} <= topics, topics
    assert rrd.exists() and rrd.stat().st_size > 0
