"""pulse_injector node: pulse events on ``wing/events`` from a schedule, a period or on demand.

A thin :class:`~.base.AeroNode` around :class:`~aeroelastic_ros.core.injector.Dispatcher`, where
the parameters, their checks and the timing live (ROS-free). Events follow
``aeroelastic_ros/event@1`` (:mod:`aeroelastic_ros.contracts`).

With ``use_sim_time`` (the normal case) times are sim times and the node acts on each ``/clock``
that rclpy's own TimeSource hears (its subscription, the node's only one to ``/clock``; no timer
wakes the node between clocks): nothing scheduled is sent before the first ``/clock``; scheduled
and periodic events leave ``send_ahead_s`` before their start. Without sim time, times count
from the moment ``wing/events`` first has a matched subscriber (the simulator; events are
volatile, so one sent before would be lost), a steady timer wakes the node at the next event's
time, and events go out without ``t_start`` (the simulator applies them at its next step).
The EventsExecutor runs the node: a ``/clock`` costs one Python callback, no wait-set rebuild.
"""

from __future__ import annotations

import sys
import time
import uuid

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.experimental import EventsExecutor
from std_msgs.msg import String
from std_srvs.srv import Trigger

from ..contracts import Event, EventError, parse_feedback
from ..core.injector import SPECS, ConfigError, Dispatcher, check_params, clock_seconds
from . import qos, ros_params, runner
from .base import AeroNode


def _one_line(text) -> str:
    return " ".join(str(text).split())


