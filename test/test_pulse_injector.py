"""pulse_injector: its parameter checks (core.injector), and the installed executable over real
DDS on sim time."""

import dataclasses
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from helpers import wait_for
from test_injector_core import ROWS

from aeroelastic_ros import contracts as events
from aeroelastic_ros.core import injector as pi
from aeroelastic_ros.nodes.spinner import Spinner

EXE = Path(sys.executable).parent / "pulse_injector"
DEFAULTS = {k: s.default for k, s in pi.SPECS.items()}


def _params(**over) -> dict:
    p = dict(DEFAULTS)
    p.update({k: [] for k in pi.SCHEDULE_KEYS})
    p.update(over)
    return p


def _schedule(*rows) -> dict:
    """rows of (kind, t_start, amplitude, tau_p, tau_w) -> the five parallel arrays."""
    cols = list(zip(*rows, strict=True)) if rows else [[] for _ in pi.SCHEDULE_KEYS]
    return {k: list(c) for k, c in zip(pi.SCHEDULE_KEYS, cols, strict=True)}


# --- the pure parameter check -------------------------------------------------------------


def test_check_params_accepts_the_default_config(config_dir):
    with open(Path(config_dir) / "default.yaml") as f:
        doc = yaml.safe_load(f)
    plan = pi.check_params(_params(**doc["/**/pulse_injector"]["ros__parameters"]))
    assert plan.schedule == (pi.EventSpec("blast", 0.02, 15.0, 1.0, 2.0),)
    assert plan.period_s == 0.0 and plan.demand.kind == "blast"


@pytest.mark.parametrize(
    "over, key",
    [
        ({"schedule_kind": ["blast"]}, "schedule_t_start has 0"),
        (_schedule(("blast", 1.0, 1.0, 1.0, 1.0), ("tornado", 2.0, 1.0, 1.0, 1.0)), "kind[1]"),
        (_schedule(("blast", 1.0, 101.0, 1.0, 1.0)), "schedule_amplitude[0]"),
        (_schedule(("gust_sharp", -1.0, 1.0, 1.0, 1.0)), "schedule_t_start[0]"),
        (_schedule(("blast", 1.0, 1.0, 0.0, 1.0)), "schedule_tau_p[0]"),
        (_schedule(("blast", 1.0, 1.0, 1.0, 1.0), ("gust_sharp", 2, 1, 1, 1.5)), "tau_w[1]"),
        (_schedule(("blast", float("nan"), 1.0, 1.0, 1.0)), "schedule_t_start[0]"),
        ({"period_s": 0.01}, "period_s"),
        ({"periodic_kind": "boom"}, "periodic_kind"),
        ({"demand_tau_p": 2e4}, "demand_tau_p"),
        ({"demand_lead_s": float("inf")}, "demand_lead_s"),
    ],
)
def test_check_params_names_the_offending_key(over, key):
    with pytest.raises(pi.ConfigError) as e:
        pi.check_params(_params(**over))
    assert key in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("field", ["amplitude", "t_start", "tau_p", "tau_w"])
def test_injector_ranges_agree_with_parse_event(field):
    """The injector's own limits must be exactly the schema's, at and just past each edge: those
    of the schedule's array (element by element) and of the periodic and on-demand events."""
    specs = [pi.SPECS[k] for k in (f"schedule_{field}", f"periodic_{field}", f"demand_{field}")
             if k in pi.SPECS]  # fmt: skip
    base = {"schema": events.SCHEMA, "id": "x", "kind": "gust_traveling", "amplitude": 1.0}
    base["tau_w"] = 0.5
    if field == "tau_p":
        base = dict(base, kind="blast", tau_w=None, tau_p=1.0)
        del base["tau_w"]
    for spec in specs:
        lo, hi = spec.lo, spec.hi
        eps = 1e-9 * max(1.0, abs(hi))
        for x in (lo, hi, lo - eps, hi + eps, (lo + hi) / 2):
            doc = json.dumps(dict(base, **{field: x}))
            try:
                events.parse_event(doc)
                schema_ok = True
            except events.EventError:
                schema_ok = False
            try:
                dataclasses.replace(spec, kind="float").check(x)  # one element, or the scalar
                mine_ok = True
            except ValueError:
                mine_ok = False
            assert schema_ok == mine_ok, (spec.name, x)


# --- over DDS ------------------------------------------------------------------------------


