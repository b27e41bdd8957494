"""flutter_monitor node: a thin shell around :class:`~aeroelastic_ros.core.monitor.MonitorCore`.

Takes every ``wing/phase`` sample (reliable, drained in bulk every ``drain_period_s``; with
``sweep_pitch`` = 1 also ``wing/joint_states`` for α), ``wing/config``, ``wing/events`` and
``wing/event_feedback``, and publishes

- ``/diagnostics``: status ``flutter_monitor: phase space`` every ``diagnostic_period_s`` and at
  once when the verdict changes (OK for a stable focus, quiet or undetermined orbit, WARN for a
  limit cycle / centre, ERROR for an unstable focus), stamped with the sim time judged up to,
  with the loss accounting of its inputs (``phase_received``, ``phase_lost``, ...); and status
  ``flutter_monitor: sweep`` with the modes identified at the latest speed step;
  (or, WARN, why a step was not identified: ``result`` = refused, ``reason``, ``repeat`` = yes
  when flying the test point again may give it: lost samples, an identification abandoned by
  the worker's watchdog after ``sweep_timeout_s``; ``abandoned_identifications`` counts those);
- ``wing/flutter_estimate`` (``aeroelastic_msgs/FlutterEstimate``) once per cycle: ζ, ω (rad/s),
  amplitude of ξ with their standard errors, the speed and the verdict;
- ``wing/flutter_prediction`` (``aeroelastic_msgs/FlutterPrediction``, latched) from the third
  identified speed on: the predicted flutter speed (ZW margin, or the damping extrapolation,
  flagged unreliable) and its 95 % bounds. The mapping is :mod:`aeroelastic_ros.flutter_messages`.

Identification runs in a worker process (:mod:`aeroelastic_ros.core.sweep_worker`).
"""

from __future__ import annotations

import math
import sys

import scipy.linalg  # noqa: F401  for the trigger's pencil check: at start, not in a drain
from aeroelastic_msgs.msg import FlutterEstimate, FlutterPrediction
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from .. import flutter_messages as fm
from ..core.monitor import MONITOR_SPECS, NODE_SPECS, MonitorCore
from ..core.monitor_status import phase_status, prediction_values, refused_status, sweep_status
from ..core.sweep_worker import IdentificationTimeout, SweepWorker
from ..core.telemetry import read_string
from ..model.verdicts import LIMIT_CYCLE, UNSTABLE
from . import qos, runner
from .base import AeroNode

NODE_NAME = "flutter_monitor"
DYNAMIC = (*MONITOR_SPECS, "diagnostic_period_s")


def level_of(verdict: str) -> str:
    """'ok', 'warn' or 'error' for a verdict."""
    return "error" if verdict == UNSTABLE else "warn" if verdict == LIMIT_CYCLE else "ok"


