"""Limit cycles live: ``aeroelastic-ros flight-test config/goland_cubic.yaml --ladder lco``
shortened to its two speeds past flutter, all five nodes as processes over DDS (issue 20).

What is asserted is what the user reads: at each speed the monitor flagged a limit cycle (a
WARN status naming its amplitude and frequency), the director judged it (the step's verdict)
and ended the step, and the summary prints the monitor's amplitude of ξ next to the model's
settled amplitude (batch integration of the same wing), within 2 %.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from aeroelastic_ros.model.verdicts import LIMIT_CYCLE

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = os.path.join(os.path.dirname(sys.executable), "aeroelastic-ros")
FRACTIONS = "1.03,1.06"


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lco")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    cmd = [CLI, "flight-test", os.path.join(ROOT, "config", "goland_cubic.yaml"), "--run", "t",
           "--bags", str(tmp), "--ladder", "lco", "--fractions", FRACTIONS]  # fmt: skip
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, cwd=ROOT)
    summary = json.loads((tmp / "t.json").read_text())
    return r, summary


def test_it_runs(flight):
    r, _ = flight
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "Traceback" not in r.stdout + r.stderr


def test_each_limit_cycle_is_judged_with_the_models_amplitude(flight):
    r, summary = flight
    steps = summary["steps"]
    assert [s["fraction"] for s in steps] == [1.03, 1.06], r.stdout[-3000:]
    for s in steps:
        assert s["verdict"] == LIMIT_CYCLE and not s["stopped"], s
        assert s["lco_amplitude_model"] is not None, s  # the batch integration settled
        assert s["lco_amplitude_monitor"] is not None, (s, r.stdout[-3000:])
        assert abs(s["lco_amplitude_error"]) <= 0.02, s
        assert abs(s["lco_omega_monitor"] / s["lco_omega_model"] - 1.0) <= 0.01, s
    a, b = (s["lco_amplitude_model"] for s in steps)
    assert b > a  # the further past flutter, the larger the cycle
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("limit cycle at ")]
    assert len(lines) == 2 and all("model settled amplitude" in ln for ln in lines), lines
    assert r.stdout.count(f"→ {LIMIT_CYCLE}  (amplitude ξ ") == 2, r.stdout[-3000:]


def test_a_linear_wing_is_refused_the_lco_ladder(tmp_path):
    cmd = [CLI, "flight-test", os.path.join(ROOT, "config", "default.yaml"), "--ladder", "lco",
           "--bags", str(tmp_path)]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode != 0 and "no cubic stiffness" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not list(tmp_path.iterdir())
