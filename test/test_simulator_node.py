"""The installed ``simulator`` executable over real DDS, probed by a test node in this process.

Each test starts the simulator as a separate process with a params file from config/, talks to
it over its topics and services only, and stops it with SIGINT/SIGTERM (exit 0, no traceback).
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from helpers import wait_for
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.loads import Blast
from aeroelastic_ros.model.statespace import build
from aeroelastic_ros.model.stepping import simulate
from aeroelastic_ros.nodes import qos

SIM = shutil.which("simulator") or os.path.join(os.path.dirname(sys.executable), "simulator")
DT_NS = 1_000_000
TYPES = {
    "/wing/joint_states": JointState,
    "/wing/phase": PointStamped,
    "/wing/load_factor": Vector3Stamped,
    "/wing/aero_load": WrenchStamped,
    "/wing/config": String,
    "/wing/event_feedback": String,
    "/diagnostics": DiagnosticArray,
    "/clock": Clock,
}


def ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Probe:
    """A test node: records (receive time, message) per topic; calls services."""

    def __init__(self, topics):
        self.node = rclpy.create_node(f"probe_{os.getpid()}")
        self.got = {t: [] for t in topics}
        for t in topics:
            q = copy.copy(qos.TOPIC_QOS.get(t) or qos.TOPIC_QOS[t.lstrip("/")])
            if q.depth == 1000:  # telemetry: a deep reader queue, so that the probe loses nothing
                q.depth = 100_000
            self.node.create_subscription(TYPES[t], t, self._cb(t), q)
        self.pub_events = self.node.create_publisher(String, "/wing/events", qos.EVENTS)
        self.params = AsyncParameterClient(self.node, "simulator")
        self.reset = self.node.create_client(Trigger, "/simulator/reset")
        self.ex = EventsExecutor()  # the default executor lags behind 4 kHz of messages
        self.ex.add_node(self.node)
        self.halt = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.halt.is_set():  # EventsExecutor.spin() in a thread does not return
            self.ex.spin_once(timeout_sec=0.05)

    def _cb(self, topic):
        out = self.got[topic]
        return lambda msg: out.append((time.monotonic(), msg))

    def msgs(self, topic):
        return [m for _, m in list(self.got[topic])]

    def result(self, future, timeout=10.0):
        wait_for(future.done, timeout, "a service response")
        return future.result()

    def send_event(self, **fields):
        doc = {"schema": "aeroelastic_ros/event@1", **fields}
        self.pub_events.publish(String(data=json.dumps(doc)))

    def feedback(self, eid, timeout=5.0, since=0):
        """The first feedback on ``eid`` among the messages from index ``since`` on."""

        def find():
            for m in self.msgs("/wing/event_feedback")[since:]:
                d = json.loads(m.data)
                if d["id"] == eid:
                    return d
            return None

        return wait_for(find, timeout, f"feedback on event {eid!r}")

    def sim_now(self) -> int:
        return ns(self.msgs("/wing/phase")[-1].header.stamp)

    def close(self):
        self.halt.set()
        self.thread.join(timeout=5.0)
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


@pytest.fixture(scope="module", autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def run_sim(ros_env, config_dir, tmp_path):
    """start(config_name, *ros_args) -> Popen; stopped with a signal at the end (exit 0)."""
    procs = []

    def start(config, *args, sig=signal.SIGINT):
        out = open(tmp_path / f"sim{len(procs)}.log", "w+")
        cmd = [SIM, "--ros-args", "--params-file", os.path.join(config_dir, config), *args]
        p = subprocess.Popen(cmd, env=ros_env, stdout=out, stderr=subprocess.STDOUT)
        procs.append((p, out, sig))
        return p

    yield start
    for p, out, sig in procs:
        if p.poll() is None:
            p.send_signal(sig)
        try:
            rc = p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            raise
        out.seek(0)
        log = out.read()
        assert rc == 0, log
        assert "Traceback" not in log, log


def check_grid(stamps: list[int]):
    """Strictly increasing by exactly dt, on the k·dt grid."""
    s = np.array(stamps, dtype=np.int64)
    d = np.diff(s)
    bad = np.nonzero(d != DT_NS)[0]
    assert d.size > 0 and bad.size == 0, f"{bad.size} gaps/repeats after {s[bad[:5]] / 1e9} s"

    assert stamps[0] % DT_NS == 0


def test_realtime_telemetry_config_clock_diagnostics(run_sim, config_dir):
    """default.yaml, rate_factor 1: every topic per contract, no gaps, sim time tracks wall time."""
    telemetry = ["/wing/joint_states", "/wing/phase", "/wing/load_factor", "/wing/aero_load"]
    pr = Probe([*telemetry, "/wing/config", "/clock", "/diagnostics"])
    try:
        run_sim("default.yaml", sig=signal.SIGTERM)
        wait_for(lambda: len(pr.got["/wing/joint_states"]) > 0, 20, "telemetry")
        time.sleep(3.0)
        got = {t: list(pr.got[t]) for t in telemetry}
        # real time: stamp span vs wall span between the first and last joint_states received
        (w0, m0), (w1, m1) = got["/wing/joint_states"][0], got["/wing/joint_states"][-1]
        sim_span = (ns(m1.header.stamp) - ns(m0.header.stamp)) / 1e9
        assert sim_span > 2.5
        assert abs(sim_span - (w1 - w0)) < 0.05, (sim_span, w1 - w0)
        common = None
        for t in telemetry:
            stamps = [ns(m.header.stamp) for _, m in got[t]]
            check_grid(stamps)
            common = set(stamps) if common is None else common & set(stamps)
        assert len(common) > 2000  # the four topics carry the same samples
        js = got["/wing/joint_states"][-1][1]
        assert list(js.name) == ["plunge", "pitch"]
        assert list(js.position) == [0.0, 0.0] and list(js.effort) == [0.0, 0.0]  # at rest
        assert got["/wing/load_factor"][-1][1].vector.z == 1.0
        assert got["/wing/phase"][-1][1].header.frame_id == "phase_space"
        assert got["/wing/aero_load"][-1][1].header.frame_id == "wing_ea"

        cfg = json.loads(pr.msgs("/wing/config")[-1].data)
        wing = load_wing(os.path.join(config_dir, "default.yaml"))
        fr = flutter(wing, "statespace")
        assert cfg["schema"] == "aeroelastic_ros/config@1"
        assert cfg["params"] == wing.values
        d = cfg["derived"]
        assert d["V"] == pytest.approx(wing.V, rel=1e-12)
        assert d["U_m_s"] == pytest.approx(100.0, rel=1e-12)
        assert d["V_F"] == pytest.approx(fr.V_F, rel=1e-9)
        assert d["U_F_m_s"] == pytest.approx(fr.U_F_m_s, rel=1e-9)
        assert set(d) == {
            "b_m", "omega_alpha_rad_s", "U_m_s", "U_inf_m_s", "V", "V_F", "U_F_m_s",
            "omega_F_rad_s", "dt_s",
        }  # fmt: skip
        assert d["dt_s"] == 0.001

        clocks = [ns(m.clock) for m in pr.msgs("/clock")]
        period_ns = round(0.1 * 1e9)  # default.yaml's clock_period_s: /clock every 100 samples
        assert len(clocks) > 0.8 * sim_span * 1e9 / period_ns, (len(clocks), sim_span)
        assert all(c % period_ns == 0 for c in clocks)
        assert all(b > a for a, b in zip(clocks, clocks[1:], strict=False))

        diag = [s for m in pr.msgs("/diagnostics") for s in m.status]
        st = [s for s in diag if s.name == "simulator: integration"][-1]
        assert st.level == DiagnosticStatus.OK
        vals = {kv.key: kv.value for kv in st.values}
        assert vals["state"] == "running" and int(vals["samples"]) > 2000
        for key in ("sim_time_s", "late_ticks_caught_up", "events_applied", "events_refused"):
            assert key in vals

        for topic, rel, dur in (
            ("/wing/joint_states", ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE),
            ("/wing/config", ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL),
            ("/clock", ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE),
        ):
            (info,) = pr.node.get_publishers_info_by_topic(topic)
            assert info.node_name == "simulator"
            assert (info.qos_profile.reliability, info.qos_profile.durability) == (rel, dur)
    finally:
        pr.close()


def test_blast_matches_batch_and_bad_input_is_refused(run_sim, config_dir):
    """paper_section.yaml at rate 2: a blast starts exactly at t_start and equals the batch API."""
    pr = Probe(["/wing/phase", "/wing/joint_states", "/wing/event_feedback", "/wing/config"])
    try:
        run_sim("paper_section.yaml", "-p", "rate_factor:=2.0")
        wait_for(lambda: len(pr.got["/wing/phase"]) > 50, 20, "telemetry")
        wait_for(pr.params.services_are_ready, 10, "parameter services")
        t_start = pr.sim_now() / 1e9 + 0.2003  # between two samples
        pr.send_event(id="blast-1", kind="blast", t_start=t_start, amplitude=0.1, tau_p=15.0)
        fb = pr.feedback("blast-1")
        assert fb["accepted"] is True and fb["t_start"] == t_start
        end_ns = round((t_start + 1.5) * 1e9)
        wait_for(lambda: pr.sim_now() > end_ns, 20, "1.5 s of response")

        phase = {ns(m.header.stamp): m.point for m in pr.msgs("/wing/phase")}
        alpha = {ns(m.header.stamp): m.position[1] for m in pr.msgs("/wing/joint_states")}
        stamps = sorted(phase)
        check_grid(stamps)
        before = [k for k in stamps if k / 1e9 <= t_start]
        after = [k for k in stamps if k / 1e9 > t_start]
        assert all(phase[k].x == 0.0 for k in before) and len(before) > 50
        assert phase[after[0]].x != 0.0 and after[0] - before[-1] == DT_NS  # first sample after

        wing = load_wing(os.path.join(config_dir, "paper_section.yaml"))
        h = wing.U * 0.001 / wing.b
        idx = np.array(after) // DT_NS
        hist = simulate(
            build(wing), Blast(amplitude=0.1, tau_p=15.0, tau0=fb["tau_start"]), idx[-1] * h, h
        )
        for name, got in (
            ("xi", [phase[k].x for k in after]),
            ("N", [phase[k].z for k in after]),
            ("alpha", [alpha[k] for k in after if k in alpha]),
        ):
            ref = hist[name][idx[: len(got)]]
            assert np.max(np.abs(np.array(got) - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))
        assert np.max(np.abs(hist["xi"][idx])) > 0.1  # a real response, not a trivial match

        # malformed, duplicate, past, too far ahead: refused with reasons
        mark = len(pr.got["/wing/event_feedback"])
        pr.pub_events.publish(String(data="{not json"))
        pr.send_event(id="x-unknown", kind="blast", amplitude=1.0, tau_p=1.0, colour="red")
        pr.send_event(id="blast-1", kind="blast", amplitude=1.0, tau_p=15.0)
        now = pr.sim_now() / 1e9
        pr.send_event(id="x-past", kind="blast", t_start=now - 0.5, amplitude=1.0, tau_p=1.0)
        pr.send_event(id="x-far", kind="blast", t_start=now + 4000, amplitude=1.0, tau_p=1.0)
        for eid, words in (
            (None, "JSON"),
            ("x-unknown", "unknown field 'colour'"),
            ("blast-1", "duplicate"),
            ("x-past", "past"),
            ("x-far", "max_event_lead_s"),
        ):
            fb = pr.feedback(eid, since=mark)
            assert fb["accepted"] is False and words in fb["reason"], fb
        # rate limit: a burst of 30 (all in the past) against 20/s
        for i in range(30):
            pr.send_event(id=f"burst-{i}", kind="blast", t_start=0.0, amplitude=1.0, tau_p=1.0)
        reasons = [pr.feedback(f"burst-{i}")["reason"] for i in range(30)]
        assert sum("rate limit" in r for r in reasons) >= 5, reasons

        # bad parameter sets through the real SetParameters service: refused, old value kept
        for value, words in (
            (150.0, "speed"),  # out of the declared range
            (float("nan"), "speed"),
            ("fast", "type"),
            (0.0, "out of range"),  # below the declared [0.001, 100]: finite numerics
        ):
            (res,) = pr.result(pr.params.set_parameters([Parameter("speed", value=value)])).results
            assert res.successful is False and words in res.reason, (value, res.reason)
        (res,) = pr.result(pr.params.set_parameters([Parameter("mass_ratio", value=20.0)])).results
        assert res.successful is False and "read-only" in res.reason
        (res,) = pr.result(
            pr.params.set_parameters([Parameter("amplitude_limit_xi", value=-1.0)])
        ).results
        assert res.successful is False
        got = pr.result(pr.params.get_parameters(["speed", "mass_ratio", "amplitude_limit_xi"]))
        assert [v.double_value for v in got.values] == [1.0, 10.0, 2.0]
        (desc,) = pr.result(pr.params.describe_parameters(["speed"])).descriptors
        assert desc.floating_point_range[0].to_value == 100.0 and not desc.read_only
        n_before = len(pr.got["/wing/phase"])
        wait_for(lambda: len(pr.got["/wing/phase"]) > n_before + 100, 10, "publishing after")

        # a good change applies and re-sends the config
        (res,) = pr.result(pr.params.set_parameters([Parameter("speed", value=1.2)])).results
        assert res.successful, res.reason
        cfg = wait_for(
            lambda: [c for c in map(json.loads, (m.data for m in pr.msgs("/wing/config")))
                     if c["params"]["speed"] == 1.2],
            10, "config at V = 1.2",
        )[-1]  # fmt: skip
        assert cfg["derived"]["V"] == 1.2
        assert cfg["derived"]["V_F"] == pytest.approx(flutter(wing, "statespace").V_F, rel=1e-9)
        stamps = sorted(ns(m.header.stamp) for m in pr.msgs("/wing/phase"))
        check_grid(stamps)  # still gap-free across all of the above
        assert all(math.isfinite(m.point.x) for m in pr.msgs("/wing/phase"))
    finally:
        pr.close()


def test_flutter_boundary_limit_stop_and_reset(run_sim, config_dir):
    """Goland at 0.95 V_F decays; at 1.05 V_F it grows to the amplitude limit, stops, resets."""
    wing = load_wing(os.path.join(config_dir, "goland.yaml"))
    U_F = flutter(wing, "statespace").U_F_m_s
    pr = Probe(["/wing/phase", "/wing/event_feedback", "/wing/config", "/diagnostics", "/clock"])
    try:
        run_sim("goland.yaml", "-p", "rate_factor:=4.0", "-p", f"speed_m_s:={0.95 * U_F!r}")
        wait_for(lambda: len(pr.got["/wing/phase"]) > 50, 20, "telemetry")
        wait_for(pr.params.services_are_ready, 10, "parameter services")

        def blast(eid, amplitude):
            pr.send_event(id=eid, kind="blast", amplitude=amplitude, tau_p=15.0)
            fb = pr.feedback(eid)
            assert fb["accepted"], fb
            return fb["t_start"]

        def window(t0, t1):
            xs = [m.point.x for m in pr.msgs("/wing/phase") if t0 <= ns(m.header.stamp) / 1e9 < t1]
            assert xs
            return max(abs(x) for x in xs)

        t_s = blast("sub", 0.01)
        wait_for(lambda: pr.sim_now() / 1e9 > t_s + 3.0, 20, "3 s of response")
        early, late = window(t_s + 0.5, t_s + 1.5), window(t_s + 2.0, t_s + 3.0)
        assert late < 0.2 * early and early > 1e-4, (early, late)
        wait_for(lambda: pr.reset.service_is_ready(), 10, "reset service")
        res = pr.result(pr.reset.call_async(Trigger.Request()))  # back to rest while running
        assert res.success and "cleared" not in res.message

        (res,) = pr.result(
            pr.params.set_parameters([Parameter("speed_m_s", value=1.05 * U_F)])
        ).results
        assert res.successful, res.reason
        wait_for(
            lambda: any(json.loads(m.data)["params"]["speed_m_s"] == 1.05 * U_F
                        for m in pr.msgs("/wing/config")),
            10, "config at 1.05 U_F",
        )  # fmt: skip
        t_s = blast("super", 1e-3)

        def error():
            for m in pr.msgs("/diagnostics"):
                for s in m.status:
                    if s.name == "simulator: integration" and s.level == DiagnosticStatus.ERROR:
                        return s
            return None

        st = wait_for(error, 30, "ERROR on /diagnostics")
        assert (
            "amplitude limit" in st.message
            and {kv.key: kv.value for kv in st.values}["state"] == "stopped"
        )
        last = pr.msgs("/wing/phase")[-1]
        time.sleep(0.5)
        assert pr.msgs("/wing/phase")[-1] is last  # no more telemetry
        m = re.search(
            r"\|xi\| = (\S+) \(limit 2\), \|alpha\| = (\S+) rad \(limit 0.5\)", st.message
        )
        assert m and (float(m[1]) >= 2.0 or float(m[2]) >= 0.5), st.message  # a limit was reached
        # the sample that crossed it was not published (issue 13): every sample sent is inside
        assert abs(last.point.x) < 2.0 < float(m[1]) or float(m[2]) >= 0.5
        assert max(abs(m.point.x) for m in pr.msgs("/wing/phase")) < 2.0
        assert window(t_s + 0.05, t_s + 0.5) < 0.1 * window(t_s + 0.5, math.inf)  # it grew
        xs = np.array([[m.point.x, m.point.y, m.point.z] for m in pr.msgs("/wing/phase")])
        assert np.isfinite(xs).all()
        frozen = ns(pr.msgs("/clock")[-1].clock)
        assert frozen == ns(last.header.stamp)  # sim time stopped with the integration

        pr.send_event(id="while-stopped", kind="blast", amplitude=0.01, tau_p=15.0)
        assert "stopped" in pr.feedback("while-stopped")["reason"]

        res = pr.result(pr.reset.call_async(Trigger.Request()))
        assert res.success and "amplitude limit" in res.message
        wait_for(lambda: pr.msgs("/wing/phase")[-1] is not last, 10, "telemetry after reset")
        after = [m for m in pr.msgs("/wing/phase") if ns(m.header.stamp) > ns(last.header.stamp)]
        assert ns(after[0].header.stamp) == ns(last.header.stamp) + DT_NS
        assert after[0].point.x == 0.0 and after[0].point.z == 1.0  # at rest
        wait_for(
            lambda: (m := pr.msgs("/diagnostics"))
            and m[-1].status[0].level == DiagnosticStatus.OK,
            5, "OK on /diagnostics after reset",
        )  # fmt: skip
    finally:
        pr.close()


def test_non_finite_state_stops_without_publishing(config_dir):
    """In process (the real node class, not started): a NaN state is never published."""
    from aeroelastic_ros.nodes.simulator import Simulator

    args = ["simulator", "--ros-args", "--params-file", os.path.join(config_dir, "goland.yaml")]
    ctx = rclpy.Context()
    rclpy.init(args=args, context=ctx)
    try:
        sim = Simulator(context=ctx)
        probe = rclpy.create_node("nan_probe", context=ctx)
        got = []
        probe.create_subscription(PointStamped, "/wing/phase", got.append, qos.TELEMETRY)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        wait_for(lambda: sim.telemetry_pubs[1].get_subscription_count() > 0, 10, "matching")
        assert sim.step() and sim.core.k == 1
        sim.core.stepper.x[0] = float("nan")
        assert sim.step() is False and sim.core.k == 1 and "non-finite" in sim.core.stopped
        assert sim.step() is False  # stays stopped until reset
        end = time.monotonic() + 1.0
        while time.monotonic() < end and len(got) < 1:
            ex.spin_once(timeout_sec=0.05)
        ex.spin_once(timeout_sec=0.2)
        assert [ns(m.header.stamp) for m in got] == [DT_NS]  # only the finite sample
        assert all(math.isfinite(m.point.x) for m in got)
        ex.shutdown()
        probe.destroy_node()
        sim.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def _sim_status(pr) -> dict:
    sts = [s for m in pr.msgs("/diagnostics") for s in m.status if s.name.startswith("simulator")]
    return {kv.key: kv.value for kv in sts[-1].values} if sts else {}


def test_sim_time_holds_at_t0_until_the_followers_hear_clock(run_sim):
    """wait_for_clock_nodes: sim time stays at t0 (diagnostics say holding) until that many
    other nodes subscribe to /clock, then starts; a follower that never comes ends the hold at
    the timeout, with a warning."""
    pr = Probe(["/diagnostics", "/wing/phase"])  # no /clock subscription: not a follower
    follower = None
    try:
        run_sim("default.yaml", "-p", "wait_for_clock_nodes:=1", "-p",
                "wait_for_clock_timeout_s:=120.0")  # fmt: skip
        wait_for(lambda: _sim_status(pr).get("state") == "holding", 20, "the hold")
        time.sleep(2.0)
        vals = _sim_status(pr)
        assert vals["state"] == "holding" and float(vals["sim_time_s"]) == 0.0, vals
        assert {ns(m.header.stamp) for m in pr.msgs("/wing/phase")} <= {0}  # t0, if matched
        follower = Probe(["/clock"])
        wait_for(lambda: float(_sim_status(pr).get("sim_time_s", 0)) > 1.0, 30, "sim time")
        assert _sim_status(pr)["state"] == "running"
        # t0 is re-sent for 0.5 s after the match; the follower's side of the DDS match may
        # lag under load, but it hears the clock long before the 2+ s it would have missed
        assert ns(follower.msgs("/clock")[0].clock) <= 1_000_000_000
        check_grid([ns(m.header.stamp) for m in pr.msgs("/wing/phase")])
    finally:
        pr.close()
        if follower is not None:
            follower.close()


def test_hold_ends_at_the_timeout_with_a_warning(run_sim, tmp_path):
    pr = Probe(["/diagnostics"])
    try:
        p = run_sim("default.yaml", "-p", "wait_for_clock_nodes:=3", "-p",
                    "wait_for_clock_timeout_s:=1.0")  # fmt: skip
        wait_for(lambda: float(_sim_status(pr).get("sim_time_s", 0)) > 1.0, 30, "sim time")
        assert _sim_status(pr)["state"] == "running"
        assert p.poll() is None
    finally:
        pr.close()
    log = (tmp_path / "sim0.log").read_text()
    assert "sim time starts with 0 of 3 node(s) on /clock after 1 s" in log, log
