"""The real-time simulator node: integrates the wing at a fixed physical step and streams it.

One integration thread paces sample k against the wall clock (target wall time = start +
k·dt/rate_factor; a late tick steps the missed samples, each with its own stamp), or free-runs
(``rate_factor`` = 0); the executor spins separately for events, parameters, the reset service
and diagnostics, and a worker thread solves for flutter on each configuration change. Shared
state is guarded by one lock; changes land between samples.

Sim time is ``t0 + k·dt`` (ns exact) and is published on ``/clock`` when ``publish_clock`` is
true. At the amplitude limit (or a non-finite state) the simulator publishes that last sample,
stops integrating and freezes sim time (``/clock`` is re-sent with the frozen time every 0.5 s),
reports ERROR on ``/diagnostics`` and waits for ``/simulator/reset``, which brings the state back
to rest and resumes at the next sample (stamps stay gap-free).
"""

from __future__ import annotations

import heapq
import json
import math
import queue
import struct
import sys
import threading
import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from .. import events
from ..model.flutter import flutter
from ..model.params import SPECS, Spec, Wing
from ..model.statespace import OUTPUTS, build
from ..model.stepping import Stepper
from . import qos, ros_params, runner

CONFIG_SCHEMA = "aeroelastic_ros/config@1"
NODE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("dt", "float", "integration and publishing step (whole ns)", "s", 1e-5, 0.1,
             default=0.001),
        Spec("rate_factor", "float", "sim seconds per wall second; 0 = free-run", "-", 0, 1000,
             default=1.0),
        Spec("publish_clock", "bool", "publish sim time on /clock", "-", default=True),
        Spec("clock_period_s", "float", "sim-time period of /clock (0: every sample)", "s", 0,
             10, default=0.01),
        Spec("amplitude_limit_xi", "float", "|ξ| = |h|/b at which integration stops", "-", 0,
             1e3, True, default=2.0),
        Spec("amplitude_limit_alpha", "float", "|α| at which integration stops", "rad", 0, 10,
             True, default=0.5),
        Spec("max_event_lead_s", "float", "events starting further ahead are refused", "s", 0,
             1e9, default=3600.0),
        Spec("max_events_per_s", "float", "token-bucket rate limit on incoming events", "1/s",
             0, 1e6, True, default=20.0),
        Spec("t0", "float", "sim time of the first sample", "s", 0, 1e9, default=0.0),
        Spec("wait_for_clock_nodes", "int", "hold sim time at t0 until this many other nodes "
             "subscribe to /clock (0: start at once)", "-", 0, 1000, default=0),
        Spec("wait_for_clock_timeout_s", "float", "longest wall-time hold for those nodes; "
             "then sim time starts anyway, with a warning", "s", 0, 3600, default=10.0),
    ]
}  # fmt: skip
NODE_DYNAMIC = (
    "rate_factor",
    "clock_period_s",
    "amplitude_limit_xi",
    "amplitude_limit_alpha",
    "max_event_lead_s",
    "max_events_per_s",
)
_I = {name: OUTPUTS.index(name) for name in OUTPUTS}
_FREE_RUN_BATCH = 50  # samples per lock-free check of the flags in free-run
# Wall seconds behind schedule after which pacing re-anchors (sim time then lags wall time; no
# sample is skipped). It bounds a catch-up burst to 250 samples at 1 kHz, a quarter of the
# telemetry publishers' keep_last 1000: a reliable writer drops its oldest unacknowledged sample
# when a burst fills its history (soak B in docs/robustness.md lost 202 with 1000-sample bursts).
_MAX_BEHIND_S = 0.25


_TELEMETRY_OUT = tuple(
    _I[n] for n in ("h", "alpha", "h_dot", "alpha_rate", "xi", "xi_dot", "N", "lift", "moment")
)
"""The outputs one telemetry sample carries, in the argument order of :class:`TelemetryCDR`."""


