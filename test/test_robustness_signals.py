"""SIGINT and SIGTERM to every node while the whole system runs: each exits 0 with no traceback
in its stderr, the recorder's bag is finished (summary readable) and the bridge's .rrd written.
"""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from helpers import wait_for
from test_robustness_support import CONFIG, NODES, Probe, Proc, ros_args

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


def _catches_sigterm(pid: int) -> bool:
    """Whether ``pid`` has its own SIGTERM handler yet (the entry point's stop handler; Python
    itself catches only SIGINT)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            cgt = next(line for line in f if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(int(cgt.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


def _signal_at(p: Proc, sig, offset_s: float, timeout_s: float = 60.0):
    """Send ``sig`` to ``p`` ``offset_s`` after its stop handlers are in: True, or why not."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if p.poll() is not None:
            return "exited"
        if _catches_sigterm(p.pid):
            time.sleep(offset_s)
            p.p.send_signal(sig)
            return True
        time.sleep(0.0005)
    return "no handler"


# from the first instant of the entry point, through the imports (~1 s), rclpy.init, the node's
# construction and its executor's, into the spin
WHEN = [(signal.SIGINT, t) for t in (0.0, 0.2, 0.5, 0.9, 1.4)]
WHEN += [(signal.SIGTERM, t) for t in (0.1, 0.7, 1.2)]


@pytest.mark.parametrize(
    "sig,offset_s", WHEN, ids=[f"{signal.Signals(s).name}-{t}s" for s, t in WHEN]
)
def test_a_signal_at_any_moment_of_start_up_stops_a_node_cleanly(sig, offset_s, tmp_path):
    """A signal while a node imports, initialises rclpy, builds itself and its executor stops
    it like one during the spin: exit 0, no traceback, no "Exception ignored" from a half-built
    executor (rclpy's own handlers raise inside those constructors; the nodes use a flag)."""
    from concurrent.futures import ThreadPoolExecutor

    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    extra = {
        "simulator": [],
        "pulse_injector": ["use_sim_time:=true"],
        "flutter_monitor": ["use_sim_time:=true"],
        "recorder": [f"output:={tmp_path / 'run.mcap'}"],
        "rerun_bridge": ["mode:=save", f"rrd_path:={tmp_path / 'run.rrd'}"],
    }
    procs = {
        n: Proc(n, ros_args(CONFIG / "default.yaml", *a), env, tmp_path) for n, a in extra.items()
    }
    sent = {}
    try:
        with ThreadPoolExecutor(len(procs)) as pool:
            futures = {n: pool.submit(_signal_at, p, sig, offset_s) for n, p in procs.items()}
            sent = {n: f.result() for n, f in futures.items()}
    finally:
        for n, p in procs.items():  # one signal only: a second one is the forced stop
            try:
                p.p.wait(timeout=20 if sent.get(n) is True else 0)
            except subprocess.TimeoutExpired:
                pass
        codes = {n: p.stop(signal.SIGKILL) for n, p in procs.items()}  # -9 if still running
    assert sent == dict.fromkeys(procs, True), sent
    for n, p in procs.items():
        err = p.err + p.out
        assert codes[n] == 0, (n, codes[n], err[-2000:])
        assert "Traceback" not in err and "Exception ignored" not in err, (n, err[-2000:])
