"""Limit cycles of the cubic-stiffness Goland wing (config/goland_cubic.yaml), off the wire.

The model's settled amplitude (model/lco.py ``settled_lco``) against an independent integrator,
and the offline monitor (``aeroelastic-ros fly --monitor``) judging the limit cycle and naming
its amplitude within 2 % of the settled one at two speeds past flutter (issue 20).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.lco import _fundamental, settled_lco
from aeroelastic_ros.model.statespace import build
from aeroelastic_ros.model.verdicts import LIMIT_CYCLE, MONITOR_STATUS

ROOT = Path(__file__).resolve().parent.parent
CUBIC = ROOT / "config" / "goland_cubic.yaml"
BIN = Path(sys.executable).parent
FRACTIONS = (1.03, 1.06)  # the speeds past flutter of flight-test --ladder lco


@pytest.fixture(scope="module")
def wing():
    w = load_wing(str(CUBIC))
    assert w.nonlinear
    return w, flutter(w).V_F


@pytest.fixture(scope="module")
def settled(wing):
    w, V_F = wing
    return {f: settled_lco(w.at_speed(f * V_F), tau_p=5.0) for f in FRACTIONS}


def test_the_cycle_settles_and_grows_with_speed(settled):
    a, b = (settled[f] for f in FRACTIONS)
    assert a.settled and b.settled and a.change < 2e-4 and b.settled_at_s < 60.0
    assert 0.01 < a.amplitude_xi < b.amplitude_xi < 0.2  # bounded, larger further past flutter
    # supercritical Hopf: amplitude ∝ sqrt(V − V_F) near V_F (measured ratio 1.46 vs sqrt 2)
    assert 1.2 < b.amplitude_xi / a.amplitude_xi < math.sqrt(2.0) * 1.1
    assert a.half_peak_to_peak_xi == pytest.approx(a.amplitude_xi, rel=0.01)  # nearly harmonic
    for c in (a, b):
        assert c.omega_rad_s == pytest.approx(70.0, rel=0.03)  # near the flutter frequency
        assert c.amplitude_h_m == pytest.approx(c.amplitude_xi * 0.9144)


def test_settled_amplitude_agrees_with_an_independent_integrator(wing, settled):
    """DOP853 at rtol 1e-10 on x' = A x + B_nl (−f_c(x)), from near the cycle, over 8 s."""
    w, V_F = wing
    lco = settled[1.06]
    m = build(w.at_speed(1.06 * V_F))
    x0 = np.zeros(m.n)
    x0[0] = lco.amplitude_xi
    tau_per_s = w.at_speed(1.06 * V_F).U / w.b
    T = 8.0 * tau_per_s
    sol = solve_ivp(lambda t, x: m.A @ x + m.B_nl @ m.cubic_force(x), (0.0, T), x0,
                    method="DOP853", rtol=1e-10, atol=1e-13, dense_output=True)  # fmt: skip
    t = np.arange(6.0, 8.0, 1e-3)
    xi = sol.sol(t * tau_per_s)[0]
    amp, w_ivp, _ = _fundamental(t, xi)
    assert amp == pytest.approx(lco.amplitude_xi, rel=2e-3)
    assert w_ivp == pytest.approx(lco.omega_rad_s, rel=1e-3)


def test_a_linear_wing_has_no_limit_cycle():
    with pytest.raises(ValueError, match="no cubic stiffness"):
        settled_lco(load_wing(str(ROOT / "config" / "goland.yaml")))


@pytest.mark.parametrize("fraction", FRACTIONS)
def test_fly_monitor_judges_the_limit_cycle_and_its_amplitude(tmp_path, wing, settled, fraction):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from aeroelastic_ros.bag.reader import Bag

    w, V_F = wing
    cfg = yaml.safe_load(CUBIC.read_text())
    speed = w.at_speed(fraction * V_F).U_inf
    cfg["/**"]["ros__parameters"]["speed_m_s"] = speed
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(cfg))
    p = {"schedule_kind": ["blast"], "schedule_t_start": [0.5], "schedule_amplitude": [0.02],
         "schedule_tau_p": [5.0], "schedule_tau_w": [1.0], "send_ahead_s": 0.25}  # fmt: skip
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"pulse_injector": {"ros__parameters": p}}))
    cmd = [
        str(BIN / "aeroelastic-ros"),
        "fly",
        str(tmp_path / "w.yaml"),
        "--schedule",
        str(tmp_path / "s.yaml"),
        "--duration",
        "8",
        "--bag",
        str(tmp_path / "b"),
        "--monitor",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    statuses = []
    for m in Bag(str(tmp_path / "b")).messages(["/diagnostics"]):
        statuses += [s for s in deserialize_message(m.data, DiagnosticArray).status
                     if s.name == MONITOR_STATUS]  # fmt: skip
    values = [{kv.key: kv.value for kv in s.values} for s in statuses]
    last = values[-1]
    assert last["verdict"] == LIMIT_CYCLE and statuses[-1].level == b"\x01", last  # WARN
    assert "amplitude xi = " in statuses[-1].message
    lco = settled[fraction]
    assert float(last["lco_amplitude"]) == pytest.approx(lco.amplitude_xi, rel=0.02)
    assert float(last["lco_frequency_rad_s"]) == pytest.approx(lco.omega_rad_s, rel=0.01)
    others = [v for v in values if v["verdict"] != LIMIT_CYCLE]
    assert all(v["lco_amplitude"] == "n/a" for v in others)


def test_the_director_judges_a_cycle_only_once_its_amplitude_has_settled():
    from aeroelastic_ros.flight_director import Director
    from aeroelastic_ros.model.verdicts import UNSTABLE

    def st(verdict, amp, t, w="70.0"):
        return (1, verdict, {"verdict": verdict, "lco_amplitude": amp,
                             "lco_frequency_rad_s": w}, t)  # fmt: skip

    ok = [st(UNSTABLE, "n/a", 1.0), st(LIMIT_CYCLE, "0.0450", 2.0),
          st(LIMIT_CYCLE, "0.04432", 3.0), st(LIMIT_CYCLE, "0.04431", 4.0),
          st(LIMIT_CYCLE, "0.04432", 5.0)]  # fmt: skip
    got = Director.lco_settled(ok)
    assert got == {"amplitude": 0.04432, "omega_rad_s": 70.0, "t": 5.0, "statuses": 5}
    assert Director.lco_settled(ok[:4]) is None  # 0.0450 is 1.5 % off: still falling onto it
    assert Director.lco_settled([*ok, st(UNSTABLE, "n/a", 6.0)]) is None  # the latest decides
    assert Director.lco_settled(ok[2:4]) is None  # two statuses are not enough
    assert Director.lco_settled([*ok[:4], st(LIMIT_CYCLE, "n/a", 5.0)]) is None  # no number