class Probe:
    """The test's side: publishes /clock, records /wing/events and /diagnostics."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("probe_pulse_injector", context=self.context)
        rel = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.clock_pub = self.node.create_publisher(
            Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        self.feedback_pub = self.node.create_publisher(String, "/wing/event_feedback", rel)
        self.lock = threading.Lock()
        self.events = []  # (probe clock at receipt, text)
        self.diag = {}
        self.clock = None
        self.node.create_subscription(String, "/wing/events", self._on_event, rel)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.node.create_timer(0.02, self._tick_clock)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spinner = Spinner(self.executor)
        self._Clock = Clock

    def _on_event(self, msg):
        with self.lock:
            self.events.append((self.clock, msg.data))

    def _on_diag(self, msg):
        for st in msg.status:
            with self.lock:
                self.diag[st.name] = (st.level, st.message, {v.key: v.value for v in st.values})

    def _tick_clock(self):
        if self.clock is not None:
            m = self._Clock()
            m.clock.sec = int(self.clock)
            m.clock.nanosec = int(round((self.clock - int(self.clock)) * 1e9))
            self.clock_pub.publish(m)

    def set_clock(self, t):
        with self.lock:
            self.clock = t

    def received(self):
        with self.lock:
            return list(self.events)

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    yield p
    p.close()


@pytest.fixture
def injector(tmp_path, ros_env, probe):
    """Start the installed executable with the given parameters; stop it with SIGINT."""
    procs = []

    def start(params: dict, sim_time: bool = True):
        cfg = tmp_path / "injector.yaml"
        cfg.write_text(yaml.safe_dump({"pulse_injector": {"ros__parameters": params}}))
        log = open(tmp_path / "injector.log", "w")
        cmd = [str(EXE), "--ros-args", "--params-file", str(cfg)]
        cmd += ["-p", f"use_sim_time:={str(sim_time).lower()}"]
        proc = subprocess.Popen(cmd, env=ros_env, stdout=log, stderr=subprocess.STDOUT)
        procs.append((proc, log))
        node = probe.node
        wait_for(
            lambda: (
                node.count_publishers("/wing/events") >= 1
                and (node.count_subscribers("/clock") >= 1 or not sim_time)  # rclpy's follower
                and node.count_subscribers("/wing/event_feedback") >= 1
            ),
            10.0,
            "pulse_injector on the graph",
        )
        return proc

    yield start
    for proc, log in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                pytest.fail("pulse_injector ignored SIGINT")
        log.close()
        out = (tmp_path / "injector.log").read_text()
        assert proc.returncode == 0, out
        assert "Traceback" not in out, out
    probe.set_clock(None)
    with probe.lock:
        probe.events.clear()
        probe.diag.clear()


def _parsed(probe):
    return [(c, events.parse_event(text)) for c, text in probe.received()]


def test_schedule_events_follow_the_sim_clock(injector, probe):
    rows = ROWS  # the Dispatcher's own test (test_injector_core) walks the same clock
    injector(_params(send_ahead_s=1.0, **_schedule(*rows)))
    # no /clock yet: nothing may be sent although the first event is due (the 1 s is the check)
    time.sleep(1.0)
    assert probe.received() == []
    n_before = 0
    for clock, n_due in [(0.0, 1), (3.9, 1), (4.0, 2), (5.0, 3), (6.0, 4), (7.0, 5)]:
        probe.set_clock(clock)
        wait_for(lambda n=n_due: len(probe.received()) >= n, 10.0,
                 lambda n=n_due, c=clock: f"{n} at clock {c}: {probe.received()}")  # fmt: skip
        if n_due == n_before:  # nothing new is due: hold the clock, nothing may come in 0.5 s
            time.sleep(0.5)
        assert len(probe.received()) == n_due, (clock, probe.received())
        n_before = n_due
    got = _parsed(probe)
    expected = rows[:5]
    for (clock_at_receipt, ev), (kind, t, amp, tau_p, tau_w) in zip(got, expected, strict=True):
        assert (ev.kind, ev.t_start, ev.amplitude) == (kind, t, amp)
        assert ev.tau_p == (tau_p if kind in ("blast", "sonic_boom", "gust_1cos") else None)
        assert ev.tau_w == (tau_w if kind == "gust_traveling" else None)
        assert clock_at_receipt >= t - 1.0  # never sent before start - send_ahead_s
    # The last one is already past when the clock jumps to 9.5: skipped, counted, not sent.
    probe.set_clock(9.5)
    wait_for(
        lambda: probe.diag.get("pulse_injector: events", (0, "", {}))[2].get("skipped") == "1",
        10.0,
        "skipped = 1",
    )
    assert len(probe.received()) == 5
    # The clock jumps back (a restarted simulator): the schedule is re-armed with fresh ids.
    probe.set_clock(0.0)
    wait_for(lambda: len(probe.received()) >= 6, 10.0, "the re-armed event")
    ids = [ev.id for _, ev in _parsed(probe)]
    assert len(set(ids)) == len(ids) == 6
    assert _parsed(probe)[5][1].t_start == 0.5
    key = "pulse_injector: events"
    wait_for(lambda: probe.diag[key][2]["sent"] == "6", 10.0, lambda: f"sent 6: {probe.diag[key]}")


def _call(node, client, request, timeout=10.0):
    fut = client.call_async(request)
    wait_for(fut.done, timeout, "the service response")
    return fut.result()


def test_periodic_on_demand_feedback_and_runtime_parameters(injector, probe):
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    injector(
        _params(
            period_s=0.5,
            send_ahead_s=0.25,
            periodic_kind="gust_sharp",
            periodic_amplitude=0.2,
            demand_kind="gust_traveling",
            demand_amplitude=-0.3,
            demand_tau_w=0.3,
            demand_lead_s=0.05,
        )
    )
    node = probe.node
    fire = node.create_client(Trigger, "/pulse_injector/fire")
    assert fire.wait_for_service(timeout_sec=10.0)
    # Before any /clock the service refuses: there is no sim time to start from.
    r = _call(node, fire, Trigger.Request())
    assert not r.success and "/clock" in r.message

    # Periodic: events at n * period_s, each sent send_ahead_s before its start, never earlier.
    for k in range(0, 19):  # clock 0 .. 2.25 s in exact binary steps
        clock = k * 0.125
        probe.set_clock(clock)
        due = [0.5 * n for n in range(1, 10) if 0.5 * n - 0.25 <= clock]
        wait_for(lambda d=due: len(probe.received()) >= len(d), 10.0,
                 f"events {due} at clock {clock}")  # fmt: skip
        got = _parsed(probe)
        assert [ev.t_start for _, ev in got] == due, clock
    for c, ev in got:
        assert ev.kind == "gust_sharp" and ev.amplitude == 0.2 and ev.tau_p is None
        assert c >= ev.t_start - 0.25

    # On demand: starts demand_lead_s after the injector's sim now; the reply is the event.
    clock = 2.25
    r = _call(node, fire, Trigger.Request())
    assert r.success, r.message
    ev = events.parse_event(r.message)
    assert ev.kind == "gust_traveling" and ev.amplitude == -0.3 and ev.tau_w == 0.3
    assert ev.t_start == pytest.approx(clock + 0.05, abs=1e-9)
    wait_for(lambda: any(e.id == ev.id for _, e in _parsed(probe)), 10.0, "the fired event")
    ids = [e.id for _, e in _parsed(probe)]
    assert len(ids) == len(set(ids))

    # Feedback: a refusal of one of its events is counted and shown in /diagnostics.
    refusal = events.feedback(ev.id, False, "test refusal")
    other = events.feedback("someone-else-1", False, "not ours")
    node_pub = probe.feedback_pub
    node_pub.publish(String(data=other))
    node_pub.publish(String(data=refusal))
    node_pub.publish(String(data="{not json"))
    key = "pulse_injector: events"
    wait_for(lambda: probe.diag.get(key, (0, "", {}))[2].get("refused") == "1", 10.0, "refused = 1")
    level, message, values = probe.diag[key]
    assert level == DiagnosticStatus.WARN and "refused" in message
    assert values["accepted"] == "0"

    # Runtime parameters: a bad set is rejected with the reason and the old value stays.
    pc = AsyncParameterClient(node, "pulse_injector")
    assert pc.wait_for_services(timeout_sec=10.0)

    def set_(params, atomic=False):
        call = pc.set_parameters_atomically if atomic else pc.set_parameters
        fut = call(params)
        wait_for(fut.done, 10.0, "set_parameters")
        return fut.result().results if not atomic else [fut.result().result]

    def get(name):
        fut = pc.get_parameters([name])
        wait_for(fut.done, 10.0, "get_parameters")
        values = fut.result().values
        return parameter_value_to_python(values[0]) if values else None

    bad = [
        ([Parameter("period_s", value=-1.0)], "period_s"),
        ([Parameter("period_s", value=0.01)], "period_s"),
        ([Parameter("demand_kind", value="tornado")], "demand_kind"),
        ([Parameter("schedule_kind", value=["blast"])], "differ in length"),
    ]
    for params, why in bad:
        (res,) = set_(params)
        assert not res.successful and why in res.reason, res.reason
    assert get("period_s") == 0.5 and get("demand_kind") == "gust_traveling"
    row = _schedule(("blast", 3.0, 500.0, 15.0, 1.0))
    (res,) = set_([Parameter(k, value=v) for k, v in row.items()], atomic=True)
    assert not res.successful and "schedule_amplitude[0]" in res.reason
    assert get("schedule_kind") == []  # still the empty schedule of the parameter file

    # A good set is taken: a new scheduled event at 3.0 s, sent at 2.75 s.
    n_before = len(probe.received())
    row = _schedule(("sonic_boom", 3.0, 2.0, 12.0, 1.0))
    (res,) = set_(
        [Parameter(k, value=v) for k, v in row.items()] + [Parameter("period_s", value=0.0)],
        atomic=True,
    )
    assert res.successful, res.reason
    assert list(get("schedule_kind")) == ["sonic_boom"] and get("period_s") == 0.0
    probe.set_clock(2.75)
    wait_for(lambda: any(e.kind == "sonic_boom" for _, e in _parsed(probe)), 10.0, "the boom")
    new = [e for _, e in _parsed(probe)[n_before:]]
    assert [(e.kind, e.t_start, e.tau_p) for e in new] == [("sonic_boom", 3.0, 12.0)]


def test_without_sim_time_events_go_out_without_t_start(injector, probe, tmp_path):
    """No use_sim_time: times count from the moment /wing/events is first matched (here the
    probe; a restarted process can take seconds to be matched again); the simulator applies
    the event at its next step, so none carries t_start."""
    from std_srvs.srv import Trigger

    injector(_params(**_schedule(("gust_sharp", 1.0, 0.5, 1.0, 1.0))), sim_time=False)
    wait_for(lambda: len(probe.received()) == 1, 10.0, "the scheduled event")
    log = (tmp_path / "injector.log").read_text()
    assert "wall time starts: /wing/events has a subscriber" in log, log
    fire = probe.node.create_client(Trigger, "/pulse_injector/fire")
    assert fire.wait_for_service(timeout_sec=10.0)
    r = _call(probe.node, fire, Trigger.Request())
    assert r.success, r.message
    wait_for(lambda: len(probe.received()) == 2, 10.0, "the fired event")
    (_, first), (_, second) = _parsed(probe)
    assert (first.kind, first.amplitude, first.t_start) == ("gust_sharp", 0.5, None)
    assert (second.kind, second.t_start) == ("blast", None) and second.id != first.id
    assert events.parse_event(r.message) == second


BAD_START = [
    ({"schedule_kind": ["blast", "blast"], "schedule_t_start": [1.0]}, "schedule_t_start"),
    (_schedule(("blast", 1.0, 1.0, 1.0, 1.0), ("tornado", 2.0, 1.0, 1.0, 1.0)), "schedule_kind[1]"),
    (_schedule(("gust_1cos", 1.0, 1.0, 0.0, 1.0)), "schedule_tau_p[0]"),
    (_schedule(("blast", 1.0, -300.0, 1.0, 1.0)), "schedule_amplitude[0]"),
    ({"period_s": -2.0}, "period_s"),
    (
        {
            "schedule_kind": ["blast"],
            "schedule_t_start": [1],
            "schedule_amplitude": [1.0],
            "schedule_tau_p": [1.0],
            "schedule_tau_w": [1.0],
        },
        "schedule_t_start",
    ),
]


def test_bad_schedule_exits_2_with_one_line(tmp_path, ros_env):
    """All cases at once (each process exits at start), so the file stays quick."""
    procs = []
    for i, (params, key) in enumerate(BAD_START):
        base = {
            "schedule_kind": ["blast"],
            "schedule_t_start": [1.0],
            "schedule_amplitude": [1.0],
            "schedule_tau_p": [1.0],
            "schedule_tau_w": [1.0],
        }
        cfg = tmp_path / f"bad{i}.yaml"
        cfg.write_text(yaml.safe_dump({"pulse_injector": {"ros__parameters": {**base, **params}}}))
        cmd = [str(EXE), "--ros-args", "--params-file", str(cfg), "-p", "use_sim_time:=true"]
        procs.append(
            (
                key,
                subprocess.Popen(
                    cmd, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
                ),
            )
        )
    for key, proc in procs:
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 2, (key, out, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and key in lines[0] and out == "", (key, err)
