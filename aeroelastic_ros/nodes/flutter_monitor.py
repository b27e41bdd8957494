"""flutter_monitor node: the phase-space verdict on ``/wing/phase`` as diagnostics and estimates.

Feeds every ``/wing/phase`` sample (x = ξ, y = ξ', z = N, stamp = sim time) to a
:class:`~aeroelastic_ros.model.phase_space.PhaseSpaceMonitor` and publishes

- ``/diagnostics`` (status ``flutter_monitor: phase space``) every ``diagnostic_period_s`` and at
  once when the verdict changes: OK for a stable focus, quiet or undetermined orbit, WARN for a
  limit cycle / centre, ERROR for an unstable focus. ``header.stamp`` is the sim stamp of the
  last sample processed, i.e. the time the verdict refers to (the node clock before any sample);
- ``/wing/flutter_estimate`` once per cycle (at each ξ' = 0 section above the centre):
  x = ζ, y = ω (rad/s), z = amplitude of ξ, stamped with the sample that completed the cycle.

``/wing/config`` (latched) resets the monitor whenever its params or stamp change (new speed,
reset); samples stamped before that config are dropped as belonging to the old one. Its derived
``omega_F_rad_s`` (or ``omega_alpha_rad_s``) sets the monitor's initial period guess.

The phase subscription is **reliable** with a deep queue (``phase_depth``, default 1000 = 1 s at
1 kHz), not best effort: the cycle fits need contiguous samples, a dropped run of samples would
bias a window, and the monitor costs a few µs per sample so it does not hold the publisher back.
Non-finite samples are ignored and counted (``rejected_samples``).

Flutter speed from the response (issue 7): the node also follows ``/wing/events`` and
``/wing/event_feedback``; after each accepted pulse (blast, sonic boom, 1-cosine gust) it gathers
the free decay from the end of the pulse for ``decay_window_s`` (ξ from ``/wing/phase``; with
``sweep_pitch`` = 1 also α from ``/wing/joint_states``, which pays off with noisy measurements but
doubles the message rate), identifies both modes on a worker thread and feeds a
:class:`~aeroelastic_ros.model.sweep.SweepPredictor` with the speed from ``/wing/config``
(U∞ in m/s for a dimensional wing, V for a section). From the third speed on it publishes
``/wing/flutter_prediction`` (latched): x = predicted flutter speed (ZW margin, or the damping
extrapolation if ZW finds no zero), y, z = its 95 % bounds, only when all three are finite; the
diagnostics carry ``predicted_V_F``, ``interval``, ``flutter_margin``, ``method``. A change of any
parameter but the speed starts a new sweep.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import fields, replace

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only contend

import numpy as np  # noqa: E402

from .. import contracts as events  # noqa: E402
from ..model.phase_space import (  # noqa: E402
    LIMIT_CYCLE,
    UNSTABLE,
    MonitorParams,
    PhaseSpaceMonitor,
)
from ..model.sweep import SweepTracker, sweep_step, worker_init  # noqa: E402
from . import runner  # noqa: E402

NODE_NAME = "flutter_monitor"
STATUS_NAME = "flutter_monitor: phase space"
CONFIG_SCHEMA = "aeroelastic_ros/config@1"

# MonitorParams field -> (description, low, high); the defaults are MonitorParams' own.
MONITOR_PARAMS = {
    "zeta_threshold": ("|zeta| needed beyond significance for a stable/unstable call", 0.0, 0.5),
    "significance": ("standard errors by which zeta must clear zero for that call", 0.0, 100.0),
    "centre_band": ("centre: |zeta| + k*SE must stay inside this band", 1e-6, 0.5),
    "centre_min_cycles": ("centre: the windows must cover this many cycles", 1.0, 100.0),
    "window_half_cycles": ("envelope points (two per cycle) in the slope fit", 3, 1000),
    "min_half_cycles": ("fewer envelope points than this: undetermined", 3, 1000),
    "fast_half_cycles": ("growth is also tested on just the latest this many points", 3, 1000),
    "period_tolerance": ("relative spread of periods above which modes are mixed", 1e-3, 10.0),
    "quiet_amplitude": ("absolute floor on the amplitude of xi (-)", 1e-300, 1e6),
    "quiet_snr": ("amplitude below quiet_snr x its noise standard error: quiet", 0.0, 1e6),
    "max_point_se": ("envelope points less certain than this (relative) are unused", 1e-6, 1e6),
    "hysteresis_rel": ("an extreme needs a reversal of this fraction of the last swing", 0.0, 0.99),
    "hysteresis_sigma": ("... and of this many noise standard deviations", 0.0, 100.0),
    "smoothing_ratio": ("trigger low-pass cut-off over the cycle frequency", 1.0, 1e6),
    "initial_period_s": ("period assumed before one is measured (s)", 1e-4, 1e4),
    "min_period_s": ("shorter cycles are noise and ignored (s)", 1e-6, 1e4),
    "max_period_s": ("longer cycles restart the history (s)", 1e-3, 1e6),
    "max_gap_s": ("a gap between samples longer than this restarts the monitor (s)", 1e-6, 1e6),
    "stale_periods": ("no extreme for this many periods: quiet", 1.0, 1e6),
    "noise_memory_samples": ("time constant of the noise estimate (samples)", 1.0, 1e9),
    "max_fit_samples": ("longer windows are fitted on every k-th sample", 16, 10**7),
    "pencil_order": ("exponentials in the matrix-pencil check of a growth call", 2, 16),
    "mix_ratio": ("a second mode this strong forbids a growth call on few points", 1e-6, 10.0),
    "pencil_samples_per_period": ("decimation of the matrix-pencil check", 6.0, 200.0),
}
NODE_PARAMS = {  # name -> (default, description, low, high, read_only)
    "diagnostic_period_s": (
        1.0,
        "period of the regular /diagnostics (s, steady clock)",
        0.05,
        60.0,
    ),
    "phase_depth": (1000, "queue depth of the reliable /wing/phase subscription", 10, 1_000_000),
    "decay_window_s": (1.5, "free decay identified after each pulse (s, sim time)", 0.2, 60.0),
    "min_decay_s": (0.5, "a decay cut short by a new config is used if this long (s)", 0.1, 60.0),
    "sweep_bootstrap": (200, "bootstrap replicates of each identification (0: none)", 0, 2000),
    "sweep_pitch": (0, "1: also identify from alpha (/wing/joint_states), for noisy data", 0, 1),
}
READ_ONLY = ("phase_depth", "decay_window_s", "min_decay_s", "sweep_bootstrap", "sweep_pitch")


def monitor_params(values: dict) -> MonitorParams:
    """MonitorParams from {name: value}; ValueError with a one-line reason if out of range."""
    return MonitorParams(
        **{f.name: values[f.name] for f in fields(MonitorParams) if f.name in values}
    )


def level_of(verdict: str) -> str:
    """'ok', 'warn' or 'error' for a verdict."""
    if verdict == UNSTABLE:
        return "error"
    if verdict == LIMIT_CYCLE:
        return "warn"
    return "ok"


def _num(v: float, fmt: str = ".6g") -> str:
    return format(v, fmt) if isinstance(v, int | float) and math.isfinite(v) else "n/a"


def status_values(state: dict, extra: dict) -> list[tuple[str, str]]:
    """The key/value pairs of the status: no 'nan' ever, unknowns are 'n/a'."""
    out = [
        ("verdict", state["verdict"]),
        ("damping_ratio", _num(state["damping_ratio"])),
        ("damping_ratio_se", _num(state["damping_ratio_se"])),
        ("frequency_rad_s", _num(state["frequency_rad_s"])),
        ("amplitude", _num(state["amplitude"])),
        ("cycles", str(state["cycles"])),
        ("verdict_stamp", _num(state["verdict_time"], ".9g")),
        ("samples", str(state["samples"])),
    ]
    out += [(k, str(v)) for k, v in extra.items()]
    return out


def prediction_values(pred, points: int) -> dict:
    """The sweep's diagnostic values (strings, 'n/a' where unknown)."""
    if pred is None:
        keys = ("predicted_V_F", "interval", "flutter_margin", "method", "predicted_V_F_damping")
        return {**dict.fromkeys(keys, "n/a"), "sweep_points": str(points)}
    best = pred.best
    upper = "inf" if best.upper == math.inf else _num(best.upper)
    return {
        "predicted_V_F": _num(best.V_F),
        "interval": f"[{_num(best.lower)}, {upper}]",
        "flutter_margin": _num(pred.margin),
        "method": best.method if best.ok else "n/a",
        "predicted_V_F_damping": _num(pred.damping.V_F),
        "sweep_points": str(points),
    }


