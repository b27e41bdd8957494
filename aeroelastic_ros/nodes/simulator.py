"""The real-time simulator node: a thin shell around :class:`.core.simulation.SimulationCore`.

One integration thread (SCHED_FIFO where the process may, ``realtime_priority``) paces sample k
against the wall clock (:class:`~aeroelastic_ros.core.pacing.Pacer`; ``rate_factor`` 0 free-runs)
and publishes the four telemetry messages as CDR bytes, and ``/clock``; the executor thread
takes events, parameter changes, ``~/reset`` and diagnostics; the flutter point of each wing
structure is solved once, on a worker thread (:mod:`.core.flutter_points`). Shared state is
guarded by one lock; changes land between samples.

Before sim time starts it holds at t0 (``/clock`` re-sent every 0.1 s) until the nodes of
``wait_for_nodes`` are on the graph with every subscription they have on this node's topics
matched, and ``wait_for_clock_nodes`` nodes subscribe to ``/clock``; then it publishes sample 0
(bags then start at t0, with sample 0). At the amplitude limit the simulator stops before the
sample that crosses it, freezes sim time and waits for ``~/reset``.

Over 300 lines because it is where the node's threads meet (the paced loop, the executor's
events, parameters, reset and diagnostics, the hold, the flutter worker's callback); what is
free of ROS already lives elsewhere (SimulationCore, EventScheduler, Pacer, FlutterPoints).
"""

from __future__ import annotations

import sys
import threading
import time

from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from ..contracts import EventError, feedback, parse_event
from ..core.flutter_points import FlutterPoints
from ..core.pacing import Pacer, set_realtime
from ..core.section_markers import FRAME, section_points
from ..core.simulation import (
    NODE_DYNAMIC,
    NODE_SPECS,
    TURBULENCE_KEYS,
    Limits,
    SimulationCore,
    turbulence_of,
)
from ..core.telemetry import read_string
from ..model.params import SPECS
from ..model.statespace import OUTPUTS
from . import qos, ros_params, runner
from .base import AeroNode, stamp
from .event_intake import EventIntake
from .hold import Hold

_FREE_RUN_BATCH = 50  # samples per check of the flags in free-run
_H, _ALPHA = OUTPUTS.index("h"), OUTPUTS.index("alpha")


def _section_markers() -> MarkerArray:
    """The three markers of wing/section_markers (namespace ``wing_section``: 0 the chord line,
    1 the elastic axis, 2 the centre of gravity) in frame ``wing``; positions set per publish."""
    from geometry_msgs.msg import Point

    out = []
    for i, (kind, rgb) in enumerate([(Marker.LINE_STRIP, (0.2, 0.6, 1.0)),
                                     (Marker.SPHERE, (1.0, 0.6, 0.1)),
                                     (Marker.SPHERE, (0.3, 0.9, 0.3))]):  # fmt: skip
        m = Marker(ns="wing_section", id=i, type=kind, action=Marker.ADD)
        m.header.frame_id = FRAME
        m.pose.orientation.w = 1.0
        m.color.r, m.color.g, m.color.b, m.color.a = (*rgb, 1.0)
        if kind == Marker.LINE_STRIP:
            m.points = [Point(), Point()]
        out.append(m)
    return MarkerArray(markers=out)


_RECOMPUTED = "applied; tau_start recomputed after a speed/sweep change"


