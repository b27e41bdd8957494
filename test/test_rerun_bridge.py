"""rerun_bridge over real DDS: a test publisher of the interface topics feeds the node (its own
process), which writes an .rrd with the real SDK; the file is verified and read back."""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from aeroelastic_msgs.msg import FlutterEstimate, FlutterPrediction
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_viz import rrd_contents, synthetic_messages, verify

BRIDGE = os.path.join(os.path.dirname(sys.executable), "rerun_bridge")
TYPES = {
    "/wing/joint_states": JointState,
    "/wing/phase": PointStamped,
    "/wing/config": String,
    "/wing/flutter_estimate": FlutterEstimate,
    "/wing/flutter_prediction": FlutterPrediction,
    "/diagnostics": DiagnosticArray,
}
LATCHED = {"/wing/config", "/wing/flutter_prediction"}


def qos(topic):
    """The publishers' QoS of docs/interfaces.md."""
    latched = topic in LATCHED
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
        depth=1 if latched else 1000,
    )


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listeners(port):
    """Local addresses listening on TCP port (from /proc/net/tcp), e.g. ['127.0.0.1']."""
    found = []
    with open("/proc/net/tcp") as f:
        for line in f.readlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                found.append(socket.inet_ntoa(bytes.fromhex(addr)[::-1]))
    return found


@pytest.fixture
def node():
    rclpy.init()
    n = rclpy.create_node("test_bridge_feeder")
    yield n
    n.destroy_node()
    rclpy.shutdown()


def spin_until(node, cond, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        rclpy.spin_once(node, timeout_sec=0.05)
    raise AssertionError(f"timed out waiting for {what}")


def stop(proc):
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


def bridge_status(node):
    """The counts the bridge reports in its /diagnostics status (filled while spinning)."""
    status = {}

    def on_diag(msg):
        for s in msg.status:
            if s.name == "rerun_bridge: logging":
                status.update({kv.key: int(kv.value) for kv in s.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    return status


def test_bridge_writes_rrd_from_dds(node, tmp_path, ros_env):
    out = tmp_path / "live.rrd"
    proc = subprocess.Popen(
        [
            BRIDGE,
            "--ros-args",
            "-p",
            "mode:=save",
            "-p",
            f"rrd_path:={out}",
            "-p",
            "phase_stride:=1",
            "-p",
            "flush_period_s:=0.05",
            "-p",
            "series_hz:=100000",  # every sample: the rows are compared below
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        pubs = {t: node.create_publisher(k, t, qos(t)) for t, k in TYPES.items()}
        status = bridge_status(node)
        spin_until(
            node,
            # /diagnostics: the bridge's subscription and ours
            lambda: (
                all(
                    p.get_subscription_count() >= 1 + (t == "/diagnostics") for t, p in pubs.items()
                )
                and status
            ),
            30,
            "the bridge's subscriptions",
        )
        msgs = synthetic_messages(n=300)
        sent = {t: 0 for t in TYPES}
        for i, (topic, m) in enumerate(msgs):
            pubs[topic].publish(m)
            sent[topic] += 1
            if i % 20 == 0:
                time.sleep(0.01)  # about 1 kHz per telemetry topic, as the simulator streams
        want = {f"received {t}": n for t, n in sent.items()}  # /diagnostics: plus its own
        spin_until(
            node,
            lambda: all(status.get(k, 0) >= n for k, n in want.items()),
            30,
            f"the bridge to receive {want} (has {status})",
        )
    finally:
        rc, _, err = stop(proc)
    assert rc == 0, err[-3000:]
    verify(out)
    c = rrd_contents(str(out))
    phase = [m for t, m in msgs if t == "/wing/phase"]
    assert c["/response/xi"]["rows"] == len(phase) == 300
    assert np.allclose(c["/response/xi"]["values"], [m.point.x for m in phase])
    assert np.allclose(
        c["/response/xi"]["t"], [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in phase]
    )
    assert c["/response/load_factor"]["rows"] == 300
    assert c["/loads/lift"]["rows"] == c["/loads/moment"]["rows"] == 300
    assert c["/monitor/damping_ratio"]["rows"] == sent["/wing/flutter_estimate"]
    assert c["/monitor/verdict"]["rows"] == 3  # the monitor's statuses, not the bridge's own
    assert c["/monitor/flutter_speed/predicted"]["values"] == [180.0]
    assert c["/phase/space/trajectory"]["rows"] >= 2
    assert c["/flutter/vg/branches"]["static"] >= 1  # the diagram from /wing/config's params


def refused(args, env):
    r = subprocess.run([BRIDGE, "--ros-args", *args], env=env, capture_output=True, text=True,
                       timeout=30)  # fmt: skip
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "] [rcl]: " not in ln]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_bridge_refuses_bad_parameters_in_one_line(tmp_path, ros_env):
    out = tmp_path / "never.rrd"
    save = ["-p", "mode:=save", "-p", f"rrd_path:={out}"]
    assert "parameter 'mode' = 'bogus' is invalid" in refused(["-p", "mode:=bogus"], ros_env)
    assert "'port'" in refused(["-p", "mode:=serve", "-p", "port:=abc"], ros_env)
    assert "'color_span_s'" in refused([*save, "-p", "color_span_s:=inf"], ros_env)
    assert "rrd_path" in refused(["-p", "mode:=save", "-p", "rrd_path:=/nonexistent/x.rrd"],
                                 ros_env)  # fmt: skip
    cfg = tmp_path / "bridge.yaml"  # the wing's '/**' keys are fine, a typo in ours is not
    cfg.write_text("/**:\n  ros__parameters:\n    speed: 1.0\n"
                   "rerun_bridge:\n  ros__parameters:\n    colour: 5\n")  # fmt: skip
    line = refused(["--params-file", str(cfg), *save], ros_env)
    assert "unknown parameter 'colour'" in line and f"{cfg}:6" in line
    cfg.write_text("rerun_bridge:\n  ros__parameters:\n    port: [9876\n")  # broken YAML
    line = refused(["--params-file", str(cfg), *save], ros_env)  # ours, before rcl sees it
    assert f"{cfg}:4: broken YAML" in line, line  # (libyaml marks the stream end)
    assert not out.exists()


def test_bridge_serves_on_loopback_only(node, ros_env):
    port = free_port()
    proc = subprocess.Popen(
        [BRIDGE, "--ros-args", "-p", "mode:=serve", "-p", f"port:={port}"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        status = bridge_status(node)
        spin_until(node, lambda: status or proc.poll() is not None, 30, "the bridge to start")
        assert listeners(port) == ["127.0.0.1"]
    finally:
        rc, _, err = stop(proc)
    assert rc == 0, err[-3000:]
    assert listeners(port) == []  # the server it started is gone with it