def status_message(state: dict) -> str:
    z, se, w = state["damping_ratio"], state["damping_ratio_se"], state["frequency_rad_s"]
    msg = state["verdict"]
    if math.isfinite(z):
        msg += f": zeta = {z:.4f} +/- {se:.4f}"
    if math.isfinite(w):
        msg += f", omega = {w:.4g} rad/s"
    return msg + f", {state['cycles']} cycles"


def parse_config(text: str) -> tuple[object, float | None]:
    """(key identifying the configuration, initial period guess s or None); ValueError if bad."""
    d = json.loads(text)
    if not isinstance(d, dict) or d.get("schema") != CONFIG_SCHEMA:
        raise ValueError(f"not a {CONFIG_SCHEMA} document")
    stamp = d.get("stamp")
    if isinstance(stamp, bool) or not isinstance(stamp, int | float) or not math.isfinite(stamp):
        raise ValueError("config stamp missing or not a finite number")
    key = (json.dumps(d.get("params"), sort_keys=True), float(stamp))
    derived = d.get("derived") or {}
    period = None
    for name in ("omega_F_rad_s", "omega_alpha_rad_s"):
        w = derived.get(name) if isinstance(derived, dict) else None
        if isinstance(w, int | float) and not isinstance(w, bool) and math.isfinite(w) and w > 0:
            period = 2.0 * math.pi / w
            break
    return key, period


