"""The installed ``flutter_monitor`` executable over real DDS, fed by a test node in this process.

The test publishes synthetic ``/wing/phase`` streams (stamps are what count, so faster than real
time, but reliable with acknowledgements so that nothing is lost), one scenario per
``/wing/config`` (each resets the monitor), and reads ``/diagnostics`` and
``/wing/flutter_estimate`` back.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from aeroelastic_msgs.msg import FlutterEstimate
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from helpers import wait_for
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from aeroelastic_ros.flutter_messages import estimate_values
from aeroelastic_ros.model.verdicts import LIMIT_CYCLE, MONITOR_STATUS, QUIET, STABLE, UNSTABLE
from aeroelastic_ros.nodes import qos

EXE = shutil.which("flutter_monitor") or os.path.join(
    os.path.dirname(sys.executable), "flutter_monitor"
)
STATUS = MONITOR_STATUS
DT = 1e-3
W = 50.0  # rad/s, the dominant mode
T = 2 * math.pi / W


def secs(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class Feeder:
    """Publishes phase samples and configs; records the monitor's diagnostics and estimates."""

    def __init__(self):
        self.node = rclpy.create_node(f"monitor_feeder_{os.getpid()}")
        # the contract's profile but a history deep enough for a whole scenario: every sample
        # stays available for retransmission, whatever the pace (checked by the sample count)
        deep_pub = QoSProfile(depth=100_000, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(PointStamped, "/wing/phase", deep_pub)
        self.pub_cfg = self.node.create_publisher(String, "/wing/config", qos.LATCHED)
        deep = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)
        self.diags: list[tuple[float, int, dict, str]] = []  # (stamp, level, values, message)
        self.estimates: list[tuple[float, float, float, float]] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, deep)
        self.node.create_subscription(FlutterEstimate, "/wing/flutter_estimate", self._on_est, deep)
        self.ex = EventsExecutor()
        self.ex.add_node(self.node)
        self.halt = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        self.msg = PointStamped()
        self.msg.header.frame_id = "phase_space"

    def _spin(self):
        while not self.halt.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == STATUS:
                lv = st.level if isinstance(st.level, int) else st.level[0]
                vals = {kv.key: kv.value for kv in st.values}
                self.diags.append((secs(msg.header.stamp), lv, vals, st.message))

    def _on_est(self, msg):
        self.estimates.append((secs(msg.header.stamp), *estimate_values(msg)))

    def config(self, stamp: float, speed: float):
        doc = {
            "schema": "aeroelastic_ros/config@1",
            "params": {"speed": speed},
            "derived": {"omega_alpha_rad_s": W, "omega_F_rad_s": None},
            "stamp": stamp,
        }
        self.pub_cfg.publish(String(data=json.dumps(doc)))

    def stream(self, t, x, xd, n):
        m = self.msg
        for k, (ti, a, b, c) in enumerate(zip(*(a.tolist() for a in (t, x, xd, n)), strict=True)):
            sec = math.floor(ti)
            m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(round((ti - sec) * 1e9))
            m.point.x, m.point.y, m.point.z = a, b, c
            self.pub.publish(m)
            if k % 1000 == 999:
                time.sleep(0.05)  # a pace the monitor keeps up with (about 10 kHz at most)

    def latest(self):
        return self.diags[-1] if self.diags else None

    def close(self):
        self.halt.set()
        self.thread.join(timeout=5.0)
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


@pytest.fixture(scope="module")
def feeder(tmp_path_factory):
    rclpy.init()
    tmp = tmp_path_factory.mktemp("monitor")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    log = open(tmp / "monitor.log", "w+")
    cmd = [EXE, "--ros-args", "-p", "phase_depth:=100000", "-p", "diagnostic_period_s:=0.25"]
    cmd += ["-p", "use_sim_time:=true"]  # as launched; no /clock here: stamps come from the data
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    f = Feeder()
    try:
        wait_for(lambda: f.pub.get_subscription_count() >= 1, 20.0, "the monitor's subscription")
        wait_for(f.latest, 20.0, "the monitor's first diagnostics")
        yield f
    finally:
        f.close()
        rclpy.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        log.seek(0)
        text = log.read()
        assert rc == 0, text
        assert "Traceback" not in text, text


