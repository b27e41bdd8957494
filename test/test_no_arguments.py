"""Every node started with no arguments at all (``ros2 run aeroelastic_ros <node>``), over real
DDS: the simulator flies the embedded default wing, the others run on their defaults, and each
publishes and listens as docs/interfaces.md says. A wing left incomplete is refused in one line.
"""

from __future__ import annotations

import json
import os
import subprocess

import pytest
from helpers import wait_for
from test_robustness_support import NODES, Probe, Proc, call, one_line_error

from aeroelastic_ros.model.params import make_wing


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    """The five nodes, each started bare in one folder (no display), and a probe."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from aeroelastic_ros.nodes import qos

    tmp = tmp_path_factory.mktemp("bare")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    pr = Probe("bare")
    for topic, kind, q in [
        ("/wing/joint_states", JointState, qos.TELEMETRY_IN),
        ("/wing/phase", PointStamped, qos.TELEMETRY_IN),
        ("/wing/load_factor", Vector3Stamped, qos.TELEMETRY_IN),
        ("/wing/aero_load", WrenchStamped, qos.TELEMETRY_IN),
        ("/wing/config", String, qos.LATCHED),
        ("/wing/events", String, qos.EVENTS),
        ("/wing/event_feedback", String, qos.EVENTS),
        ("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS_IN),
        ("/clock", Clock, qos.CLOCK),
    ]:
        pr.subscribe(topic, kind, q)
    procs = {n: Proc(n, [], env, tmp / "logs", cwd=tmp) for n in NODES}
    try:
        yield pr, procs, tmp
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        pr.close()
        rclpy.try_shutdown()


def _status(pr, name):
    got = pr.statuses(name)
    return got[-1] if got else None


def test_each_bare_node_publishes_and_listens_as_documented(bare):
    from std_srvs.srv import Trigger

    pr, procs, tmp = bare
    logs = lambda: {n: p.out + p.err for n, p in procs.items()}  # noqa: E731
    statuses = (
        "simulator: integration",
        "pulse_injector: events",
        "flutter_monitor: phase space",
        "recorder: bag",
        "rerun_bridge: logging",
    )
    exited = lambda: any(p.poll() is not None for p in procs.values())  # noqa: E731
    for name in statuses:
        wait_for(lambda n=name: _status(pr, n) or exited(), 90, name)
        assert all(p.poll() is None for p in procs.values()), logs()
    # simulator: the four telemetry topics, the clock, and the embedded wing on wing/config
    for topic in ("/wing/joint_states", "/wing/phase", "/wing/load_factor", "/wing/aero_load"):
        wait_for(lambda t=topic: pr.count(t) > 100, 30, topic)
    assert list(pr.msgs("/wing/joint_states")[-1].name) == ["plunge", "pitch"]
    clocks = [m.clock.sec + 1e-9 * m.clock.nanosec for m in pr.msgs("/clock")]
    assert len(clocks) > 3 and clocks[-1] > clocks[0]
    cfg = json.loads(pr.msgs("/wing/config")[-1].data)
    assert cfg["params"] == make_wing({}).values  # the Goland wing at 100 m/s
    assert cfg["derived"]["U_inf_m_s"] == pytest.approx(100.0, rel=1e-12)
    # the monitor and the recorder listen to the telemetry; the bridge saves (no display)
    subscribers = {i.node_name for i in pr.node.get_subscriptions_info_by_topic("/wing/phase")}
    assert {"flutter_monitor", "recorder", "rerun_bridge"} <= subscribers, subscribers
    wait_for(lambda: "recording" in _status(pr, "recorder: bag").message, 30, "recording")
    bridge = _status(pr, "rerun_bridge: logging").message
    assert "(save: bags/rerun-" in bridge and bridge.endswith(".rrd)"), bridge
    fallback = [ln for ln in procs["rerun_bridge"].err.splitlines() if "no display" in ln]
    assert len(fallback) == 1 and "saving to bags/rerun-" in fallback[0], procs["rerun_bridge"].err
    # the injector: its fire service sends the on-demand event, which the simulator takes
    fire = pr.node.create_client(Trigger, "/pulse_injector/fire")
    assert fire.wait_for_service(timeout_sec=30)
    res = call(fire.call_async(Trigger.Request()), 30)
    assert res.success, res.message
    wait_for(lambda: pr.feedback(), 30, "event feedback")
    sent = json.loads(pr.msgs("/wing/events")[-1].data)
    fb = pr.feedback()[-1]
    assert fb["id"] == sent["id"] and fb["accepted"], fb
    # the embedded demand blast is the safe one of config/default.yaml (0.02, not 1.0): the wing
    # answers it in its linear range and the simulator flies on (no amplitude-limit stop)
    assert (sent["kind"], sent["amplitude"], sent["tau_p"]) == ("blast", 0.02, 15.0), sent
    assert "t_start" not in sent  # bare nodes are on wall time
    b = make_wing({}).values["chord_m"] / 2.0

    def stamp(m):
        return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    t_fb = stamp(pr.msgs("/wing/joint_states")[-1])  # wall time: applied at the next step
    t_end = t_fb + 1.5
    wait_for(lambda: stamp(pr.msgs("/wing/joint_states")[-1]) > t_end or exited(), 60,
             "1.5 s of telemetry after the blast")  # fmt: skip
    after = [m for m in pr.msgs("/wing/joint_states") if t_fb - 0.5 <= stamp(m) <= t_end]
    xi = max(abs(m.position[0]) / b for m in after)
    alpha = max(abs(m.position[1]) for m in after)
    # peaks 0.054 rad and 0.19 (`aeroelastic-ros simulate config/default.yaml --pulse blast
    # --amplitude 0.02 --tau-p 15 --tau-end 300`; 2.7 rad and 9.6 at amplitude 1.0): within a
    # fifth of the simulator's limits (0.5 rad, 2.0)
    assert len(after) > 1000 and 0.0 < alpha < 0.1 and xi < 0.4, (len(after), xi, alpha)
    assert "amplitude limit" not in procs["simulator"].err + procs["simulator"].out
    assert "stopped" not in _status(pr, "simulator: integration").message
    reset = pr.node.create_client(Trigger, "/simulator/reset")
    assert reset.wait_for_service(timeout_sec=30)
    assert call(reset.call_async(Trigger.Request()), 30).success
    # every node stops cleanly on SIGINT; the recorder leaves a finished bag folder
    codes = {n: p.stop() for n, p in procs.items()}
    assert codes == dict.fromkeys(NODES, 0), logs()
    bags = [d for d in (tmp / "bags").iterdir() if d.is_dir()]
    assert len(bags) == 1 and (bags[0] / "metadata.yaml").is_file(), list((tmp / "bags").iterdir())
    rrd = list((tmp / "bags").glob("rerun-*.rrd"))
    assert len(rrd) == 1 and rrd[0].stat().st_size > 0
    # `rerun <file>` opens it in the viewer (no display here): the viewer's own loader checks it
    from aeroelastic_ros.viz.sinks import rerun_executable

    r = subprocess.run([rerun_executable(), "rrd", "verify", str(rrd[0])], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize(
    "given, named",
    [
        (["mass_ratio:=10.0"], ["aspect_ratio", "elastic_axis", "frequency_ratio",
                                "radius_of_gyration", "speed", "static_unbalance", "sweep_deg"]),
        (["bending_stiffness:=1.0e6", "torsional_stiffness:=1.0e6"],
         ["cg_chord", "chord_m", "elastic_axis_chord", "inertia_per_length", "mass_per_length",
          "semispan_m", "speed_m_s", "sweep_deg"]),
    ],
)  # fmt: skip
def test_an_incomplete_wing_is_refused_in_one_line_naming_every_missing_key(given, named, tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"))
    args = ["--ros-args", *(x for g in given for x in ("-p", g))]
    p = Proc("simulator", args, env, tmp_path)
    assert p.p.wait(timeout=60) == 2
    p.stop()
    line = one_line_error(p.err, "simulator: error: missing parameters ")
    for key in named:
        assert f"'{key}' (" in line, (key, line)


def test_an_old_stiffness_name_is_refused_in_one_line_naming_the_new(tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"))
    p = Proc("simulator", ["--ros-args", "-p", "EI:=1.0e6"], env, tmp_path)
    assert p.p.wait(timeout=60) == 2
    p.stop()
    line = one_line_error(p.err, "simulator: error: parameter 'EI' is now 'bending_stiffness' (")
    assert line.endswith("write bending_stiffness"), line
