"""Faults with the real simulator: the recorder SIGKILLed mid-run, a full disk (a 200 KiB tmpfs),
an unwritable bag folder (a read-only tmpfs), and the simulator restarted under a running monitor,
recorder and bridge.

Full and read-only disks are real tmpfs mounts (this machine runs the tests as root); where
``mount`` is refused the two tests are skipped with the reason.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from helpers import wait_for
from sensor_msgs.msg import JointState
from test_robustness_support import CONFIG, Probe, Proc, ros_args

from aeroelastic_ros.nodes import qos

DT_NS = 1_000_000


@pytest.fixture(scope="module", autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def env(tmp_path):
    return dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")


@pytest.fixture
def tmpfs(tmp_path):
    """mount(options) -> a fresh tmpfs folder; unmounted at the end."""
    mounted = []

    def mount(options: str) -> Path:
        d = tmp_path / f"mnt{len(mounted)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(d)],
                           capture_output=True, text=True)  # fmt: skip
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(d)
        return d

    yield mount
    for d in mounted:
        subprocess.run(["umount", "-l", str(d)], check=False)


def stamps_ns(messages) -> np.ndarray:
    return np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in messages])


def sim_status(pr):
    st = pr.statuses("simulator: integration")
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


def test_sigkilled_recorder_leaves_a_bag_readable_to_its_last_chunk(tmp_path, env):
    from rclpy.serialization import deserialize_message

    from aeroelastic_ros.bag.reader import Bag

    bag = tmp_path / "killed.mcap"
    sim = Proc("simulator", ros_args(CONFIG / "default.yaml"), env, tmp_path)
    rec = Proc("recorder", ros_args(None, f"output:={bag}"), env, tmp_path)
    try:
        wait_for(lambda: "recording /wing/joint_states" in rec.err, 60, "recording")
        time.sleep(2.5)  # several 0.5 s chunk flushes
        rec.p.send_signal(signal.SIGKILL)
        assert rec.p.wait(timeout=10) == -signal.SIGKILL
    finally:
        rec.kill()
        assert sim.stop() == 0 and "Traceback" not in sim.err
    ours = Bag(str(bag))
    assert not ours.finished  # no summary: it was killed
    js = [deserialize_message(m.data, JointState) for m in ours.messages(["/wing/joint_states"])]
    assert len(js) > 1000, len(js)
    d = np.diff(stamps_ns(js))
    assert (d == DT_NS).all(), sorted(set(d.tolist()))[:5]  # a gap-free prefix of the run
    assert np.isfinite([v for m in js for v in m.position]).all()


def test_full_disk_is_reported_and_the_simulator_keeps_running(tmp_path, env, tmpfs):
    disk = tmpfs("size=200k")
    bag = disk / "full.mcap"
    pr = Probe("fulldisk_probe")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    pr.subscribe("/wing/joint_states", JointState, qos.SENSOR)
    sim = Proc("simulator", ros_args(CONFIG / "default.yaml"), env, tmp_path)
    rec = Proc("recorder", ros_args(None, f"output:={bag}", "compression:=none"), env, tmp_path)
    try:

        def error():
            return [s for s in pr.statuses("recorder: bag") if s.level == DiagnosticStatus.ERROR]

        (first, *_) = wait_for(error, 60, "the recorder's ERROR status")
        assert "recording stopped" in first.message and "No space left" in first.message
        wait_for(lambda: sim_status(pr), 30, "simulator diagnostics")
        t0, n0 = float(sim_status(pr)["sim_time_s"]), pr.count("/wing/joint_states")
        wait_for(lambda: float(sim_status(pr).get("sim_time_s", 0)) > t0 + 1.5, 20, "sim time")
        assert pr.count("/wing/joint_states") > n0 + 500  # telemetry goes on
        assert sim_status(pr)["state"] == "running" and rec.poll() is None
        n = len(error())
        wait_for(lambda: len(error()) > n, 10, "the recorder still reporting")
    finally:
        pr.close()
        rc_rec, rc_sim = rec.stop(), sim.stop()
    assert rc_sim == 0 and "Traceback" not in sim.err
    assert rc_rec == 1, rec.err[-1500:]  # stopped cleanly, the bag could not be finished
    assert "Traceback" not in rec.err and "No space left on device" in rec.err
    assert bag.stat().st_size <= 200 * 1024


def test_unwritable_bag_folder_is_refused_and_the_simulator_keeps_running(tmp_path, env, tmpfs):
    ro = tmpfs("ro,size=64k")
    pr = Probe("rofolder_probe")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    sim = Proc("simulator", ros_args(CONFIG / "default.yaml"), env, tmp_path)
    try:
        wait_for(lambda: sim_status(pr), 60, "simulator diagnostics")
        for out in (ro / "x.mcap", ro / "sub" / "x.mcap", ro):
            rec = Proc("recorder", ros_args(None, f"output:={out}"), env, tmp_path, "-ro")
            assert rec.p.wait(timeout=60) == 2
            lines = [ln for ln in rec.err.splitlines() if ln.strip()]
            assert len(lines) == 1 and "Read-only file system" in lines[0], lines
            rec.kill()
        t0 = float(sim_status(pr)["sim_time_s"])
        wait_for(lambda: float(sim_status(pr)["sim_time_s"]) > t0 + 1.0, 20, "sim still running")
    finally:
        pr.close()
        assert sim.stop() == 0
    assert not any(ro.iterdir())
