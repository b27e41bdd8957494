"""pulse_injector node: pulse events on ``/wing/events`` from a schedule, a period or on demand.

Events follow schema ``aeroelastic_ros/event@1`` and are built with :func:`events.make_event`.
With ``use_sim_time`` (the normal case) times are sim times: nothing scheduled is sent before the
first ``/clock``; scheduled and periodic events leave ``send_ahead_s`` before their start. Without
sim time, times count from the moment ``/wing/events`` first has a matched subscriber (the
simulator; events are volatile, so one sent before would be lost) and events go out at their time
without ``t_start`` (the simulator applies them at its next step).
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
import uuid
from dataclasses import dataclass

from .. import contracts as events
from . import runner

KINDS = events.KINDS
MIN_PERIOD_S = 0.05  # the simulator's default rate limit is 20 events/s
SCHEDULE_KEYS = (
    "schedule_kind",
    "schedule_t_start",
    "schedule_amplitude",
    "schedule_tau_p",
    "schedule_tau_w",
)
# Event field -> (low, high, low end open); the same limits as events.parse_event.
RANGES = {
    "t_start": (0.0, 1e9, False),
    "amplitude": (-100.0, 100.0, False),
    "tau_p": (0.0, 1e4, True),
    "tau_w": (0.0, 1.0, True),
}
# Scalar parameters: name -> (default, low, high, description). Kinds are strings.
SCALARS = {
    "period_s": (
        0.0,
        0.0,
        86400.0,
        f"periodic events every period_s of sim time; 0 = none, else >= {MIN_PERIOD_S} s",
    ),
    "periodic_kind": ("blast", None, None, "kind of the periodic events"),
    "periodic_amplitude": (1.0, -100.0, 100.0, "amplitude of the periodic events"),
    "periodic_tau_p": (15.0, 0.0, 1e4, "tau_p of the periodic events, (0, 1e4]"),
    "periodic_tau_w": (1.0, 0.0, 1.0, "tau_w of the periodic events, (0, 1]"),
    "demand_kind": ("blast", None, None, "kind of the on-demand event (/pulse_injector/fire)"),
    "demand_amplitude": (1.0, -100.0, 100.0, "amplitude of the on-demand event"),
    "demand_tau_p": (15.0, 0.0, 1e4, "tau_p of the on-demand event, (0, 1e4]"),
    "demand_tau_w": (1.0, 0.0, 1.0, "tau_w of the on-demand event, (0, 1]"),
    "demand_lead_s": (0.05, 0.0, 3600.0, "on-demand events start this far ahead of sim now, s"),
    "send_ahead_s": (
        1.0,
        0.0,
        3600.0,
        "scheduled/periodic events are sent this long before their start, sim s",
    ),
}
_FIELD_KEY = re.compile(r"field '(\w+)'")


class ConfigError(ValueError):
    """A refused parameter set; the message names the key (and index)."""


@dataclass(frozen=True)
class Spec:
    """One event to send, without id; ``t_start`` is the scheduled time or None."""

    kind: str
    amplitude: float
    tau_p: float
    tau_w: float
    t_start: float | None = None

    def fields(self, event_id: str, t_start: float | None) -> dict:
        d = {"id": event_id, "kind": self.kind, "amplitude": self.amplitude}
        if t_start is not None:
            d["t_start"] = t_start
        if self.kind in ("blast", "sonic_boom", "gust_1cos"):
            d["tau_p"] = self.tau_p
        if self.kind == "gust_traveling":
            d["tau_w"] = self.tau_w
        return d


@dataclass(frozen=True)
class Plan:
    """The validated parameter set."""

    schedule: tuple[Spec, ...]
    period_s: float
    periodic: Spec
    demand: Spec
    demand_lead_s: float
    send_ahead_s: float


def _in_range(key: str, value, field: str) -> float:
    lo, hi, lo_open = RANGES[field]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{key} = {value!r} is not a number")
    x = float(value)
    if not math.isfinite(x) or x < lo or x > hi or (lo_open and x == lo):
        raise ConfigError(
            f"{key} = {value!r} out of range {'(' if lo_open else '['}{lo:g}, {hi:g}]"
        )
    return x


def _spec(keys: dict, values: dict, t_start: float | None = None) -> Spec:
    """Check one event description; ``keys`` maps kind/amplitude/tau_p/tau_w to parameter keys."""
    kind = values["kind"]
    if kind not in KINDS:
        raise ConfigError(
            f"{keys['kind']} = {kind!r}: unknown kind, expected one of {', '.join(KINDS)}"
        )
    nums = {f: _in_range(keys[f], values[f], f) for f in ("amplitude", "tau_p", "tau_w")}
    spec = Spec(kind=kind, t_start=t_start, **nums)
    try:  # the schema's own check, the final word
        events.make_event(**spec.fields("check", t_start))
    except (events.EventError, ValueError, TypeError) as e:
        m = _FIELD_KEY.match(str(e))
        key = keys.get(m.group(1), "event") if m else "event"
        raise ConfigError(f"{key}: {e}") from None
    return spec


def check_params(p: dict) -> Plan:
    """Validate a full parameter dict (name -> value); raises :class:`ConfigError`."""
    arrays = {k: list(p.get(k) or []) for k in SCHEDULE_KEYS}
    n = len(arrays["schedule_kind"])
    for k in SCHEDULE_KEYS[1:]:
        if len(arrays[k]) != n:
            raise ConfigError(
                f"schedule arrays differ in length: schedule_kind has {n}, {k} has {len(arrays[k])}"
            )
    schedule = []
    for i in range(n):
        keys = {f: f"schedule_{f}[{i}]" for f in ("kind", "t_start", "amplitude", "tau_p", "tau_w")}
        t = _in_range(keys["t_start"], arrays["schedule_t_start"][i], "t_start")
        vals = {f: arrays[f"schedule_{f}"][i] for f in ("kind", "amplitude", "tau_p", "tau_w")}
        schedule.append(_spec(keys, vals, t_start=t))
    period = p["period_s"]
    if not (math.isfinite(period) and (period == 0.0 or MIN_PERIOD_S <= period <= 86400.0)):
        raise ConfigError(f"period_s = {period!r}: must be 0 (off) or in [{MIN_PERIOD_S}, 86400]")
    specs = {}
    for group in ("periodic", "demand"):
        keys = {f: f"{group}_{f}" for f in ("kind", "amplitude", "tau_p", "tau_w")}
        specs[group] = _spec(keys, {f: p[k] for f, k in keys.items()})
    for key in ("demand_lead_s", "send_ahead_s"):
        v = p[key]
        if not (math.isfinite(v) and 0.0 <= v <= 3600.0):
            raise ConfigError(f"{key} = {v!r} out of range [0, 3600]")
    return Plan(
        tuple(schedule),
        float(period),
        specs["periodic"],
        specs["demand"],
        float(p["demand_lead_s"]),
        float(p["send_ahead_s"]),
    )


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _make_node_class():
    """Build the rclpy node class (rclpy imported only when the node runs)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
    from rclpy.clock import Clock, ClockType
    from rclpy.exceptions import ParameterException, ParameterUninitializedException
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock as ClockMsg
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    events_qos = QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    diag_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    array_ranges = {
        "schedule_t_start": ("t_start", "start of each scheduled event, sim s"),
        "schedule_amplitude": ("amplitude", "amplitude of each scheduled event"),
        "schedule_tau_p": ("tau_p", "tau_p of each (used by blast, sonic_boom, gust_1cos)"),
        "schedule_tau_w": ("tau_w", "tau_w of each (used by gust_traveling)"),
    }

    def descriptor(desc: str, lo=None, hi=None, constraints="") -> ParameterDescriptor:
        d = ParameterDescriptor(description=desc, additional_constraints=constraints)
        if lo is not None:
            d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        return d

    class PulseInjector(Node):
        """Publishes pulse events; see the module docstring."""

        def __init__(self):
            super().__init__("pulse_injector")
            self._declare()
            refusal = runner.unknown_keys(self, self._parameters)
            if refusal:
                raise ConfigError(refusal)
            try:
                self._plan = check_params(self._values())
            except ConfigError as e:
                raise ConfigError(f"bad schedule: {e}") from None
            self._prefix = f"inj-{uuid.uuid4().hex[:6]}-"
            self._counter = 0
            self._stats = {"sent": 0, "accepted": 0, "refused": 0, "skipped": 0}
            self._last_refusal = False
            self._sim_now: float | None = None
            self._t0: float | None = None  # wall time: set when /wing/events is first matched
            self._last_now: float | None = None
            self._armed = False
            self._pending: list[Spec] = []
            self._sent_specs: set[Spec] = set()
            self._next_periodic: float | None = None
            self._pub = self.create_publisher(String, "wing/events", events_qos)
            self._diag = self.create_publisher(DiagnosticArray, "/diagnostics", diag_qos)
            self.create_subscription(ClockMsg, "/clock", self._on_clock, clock_qos)
            self.create_subscription(String, "wing/event_feedback", self._on_feedback, events_qos)
            self.create_service(Trigger, "~/fire", self._on_fire)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(0.01, self._tick, clock=steady)
            self.create_timer(1.0, self._publish_diagnostics, clock=steady)
            self.add_on_set_parameters_callback(self._on_set)
            self.add_post_set_parameters_callback(self._after_set)
            mode = (
                "sim time: waiting for /clock"
                if self._use_sim_time()
                else "wall time: times count from the first subscriber of /wing/events, "
                "events sent without t_start"
            )
            self.get_logger().info(
                f"{len(self._plan.schedule)} scheduled event(s), period_s="
                f"{self._plan.period_s:g}, ids {self._prefix}NNNN; {mode}"
            )

        # parameters ----------------------------------------------------------------------
        def _declare(self):
            try:
                self.declare_parameter(
                    "schedule_kind",
                    Parameter.Type.STRING_ARRAY,
                    descriptor(
                        "kind of each scheduled event",
                        constraints="each one of " + ", ".join(KINDS),
                    ),
                )
                for key, (field, desc) in array_ranges.items():
                    lo, hi, lo_open = RANGES[field]
                    self.declare_parameter(
                        key,
                        Parameter.Type.DOUBLE_ARRAY,
                        descriptor(
                            desc,
                            lo,
                            hi,
                            f"each in {'(' if lo_open else '['}{lo:g}, "
                            f"{hi:g}]; same length as schedule_kind",
                        ),
                    )
                for key, (default, lo, hi, desc) in SCALARS.items():
                    cons = "one of " + ", ".join(KINDS) if lo is None else ""
                    self.declare_parameter(key, default, descriptor(desc, lo, hi, cons))
            except ParameterException as e:
                raise ConfigError(_one_line(e)) from None

        def _values(self, changes=()) -> dict:
            vals = {}
            for n in SCHEDULE_KEYS + tuple(SCALARS):
                try:
                    vals[n] = self.get_parameter(n).value
                except ParameterUninitializedException:  # an empty YAML list: no value
                    vals[n] = None
            for p in changes:
                if p.name in vals:
                    vals[p.name] = p.value
            return vals

        def _on_set(self, params):
            if not any(p.name in SCHEDULE_KEYS or p.name in SCALARS for p in params):
                return SetParametersResult(successful=True)
            try:
                check_params(self._values(params))
            except ConfigError as e:
                self.get_logger().warning(f"parameter change rejected: {e}")
                return SetParametersResult(successful=False, reason=str(e))
            return SetParametersResult(successful=True)

        def _after_set(self, params):
            if not any(p.name in SCHEDULE_KEYS or p.name in SCALARS for p in params):
                return
            old, self._plan = self._plan, check_params(self._values())
            if self._armed and old.schedule != self._plan.schedule:
                self._arm_schedule(self._now())
            if self._armed and old.period_s != self._plan.period_s:
                self._arm_periodic(self._now())
            self.get_logger().info(
                f"parameters changed: {len(self._plan.schedule)} scheduled event(s), "
                f"period_s={self._plan.period_s:g}"
            )

        # time ----------------------------------------------------------------------------
        def _use_sim_time(self) -> bool:
            return bool(self.get_parameter("use_sim_time").value)

        def _on_clock(self, msg):
            self._sim_now = msg.clock.sec + msg.clock.nanosec * 1e-9

        def _now(self) -> float | None:
            """Sim time (None before the first /clock), or seconds since ``/wing/events`` was
            first matched (None before)."""
            if self._use_sim_time():
                return self._sim_now
            if self._t0 is None:
                if self._pub.get_subscription_count() == 0:
                    return None
                self._t0 = time.monotonic()
                self.get_logger().info("wall time starts: /wing/events has a subscriber")
            return time.monotonic() - self._t0

        def _arm_schedule(self, now: float):
            self._pending = sorted(
                (s for s in self._plan.schedule if s not in self._sent_specs),
                key=lambda s: s.t_start,
            )

        def _arm_periodic(self, now: float):
            per = self._plan.period_s
            self._next_periodic = per * (math.floor(now / per) + 1) if per > 0 else None

        def _tick(self):
            now = self._now()
            if now is None:
                return
            if self._last_now is not None and now < self._last_now - 1e-9:
                self.get_logger().warning(
                    f"clock jumped back from {self._last_now:.3f} s to {now:.3f} s: "
                    "schedule re-armed"
                )
                self._sent_specs.clear()
                self._armed = False
            self._last_now = now
            if not self._armed:
                self._armed = True
                self._arm_schedule(now)
                self._arm_periodic(now)
            sim = self._use_sim_time()
            ahead = self._plan.send_ahead_s if sim else 0.0
            while self._pending and self._pending[0].t_start - ahead <= now:
                spec = self._pending.pop(0)
                self._sent_specs.add(spec)
                if sim and spec.t_start < now:
                    self._stats["skipped"] += 1
                    self.get_logger().warning(
                        f"scheduled {spec.kind} at t={spec.t_start:g} s is in the past "
                        f"(now {now:.3f} s): skipped"
                    )
                    continue
                self._send(spec, spec.t_start if sim else None)
            while self._next_periodic is not None and self._next_periodic - ahead <= now:
                t = self._next_periodic
                self._next_periodic = t + self._plan.period_s
                self._send(self._plan.periodic, t if sim else None)

        # events --------------------------------------------------------------------------
        def _send(self, spec: Spec, t_start: float | None) -> events.Event:
            self._counter += 1
            ev = events.make_event(**spec.fields(f"{self._prefix}{self._counter:04d}", t_start))
            self._pub.publish(String(data=ev.to_json()))
            self._stats["sent"] += 1
            when = "next step" if t_start is None else f"t={t_start:.3f} s"
            self.get_logger().info(f"sent {ev.kind} {ev.id} amplitude={ev.amplitude:g} at {when}")
            return ev

        def _waiting(self) -> str:
            if self._use_sim_time():
                return "no /clock received yet: sim time is not running"
            return "no subscriber on /wing/events yet: wall time is not running"

        def _on_fire(self, request, response):
            now = self._now()
            if now is None:
                response.success = False
                response.message = self._waiting()
                return response
            t = now + self._plan.demand_lead_s if self._use_sim_time() else None
            try:
                ev = self._send(self._plan.demand, t)
            except (events.EventError, ValueError) as e:
                response.success, response.message = False, f"event refused: {e}"
                return response
            response.success, response.message = True, ev.to_json()
            return response

        def _on_feedback(self, msg):
            try:
                d = json.loads(msg.data)
            except ValueError:
                return
            if not isinstance(d, dict) or d.get("schema") != events.FEEDBACK_SCHEMA:
                return
            eid = d.get("id")
            if not isinstance(eid, str) or not eid.startswith(self._prefix):
                return
            if d.get("accepted") is True:
                self._stats["accepted"] += 1
                self._last_refusal = False
            else:
                self._stats["refused"] += 1
                self._last_refusal = True
                self.get_logger().warning(
                    f"event {eid} refused by the simulator: {_one_line(d.get('reason'))}"
                )

        def _publish_diagnostics(self):
            now = self._now()
            ns = self.get_namespace().strip("/")  # the other nodes' "<ns>/<node>: <task>"
            name = f"{ns}/pulse_injector: events" if ns else "pulse_injector: events"
            st = DiagnosticStatus(name=name, hardware_id="pulse_injector")
            if now is None:
                st.level, st.message = DiagnosticStatus.WARN, self._waiting()
            elif self._last_refusal:
                st.level, st.message = DiagnosticStatus.WARN, "last event refused"
            else:
                st.level, st.message = DiagnosticStatus.OK, "running"
            vals = dict(self._stats, pending=len(self._pending))
            st.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
            st.values.append(KeyValue(key="time_s", value="" if now is None else f"{now:.3f}"))
            arr = DiagnosticArray(status=[st])
            arr.header.stamp = self.get_clock().now().to_msg()
            self._diag.publish(arr)

    return PulseInjector


def main(argv=None) -> int:
    """Console entry point: ``pulse_injector --ros-args --params-file config/default.yaml``."""
    return runner.run_node(
        "pulse_injector", argv, _make_node_class(), refused=ConfigError, describe=_one_line
    )[0]


if __name__ == "__main__":
    sys.exit(main())