class Simulator(AeroNode):
    """The ``simulator`` node (docs/interfaces.md); :meth:`start` launches the integration."""

    def __init__(self, **node_kwargs):
        super().__init__("simulator", NODE_SPECS, NODE_DYNAMIC, allowed=SPECS, **node_kwargs)
        wing = ros_params.declare_wing(self)
        p = self.p
        self.core = SimulationCore(
            wing, round(p["dt"] * 1e9), round(p["t0"] * 1e9),
            Limits(p["amplitude_limit_xi"], p["amplitude_limit_alpha"]), p["max_event_lead_s"],
            turbulence_of(p),
        )  # fmt: skip
        self.dt = self.core.dt_ns / 1e9
        self.lock = threading.Lock()
        self.pacer = Pacer(self.dt, p["rate_factor"])
        self.resync = True
        self.realtime: str = "off"
        self._resyncs_reported = 0
        self.crashed: str | None = None
        self.flutter = FlutterPoints(self._on_flutter_point, self.get_logger().error)

        tq = qos.TELEMETRY
        self.telemetry_pubs = [
            self.create_publisher(t, name, tq)
            for t, name in zip((JointState, PointStamped, Vector3Stamped, WrenchStamped),
                               qos.TELEMETRY_TOPICS, strict=True)
        ]  # fmt: skip
        self.pub_gust = None  # wing/gust: created when turbulence is first on (none in still air)
        if self.core.gust_on:
            self.pub_gust = self.create_publisher(Vector3Stamped, qos.GUST, tq)
        self.pub_config = self.create_publisher(String, qos.CONFIG, qos.LATCHED)
        self.pub_fb = self.create_publisher(String, qos.FEEDBACK, qos.EVENTS)
        self.pub_clock = (
            self.create_publisher(ClockMsg, qos.CLOCK_TOPIC, qos.CLOCK)
            if p["publish_clock"]
            else None
        )
        self._clock_msg, self._last_clock_ns = ClockMsg(), None
        self.pub_markers = (
            self.create_publisher(MarkerArray, qos.SECTION_MARKERS, qos.MARKERS)
            if p["marker_period_s"] > 0
            else None
        )
        self._markers, self._next_marker = _section_markers(), 0.0
        self.pub_lock = threading.Lock()  # feedback, config and diagnostics: several threads
        self.intake = EventIntake(self, self._on_events, p["max_events_per_s"])
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.on_change(self._on_change)
        self.create_timer(1.0, self._publish_diagnostics, clock=self.steady)
        self.hold = Hold(self, p["wait_for_nodes"], p["wait_for_clock_nodes"])

        self.halt = threading.Event()
        self._publish_config(self.core.config(self.flutter.solve(wing)))  # before any sample
        self.loop_thread = threading.Thread(target=self._guarded, args=(self._loop,),
                                            name="integration", daemon=True)  # fmt: skip
        self.get_logger().info(
            f"{wing.form} wing, V = {wing.V:.6g}, U = {wing.U:.6g} m/s, dt = {self.dt:g} s "
            f"(h = {self.core.stepper.h:.6g}), rate_factor = {p['rate_factor']:g}"
        )

    def start(self):
        sys.setswitchinterval(0.001)  # the paced thread waits at most 1 ms for the GIL
        self.flutter.start()  # before the loop, which sets the priority of every thread
        self.loop_thread.start()

    def stop(self):
        self.halt.set()
        self.flutter.stop()
        if self.loop_thread.is_alive():
            self.loop_thread.join(timeout=5.0)

    def _guarded(self, target):
        """A thread body; publishing into a context shut down by a signal ends it quietly,
        anything else is logged and shuts the node down (exit 1)."""
        try:
            target()
        except Exception as e:
            if not self.context.ok() or self.halt.is_set():
                return
            self.crashed = f"{threading.current_thread().name} thread failed: {e!r}"
            self.get_logger().fatal(self.crashed)
            self.context.try_shutdown()

    # ---- integration thread --------------------------------------------------------------
    def _set_priority(self, rate: float) -> None:
        want = self.p["realtime_priority"] if rate > 0 else 0  # never FIFO while free-running
        why = set_realtime(want)
        if why:
            if self.realtime != "refused":
                self.get_logger().warning(why)
            self.realtime = "refused"
        else:
            self.realtime = f"SCHED_FIFO {want}" if want else "off"

    def _loop(self):
        with self.lock:
            ns0, y0 = self.core.stamp_ns(), self.core.outputs()
            g0 = self.core.gust_message(ns0) if self.core.gust_on else None
        self.hold.wait(
            self.halt,
            lambda: self._publish_clock(self.core.t0_ns, force=True),
            self.p["wait_for_clock_timeout_s"],
        )
        self._publish_sample(ns0, y0, g0)  # after the hold: the consumers' bags start with it
        rate_now, frozen_sent = None, 0.0
        while not self.halt.is_set():
            with self.lock:
                stopped, rate, k = self.core.stopped, self.p["rate_factor"], self.core.k
                resync, self.resync = self.resync, False
            if rate != rate_now:
                self._set_priority(rate)
                rate_now, self.pacer.rate_factor, resync = rate, rate, True
            now = time.monotonic()
            if stopped:  # sim time frozen: /clock re-sent every 0.5 s, reset looked for often
                if now - frozen_sent >= 0.5:
                    self._publish_clock(self.core.stamp_ns(k), force=True)
                    frozen_sent = now
                self.halt.wait(0.01)
                continue
            if resync:
                self.pacer.anchor(k + 1, now)
            due = _FREE_RUN_BATCH if rate == 0.0 else self.pacer.due(k, now)  # samples
            if due == 0:
                time.sleep(max(0.0, self.pacer.due_time(k + 1) - now))
                continue
            for _ in range(due):
                if not self.step():
                    break

    def step(self) -> bool:
        """Integrate and publish one sample; False (nothing published) once stopped."""
        with self.lock:
            sample = self.core.advance()
            recomputed, self.core.recomputed = self.core.recomputed, []
            gust = self.core.gust_message(sample[0]) if sample and self.core.gust_on else None
        for eid, t_start, tau_start in recomputed:
            self._send_feedback(eid, True, _RECOMPUTED, t_start=t_start, tau_start=tau_start)
        if sample is None:
            self.get_logger().error(f"integration stopped: {self.core.stopped}")
            self._publish_diagnostics()
            return False
        self._publish_sample(*sample, gust)
        self.pacer.sent(self.core.k, time.monotonic())
        return True

    def _publish_sample(self, ns: int, y, gust: bytes | None = None) -> None:
        for pub, data in zip(self.telemetry_pubs, self.core.telemetry(ns, y), strict=True):
            pub.publish(data)
        if gust is not None and self.pub_gust is not None:
            self.pub_gust.publish(gust)
        self._publish_clock(ns)
        if self.pub_markers is not None:
            now = time.monotonic()
            if now >= self._next_marker:  # wall time: a viewer's rate, also in free-run
                self._next_marker = now + self.p["marker_period_s"]
                self._publish_markers(ns, float(y[_H]), float(y[_ALPHA]))

    def _publish_markers(self, ns: int, h: float, alpha: float) -> None:
        """wing/section_markers: the chord line at (h, α), the elastic axis and the centre of
        gravity (:mod:`..core.section_markers`), stamped with the sample's sim time."""
        w = self.core.wing
        pts = section_points(w.b, w.a, w.x_alpha, h, alpha)
        chord, ea, cg = self._markers.markers
        for m in (chord, ea, cg):
            m.header.stamp = stamp(ns)
        (le, te) = chord.points
        le.x, le.z = pts["leading_edge"]
        te.x, te.z = pts["trailing_edge"]
        ea.pose.position.x, ea.pose.position.z = pts["elastic_axis"]
        cg.pose.position.x, cg.pose.position.z = pts["cg"]
        chord.scale.x = 0.02 * w.b
        for m in (ea, cg):
            m.scale.x = m.scale.y = m.scale.z = 0.1 * w.b
        self.pub_markers.publish(self._markers)

    def _publish_clock(self, ns: int, force: bool = False) -> None:
        if self.pub_clock is None:
            return
        last = self._last_clock_ns
        if force or last is None or ns - last >= round(self.p["clock_period_s"] * 1e9):
            self._clock_msg.clock = stamp(ns)
            self.pub_clock.publish(self._clock_msg)
            self._last_clock_ns = ns

    # ---- configuration and flutter -------------------------------------------------------
    def _queue_config(self) -> None:
        """Publish wing/config with the flutter point of the current wing (solved if new)."""
        with self.lock:
            wing = self.core.wing
        self.flutter.request(wing)

    def _on_flutter_point(self, wing, result) -> None:
        with self.lock:
            doc = self.core.config(result) if self.core.wing is wing else None
        if doc is not None:  # else the wing changed meanwhile: its own request follows
            self._publish_config(doc)

    def _publish_config(self, doc: str) -> None:
        with self.pub_lock:
            self.pub_config.publish(String(data=doc))

    def _on_change(self, values: dict) -> str | None:
        """A run-time change of the node's own parameters (the wing's: _on_set_parameters)."""
        with self.lock:
            if "rate_factor" in values:
                self.resync = True
            lim = self.core.limits
            lim.xi = values.get("amplitude_limit_xi", lim.xi)
            lim.alpha = values.get("amplitude_limit_alpha", lim.alpha)
            self.core.scheduler.max_lead_s = values.get(
                "max_event_lead_s", self.core.scheduler.max_lead_s
            )
            if "max_events_per_s" in values:
                self.intake.set_rate(values["max_events_per_s"])
        if any(k in values for k in TURBULENCE_KEYS):  # from the next sample on
            turb = turbulence_of({**self.p, **values})
            if turb.kind != "none" and self.pub_gust is None:
                self.pub_gust = self.create_publisher(Vector3Stamped, qos.GUST, qos.TELEMETRY)
            with self.lock:
                self.core.set_turbulence(turb)
            self.get_logger().info(f"turbulence: {turb.kind}" + (
                f", sigma_w = {turb.sigma_w_m_s:.4g} m/s, L_w = {turb.scale_length_m:.6g} m, "
                f"seed {turb.seed}" if turb.kind != "none" else ""))  # fmt: skip
        return None

    def _on_set_parameters(self, params):
        changes = {p.name: p.value for p in params if p.name in SPECS}
        if not changes or not hasattr(self, "core"):  # (declarations: checked already)
            return super()._on_set_parameters(params)
        try:  # the model and its matrix exponential are formed outside the lock
            wing, model, disc = self.core.prepare_wing(**changes)
        except ValueError as e:
            reason = str(e).splitlines()[0]
            self.get_logger().warning(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        result = super()._on_set_parameters(params)
        if result.successful:
            with self.lock:
                self.core.set_wing(wing, model, disc)
            self.get_logger().info(
                f"wing changed ({', '.join(f'{k} = {v}' for k, v in changes.items())}): "
                f"V = {wing.V:.6g}, U = {wing.U:.6g} m/s"
            )
            self._queue_config()
        return result

    # ---- events, reset, diagnostics ------------------------------------------------------
    def _send_feedback(self, eid, accepted: bool, reason: str, **extra) -> None:
        with self.pub_lock:
            self.pub_fb.publish(String(data=feedback(eid, accepted, reason, **extra)))

    def _on_events(self, batch: list[bytes]) -> None:
        """A batch of raw wing/events messages, oldest first (:class:`EventIntake`)."""
        for data in batch:
            try:
                ev = parse_event(read_string(data))
            except EventError as e:
                if self.intake.answer_malformed():
                    self.get_logger().warning(f"event {e.event_id!r} refused: {e}")
                    self._send_feedback(e.event_id, False, str(e))
                continue
            if not self.intake.admit(ev.id):
                if self.intake.answer_rate_limited(ev.id):  # (else counted only)
                    self._send_feedback(ev.id, False, self.intake.rate_reason())
                continue
            with self.lock:
                verdict = self.core.submit(ev)
            if verdict.accepted:
                self.get_logger().info(f"event '{ev.id}' ({ev.kind}) accepted for "
                                       f"t = {verdict.t_start:.9g} s")  # fmt: skip
                self._send_feedback(ev.id, True, "accepted", t_start=verdict.t_start,
                                    tau_start=verdict.tau_start)  # fmt: skip
            else:
                self.get_logger().warning(f"event {ev.id!r} refused: {verdict.reason}")
                self._send_feedback(ev.id, False, verdict.reason)

    def _on_reset(self, request, response):
        with self.lock:
            dropped, was = self.core.reset()
            self.resync = True
            t_now = self.core.t()
        for eid in dropped:
            self._send_feedback(eid, False, "dropped by reset")
        self._queue_config()
        response.success = True
        response.message = f"state at rest at t = {t_now:.9g} s" + (
            f" (cleared stop: {was})" if was else ""
        )
        self.get_logger().info(response.message)
        return response

    def _publish_diagnostics(self) -> None:
        with self.lock:
            values = self.core.diagnostic_values()
            values.update(self.pacer.diagnostic_values())
            stopped, k = self.core.stopped, self.core.k
        holding = self.hold.holding
        intake = self.intake.counts()
        values.update(intake)  # refused: by the rules, for the rate, malformed (answered or not)
        values["events_refused"] += intake["events_rate_limited"] + intake["events_malformed"]
        state = "stopped" if stopped else "holding" if holding else "running"
        values.update(realtime=self.realtime, rate_factor=f"{self.p['rate_factor']:g}", state=state)
        resyncs = self.pacer.resyncs
        if stopped:
            level, msg = "error", f"stopped: {stopped}"
        elif holding:
            level, msg = "ok", holding
        elif resyncs > self._resyncs_reported:
            level, msg = "warn", "falling behind real time (re-anchored)"
            self._resyncs_reported = resyncs
        else:
            level, msg = "ok", "running"
        diag = self.status("integration", level, msg, values)
        with self.pub_lock:
            self.publish_status(diag, stamp_ns=self.core.stamp_ns(k))


def main(args=None) -> int:
    """Console script ``simulator``: run until SIGINT/SIGTERM (exit 0); bad parameters exit 2."""
    rc, node = runner.run_node(
        "simulator", args, Simulator, on_start=Simulator.start, on_stop=Simulator.stop
    )
    if rc == 0 and node is not None and node.crashed:
        print(f"simulator: error: {node.crashed}", file=sys.stderr)
        return 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
