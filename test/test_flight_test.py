"""The main job as a tested product: ``aeroelastic-ros flight-test`` end to end, as a user runs it.

A shortened ladder (four subcritical speeds, then one past flutter) on the embedded default, all
five nodes as processes over DDS. What is asserted is what the user reads in the summary: every
step identified, the monitor's least-damped mode next to the eigenvalue's, a flutter speed
predicted from the subcritical steps, and an instrument that kept time and lost nothing.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from aeroelastic_ros.model.verdicts import QUIET, STABLE, UNSTABLE

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = os.path.join(os.path.dirname(sys.executable), "aeroelastic-ros")
FRACTIONS = "0.75,0.85,0.92,0.97,1.03"
ZETA_TOL = 0.005  # the monitor's damping ratio against the eigenvalue's (issue 14)
OMEGA_TOL = 0.02  # relative
PREDICTION_TOL = 0.01  # relative, against the state-space flutter speed


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("flight")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    cmd = [CLI, "flight-test", os.path.join(ROOT, "config", "default.yaml"), "--run", "t",
           "--bags", str(tmp), "--fractions", FRACTIONS]  # fmt: skip
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=ROOT)
    summary = json.loads((tmp / "t.json").read_text())
    return r, summary, tmp


def test_it_runs_and_leaves_its_files(flight):
    r, summary, tmp = flight
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "Traceback" not in r.stdout + r.stderr
    assert (tmp / "t" / "metadata.yaml").is_file() and (tmp / "t.rrd").stat().st_size > 0
    assert "[launcher] all stopped cleanly" in r.stdout


def test_every_subcritical_step_is_identified_as_the_eigenvalues_say(flight):
    r, summary, _ = flight
    rows = [s for s in summary["steps"] if s["fraction"] < 1.0]
    assert [s["fraction"] for s in rows] == [0.75, 0.85, 0.92, 0.97]
    said = "\n".join(ln for ln in r.stdout.splitlines()
                     if "flutter_monitor]" in ln or "[flight-test]" in ln)  # fmt: skip
    for s in rows:
        assert s["zeta_monitor"] is not None, (s, said)
        assert abs(s["zeta_monitor"] - s["zeta_eigen"]) <= ZETA_TOL, s
        assert abs(s["omega_monitor"] / s["omega_eigen"] - 1.0) <= OMEGA_TOL, s
        assert s["verdict"] in (STABLE, QUIET), s


def test_the_flutter_speed_is_predicted_from_the_subcritical_steps(flight):
    _, summary, _ = flight
    assert summary["prediction"] is not None, summary
    p, lo, hi = summary["prediction"]
    U_F = summary["computed_flutter_speed"]
    assert abs(p / U_F - 1.0) <= PREDICTION_TOL, (p, U_F)
    assert lo <= p <= hi


def test_past_flutter_is_flagged(flight):
    _, summary, _ = flight
    last = summary["steps"][-1]
    assert last["fraction"] == 1.03 and (last["verdict"] == UNSTABLE or last["stopped"])


def test_the_instrument_kept_time_and_lost_nothing(flight):
    _, summary, _ = flight
    h = summary["health"]
    assert int(h["simulator"]["resyncs"]) == 0, h
    for name in ("flutter_monitor", "recorder", "rerun_bridge"):
        assert h[name]["received"] > 5000 and h[name]["lost"] == 0, (name, h)


def test_a_domain_with_another_wing_on_it_is_refused(tmp_path):
    """Another simulator in the chosen domain would mix its samples into the monitor's sweep
    windows: refused in one line before any node starts, exit 2."""
    import rclpy
    from std_msgs.msg import String

    from aeroelastic_ros.nodes import qos

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("other_wing", context=ctx)
    node.create_publisher(String, "/wing/config", qos.LATCHED)
    try:
        env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"))
        cmd = [CLI, "flight-test", os.path.join(ROOT, "config", "default.yaml"), "--run", "t",
               "--bags", str(tmp_path)]  # fmt: skip
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, cwd=ROOT)
    finally:
        node.destroy_node()
        ctx.try_shutdown()
    assert r.returncode == 2, r.stdout[-2000:] + r.stderr[-2000:]
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and "already has a publisher on /wing/config" in errors[0], r.stderr
    assert "[launcher] started" not in r.stdout and not (tmp_path / "t").exists()


def test_a_refused_decay_is_flown_again_and_the_summary_says_why(tmp_path):
    """The monitor's watchdog abandons every identification (2000 bootstrap replicates take
    seconds of CPU, the watchdog allows 0.5 s of CPU): each subcritical test point is refused
    ("repeat the test point"), flown again --max-repeats times, and the summary says so and
    why."""
    import yaml

    cfg = yaml.safe_load(open(os.path.join(ROOT, "config", "default.yaml")).read())
    cfg["/**/flutter_monitor"]["ros__parameters"] = {"sweep_bootstrap": 2000,
                                                     "sweep_timeout_s": 0.5}  # fmt: skip
    path = tmp_path / "slow_monitor.yaml"
    path.write_text(yaml.safe_dump(cfg))
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    cmd = [CLI, "flight-test", str(path), "--run", "r", "--bags", str(tmp_path),
           "--fractions", "0.75", "--max-repeats", "1"]  # fmt: skip
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, cwd=ROOT)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-4000:]
    (row,) = json.loads((tmp_path / "r.json").read_text())["steps"]
    # the watchdog's reason (its CPU allowance, or 10x it of wall time on a machine so busy that
    # the worker got less); where the monitor lost samples of the decay, the refusal for those
    # comes first (both ask for the test point again)
    why = re.compile(r"identification abandoned after (0\.5 s of CPU|[\d.]+ s) \(worker "
                     r"restarted\)|"
                     r"insufficient data: \d+ of \d+ samples lost in the decay window; repeat "
                     r"the test point")  # fmt: skip
    assert len(row["repeats"]) == 1 and why.fullmatch(row["repeats"][0]), row  # flown twice
    assert why.fullmatch(row["refused"]) and row["zeta_monitor"] is None  # no verdict on it
    assert out.count("step 1/1: speed") == 2
    again = f"step 1 (75 % V_F) flown again (1): the monitor refused the decay: {row['repeats'][0]}"
    assert again in out
    assert f"step 1 (75 % V_F) not identified: {row['refused']}" in out
    assert "none published (0 identified steps" in out