def telemetry_messages(stamp: Time, h, alpha, h_dot, alpha_rate, xi, xi_dot, N, lift, moment):
    """The four telemetry messages of one sample (docs/interfaces.md)."""
    js = JointState(name=["plunge", "pitch"], position=[h, alpha], velocity=[h_dot, alpha_rate])
    js.effort = [-lift, moment]
    js.header.stamp = stamp
    ph = PointStamped()
    ph.header.stamp, ph.header.frame_id = stamp, "phase_space"
    ph.point.x, ph.point.y, ph.point.z = xi, xi_dot, N
    n = Vector3Stamped()
    n.header.stamp, n.header.frame_id = stamp, "wing_ea"
    n.vector.z = N
    a = WrenchStamped()
    a.header.stamp, a.header.frame_id = stamp, "wing_ea"
    a.wrench.force.z, a.wrench.torque.y = lift, -moment
    return js, ph, n, a


def _cdr_const(*parts) -> bytes:
    """CDR bytes of constant fields after a header stamp (payload offset 8): strings (uint32
    length with the NUL, the bytes, the NUL) and uint32s, each 4-aligned; zero-padded to 8."""
    b = bytearray(8)
    for p in parts:
        b += bytes(-len(b) % 4)
        if isinstance(p, str):
            data = p.encode() + b"\0"
            b += struct.pack("<I", len(data)) + data
        else:
            b += struct.pack("<I", p)
    b += bytes(-len(b) % 8)
    return bytes(b[8:])


class TelemetryCDR:
    """The four telemetry messages of a sample as serialized CDR (little endian, as rmw_fastrtps
    writes it), one ``struct.pack`` each instead of message setters and rclpy's serializer
    (about 25 µs a message). Padding bytes are zero (rclpy leaves them uninitialised)."""

    HEADER = b"\x00\x01\x00\x00"  # encapsulation: CDR_LE

    def __init__(self):
        c = _cdr_const("", 2, "plunge", "pitch", 2)  # frame_id, name[2], len(position)
        self._js = struct.Struct(f"<4siI{len(c)}s2dI4x2dI4x2d")
        self._js_const = c
        self._phase_const = _cdr_const("phase_space")
        self._wing_const = _cdr_const("wing_ea")
        self._point = struct.Struct(f"<4siI{len(self._phase_const)}s3d")
        self._vector = struct.Struct(f"<4siI{len(self._wing_const)}s3d")
        self._wrench = struct.Struct(f"<4siI{len(self._wing_const)}s6d")

    def pack(self, sec, nsec, h, alpha, h_dot, alpha_rate, xi, xi_dot, N, lift, moment):
        """(JointState, PointStamped, Vector3Stamped, WrenchStamped) bytes, as
        :func:`telemetry_messages` with the same arguments would serialize."""
        H = self.HEADER
        return (
            self._js.pack(H, sec, nsec, self._js_const, h, alpha, 2, h_dot, alpha_rate, 2,
                          -lift, moment),
            self._point.pack(H, sec, nsec, self._phase_const, xi, xi_dot, N),
            self._vector.pack(H, sec, nsec, self._wing_const, 0.0, 0.0, N),
            self._wrench.pack(H, sec, nsec, self._wing_const, 0.0, 0.0, lift, 0.0, -moment, 0.0),
        )  # fmt: skip

    def matches(self, values=(0.1, -0.2, 3.0, -4.5, 5e-3, -6e3, 1.25, -7.5e4, 8.0e2)) -> bool:
        """Whether packed bytes deserialize to exactly the messages they stand for."""
        sec, nsec = 12, 345_678_901
        ref = telemetry_messages(Time(sec=sec, nanosec=nsec), *values)
        return all(
            deserialize_message(b, type(m)) == m
            for b, m in zip(self.pack(sec, nsec, *values), ref, strict=True)
        )


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


