"""Numerics at the edges: past flutter, sweep ±85°, the highest speed, stiff parameters
(frequency_ratio 20, mass_ratio 1e4 and 0.5). Never a NaN or inf on any topic or in a bag; the
amplitude limit stops the run with a diagnostic.

* model level, every case and both reductions: stepping a blast response, every output stays
  finite until the simulator's default amplitude limit (|ξ| 2, |α| 0.5 rad) would stop it;
* node level, a sample of the cases: the installed simulator, recorded by the installed recorder;
  every floating-point field of every message in the bag is finite, no published |ξ| or |α|
  reaches the limit (at 9999 m/s too), and the stop is reported.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from helpers import wait_for
from test_robustness_support import CONFIG, Probe, Proc, ros_args

from aeroelastic_ros.model import build, make_wing
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.loads import Blast
from aeroelastic_ros.model.statespace import OUTPUTS
from aeroelastic_ros.model.stepping import Stepper
from aeroelastic_ros.nodes import qos

SECTION = {
    "mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
    "static_unbalance": 0.125, "elastic_axis": -0.2, "speed": 1.0, "sweep_deg": 15.0,
    "aspect_ratio": 6.0,
}  # fmt: skip
CASES = {
    "past flutter (1.5 V_F)": {"speed": 1.5 * 1.68},
    "sweep +85 deg": {"sweep_deg": 85.0},
    "sweep -85 deg": {"sweep_deg": -85.0},
    "highest speed V = 100": {"speed": 100.0},
    "frequency_ratio 20": {"frequency_ratio": 20.0},
    "mass_ratio 1e4": {"mass_ratio": 1e4},
    "mass_ratio 0.5": {"mass_ratio": 0.5, "radius_of_gyration": 0.5, "static_unbalance": 0.1},
    "sweep 85, V = 100, omega_bar 20": {"sweep_deg": 85.0, "speed": 100.0,
                                        "frequency_ratio": 20.0},
}  # fmt: skip
LIMIT_XI, LIMIT_ALPHA = 2.0, 0.5
DT = 0.001  # s, the simulator's default step


def response(values: dict, steps: int = 6000):
    """Step a blast response like the simulator does; (outputs until the limit, stopped at)."""
    wing = make_wing(values)
    h = wing.U * DT / wing.b
    st = Stepper(build(wing), h)
    st.loads.add(Blast(amplitude=1.0, tau_p=15.0, tau0=0.0))
    rows = []
    for k in range(steps):
        st.advance()
        y = st.outputs()
        rows.append(y)
        if not np.isfinite(y).all():
            return np.array(rows), ("non-finite", k)
        if abs(y[OUTPUTS.index("xi")]) >= LIMIT_XI or abs(y[OUTPUTS.index("alpha")]) >= LIMIT_ALPHA:
            return np.array(rows), ("limit", k)
    return np.array(rows), None


@pytest.mark.parametrize("reduction", ["section", "modal"])
@pytest.mark.parametrize("case", list(CASES))
def test_model_stays_finite_until_the_amplitude_limit(case, reduction):
    rows, stop = response({**SECTION, **CASES[case], "reduction": reduction})
    assert stop is None or stop[0] == "limit", f"{case}: non-finite output at step {stop[1]}"
    assert np.isfinite(rows).all()
    if case.startswith("past flutter") or "V = 100" in case or case.startswith("highest"):
        assert stop is not None, f"{case}: no growth to the limit in {len(rows)} steps"


def test_past_flutter_case_is_past_flutter():
    fr = flutter(make_wing(SECTION), "statespace")
    assert 1.5 * 1.68 > 1.2 * fr.V_F  # the "past flutter" case is really past it


# ---- node level: the simulator recorded -------------------------------------------------
NODE_CASES = {
    "goland past flutter (1.3 U_F)": ("goland.yaml", None),
    "sweep 85, V = 100, omega_bar 20": ("paper_section.yaml",
                                        CASES["sweep 85, V = 100, omega_bar 20"]),
    "sweep -85, mass_ratio 1e4": ("paper_section.yaml", {"sweep_deg": -85.0, "mass_ratio": 1e4}),
    "mass_ratio 0.5": ("paper_section.yaml", CASES["mass_ratio 0.5"]),
    # issue 13, item 8: the last published sample had |xi| = 6.1 against the limit 2
    # (Goland's 9999 m/s is V = 126, above the range: a section with b ω_α = 100 m/s instead)
    "U = 9999 m/s (V = 99.99, b ω_α = 100 m/s)": ("paper_section.yaml",
                                                   {"speed": 99.99, "omega_alpha_rad_s": 100.0}),
}  # fmt: skip


def sim_values(pr) -> dict:
    st = pr.statuses("simulator: integration")
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


def recorder_values(pr) -> dict:
    st = pr.statuses("recorder: bag")
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


def finite_fields(msg, path="") -> list[str]:
    """Paths of the non-finite floats in a decoded message (any nesting)."""
    bad = []
    if isinstance(msg, float):
        return [] if math.isfinite(msg) else [path]
    if msg is None or isinstance(msg, int | str | bytes | bytearray):
        return []
    if isinstance(msg, np.ndarray):
        return [] if np.isfinite(msg.astype(float)).all() else [path]
    if isinstance(msg, list | tuple):
        for i, v in enumerate(msg):
            bad += finite_fields(v, f"{path}[{i}]")
        return bad
    slots = getattr(msg, "__slots__", None) or [k for k in vars(msg) if not k.startswith("_")]
    for name in slots:
        bad += finite_fields(getattr(msg, name), f"{path}.{name}")
    return bad


@pytest.fixture(scope="module")
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize("case", list(NODE_CASES))
def test_no_nan_on_any_topic_or_in_the_bag(case, ros, tmp_path, ros_env):
    from mcap_ros2.reader import read_ros2_messages

    config, over = NODE_CASES[case]
    params = ["rate_factor:=4.0"]
    if over is None:  # the Goland wing at 1.3 times its flutter speed
        from aeroelastic_ros.model.config import load_wing

        U_F = flutter(load_wing(str(CONFIG / config)), "statespace").U_F_m_s
        params.append(f"simulator:speed_m_s:={1.3 * U_F!r}")
    else:
        params += [f"simulator:{k}:={v!r}" for k, v in over.items()]
    bag = tmp_path / "run.mcap"
    pr = Probe("numerics_probe")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    rec = Proc("recorder", ros_args(None, f"output:={bag}", "topic_regex:='/wing/.*|/diagnostics'"),
               ros_env, tmp_path)  # fmt: skip
    sim = None
    try:
        wait_for(lambda: pr.statuses("recorder: bag") or rec.poll() is not None, 60, "recorder")
        sim = Proc("simulator", ros_args(CONFIG / config, *params), ros_env, tmp_path)
        wait_for(lambda: pr.statuses("simulator: integration") or sim.poll() is not None, 60,
                 "simulator")  # fmt: skip
        assert sim.poll() is None, sim.err[-2000:]
        telemetry = ("joint_states", "phase", "load_factor", "aero_load")
        wait_for(lambda: all(f"recording /wing/{t} " in rec.err for t in telemetry), 30,
                 "the recorder subscribed to the telemetry")  # fmt: skip
        # and its subscriptions matched (a kick grows to the limit in ~1 s): it has received each
        wait_for(lambda: all(int(recorder_values(pr).get(f"{t}_received", 0)) > 0
                             for t in telemetry), 30, "the telemetry at the recorder")  # fmt: skip
        n_before = len(pr.statuses("simulator: integration"))
        pr.event(id="kick", kind="blast", amplitude=0.01, tau_p=15.0)

        def stopped_or_long():  # (sim time counted from the kick: start-up may take long)
            st = pr.statuses("simulator: integration")[n_before:]
            v = {kv.key: kv.value for kv in st[-1].values} if st else {}
            long = v.get("events_accepted") == "1" and float(v["sim_time_s"]) > t_kick + limit_s
            return v.get("state") == "stopped" or long

        limit_s = 30.0 if "past flutter" in case else 4.0  # sim s (rate 4)
        t_kick = float(sim_values(pr).get("sim_time_s", 0.0))
        wait_for(stopped_or_long, 60, f"a stop or {limit_s} s of sim time")
        status = pr.statuses("simulator: integration")[-1]
        # no wait for what is in flight: the recorder stops after the simulator, and its close()
        # takes what DDS still delivers (until 50 ms without a message)
    finally:
        pr.close()
        codes = {p.name: p.stop() for p in (sim, rec) if p is not None}
    assert codes == {"simulator": 0, "recorder": 0}, (codes, sim.err[-1500:], rec.err[-1500:])
    vals = {kv.key: kv.value for kv in status.values}
    if "past flutter" in case or "V = 100" in case or "9999" in case:
        assert vals["state"] == "stopped", vals  # grows to the limit
    if vals["state"] == "stopped":
        assert "amplitude limit" in status.message, status.message  # not a non-finite state
    counts, bad, xi, alpha = {}, [], [0.0], [0.0]
    with open(bag, "rb") as f:
        for m in read_ros2_messages(f):
            counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
            bad += [f"{m.channel.topic}{p}" for p in finite_fields(m.ros_msg)]
            if m.channel.topic == "/wing/phase":
                xi.append(abs(m.ros_msg.point.x))
            elif m.channel.topic == "/wing/joint_states":
                alpha.append(abs(m.ros_msg.position[list(m.ros_msg.name).index("pitch")]))
    assert counts.get("/wing/joint_states", 0) > 10 and "/wing/config" in counts, counts
    assert not bad, bad[:10]
    assert max(xi) < LIMIT_XI and max(alpha) < LIMIT_ALPHA, (max(xi), max(alpha))  # published
    assert os.path.getsize(bag) > 0