class FlutterMonitor(AeroNode):
    """See the module docstring."""

    def __init__(self):
        super().__init__(NODE_NAME, {**MONITOR_SPECS, **NODE_SPECS}, DYNAMIC)
        p = self.p
        self.core = MonitorCore({k: p[k] for k in MONITOR_SPECS}, p["decay_window_s"],
                                p["min_decay_s"], p["max_lost_samples"])  # ValueError  # fmt: skip
        self.sweep = SweepWorker(p["sweep_bootstrap"], self._on_step, self._on_step_error,
                                 timeout_s=p["sweep_timeout_s"])  # fmt: skip
        self.counts = {"identified_steps": 0, "failed_steps": 0, "reported_steps": 0}
        self.last_step: dict = {}
        self._steps: list = []  # identified steps waiting to be reported
        tq = qos.profile(p["phase_depth"])
        self.phase_sub = self.create_polled_subscription(PointStamped, qos.PHASE, tq)
        self.joint_sub = (
            self.create_polled_subscription(JointState, qos.JOINT_STATES, tq)
            if p["sweep_pitch"]
            else None
        )
        streams = {qos.PHASE: self.core.phase}
        if self.joint_sub is not None:
            streams[qos.JOINT_STATES] = self.core.alpha
        self.watch_loss({self.resolve_topic_name(t): c for t, c in streams.items()})
        self.create_subscription(String, qos.CONFIG, self._on_config, qos.LATCHED)
        self.create_subscription(String, qos.EVENTS_TOPIC, self._on_event, qos.EVENTS, raw=True)
        self.create_subscription(String, qos.FEEDBACK, self._on_feedback, qos.EVENTS, raw=True)
        self.pub_est = self.create_publisher(FlutterEstimate, qos.ESTIMATE, qos.EVENTS)
        self.pub_pred = self.create_publisher(FlutterPrediction, qos.PREDICTION, qos.LATCHED)
        self.create_timer(p["drain_period_s"], self.drain, clock=self.steady)
        self._diag_timer = self.create_timer(p["diagnostic_period_s"], self.publish_diagnostics,
                                             clock=self.steady)  # fmt: skip
        self.on_change(self._on_change)
        self.get_logger().info(
            f"monitoring {self.phase_sub.topic_name} (reliable, depth {p['phase_depth']}, taken "
            f"every {p['drain_period_s']:g} s); zeta_threshold={p['zeta_threshold']:g}"
        )

    # ---- parameters ---------------------------------------------------------------------
    def _on_change(self, values: dict) -> str | None:
        mon = {k: v for k, v in values.items() if k in MONITOR_SPECS}
        if mon:
            try:
                new = {**{k: self.p[k] for k in MONITOR_SPECS}, **mon}
                self.core.set_params(new)  # ValueError: refused, nothing changed
            except (ValueError, TypeError) as e:
                return str(e).splitlines()[0]
            self.get_logger().info("monitor reset: parameters changed")
        if "diagnostic_period_s" in values:
            self._diag_timer.cancel()
            period = values["diagnostic_period_s"]
            self._diag_timer = self.create_timer(
                period, self.publish_diagnostics, clock=self.steady
            )
        return None

    # ---- inputs -------------------------------------------------------------------------
    def drain(self) -> None:
        """Take every queued sample (α first, so a decay has both), judge, publish."""
        if self.joint_sub is not None:
            self.core.on_joint_states(self.take(self.joint_sub))
        estimates, changes, done = self.core.on_phase(self.take(self.phase_sub))
        for e in estimates:
            fields = fm.estimate_fields(e, self.core.config)  # None: not finite, not sent
            if fields is not None:
                m = fm.fill(FlutterEstimate(), fields, round(e.t * 1e9), fm.ESTIMATE_FRAME)
                self.pub_est.publish(m)
        self._submit(done)
        self._report_steps()
        while self.core.errors:
            self.get_logger().error(self.core.errors.pop(0))
        for state in changes:  # each change of verdict, stamped with its own time
            self.publish_diagnostics(state)

    def _submit(self, windows) -> None:
        """Each finished window to the worker, or refused now (it lost samples)."""
        for w in windows:
            reason = self.core.refusal(w)
            if reason is None:
                self.sweep.submit(w)
            else:
                self._steps.append(("refused", w, reason, True))
        self._report_steps()

    def _on_config(self, msg) -> None:
        self.drain()  # the samples of the old configuration first
        line, done, new_sweep = self.core.on_config(msg.data)
        if line is None:
            return
        (self.get_logger().warning if "ignored" in line else self.get_logger().info)(line)
        self._submit(done)
        if new_sweep:
            self.sweep.new_sweep()

    def _on_event(self, raw: bytes) -> None:
        self._submit(self.core.on_event(read_string(raw)))

    def _on_feedback(self, raw: bytes) -> None:
        self.drain()
        self._submit(self.core.on_feedback(read_string(raw)))

    # ---- the sweep (on the worker's result thread) --------------------------------------
    def _on_step(self, window, t, alpha, point, pred) -> None:
        self._steps.append(("ok", window, t, alpha, point, pred))  # published by the executor

    def _report_steps(self) -> None:
        while self._steps:
            kind, *args = self._steps.pop(0)
            if kind == "ok":
                self._report(*args)
            else:
                self._report_refused(*args)

    def _report_refused(self, window, reason: str, repeat: bool) -> None:
        self.counts["failed_steps"] += 1  # not used: refused data or identification
        self.counts["reported_steps"] += 1
        self.last_step = refused_status(window, reason, repeat, self.counts["reported_steps"])
        self.get_logger().warning(self.last_step.pop("_log"))
        self.publish_diagnostics()

    def _report(self, window, t, alpha, point, pred) -> None:
        self.counts["identified_steps"] += 1
        self.counts["reported_steps"] += 1
        self.last_step = sweep_status(window, t, alpha, point, pred, self.counts["reported_steps"])
        self.get_logger().info(self.last_step.pop("_log"))
        fields = fm.prediction_fields(pred, window.speed, self.core.config) if pred else None
        if fields is not None:  # None: not finite, and no NaN or inf goes on a topic
            ns = round(t[-1] * 1e9)
            self.pub_pred.publish(fm.fill(FlutterPrediction(), fields, ns, fm.PREDICTION_FRAME))
        self.publish_diagnostics()

    def _on_step_error(self, window, error) -> None:
        """On the worker's result or watchdog thread: reported by the executor's next drain."""
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        self._steps.append(("refused", window, reason, isinstance(error, IdentificationTimeout)))

    # ---- outputs ------------------------------------------------------------------------
    def publish_diagnostics(self, state: dict | None = None) -> None:
        """The statuses now, or as of ``state`` (a change of verdict, stamped at its time)."""
        core = self.core
        changed = state is not None
        state = state if changed else core.mon.state()
        extra = dict(core.counts, **self.counts, **self.sweep.counts,
                     rejected_samples=core.mon.rejected)  # fmt: skip
        extra.update(core.stream_values())
        extra.update(prediction_values(self.sweep.prediction, len(self.sweep.points)))
        extra.update({f"sweep_{k}": v for k, v in core.tracker.counts.items()})
        level, msg, values = phase_status(state, extra, level_of(state["verdict"]))
        statuses = [self.status("phase space", level, msg, values), self.loss_status()[2]]
        if self.last_step:
            statuses.append(self.status("sweep", self.last_step["level"],
                                        self.last_step["message"],
                                        self.last_step["values"]))  # fmt: skip
        t = state["verdict_time"] if changed else state["t_last"]
        self.publish_status(*statuses, stamp_ns=round(t * 1e9) if math.isfinite(t) else None)

    def destroy_node(self):
        self.sweep.close()
        return super().destroy_node()


def main(argv=None) -> int:
    """Console entry point: ``flutter_monitor [--ros-args -p name:=value ...]``."""
    from rclpy.exceptions import ParameterException

    refused = (ValueError, TypeError, ParameterException)
    return runner.run_node(NODE_NAME, argv, FlutterMonitor, refused=refused)[0]


if __name__ == "__main__":
    sys.exit(main())