class PulseInjector(AeroNode):
    """The ``pulse_injector`` node (docs/interfaces.md); see the module docstring."""

    def __init__(self, **node_kwargs):
        super().__init__("pulse_injector", SPECS, dynamic=SPECS, **node_kwargs)
        given = {k: v for k, v in ros_params.startup_overrides(self).items() if k in SPECS}
        try:  # the file's own types: a YAML [1] is an integer array, refused as ROS would
            plan = check_params({**self.p, **given}, strict_types=True)
        except ConfigError as e:
            raise ConfigError(f"bad schedule: {e}") from None
        self.disp = Dispatcher(plan, f"inj-{uuid.uuid4().hex[:6]}-", self._use_sim_time())
        self.answers = {"accepted": 0, "refused": 0}
        self._last_refusal = False
        self._t0: float | None = None  # wall time: monotonic s when wing/events was matched
        self._wake = None  # wall time: the timer of the next event
        self._next_plan = None
        self._clock_inner = None
        callbacks = PublisherEventCallbacks(matched=self._on_matched)
        self.pub = self.create_publisher(String, qos.EVENTS_TOPIC, qos.EVENTS,
                                         event_callbacks=callbacks)  # fmt: skip
        self.create_subscription(String, qos.FEEDBACK, self._on_feedback, qos.EVENTS)
        self.create_service(Trigger, "~/fire", self._on_fire)
        self.create_timer(1.0, self._publish_diagnostics, clock=self.steady)
        self.on_change(self._check_change)
        self.add_post_set_parameters_callback(self._after_set)
        self._follow_clock()
        mode = (
            "sim time: waiting for /clock"
            if self.disp.sim_time
            else "wall time: times count from the first subscriber of wing/events, "
            "events sent without t_start"
        )
        self.get_logger().info(
            f"{len(plan.schedule)} scheduled event(s), period_s={plan.period_s:g}, "
            f"ids {self.disp.prefix}NNNN; {mode}"
        )

    # ---- parameters ------------------------------------------------------------------------
    def _use_sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    def _check_change(self, values: dict) -> str | None:
        try:
            self._next_plan = check_params({**self.p, **values})
        except ConfigError as e:
            return str(e)
        return None

    def _after_set(self, params) -> None:
        names = {p.name for p in params}
        if names & set(SPECS) and self._next_plan is not None:
            plan, self._next_plan = self._next_plan, None
            self.disp.set_plan(plan)
            self.get_logger().info(f"parameters changed: {len(plan.schedule)} scheduled "
                                   f"event(s), period_s={plan.period_s:g}")  # fmt: skip
        if "use_sim_time" in names and self._use_sim_time() != self.disp.sim_time:
            self.disp.switch(self._use_sim_time())
            self._follow_clock()
        self._wall_tick()

    # ---- time ------------------------------------------------------------------------------
    def _follow_clock(self) -> None:
        """Act on the ``/clock`` subscription of rclpy's TimeSource (rclpy 7 keeps it in
        ``Node._time_source._clock_sub``, no public accessor), so the node hears it once."""
        sub = self._time_source._clock_sub
        if sub is not None and sub.callback != self._on_clock:
            self._clock_inner, sub.callback = sub.callback, self._on_clock

    def _on_clock(self, msg) -> None:
        self._clock_inner(msg)  # the node's clock follows first
        if self.disp.sim_time:
            self._act(clock_seconds(msg.clock.sec, msg.clock.nanosec))

    def _now(self) -> float | None:
        """Sim time of the last /clock (None before the first), or wall seconds since
        wing/events was first matched (None before)."""
        if self.disp.sim_time:
            return self.disp.last
        return None if self._t0 is None else time.monotonic() - self._t0

    def _on_matched(self, info) -> None:
        if self._t0 is None and info.current_count > 0 and not self.disp.sim_time:
            self._t0 = time.monotonic()
            self.get_logger().info("wall time starts: /wing/events has a subscriber")
            self._wall_tick()

    def _wall_tick(self) -> None:
        """Without sim time: send what is due, then sleep until the next event's time."""
        now = self._now()
        if self.disp.sim_time or now is None:
            if self._wake is not None:
                self._wake.cancel()
            return
        self._act(now)
        t = self.disp.next_time()
        if t is None:
            if self._wake is not None:
                self._wake.cancel()
            return
        delay_ns = max(1_000_000, round((t - (time.monotonic() - self._t0)) * 1e9))
        if self._wake is None:
            self._wake = self.create_timer(delay_ns / 1e9, self._wall_tick, clock=self.steady)
        else:
            self._wake.timer_period_ns = delay_ns
            self._wake.reset()

    # ---- events ----------------------------------------------------------------------------
    def _act(self, now: float) -> None:
        due = self.disp.at(now)
        log = self.get_logger()
        if due.jumped_back is not None:
            log.warning(f"clock jumped back from {due.jumped_back:.3f} s to {now:.3f} s: "
                        "schedule re-armed")  # fmt: skip
        for spec in due.skipped:
            log.warning(f"scheduled {spec.kind} at t={spec.t_start:g} s is in the past "
                        f"(now {now:.3f} s): skipped")  # fmt: skip
        for ev in due.events:
            self._publish(ev)

    def _publish(self, ev: Event) -> None:
        self.pub.publish(String(data=ev.to_json()))
        when = "next step" if ev.t_start is None else f"t={ev.t_start:.3f} s"
        self.get_logger().info(f"sent {ev.kind} {ev.id} amplitude={ev.amplitude:g} at {when}")

    def _waiting(self) -> str:
        if self.disp.sim_time:
            return "no /clock received yet: sim time is not running"
        return "no subscriber on /wing/events yet: wall time is not running"

    def _on_fire(self, request, response):
        now = self._now()
        if now is None:
            response.success, response.message = False, self._waiting()
            return response
        try:
            ev = self.disp.fire(now)
        except (EventError, ValueError) as e:
            response.success, response.message = False, f"event refused: {e}"
            return response
        self._publish(ev)
        response.success, response.message = True, ev.to_json()
        return response

    def _on_feedback(self, msg) -> None:
        try:
            fb = parse_feedback(msg.data)
        except ValueError:
            return
        if fb.id is None or not fb.id.startswith(self.disp.prefix):
            return
        self._last_refusal = not fb.accepted
        self.answers["accepted" if fb.accepted else "refused"] += 1
        if not fb.accepted:
            self.get_logger().warning(
                f"event {fb.id} refused by the simulator: {_one_line(fb.reason)}"
            )

    def _publish_diagnostics(self) -> None:
        now = self._now()
        if now is None:
            level, message = "warn", self._waiting()
        elif self._last_refusal:
            level, message = "warn", "last event refused"
        else:
            level, message = "ok", "running"
        d = self.disp
        values = {"sent": d.sent, **self.answers, "skipped": d.skipped, "pending": d.pending,
                  "time_s": "" if now is None else f"{now:.3f}"}  # fmt: skip
        self.publish_status(self.status("events", level, message, values))


def main(argv=None) -> int:
    """Console entry point: ``pulse_injector --ros-args --params-file config/default.yaml``."""
    return runner.run_node("pulse_injector", argv, PulseInjector, executor=EventsExecutor,
                           describe=_one_line)[0]  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
