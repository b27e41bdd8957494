"""The simulator restarted mid-run (stopped, started again) under a running flutter monitor,
recorder and rerun bridge: each picks the new one up without being restarted, and the bag holds
both runs.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from helpers import wait_for
from test_robustness_faults import sim_status, stamps_ns
from test_robustness_support import CONFIG, Probe, Proc, ros_args

from aeroelastic_ros.nodes import qos


@pytest.fixture(scope="module", autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def env(tmp_path):
    return dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")


def test_restarted_simulator_is_picked_up_without_restarting_the_others(tmp_path, env):
    from mcap_ros2.reader import read_ros2_messages

    bag, rrd = tmp_path / "restart.mcap", tmp_path / "restart.rrd"
    pr = Probe("restart_probe")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    cfg = CONFIG / "paper_section.yaml"
    others = {
        "recorder": Proc("recorder", ros_args(None, f"output:={bag}"), env, tmp_path),
        "rerun_bridge": Proc(
            "rerun_bridge", ros_args(None, "mode:=save", f"rrd_path:={rrd}"), env, tmp_path
        ),  # fmt: skip
        "flutter_monitor": Proc("flutter_monitor", ros_args(cfg), env, tmp_path),
    }

    def bridge_received():
        st = pr.statuses("rerun_bridge: logging")
        vals = {kv.key: kv.value for kv in st[-1].values} if st else {}
        return int(vals.get("received /wing/phase", 0))

    def written():
        st = pr.statuses("recorder: bag")
        vals = {kv.key: kv.value for kv in st[-1].values} if st else {}
        return int(vals.get("messages_written", 0))

    def monitor_values():
        st = pr.statuses("flutter_monitor: phase space")
        return {kv.key: kv.value for kv in st[-1].values} if st else {}

    sims = []
    try:
        for i in range(2):
            sims.append(Proc("simulator", ros_args(cfg, "rate_factor:=2.0"), env, tmp_path, f"{i}"))
            wait_for(lambda: sim_status(pr).get("state") == "running", 60, f"simulator #{i}")
            b0, w0 = bridge_received(), written()
            m0 = int(monitor_values().get("samples", 0))
            wait_for(lambda b0=b0: bridge_received() > b0 + 500, 30, f"bridge fed by #{i}")
            wait_for(lambda m0=m0: int(monitor_values().get("samples", 0)) > m0 + 500, 30,
                     f"monitor fed by #{i}")  # fmt: skip
            # the recorder too: 4 telemetry topics at 2 kHz sim, so > 4000 is this simulator
            wait_for(lambda w0=w0: written() > w0 + 4000, 30, f"recorder fed by #{i}")
            assert sims[-1].stop() == 0 and "Traceback" not in sims[-1].err
            time.sleep(0.5)
        assert all(p.poll() is None for p in others.values())  # never restarted
    finally:
        pr.close()
        for s in sims:
            s.kill()
        codes = {}
        for n, p in others.items():
            try:
                codes[n] = p.stop(timeout=30)
            except AssertionError:  # ignored SIGINT for 30 s and was killed
                codes[n] = "hung"
    assert codes == dict.fromkeys(codes, 0), {n: others[n].err[-800:] for n in codes}
    configs, js = 0, []
    with open(bag, "rb") as f:
        for m in read_ros2_messages(f, topics=["/wing/config", "/wing/joint_states"]):
            if m.channel.topic == "/wing/config":
                configs += 1
            else:
                js.append(m.ros_msg)
    s = stamps_ns(js)
    restarts = np.flatnonzero(np.diff(s) < 0)
    assert configs >= 2 and len(restarts) == 1, (configs, restarts)  # both runs in one bag
    assert len(s[: restarts[0] + 1]) > 500 and len(s[restarts[0] + 1 :]) > 500


def test_a_simulator_killed_and_started_again_waits_for_its_consumers(tmp_path, env):
    """Issue 13, item 6: the simulator SIGKILLed while the others run and started again with the
    same command (the launcher's, with its hold) holds sim time at t0 until their subscriptions
    are matched, as a fresh one does: both runs are in the bag from t0 on, every sample."""
    from aeroelastic_ros.bag.reader import Bag
    from aeroelastic_ros.core.telemetry import read_stamp
    from aeroelastic_ros.launcher import start_nodes

    bag = tmp_path / "bag"
    extra = ["--ros-args", "-p", f"recorder:output:={bag}", "-p", "rerun_bridge:mode:=save",
             "-p", f"rerun_bridge:rrd_path:={tmp_path / 'run.rrd'}"]  # fmt: skip
    log = open(tmp_path / "launch.log", "w")
    launch = start_nodes(CONFIG / "default.yaml", extra_args=extra, env=env, output=log)
    text = lambda: (tmp_path / "launch.log").read_text(errors="replace")  # noqa: E731
    try:
        wait_for(lambda: "recording /wing/joint_states" in text(), 120, "the first run recorded")
        time.sleep(3.0)
        first = launch.procs["simulator"]
        cmd = first.args
        first.kill()
        first.wait()
        time.sleep(1.0)  # the others run on without a simulator
        launch._start("simulator", cmd, launch_env(env))
        n = text().count("[simulator]")
        wait_for(lambda: text().count("[simulator]") > n, 60, "the second simulator")
        time.sleep(8.0)  # its hold, then a few seconds of sim time
        assert all(p.poll() is None for p in launch.procs.values()), launch.returncodes()
    finally:
        rc = launch.stop()
        log.close()
    assert rc == 0, text()[-3000:]
    stamps = [read_stamp(m.data) for m in Bag(str(bag)).messages(["/wing/joint_states"])]
    s = np.array(stamps, dtype=np.int64)
    cut = np.flatnonzero(np.diff(s) < 0)
    assert len(cut) == 1, cut  # two runs
    for part in (s[: cut[0] + 1], s[cut[0] + 1 :]):
        assert part[0] == 0, part[:5]  # from t0: nothing of the start missing
        assert len(part) > 1000 and (np.diff(part) == 1_000_000).all(), np.diff(part).max()


def launch_env(env: dict) -> dict:
    from aeroelastic_ros.launcher import child_env

    return child_env(env)