class Scenario:
    """One configuration: reset the monitor, stream, wait until every sample was processed."""

    count = 0

    def __init__(self, f: Feeder, t0: float):
        Scenario.count += 1
        self.f, self.t0 = f, t0
        resets = int(f.latest()[2]["resets"])
        f.config(t0, float(Scenario.count))
        wait_for(
            lambda: int(f.latest()[2]["resets"]) > resets, 10.0, "the monitor's reset on config"
        )
        self.resets = int(f.latest()[2]["resets"])
        self.first_diag = len(f.diags)
        self.first_est = len(f.estimates)

    def run(self, t, x, noise, seed, nans=0):
        rng = np.random.default_rng(seed)
        x = x + rng.normal(0.0, noise, x.size)
        xd = np.gradient(x, DT) * 0.02  # ξ' = dξ/dτ with b/U = 0.02 s
        n = 1.0 + 0.5 * x
        if nans:
            idx = rng.choice(x.size, nans, replace=False)
            x[idx[: nans // 2]] = np.nan
            n[idx[nans // 2 :]] = np.inf
        self.f.stream(t, x, xd, n)
        want = str(t.size - nans)
        wait_for(
            lambda: self.f.latest()[2]["samples"] == want, 30.0, f"the monitor to process {want}"
        )
        time.sleep(0.3)  # one more regular diagnostic
        diags = [d for d in self.f.diags[self.first_diag :] if int(d[2]["resets"]) == self.resets]
        return diags, self.f.estimates[self.first_est :]


def _time(t0, seconds):
    return t0 + DT * np.arange(1, int(round(seconds / DT)) + 1)


def test_rest_decay_growth_and_centre(feeder):
    f = feeder
    t0 = 100.0

    # at rest (tiny noise), with a few non-finite samples: quiet, never WARN/ERROR
    sc = Scenario(f, t0)
    t = _time(t0, 2.0)
    diags, est = sc.run(t, np.zeros_like(t), 1e-7, seed=1, nans=6)
    assert diags and all(d[1] == DiagnosticStatus.OK[0] for d in diags)
    assert diags[-1][2]["verdict"] == QUIET
    assert int(diags[-1][2]["rejected_samples"]) >= 6
    t0 = float(t[-1])

    # two-mode decay (the faster mode dies first) with 5 % noise: OK throughout, stable focus
    sc = Scenario(f, t0)
    t = _time(t0, 6.0)
    tau = t - t0
    x = np.exp(-0.02 * W * tau) * np.cos(W * tau) + 0.5 * np.exp(-0.1 * 110 * tau) * np.cos(
        110 * tau + 1.0
    )
    diags, est = sc.run(t, x, 0.05, seed=2)
    levels = {d[1] for d in diags}
    assert levels == {DiagnosticStatus.OK[0]}, [d[3] for d in diags if d[1]]
    verdicts = [d[2]["verdict"] for d in diags]
    assert STABLE in verdicts, verdicts
    zetas = np.array([e[1] for e in est])
    omegas = np.array([e[2] for e in est])
    assert len(est) >= 10 and np.isfinite(zetas).all()
    assert abs(np.median(zetas) - 0.02) < 0.004 and abs(np.median(omegas) - W) < 1.0
    assert all(t0 < e[0] <= t[-1] for e in est)
    t0 = float(t[-1])

    # growth from rest (pulse at t_on), zeta = -0.03, 5 % noise: ERROR within 3 cycles
    sc = Scenario(f, t0)
    t = _time(t0, 1.5)
    t_on = t0 + 0.2
    tau = np.maximum(t - t_on, 0.0)
    x = np.where(t >= t_on, 0.01 * np.exp(0.03 * W * tau) * np.sin(W * tau), 0.0)
    diags, est = sc.run(t, x, 0.0005, seed=3)
    errors = [d for d in diags if d[1] == DiagnosticStatus.ERROR[0]]
    assert errors, [d[2]["verdict"] for d in diags]
    assert all(d[2]["verdict"] == UNSTABLE for d in errors)
    first = errors[0]
    delay = (first[0] - t_on) / T
    assert 0.0 < delay <= 3.0, f"growth flagged {delay:.2f} cycles after its onset"
    assert float(first[2]["verdict_stamp"]) == pytest.approx(first[0], abs=1e-6)
    assert float(errors[-1][2]["damping_ratio"]) == pytest.approx(-0.03, abs=0.01)
    assert not [d for d in diags if d[0] < t_on and d[1] != DiagnosticStatus.OK[0]]
    t0 = float(t[-1])

    # constant amplitude with 2 % noise: WARN (limit cycle / centre), never ERROR
    sc = Scenario(f, t0)
    t = _time(t0, 3.0)
    diags, est = sc.run(t, 0.3 * np.sin(W * (t - t0) + 0.4), 0.006, seed=4)
    levels = [d[1] for d in diags]
    assert DiagnosticStatus.ERROR[0] not in levels
    assert DiagnosticStatus.WARN[0] in levels
    assert diags[-1][2]["verdict"] == LIMIT_CYCLE
    assert all(abs(e[1]) < 0.01 for e in est[4:])


def test_old_samples_after_a_config_are_dropped(feeder):
    f = feeder
    t0 = 1000.0
    sc = Scenario(f, t0)
    t_old = t0 - DT * np.arange(50, 0, -1)  # stamped before the configuration: the old run
    f.stream(t_old, np.ones(50), np.zeros(50), np.ones(50))
    t = _time(t0, 0.5)
    diags, _ = sc.run(t, np.zeros_like(t), 0.0, seed=5)
    last = diags[-1][2]
    assert int(last["dropped_old_samples"]) >= 50
    assert last["verdict"] == QUIET
    assert all("nan" not in v for d in diags for v in d[2].values())


def test_parameters_are_range_checked_and_a_change_resets(feeder):
    f = feeder
    client = AsyncParameterClient(f.node, "flutter_monitor")
    assert client.wait_for_services(timeout_sec=10.0)

    def setp(name, value):
        fut = client.set_parameters([Parameter(name, value=value)])
        wait_for(fut.done, 10.0, "set_parameters")
        return fut.result().results[0]

    resets = int(f.latest()[2]["resets"])
    bad = setp("significance", -1.0)
    assert not bad.successful
    bad = setp("min_half_cycles", 2)
    assert not bad.successful and "min_half_cycles" in bad.reason
    assert not setp("phase_depth", 5).successful  # read-only (and out of range)
    assert setp("significance", 5.0).successful
    wait_for(lambda: int(f.latest()[2]["resets"]) == resets + 1, 10.0, "a reset on the change")
    fut = client.get_parameters(["significance", "zeta_threshold"])
    wait_for(fut.done, 10.0, "get_parameters")
    assert [v.double_value for v in fut.result().values] == [5.0, 0.003]