def _make_node_class():
    """Build the rclpy node class (rclpy imported only when the node runs)."""
    import multiprocessing
    import threading
    from collections import deque

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        SetParametersResult,
    )
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from . import qos

    levels = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN}
    levels["error"] = DiagnosticStatus.ERROR

    def descriptor(name, desc, lo, hi, read_only=False) -> ParameterDescriptor:
        d = ParameterDescriptor(name=name, description=desc, read_only=read_only)
        d.additional_constraints = f"in [{lo:g}, {hi:g}]"
        if isinstance(lo, int) and isinstance(hi, int):
            d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
        else:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
        return d

    class FlutterMonitor(Node):
        """See the module docstring."""

        def __init__(self):
            super().__init__(NODE_NAME)
            defaults = MonitorParams()
            for name, (desc, lo, hi) in MONITOR_PARAMS.items():
                self.declare_parameter(
                    name, getattr(defaults, name), descriptor(name, desc, lo, hi)
                )
            for name, (default, desc, lo, hi) in NODE_PARAMS.items():
                ro = name in READ_ONLY
                self.declare_parameter(name, default, descriptor(name, desc, lo, hi, ro))
            refusal = runner.unknown_keys(self, self._parameters)
            if refusal:
                raise ValueError(refusal)
            self._params = monitor_params(self._values())  # ValueError: bad combination
            self._period_guess: float | None = None
            self.mon = PhaseSpaceMonitor(self._params)
            self._config_key = None
            self._t_config = -math.inf
            self._counts = {"dropped_old_samples": 0, "bad_config": 0, "resets": 0}
            depth = int(self.get_parameter("phase_depth").value)
            phase_qos = qos.profile(depth)
            self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
            self._pub_est = self.create_publisher(
                Vector3Stamped, "/wing/flutter_estimate", qos.EVENTS
            )
            self.create_subscription(PointStamped, "/wing/phase", self._on_phase, phase_qos)
            self.create_subscription(String, "/wing/config", self._on_config, qos.LATCHED)
            # the sweep: pulses, their acceptance, α (raw: decoded only while a decay is gathered)
            self.tracker = SweepTracker(
                float(self.get_parameter("decay_window_s").value),
                min(
                    float(self.get_parameter("min_decay_s").value),
                    float(self.get_parameter("decay_window_s").value),
                ),
            )
            # identification runs in a worker process: in a thread it would take the GIL from
            # the executor, which then loses samples of the next decay on a busy machine
            self._n_boot = int(self.get_parameter("sweep_bootstrap").value)
            self._pool = multiprocessing.get_context("spawn").Pool(1, initializer=worker_init)
            self._pool.apply_async(int)  # start the worker (imports numpy, scipy) ahead of need
            self._lock = threading.Lock()
            self._queue: deque = deque()  # (sweep generation, window) waiting for the worker
            self._busy = False
            self._gen = 0
            self._points: list = []
            self._prediction = None
            self._sweep_points = 0
            self._counts.update(identified_steps=0, failed_steps=0, bad_events=0)
            self._pub_pred = self.create_publisher(
                Vector3Stamped, "/wing/flutter_prediction", qos.LATCHED
            )
            self.create_subscription(String, "/wing/events", self._on_event, qos.EVENTS)
            self.create_subscription(String, "/wing/event_feedback", self._on_feedback, qos.EVENTS)
            if int(self.get_parameter("sweep_pitch").value):  # a second 1 kHz stream: costly
                self.create_subscription(
                    JointState, "/wing/joint_states", self._on_joint, phase_qos, raw=True
                )
            self._steady = Clock(clock_type=ClockType.STEADY_TIME)
            self._timer = self.create_timer(
                float(self.get_parameter("diagnostic_period_s").value),
                self.publish_diagnostics,
                clock=self._steady,
            )
            self.add_on_set_parameters_callback(self._on_set)
            self.add_post_set_parameters_callback(self._after_set)
            self._est = Vector3Stamped()
            self._est.header.frame_id = "phase_space"
            self.get_logger().info(
                f"monitoring /wing/phase (reliable, depth {depth}); "
                f"zeta_threshold={self._params.zeta_threshold:g}, "
                f"significance={self._params.significance:g}"
            )

        # parameters ------------------------------------------------------------------------
        def _values(self, changes=()) -> dict:
            vals = {n: self.get_parameter(n).value for n in MONITOR_PARAMS}
            vals.update({p.name: p.value for p in changes if p.name in MONITOR_PARAMS})
            return vals

        def _on_set(self, params):
            if any(p.name in MONITOR_PARAMS for p in params):
                try:
                    monitor_params(self._values(params))
                except (ValueError, TypeError) as e:
                    reason = str(e).splitlines()[0]
                    self.get_logger().warning(f"parameter change refused: {reason}")
                    return SetParametersResult(successful=False, reason=reason)
            return SetParametersResult(successful=True)

        def _after_set(self, params):
            names = {p.name for p in params}
            if names & set(MONITOR_PARAMS):
                self._params = monitor_params(self._values())
                self._reset("parameters changed")
            if "diagnostic_period_s" in names:
                self._timer.cancel()
                self._timer = self.create_timer(
                    float(self.get_parameter("diagnostic_period_s").value),
                    self.publish_diagnostics,
                    clock=self._steady,
                )

        def _reset(self, why: str) -> None:
            params = self._params
            if self._period_guess is not None:
                guess = min(max(self._period_guess, params.min_period_s), params.max_period_s)
                params = replace(params, initial_period_s=guess)
            counts = (self.mon.rejected, self.mon.restarts)
            self.mon = PhaseSpaceMonitor(params)
            self.mon.rejected, self.mon.restarts = counts
            self._counts["resets"] += 1
            self.get_logger().info(f"monitor reset: {why}")

        # inputs ----------------------------------------------------------------------------
        def _on_config(self, msg) -> None:
            try:
                key, period = parse_config(msg.data)
            except (ValueError, TypeError) as e:
                self._counts["bad_config"] += 1
                self.get_logger().warning(f"/wing/config ignored: {str(e).splitlines()[0]}")
                return
            if key == self._config_key:
                return
            done, new_sweep = self.tracker.on_config(json.loads(msg.data))
            if done is not None:
                self._submit(done)
            if new_sweep:
                self._new_sweep()
            self._config_key, self._t_config = key, key[1]
            self._period_guess = period
            before = self.mon.verdict
            self._reset(f"configuration of t = {key[1]:.6g} s")
            if self.mon.verdict != before:
                self.publish_diagnostics()

        def _on_phase(self, msg) -> None:
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if t < self._t_config:
                self._counts["dropped_old_samples"] += 1
                return
            p = msg.point
            before = self.mon.verdict
            try:
                estimates = self.mon.update(t, p.x, p.y, p.z)
            except Exception as e:  # a monitor bug must not take the safety node down
                self.get_logger().error(f"monitor failed on a sample, reset: {e}")
                self._reset("internal error")
                return
            for e in estimates:
                if e.section == "max" and all(map(math.isfinite, (e.zeta, e.omega_rad_s))):
                    self._publish_estimate(e)
            if self.tracker.collecting and math.isfinite(p.x):
                st = msg.header.stamp
                done = self.tracker.on_xi(st.sec * 1_000_000_000 + st.nanosec, p.x)
                if done is not None:
                    self._submit(done)
            if self.mon.verdict != before:
                self.publish_diagnostics()

        def _on_joint(self, raw) -> None:
            if not self.tracker.collecting:
                return
            msg = deserialize_message(raw, JointState)
            names = list(msg.name)
            i = names.index("pitch") if "pitch" in names else 1
            if len(msg.position) > i:
                st = msg.header.stamp
                self.tracker.on_alpha(st.sec * 1_000_000_000 + st.nanosec, msg.position[i])

        def _on_event(self, msg) -> None:
            try:
                ev = events.parse_event(msg.data)
            except events.EventError:
                self._counts["bad_events"] += 1  # the simulator tells the sender why
                return
            done = self.tracker.on_event(ev.kind, ev.id, ev.tau_p)
            if done is not None:
                self._submit(done)

        def _on_feedback(self, msg) -> None:
            try:
                d = json.loads(msg.data)
            except ValueError:
                return
            if not isinstance(d, dict) or d.get("schema") != events.FEEDBACK_SCHEMA:
                return
            done = self.tracker.on_feedback(
                d.get("id"), d.get("accepted") is True, d.get("t_start")
            )
            if done is not None:
                self._submit(done)

        # the sweep (worker process: identification takes ~1 s with the bootstrap) ---------
        def _submit(self, window) -> None:
            with self._lock:
                self._queue.append((self._gen, window))
                if not self._busy:
                    self._next_locked()

        def _new_sweep(self) -> None:
            with self._lock:
                self._gen += 1
                self._points, self._prediction, self._sweep_points = [], None, 0

        def _next_locked(self) -> None:
            """Hand the oldest current window to the worker (one at a time: each step needs
            the points of the steps before it)."""
            while self._queue:
                gen, w = self._queue.popleft()
                if gen != self._gen:
                    continue  # from a sweep that has since been abandoned
                t, xi, alpha = w.arrays()
                args = (list(self._points), w.speed, t, xi, alpha, self._n_boot)
                try:
                    self._pool.apply_async(
                        sweep_step,
                        args,
                        callback=lambda r, g=gen, w=w, t=t, a=alpha: self._done(
                            r, None, g, w, t, a
                        ),
                        error_callback=lambda e, g=gen, w=w, t=t, a=alpha: self._done(
                            None, e, g, w, t, a
                        ),
                    )
                except ValueError:  # the pool is closed: the node is stopping
                    break
                self._busy = True
                return
            self._busy = False

        def _done(self, result, error, gen: int, window, t, alpha) -> None:
            """The worker's answer (on the pool's result thread)."""
            if error is not None:  # a bad decay costs this step, never the node
                self._counts["failed_steps"] += 1
                self.get_logger().warning(f"sweep: step at {window.speed:.6g} not used: {error}")
            else:
                point, points, pred = result
                with self._lock:
                    current = gen == self._gen
                    if current:
                        self._points, self._prediction = points, pred
                        self._sweep_points = len(points)
                if current:
                    self._counts["identified_steps"] += 1
                    try:
                        self._report(window, t, alpha, point, pred)
                    except Exception as e:  # never kill the pool's result thread
                        self.get_logger().error(f"sweep: reporting step failed: {e}")
            with self._lock:
                self._next_locked()

        def _report(self, window, t, alpha, point, pred) -> None:
            m = point.modes
            gaps = int(np.count_nonzero(np.diff(t) > 1.5 * np.median(np.diff(t))))
            text = (
                f"sweep: speed {window.speed:.6g} ({t.size} samples over {t[-1] - t[0]:.3f} s, "
                f"{gaps} gaps, {'xi+alpha' if alpha is not None else 'xi only'}): "
                f"zeta = {m[0].zeta:.4f}, {m[1].zeta:.4f} "
                f"at {m[0].omega:.4g}, {m[1].omega:.4g} rad/s"
            )
            if pred is not None:
                b = pred.best
                text += f"; {b.method} flutter speed {b.V_F:.6g} [{b.lower:.6g}, {b.upper:.6g}]"
                self._publish_prediction(b, float(t[-1]))
            self.get_logger().info(text)  # the diagnostics carry it from the next period on

        def _publish_prediction(self, best, t: float) -> None:
            vals = (best.V_F, best.lower, best.upper)
            if not all(math.isfinite(v) for v in vals):
                return  # no NaN or inf on a topic: the diagnostics say why
            m = Vector3Stamped()
            sec = math.floor(t)
            m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int((t - sec) * 1e9)
            m.header.frame_id = "flutter_prediction"
            m.vector.x, m.vector.y, m.vector.z = (float(v) for v in vals)
            self._pub_pred.publish(m)

        def destroy_node(self):
            self._pool.terminate()  # an identification in progress is not worth waiting for
            return super().destroy_node()

        # outputs ---------------------------------------------------------------------------
        def _publish_estimate(self, e) -> None:
            m = self._est
            sec = math.floor(e.t)
            m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int((e.t - sec) * 1e9)
            m.vector.x, m.vector.y, m.vector.z = e.zeta, e.omega_rad_s, e.amplitude
            self._pub_est.publish(m)

        def publish_diagnostics(self) -> None:
            state = self.mon.state()
            st = DiagnosticStatus(name=STATUS_NAME, hardware_id="aeroelastic_ros")
            st.level = levels[level_of(state["verdict"])]
            st.message = status_message(state)
            extra = dict(self._counts, rejected_samples=self.mon.rejected)
            extra.update(prediction_values(self._prediction, self._sweep_points))
            extra.update({f"sweep_{k}": v for k, v in self.tracker.counts.items()})
            st.values = [KeyValue(key=k, value=v) for k, v in status_values(state, extra)]
            arr = DiagnosticArray(status=[st])
            t = state["t_last"]
            if math.isfinite(t):
                sec = math.floor(t)
                arr.header.stamp.sec, arr.header.stamp.nanosec = int(sec), int((t - sec) * 1e9)
            else:
                arr.header.stamp = self.get_clock().now().to_msg()
            self._pub_diag.publish(arr)

    return FlutterMonitor


def main(argv=None) -> int:
    """Console entry point: ``flutter_monitor [--ros-args -p name:=value ...]``."""
    from rclpy.exceptions import ParameterException

    refused = (ValueError, TypeError, ParameterException)
    return runner.run_node(NODE_NAME, argv, _make_node_class(), refused=refused)[0]


if __name__ == "__main__":
    sys.exit(main())