class TokenBucket:
    """Rate limit: ``rate`` tokens per (wall) second, burst of max(1, rate)."""

    def __init__(self, rate: float):
        self.rate, self.tokens, self.last = rate, max(1.0, rate), time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(max(1.0, self.rate), self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class Simulator(Node):
    """The ``simulator`` node (docs/interfaces.md); :meth:`start` launches the integration."""

    def __init__(self, **node_kwargs):
        super().__init__("simulator", **node_kwargs)
        refusal = runner.unknown_keys(self, {*SPECS, *NODE_SPECS})  # a typo, before the wing
        if refusal:
            raise ValueError(refusal)
        self.wing: Wing = ros_params.declare_wing(self)
        self.cfg = ros_params.declare_specs(self, NODE_SPECS, NODE_DYNAMIC)
        self.dt_ns = round(self.cfg["dt"] * 1e9)
        self.dt = self.dt_ns / 1e9
        self.t0_ns = round(self.cfg["t0"] * 1e9)
        self.st = Stepper(build(self.wing), self._h(self.wing))

        self.lock = threading.Lock()
        self.k = 0  # index of the last integrated (and published) sample
        self.stopped: str | None = None  # reason, when stopped
        self.gen = 0  # model generation: changes of U (τ ↔ t mapping)
        self.pending: list = []  # heap of (t_start, seq, event, tau_start, gen)
        self.seq = 0
        self.seen_ids: set[str] = set()
        self.bucket = TokenBucket(self.cfg["max_events_per_s"])
        self.resync = True
        self.n = dict(late=0, resyncs=0, applied=0, accepted=0, refused=0, resets=0)
        self.last_clock_ns: int | None = None
        self.flutter_cache: dict = {}
        self.resync_reported = 0
        self.holding: str | None = None  # why sim time has not started yet

        tq = qos.TELEMETRY
        self.pub_js = self.create_publisher(JointState, "/wing/joint_states", tq)
        self.pub_phase = self.create_publisher(PointStamped, "/wing/phase", tq)
        self.pub_n = self.create_publisher(Vector3Stamped, "/wing/load_factor", tq)
        self.pub_aero = self.create_publisher(WrenchStamped, "/wing/aero_load", tq)
        self.pub_config = self.create_publisher(String, "/wing/config", qos.LATCHED)
        self.pub_fb = self.create_publisher(String, "/wing/event_feedback", qos.EVENTS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        self.pub_clock = (
            self.create_publisher(ClockMsg, "/clock", qos.CLOCK)
            if self.cfg["publish_clock"]
            else None
        )
        self.pub_lock = threading.Lock()  # feedback and diagnostics come from several threads
        self._init_messages()

        self.create_subscription(String, "/wing/events", self._on_event, qos.EVENTS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)

        self.halt = threading.Event()
        self.flutter_q: queue.Queue = queue.Queue()
        self._publish_config(self.wing, self._t(0))  # latched before the first sample
        self.crashed: str | None = None
        self.loop_thread = threading.Thread(
            target=self._guarded, args=(self._loop,), name="integration", daemon=True
        )
        self.flutter_thread = threading.Thread(
            target=self._guarded, args=(self._flutter_worker,), name="flutter", daemon=True
        )
        self.get_logger().info(
            f"{self.wing.form} wing, V = {self.wing.V:.6g}, U = {self.wing.U:.6g} m/s, "
            f"dt = {self.dt:g} s (h = {self.st.h:.6g}), rate_factor = {self.cfg['rate_factor']:g}"
        )

    # ---- helpers -------------------------------------------------------------------------
    def _h(self, wing: Wing) -> float:
        """τ-step of the physical step dt: h = U dt / b."""
        return wing.U * (self.dt_ns / 1e9) / wing.b

    def _t(self, k: int) -> float:
        return (self.t0_ns + k * self.dt_ns) / 1e9

    def _init_messages(self):
        self.m_clock = ClockMsg()
        self.cdr: TelemetryCDR | None = TelemetryCDR()
        if not self.cdr.matches():  # never expected: then publish the message objects
            self.get_logger().warning("telemetry CDR check failed; publishing messages")
            self.cdr = None

    def start(self):
        self.loop_thread.start()
        self.flutter_thread.start()

    def stop(self):
        self.halt.set()
        self.flutter_q.put(None)
        for th in (self.loop_thread, self.flutter_thread):
            if th.is_alive():
                th.join(timeout=5.0)

    # ---- integration thread --------------------------------------------------------------
    def _guarded(self, target):
        """Run a thread body; publishing into a context shut down by a signal ends it quietly,
        anything else is logged and shuts the node down (exit 1)."""
        try:
            target()
        except Exception as e:
            if not self.context.ok() or self.halt.is_set():
                return
            self.crashed = f"{threading.current_thread().name} thread failed: {e!r}"
            self.get_logger().fatal(self.crashed)
            self.context.try_shutdown()

    def _clock_followers(self) -> int:
        """Other nodes with a /clock subscription that this node's /clock publisher matched."""
        names = {
            (i.node_namespace, i.node_name)
            for i in self.get_subscriptions_info_by_topic("/clock")
            if (i.node_namespace, i.node_name) != (self.get_namespace(), self.get_name())
        }
        return min(len(names), self.pub_clock.get_subscription_count())

    def _hold_for_followers(self) -> None:
        """Keep sim time at t0 (``/clock`` re-sent every 0.1 s) until ``wait_for_clock_nodes``
        followers are matched, so that none of them starts late and misses the first seconds
        (a scheduled event in the past is skipped); at most ``wait_for_clock_timeout_s``."""
        want = self.cfg["wait_for_clock_nodes"]
        if not want or self.pub_clock is None:
            return
        self.holding = f"waiting for {want} node(s) on /clock"
        end = time.monotonic() + self.cfg["wait_for_clock_timeout_s"]
        have = 0
        while not self.halt.is_set() and time.monotonic() < end:
            have = self._clock_followers()
            if have >= want:
                break
            self._publish_clock(self.t0_ns, force=True)
            self.halt.wait(0.1)
        else:
            if not self.halt.is_set():
                self.get_logger().warning(
                    f"sim time starts with {have} of {want} node(s) on /clock after "
                    f"{self.cfg['wait_for_clock_timeout_s']:g} s"
                )
        # the followers' side of the match, and their first /clock at t0
        for _ in range(5):
            self._publish_clock(self.t0_ns, force=True)
            self.halt.wait(0.1)
        self.holding = None
        with self.lock:
            self.resync = True

    def _loop(self):
        self._publish_sample(self.t0_ns, self.st.outputs())
        self._hold_for_followers()
        anchor_wall, anchor_k, frozen_sent = 0.0, 0, 0.0
        while not self.halt.is_set():
            with self.lock:
                stopped, rate, k = self.stopped, self.cfg["rate_factor"], self.k
                resync, self.resync = self.resync, False
            now = time.monotonic()
            if stopped:
                if now - frozen_sent >= 0.5:
                    self._publish_clock(self.t0_ns + k * self.dt_ns, force=True)
                    frozen_sent = now
                self.halt.wait(0.01)
                continue
            if resync:
                anchor_wall, anchor_k = now, k
            if rate == 0.0:
                n = _FREE_RUN_BATCH
            else:
                period = self.dt / rate
                due = anchor_k + int((now - anchor_wall) / period)
                n = due - k
                if n <= 0:
                    time.sleep(max(0.0, anchor_wall + (k + 1 - anchor_k) * period - now))
                    continue
                if n * period > _MAX_BEHIND_S:  # hopelessly behind (suspend, overload)
                    with self.lock:
                        self.n["resyncs"] += 1
                        self.resync = True
                    n = 1
                elif n > 1:
                    with self.lock:
                        self.n["late"] += n - 1
            for _ in range(n):
                if not self._advance():
                    break

    def _apply_due(self, t_next: float, strict: bool) -> None:
        """Move the pending events that start before (or at) t_next into the stepper."""
        while self.pending and (
            self.pending[0][0] < t_next or (not strict and self.pending[0][0] <= t_next)
        ):
            t_start, _, ev, tau_start, gen = heapq.heappop(self.pending)
            if gen != self.gen:  # U changed since acceptance: recompute on the current mapping
                t_k = self._t(self.k)
                tau_start = self.st.tau + (t_start - t_k) * self.wing.U / self.wing.b
                self._send_feedback(
                    ev.id, True, "applied; tau_start recomputed after a speed/sweep change",
                    t_start=t_start, tau_start=tau_start,
                )  # fmt: skip
            self.st.add_load(events.to_load(ev, tau_start))  # τ_w clashes refused on acceptance
            self.n["applied"] += 1

    def _advance(self) -> bool:
        """One sample: step, check, publish. False when the simulator stopped."""
        with self.lock:
            if self.stopped:
                return False
            k1 = self.k + 1
            t_next = self._t(k1)
            self._apply_due(t_next, strict=True)
            x = self.st.advance()
            self._apply_due(t_next, strict=False)
            y = self.st.outputs()
            if not math.isfinite(float(y @ y + x @ x)):  # NaN, inf (or beyond 1e154)
                self.stopped = f"non-finite state at t = {t_next:.6f} s (sample not published)"
                reason = self.stopped
            else:
                self.k = k1
                xi, al = y[_I["xi"]], y[_I["alpha"]]
                lx, la = self.cfg["amplitude_limit_xi"], self.cfg["amplitude_limit_alpha"]
                reason = None
                if abs(xi) >= lx or abs(al) >= la:
                    reason = self.stopped = (
                        f"amplitude limit at t = {t_next:.6f} s: |xi| = {abs(xi):.4g} (limit "
                        f"{lx:g}), |alpha| = {abs(al):.4g} rad (limit {la:g}); "
                        "call /simulator/reset"
                    )
        if reason is None or self.k == k1:
            self._publish_sample(self.t0_ns + k1 * self.dt_ns, y)
        if reason is not None:
            self.get_logger().error(f"integration stopped: {reason}")
            self._publish_diagnostics()
            return False
        return True

    def _publish_sample(self, ns: int, y: np.ndarray) -> None:
        v = y.tolist()
        if self.cdr is not None:  # serialized bytes, published raw (same bytes on the wire)
            sec, nsec = divmod(ns, 1_000_000_000)
            msgs = self.cdr.pack(sec, nsec, *(v[i] for i in _TELEMETRY_OUT))
        else:
            msgs = telemetry_messages(_stamp(ns), *(v[i] for i in _TELEMETRY_OUT))
        self.pub_js.publish(msgs[0])
        self.pub_phase.publish(msgs[1])
        self.pub_n.publish(msgs[2])
        self.pub_aero.publish(msgs[3])
        self._publish_clock(ns)

    def _publish_clock(self, ns: int, force: bool = False) -> None:
        if self.pub_clock is None:
            return
        period = round(self.cfg["clock_period_s"] * 1e9)
        if force or self.last_clock_ns is None or ns - self.last_clock_ns >= period:
            self.m_clock.clock = _stamp(ns)
            self.pub_clock.publish(self.m_clock)
            self.last_clock_ns = ns

    # ---- configuration and flutter -------------------------------------------------------
    def _flutter_worker(self):
        while True:
            item = self.flutter_q.get()
            if item is None:
                return
            self._publish_config(*item)

    def _publish_config(self, wing: Wing, stamp: float) -> None:
        """Publish /wing/config; the flutter point is solved once per configuration (cached)."""
        key = tuple(sorted(wing.values.items()))
        if key not in self.flutter_cache:
            try:
                self.flutter_cache[key] = flutter(wing, "statespace")
            except Exception as e:  # a solver failure must not take the node down
                self.get_logger().error(f"flutter solver failed: {e}")
                self.flutter_cache[key] = None
        fr = self.flutter_cache[key]
        derived = {
            "b_m": wing.b,
            "omega_alpha_rad_s": wing.omega_alpha,
            "U_m_s": wing.U,
            "U_inf_m_s": wing.U_inf,
            "V": wing.V,
            "V_F": _finite_or_none(fr.V_F) if fr else None,
            "U_F_m_s": _finite_or_none(fr.U_F_m_s) if fr else None,
            "omega_F_rad_s": _finite_or_none(fr.omega_F_rad_s) if fr else None,
        }
        doc = {"schema": CONFIG_SCHEMA, "params": wing.values, "derived": derived, "stamp": stamp}
        self.pub_config.publish(String(data=json.dumps(doc, allow_nan=False)))

    def _on_set_parameters(self, params) -> SetParametersResult:
        wing_changes, node_changes = {}, {}
        try:
            for p in params:
                if p.name in SPECS:
                    wing_changes[p.name] = p.value
                elif p.name in NODE_SPECS:
                    node_changes[p.name] = ros_params.check(NODE_SPECS[p.name], p.value)
            new_wing = model = disc = None
            if wing_changes:  # the model and its matrix exponential are formed outside the lock
                new_wing = self.wing.replace(**wing_changes)
                model = build(new_wing, self.st.model.tau_w)
                disc = Stepper.prepare(model, self._h(new_wing))
        except ValueError as e:
            reason = str(e).splitlines()[0]
            self.get_logger().warning(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        with self.lock:
            self.cfg.update(node_changes)
            if "rate_factor" in node_changes:
                self.resync = True
            if "max_events_per_s" in node_changes:
                self.bucket = TokenBucket(node_changes["max_events_per_s"])
            if new_wing is not None:
                if model.tau_w != self.st.model.tau_w:  # a gust arrived meanwhile: rare
                    model, disc = model.with_gust(self.st.model.tau_w), None
                self.st.set_model(model, self._h(new_wing), disc)
                self.wing = new_wing
                self.gen += 1
                stamp = self._t(self.k)
        if new_wing is not None:
            self.get_logger().info(
                f"wing changed ({', '.join(f'{k} = {v}' for k, v in wing_changes.items())}): "
                f"V = {new_wing.V:.6g}, U = {new_wing.U:.6g} m/s"
            )
            self.flutter_q.put((new_wing, stamp))
        return SetParametersResult(successful=True)

    # ---- events --------------------------------------------------------------------------
    def _send_feedback(self, eid, accepted: bool, reason: str, **extra) -> None:
        with self.pub_lock:
            self.pub_fb.publish(String(data=events.feedback(eid, accepted, reason, **extra)))

    def _refuse(self, eid, reason: str) -> None:
        self.n["refused"] += 1
        self.get_logger().warning(f"event {eid!r} refused: {reason}")
        self._send_feedback(eid, False, reason)

    def _gust_tau_ws(self) -> set:
        active = {ld.tau_w for ld in self.st.loads.loads if ld.tau_w is not None}
        return active | {
            (e.tau_w if e.kind == "gust_traveling" else 1.0)
            for _, _, e, _, _ in self.pending
            if e.kind.startswith("gust")
        }

    def _on_event(self, msg: String) -> None:
        with self.lock:
            token = self.bucket.take()
            try:
                ev = events.parse_event(msg.data)
            except events.EventError as e:
                return self._refuse(e.event_id, str(e))
            if not token:
                return self._refuse(
                    ev.id, f"rate limit: more than {self.cfg['max_events_per_s']:g} events/s"
                )
            if self.stopped:
                return self._refuse(ev.id, "simulator stopped (amplitude limit); reset first")
            if ev.id in self.seen_ids:
                return self._refuse(ev.id, f"duplicate id '{ev.id}'")
            t_now = self._t(self.k)
            t_start = t_now if ev.t_start is None else ev.t_start
            if t_start < t_now:
                return self._refuse(
                    ev.id, f"t_start = {t_start:.9g} s is in the past (sim time {t_now:.9g} s)"
                )
            lead = self.cfg["max_event_lead_s"]
            if t_start - t_now > lead:
                return self._refuse(
                    ev.id,
                    f"t_start = {t_start:.9g} s is more than max_event_lead_s = {lead:g} s ahead "
                    f"of sim time {t_now:.9g} s",
                )
            if ev.kind.startswith("gust"):
                tw = ev.tau_w if ev.kind == "gust_traveling" else 1.0
                others = self._gust_tau_ws() - {tw}
                if others:
                    return self._refuse(
                        ev.id, f"gust with tau_w = {tw:g} while a gust with tau_w = "
                        f"{min(others):g} is active or pending; reset first",
                    )  # fmt: skip
            tau_start = self.st.tau + (t_start - t_now) * self.wing.U / self.wing.b
            heapq.heappush(self.pending, (t_start, self.seq, ev, tau_start, self.gen))
            self.seq += 1
            self.seen_ids.add(ev.id)
            self.n["accepted"] += 1
        self.get_logger().info(f"event '{ev.id}' ({ev.kind}) accepted for t = {t_start:.9g} s")
        self._send_feedback(ev.id, True, "accepted", t_start=t_start, tau_start=tau_start)

    # ---- reset and diagnostics -----------------------------------------------------------
    def _on_reset(self, request, response):
        with self.lock:
            self.st.reset()
            dropped = [e.id for _, _, e, _, _ in self.pending]
            self.pending.clear()
            was = self.stopped
            self.stopped = None
            self.resync = True
            self.n["resets"] += 1
            t_now, wing = self._t(self.k), self.wing
        for eid in dropped:
            self._send_feedback(eid, False, "dropped by reset")
        self.flutter_q.put((wing, t_now))
        response.success = True
        response.message = f"state at rest at t = {t_now:.9g} s" + (
            f" (cleared stop: {was})" if was else ""
        )
        self.get_logger().info(response.message)
        return response

    def _publish_diagnostics(self) -> None:
        with self.lock:
            k, stopped, n = self.k, self.stopped, dict(self.n)
            pending, wing = len(self.pending), self.wing
        st = DiagnosticStatus(name="simulator: integration", hardware_id="aeroelastic_ros")
        holding = self.holding
        if stopped:
            st.level, st.message = DiagnosticStatus.ERROR, f"stopped: {stopped}"
        elif holding:
            st.level, st.message = DiagnosticStatus.OK, holding
        elif n["resyncs"] > self.resync_reported:
            st.level, st.message = DiagnosticStatus.WARN, "falling behind real time (re-anchored)"
            self.resync_reported = n["resyncs"]
        else:
            st.level, st.message = DiagnosticStatus.OK, "running"
        values = {
            "sim_time_s": f"{self._t(k):.9f}",
            "samples": k + 1,
            "late_ticks_caught_up": n["late"],
            "resyncs": n["resyncs"],
            "events_accepted": n["accepted"],
            "events_applied": n["applied"],
            "events_refused": n["refused"],
            "events_pending": pending,
            "resets": n["resets"],
            "state": "stopped" if stopped else "holding" if holding else "running",
            "rate_factor": f"{self.cfg['rate_factor']:g}",
            "dt_s": f"{self.dt:g}",
            "V": f"{wing.V:.9g}",
            "U_m_s": f"{wing.U:.9g}",
        }
        st.values = [KeyValue(key=key, value=str(v)) for key, v in values.items()]
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = _stamp(self.t0_ns + k * self.dt_ns)
        with self.pub_lock:
            self.pub_diag.publish(msg)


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
