"""Bad parameters at run time, through the real ``SetParameters`` service of every running node.

All five nodes run on config/default.yaml. For each node, the parameters it declares are listed
over ``ListParameters``; each gets the bad values of the start-up cases (test_robustness_startup:
out of range, non-finite, wrong type) plus a wrong type for any other parameter. Expected: refused
(``successful`` false) with a one-line reason, the old value kept (``GetParameters``), and the
node still publishing afterwards.
"""

from __future__ import annotations

import math
import re

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from helpers import wait_for
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from test_robustness_startup import cases
from test_robustness_support import CONFIG, NODES, Probe, Proc, call, ros_args

from aeroelastic_ros.model.config import _Loader
from aeroelastic_ros.nodes import qos

STATUS = {
    "simulator": "simulator: integration",
    "pulse_injector": "pulse_injector: events",
    "flutter_monitor": "flutter_monitor: phase space",
    "recorder": "recorder: bag",
    "rerun_bridge": "rerun_bridge: logging",
}


BUILTIN = {"use_sim_time", "start_type_description_service"}  # rclpy's own


def typed(text: str):
    """The Python value of a ``-p`` value text, as rcl reads it."""
    low = text.lower().lstrip("+")
    if low in ("nan", ".nan"):
        return math.nan
    if low in ("inf", ".inf", "-inf", "-.inf"):
        return -math.inf if low.startswith("-") else math.inf
    v = yaml.load(text, Loader=_Loader)
    if isinstance(v, list) and v and all(isinstance(x, int | float) for x in v):
        return [float(x) for x in v]
    return v


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return list(a) == list(b) if isinstance(a, list | tuple) else a == b


def value_of(pv):
    """The Python value of an rcl_interfaces ParameterValue."""
    return Parameter.from_parameter_msg(type("P", (), {"name": "x", "value": pv})()).value


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """All nodes running; a probe subscribed to /diagnostics and /wing/joint_states."""
    import os

    tmp = tmp_path_factory.mktemp("runtime")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    cfg = CONFIG / "default.yaml"
    extra = {
        "recorder": [f"output:={tmp / 'run.mcap'}"],
        "rerun_bridge": ["mode:=save", f"rrd_path:={tmp / 'run.rrd'}"],
        "pulse_injector": ["schedule_kind:=['blast']", "schedule_t_start:=[3600.0]"],
    }
    procs = {}
    probe = Probe("runtime_probe")
    probe.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    probe.subscribe("/wing/joint_states", JointState, qos.SENSOR)
    try:
        for n in NODES:
            procs[n] = Proc(n, ros_args(cfg, *extra.get(n, [])), env, tmp)
        for n in procs:
            wait_for(lambda n=n: probe.statuses(STATUS[n]) or procs[n].poll() is not None, 60,
                     f"{n} diagnostics")  # fmt: skip
            assert procs[n].poll() is None, procs[n].err[-2000:]
        yield procs, probe
    finally:
        probe.close()
        failed = {}
        for n, p in procs.items():
            rc = p.stop()
            if rc != 0 or "Traceback" in p.err:
                failed[n] = (rc, p.err[-1500:])
        rclpy.try_shutdown()
        assert not failed, failed


def bad_values(node: str, name: str, ptype: int) -> list:
    """The start-up cases of this parameter, plus a wrong type and non-finite numbers."""
    out = [typed(v) for _, p, v, _ in cases(node) if p == name]
    wrong = {ParameterType.PARAMETER_STRING: 5, ParameterType.PARAMETER_STRING_ARRAY: 5}
    out.append(wrong.get(ptype, "abc"))
    if ptype == ParameterType.PARAMETER_DOUBLE:
        out += [math.nan, math.inf, -math.inf]
    return out


def _runtime_cases():
    return [pytest.param(n, id=n) for n in NODES]


@pytest.mark.parametrize("node", _runtime_cases())
def test_bad_values_at_run_time_are_refused_and_change_nothing(system, node):
    procs, probe = system
    client = AsyncParameterClient(probe.node, node)
    wait_for(client.services_are_ready, 30, f"{node} parameter services")
    names = sorted(call(client.list_parameters()).result.names)
    assert names, node
    descs = {d.name: d for d in call(client.describe_parameters(names)).descriptors}
    before = dict(zip(names, map(value_of, call(client.get_parameters(names)).values), strict=True))
    covered = {p for _, p, _, _ in cases(node)}  # the simulator's: both wing forms
    missing = set(names) - BUILTIN - covered
    assert not missing, f"parameters without start-up cases: {missing}"
    accepted, tried = [], 0
    for name in names:
        for value in bad_values(node, name, descs[name].type):
            try:
                param = Parameter(name, value=value)
            except (TypeError, ValueError):
                continue  # not expressible as a ROS parameter (e.g. a mixed list)
            tried += 1
            (res,) = call(client.set_parameters([param])).results
            if res.successful:
                accepted.append(f"{name}={value!r}")
                continue
            assert res.reason and "\n" not in res.reason.strip(), (name, value, res.reason)
    after = dict(zip(names, map(value_of, call(client.get_parameters(names)).values), strict=True))
    changed = [n for n in names if not same(before[n], after[n])]
    assert not accepted, f"{node} accepted {len(accepted)}/{tried}: {accepted[:8]}"
    assert not changed, changed
    n_diag = len(probe.statuses(STATUS[node]))
    wait_for(lambda: len(probe.statuses(STATUS[node])) > n_diag, 10, f"{node} still publishing")
    assert procs[node].poll() is None
    if node == "simulator":
        n_js = probe.count("/wing/joint_states")
        wait_for(lambda: probe.count("/wing/joint_states") > n_js + 100, 10, "telemetry")


def test_reasons_name_the_parameter_and_a_good_value_still_applies(system):
    """A sample of reasons, and the refusals above did not block a valid change."""
    procs, probe = system
    client = AsyncParameterClient(probe.node, "simulator")
    wait_for(client.services_are_ready, 30, "simulator parameter services")
    (res,) = call(client.set_parameters([Parameter("speed_m_s", value=-5.0)])).results
    assert not res.successful and re.search(r"speed_m_s", res.reason), res.reason
    (res,) = call(client.set_parameters([Parameter("speed_m_s", value=110.0)])).results
    assert res.successful, res.reason
    got = call(client.get_parameters(["speed_m_s"])).values[0].double_value
    assert got == 110.0
