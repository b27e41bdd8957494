"""The flight-flutter-test instrument end to end over DDS: the installed ``simulator`` and
``flutter_monitor`` as processes, and a test director in this process that steps the Goland
wing's speed (SetParameters on /simulator, reset), fires one blast per step on /wing/events and
reads /wing/flutter_prediction and /diagnostics back. Speeds 50-90 % of the eigenvalue flutter
speed; the prediction must come before the sweep ends and lie within 1 % of U_F."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading

import pytest
import rclpy
from aeroelastic_msgs.msg import FlutterPrediction
from diagnostic_msgs.msg import DiagnosticArray
from helpers import wait_for
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import Trigger

from aeroelastic_ros.flutter_messages import prediction_values
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.verdicts import MONITOR_STATUS
from aeroelastic_ros.nodes import qos

BIN = os.path.dirname(sys.executable)
FRACTIONS = (0.5, 0.6, 0.7, 0.8, 0.9)
STATUS = MONITOR_STATUS
TAU_P, AMPLITUDE, DECAY_S = 5.0, 0.02, 1.5


def exe(name: str) -> str:
    return shutil.which(name) or os.path.join(BIN, name)


class Director:
    """The test director: a real rclpy node talking to the nodes' public interfaces only."""

    def __init__(self):
        self.node = rclpy.create_node(f"sweep_director_{os.getpid()}")
        n = self.node
        self.lock = threading.Lock()
        self.config, self.clock, self.diag = None, None, None
        self.predictions: list[tuple[int, tuple[float, float, float]]] = []  # (step, x y z)
        self.feedback: dict[str, dict] = {}
        self.step = -1
        n.create_subscription(String, "/wing/config", self._on_config, qos.LATCHED)
        n.create_subscription(Clock, "/clock", self._on_clock, qos.CLOCK)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.sub_fb = n.create_subscription(String, "/wing/event_feedback", self._on_fb, qos.EVENTS)
        n.create_subscription(
            FlutterPrediction, "/wing/flutter_prediction", self._on_pred, qos.LATCHED
        )
        self.pub_events = n.create_publisher(String, "/wing/events", qos.EVENTS)
        self.params = AsyncParameterClient(n, "simulator")
        self.reset = n.create_client(Trigger, "/simulator/reset")
        self.ex = EventsExecutor()
        self.ex.add_node(n)
        self.halt = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.halt.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def _on_config(self, msg):
        with self.lock:
            self.config = json.loads(msg.data)

    def _on_clock(self, msg):
        with self.lock:
            self.clock = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == STATUS:
                with self.lock:
                    self.diag = {kv.key: kv.value for kv in st.values}

    def _on_fb(self, msg):
        d = json.loads(msg.data)
        with self.lock:
            self.feedback[d["id"]] = d

    def _on_pred(self, msg):
        with self.lock:
            self.predictions.append((self.step, prediction_values(msg)))

    def counts(self) -> tuple[int, int]:
        """(identified, failed) steps according to the monitor's latest diagnostics."""
        d = self.get("diag") or {}
        return int(d.get("identified_steps", 0)), int(d.get("failed_steps", 0))

    def get(self, name):
        with self.lock:
            return getattr(self, name)

    def set_speed(self, speed: float) -> None:
        fut = self.params.set_parameters([Parameter("speed_m_s", value=float(speed))])
        wait_for(fut.done, 10.0, "set_parameters")
        assert fut.result().results[0].successful, fut.result().results[0].reason
        fut = self.reset.call_async(Trigger.Request())
        wait_for(fut.done, 10.0, "reset")
        wait_for(
            lambda: (
                abs((self.get("config") or {}).get("params", {}).get("speed_m_s", -1) - speed)
                < 1e-9
            ),
            20.0,
            f"the config at {speed} m/s",
        )

    def blast(self, eid: str) -> float:
        """Fire one blast now; returns the sim time its free decay has been identified after."""
        doc = {
            "schema": "aeroelastic_ros/event@1",
            "id": eid,
            "kind": "blast",
            "amplitude": AMPLITUDE,
            "tau_p": TAU_P,
        }
        self.pub_events.publish(String(data=json.dumps(doc)))
        fb = wait_for(lambda: self.get("feedback").get(eid), 10.0, f"feedback on {eid}")
        assert fb["accepted"], fb
        d = self.get("config")["derived"]
        return fb["t_start"] + TAU_P * d["b_m"] / d["U_m_s"] + DECAY_S

    def close(self):
        self.halt.set()
        self.thread.join(timeout=5.0)
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


