"""Two wings in one DDS domain, each a whole namespace: ``aeroelastic-ros run --namespace left``
and ``--namespace right`` at different speeds, each with its own monitor and its own bag, and
each on its own clock (``/left/clock``, ``/right/clock``; nothing on ``/clock``). They do not
mix: each monitor identifies its own wing's speed, damping and frequency (its status prefixed
with its namespace), each bag holds its own wing's topics only (read with rosbags).
"""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest
from helpers import wait_for
from test_robustness_support import CONFIG, Probe, Proc

from aeroelastic_ros.flight_report import least_damped
from aeroelastic_ros.model import make_wing

SPEEDS = {"left": 116.62, "right": 133.09}  # 85 % and 97 % of the flutter speed (README)
NODES = "simulator,pulse_injector,flutter_monitor,recorder"


def wing_config(tmp: Path, ns: str) -> Path:
    """default.yaml at this wing's speed, 500 Hz, its bag in tmp/<ns>."""
    text = (CONFIG / "default.yaml").read_text()
    for a, b in [("speed_m_s: 100.0", f"speed_m_s: {SPEEDS[ns]}"), ("dt: 0.001", "dt: 0.002"),
                 ("/**/recorder:\n  ros__parameters: {}",
                  f"/**/recorder:\n  ros__parameters:\n    output: {tmp / ns}")]:  # fmt: skip
        assert a in text
        text = text.replace(a, b)
    path = tmp / f"{ns}.yaml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def wings(tmp_path_factory):
    import os

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from aeroelastic_ros.nodes import qos

    tmp = tmp_path_factory.mktemp("wings")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    pr = Probe("wings")
    pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS_IN)
    runs = {ns: Proc("aeroelastic-ros", ["run", str(wing_config(tmp, ns)), "--namespace", ns,
                                         "--viewer", "none", "--nodes", NODES], env, tmp, f"-{ns}",
                     cwd=tmp)
            for ns in SPEEDS}  # fmt: skip
    try:
        yield pr, runs, tmp
    finally:
        for p in runs.values():
            p.kill()  # the test stops them; this only if it failed first
        pr.close()
        rclpy.try_shutdown()


def _identified(pr, ns):
    """The values of the last ``<ns>/flutter_monitor: sweep`` status (the modes identified in
    the free decay after the blast), or None."""
    for st in reversed([s for m in pr.msgs("/diagnostics") for s in m.status]):
        if st.name == f"{ns}/flutter_monitor: sweep":
            return {kv.key: kv.value for kv in st.values}
    return None


def test_two_namespaced_wings_do_not_mix(wings):
    from rosbags.highlevel import AnyReader

    pr, runs, tmp = wings
    logs = lambda: {ns: p.out[-3000:] for ns, p in runs.items()}  # noqa: E731
    judged = {}
    for ns in SPEEDS:
        judged[ns] = wait_for(lambda n=ns: _identified(pr, n) or any(p.poll() is not None
                                                                      for p in runs.values()),
                              240, f"{ns}'s monitor to identify")  # fmt: skip
        assert all(p.poll() is None for p in runs.values()), logs()
    # each wing on its own clock, none on /clock; each topic subscribed from its own namespace
    node = pr.node
    assert node.get_publishers_info_by_topic("/clock") == []
    for ns in SPEEDS:
        pubs = node.get_publishers_info_by_topic(f"/{ns}/clock")
        assert [(p.node_namespace, p.node_name) for p in pubs] == [(f"/{ns}", "simulator")]
        subs = node.get_subscriptions_info_by_topic(f"/{ns}/wing/phase")
        assert {s.node_namespace for s in subs} == {f"/{ns}"}, subs
    # each monitor judges its own wing: its speed, and the damping and frequency at that speed
    wing = make_wing({})
    eig = {ns: least_damped(wing, wing.replace(speed_m_s=u).V) for ns, u in SPEEDS.items()}
    for ns, other in (("left", "right"), ("right", "left")):
        assert judged[ns]["speed"] == repr(SPEEDS[ns]), judged[ns]
        z = float(judged[ns]["least_damped_zeta"])
        w = float(judged[ns]["least_damped_omega_rad_s"])
        assert abs(z - eig[ns][0]) < 0.01 and abs(w - eig[ns][1]) < 1.5, (ns, judged[ns], eig)
        assert abs(w - eig[ns][1]) < abs(w - eig[other][1]), (ns, w, eig)
    # stop: each launcher stops its wing cleanly; each bag holds its own wing only
    for p in runs.values():
        p.p.send_signal(signal.SIGINT)
    for ns, p in runs.items():
        assert p.p.wait(60) == 128 + signal.SIGINT, logs()[ns]
        assert f"[{ns}/launcher] all stopped cleanly" in p.out, logs()[ns]
    for ns, other in (("left", "right"), ("right", "left")):
        with AnyReader([tmp / ns]) as bag:
            topics = {c.topic for c in bag.connections}
            assert f"/{ns}/wing/joint_states" in topics and "/diagnostics" in topics, topics
            assert not [t for t in topics if t.startswith(f"/{other}/")], topics
            assert {t.split("/")[1] for t in topics if t != "/diagnostics"} == {ns}, topics
            config = [c for c in bag.connections if c.topic == f"/{ns}/wing/config"]
            docs = [json.loads(bag.deserialize(raw, c.msgtype).data)
                    for c, _, raw in bag.messages(connections=config)]  # fmt: skip
            assert docs and {d["params"]["speed_m_s"] for d in docs} == {SPEEDS[ns]}