@pytest.fixture
def nodes(ros_env, config_dir, tmp_path):
    rclpy.init()
    procs = []
    cfg = os.path.join(config_dir, "goland.yaml")
    cmds = {
        # real time: at rate_factor 2 (4 kHz of phase + joint states) the monitor falls behind
        # on this shared 2-core machine and the test points have to be flown again and again
        "simulator": [exe("simulator"), "--ros-args", "--params-file", cfg]
        + ["-p", "rate_factor:=1.0"],
        "flutter_monitor": [exe("flutter_monitor"), "--ros-args", "-p", "sweep_bootstrap:=100"]
        + ["-p", f"decay_window_s:={DECAY_S}", "-p", "phase_depth:=10000", "-p", "sweep_pitch:=1"],
    }
    for name, cmd in cmds.items():
        log = open(tmp_path / f"{name}.log", "w+")
        procs.append(
            (name, subprocess.Popen(cmd, env=ros_env, stdout=log, stderr=subprocess.STDOUT), log)
        )
    director = Director()
    try:
        yield director, procs
    finally:
        director.close()
        rclpy.try_shutdown()
        texts = {}
        for name, p, log in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
            try:
                rc = p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                raise
            log.seek(0)
            texts[name] = log.read()
            assert rc == 0, texts[name]
            assert "Traceback" not in texts[name], texts[name]


def test_the_sweep_over_dds_predicts_the_flutter_speed_before_it_ends(nodes, config_dir):
    director, procs = nodes
    wing = load_wing(os.path.join(config_dir, "goland.yaml"))
    U_F = flutter(wing).U_F_m_s
    wait_for(lambda: director.get("config") and director.get("clock"), 30.0, "the simulator")
    wait_for(lambda: director.get("diag"), 30.0, "the monitor's diagnostics")
    # the monitor has matched the simulator (its latched config and the phase stream): a monitor
    # still discovering it when the sweep starts missed the first test point (seen under load)
    wait_for(lambda: int(director.get("diag").get("samples", 0)) > 200, 30.0,
             "the monitor fed by the simulator")  # fmt: skip
    graph = director.node.get_subscriptions_info_by_topic
    for topic, n in (
        ("/wing/events", 2),
        ("/wing/event_feedback", 2),
        ("/wing/phase", 1),
        ("/wing/joint_states", 1),
    ):  # volatile topics: every reader must be there
        wait_for(lambda t=topic, n=n: len(graph(t)) >= n, 20.0, f"{n} readers of {topic}")
    # discovered is not yet matched: the director's blasts reach the simulator and the monitor,
    # and the simulator's feedback reaches the director (a test point whose samples the monitor
    # still lost is flown again below)
    wait_for(lambda: director.pub_events.get_subscription_count() >= 2, 20.0, "events matched")
    wait_for(lambda: director.sub_fb.get_publisher_count() >= 1, 20.0, "feedback matched")
    assert director.params.wait_for_services(timeout_sec=10.0)
    repeats = 0
    for i, f in enumerate(FRACTIONS):
        director.step = i
        director.set_speed(f * U_F)
        for attempt in range(3):  # a test point whose samples were lost is flown again
            counts = director.counts()
            t_done = director.blast(f"sweep-{i}-{attempt}")
            wait_for(lambda t=t_done: director.get("clock") >= t + 0.05, 30.0, f"step {i} decay")
            wait_for(
                lambda c=counts: sum(director.counts()) > sum(c),
                30.0,
                f"the monitor's verdict on step {i} ({director.get('diag')})",
            )
            if director.counts()[0] > counts[0]:
                break
            repeats += 1
        else:
            raise AssertionError(f"step {i} failed 3 times: {director.get('diag')}")
        assert all(p.poll() is None for _, p, _ in procs)
    preds = director.get("predictions")
    assert preds, "no /wing/flutter_prediction"
    assert min(step for step, _ in preds) < len(FRACTIONS) - 1  # before the sweep ended
    wait_for(
        lambda: director.get("diag").get("sweep_points") == str(len(FRACTIONS)),
        10.0,
        "all five speeds in the sweep",
    )
    wait_for(
        lambda: director.get("predictions")[-1][0] == len(FRACTIONS) - 1,
        10.0,
        "the prediction after the last step",
    )
    x, lo, hi = director.get("predictions")[-1][1]
    print(
        f"\nsweep over DDS: {x:.3f} [{lo:.3f}, {hi:.3f}] m/s, eigenvalue U_F = {U_F:.3f} m/s, "
        f"first prediction after step {min(s for s, _ in preds) + 1}"
    )
    assert abs(x / U_F - 1) < 0.01, (x, U_F)  # ZW from the free decays on the wire
    assert lo <= x <= hi and hi - lo < 0.02 * U_F
    d = director.get("diag")
    assert d["method"] == "zw" and float(d["predicted_V_F"]) == pytest.approx(x, rel=1e-5)
    assert float(d["flutter_margin"]) > 0 and int(d["failed_steps"]) == repeats
    assert float(d["predicted_V_F_damping"]) > 1.03 * U_F  # the extrapolation lands high
