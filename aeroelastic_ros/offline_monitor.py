"""``fly --monitor``: the flutter monitor's outputs, computed offline from the flight's samples.

:class:`OfflineMonitor` feeds :class:`~aeroelastic_ros.core.monitor.MonitorCore` as the
flutter_monitor node does (nodes/flutter_monitor.py): the configuration, the events and their
feedback, and every ``wing/phase`` sample in takes of ``drain_period_s`` (the node's drain at
rate 1). It identifies each free decay in process with
:func:`~aeroelastic_ros.model.sweep.sweep_step` (the node hands it to a worker process) and
writes what the node publishes: ``wing/flutter_estimate`` once per cycle (FlutterEstimate),
``wing/flutter_prediction`` from the third identified speed (FlutterPrediction; both mapped by
:mod:`aeroelastic_ros.flutter_messages`), ``/diagnostics``
with the ``flutter_monitor: phase space`` status at each change of verdict (stamped at its time)
and every ``diagnostic_period_s`` of sim time (the node: of wall time), and
``flutter_monitor: sweep`` after each identified step. The parameters are those of CONFIG's
``flutter_monitor`` section, as the node reads them.
"""

from __future__ import annotations

import math

import numpy as np

from . import flutter_messages as fm
from . import topics
from .core.monitor import MONITOR_SPECS, NODE_SPECS, MonitorCore
from .core.monitor_status import phase_status, prediction_values, refused_status, sweep_status
from .model.sweep import sweep_step
from .model.verdicts import LIMIT_CYCLE, UNSTABLE

__all__ = ["OfflineMonitor"]

_LEVEL = {"ok": 0, "warn": 1, "error": 2}


def _header(ns: int, frame: str = "") -> dict:
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}


class OfflineMonitor:
    """See the module docstring; :meth:`attach` it to the flight's bag before feeding it."""

    TYPES = {
        topics.ESTIMATE: fm.ESTIMATE_TYPE,
        topics.PREDICTION: fm.PREDICTION_TYPE,
        topics.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    }

    def __init__(self, params: dict | None = None):
        p = {k: s.default for k, s in {**MONITOR_SPECS, **NODE_SPECS}.items()}
        p.update(params or {})
        self.p = p
        self.core = MonitorCore({k: p[k] for k in MONITOR_SPECS}, p["decay_window_s"],
                                p["min_decay_s"], p["max_lost_samples"])  # fmt: skip
        self.points: list = []
        self.prediction = None
        self.counts = {"identified_steps": 0, "failed_steps": 0, "reported_steps": 0}
        self.last_step: dict = {}
        self._next_diag: float | None = None
        self._take: list[bytes] = []

    @classmethod
    def for_config(cls, path: str) -> OfflineMonitor:
        """The monitor with the ``flutter_monitor`` section of a params file (checked)."""
        from .model.config import ConfigError, read_sections

        sections, _ = read_sections(path)
        given = {**sections.get("flutter_monitor", {}), **sections.get("/flutter_monitor", {})}
        specs = {**MONITOR_SPECS, **NODE_SPECS}
        try:
            return cls({k: specs[k].check(v) for k, v in given.items() if k in specs})
        except ValueError as e:
            raise ConfigError(f"{path}: {e}") from None

    def attach(self, out, channels: dict, dt_ns: int) -> None:
        """Write into ``out`` (a BulkWriter) on ``channels``; samples are ``dt_ns`` apart."""
        from mcap_ros2._dynamic import serialize_dynamic  # zeroed padding (rclpy's is not)

        from .bag.definitions import full_text

        self._cdr = {t: serialize_dynamic(n, full_text(n).decode())[n]
                     for t, n in self.TYPES.items()}  # fmt: skip
        self.out, self.ch = out, channels
        self._size = max(1, round(self.p["drain_period_s"] * 1e9 / dt_ns))  # the node's takes

    def _write(self, topic: str, ns: int, msg: dict) -> None:
        data = self._cdr[topic](msg)
        self.out.add(self.ch[topic], ns, data + bytes(-len(data) % 4))  # as the rmw pads it

    # ---- inputs -------------------------------------------------------------------------------
    def on_string(self, topic: str, ns: int, text: str) -> None:
        c = self.core
        if topic == topics.CONFIG:
            self._drain()  # the samples of the old configuration first
            _, done, new_sweep = c.on_config(text)
            if new_sweep:  # the node's worker drops what it had queued of the old sweep
                self.points, self.prediction = [], None
            else:
                self._identify(done)
        elif topic == topics.EVENTS:
            self._identify(c.on_event(text))
        elif topic == topics.FEEDBACK:
            self._drain()
            self._identify(c.on_feedback(text))

    def on_phase(self, stamps: np.ndarray, rows: np.ndarray) -> None:
        """A block of serialized PointStamped samples (structured rows), fed in takes."""
        for ns, b in zip(stamps.tolist(), rows.view(np.uint8).reshape(rows.size, -1),
                         strict=True):  # fmt: skip
            self._take.append(b.tobytes())
            if len(self._take) >= self._size:
                self._drain()
                self._periodic(ns)

    def finish(self) -> None:
        self._drain()
        self.publish_diagnostics()

    # ---- as the node --------------------------------------------------------------------------
    def _drain(self) -> None:
        if not self._take:
            return
        estimates, changes, done = self.core.on_phase(self._take)
        self._take = []
        for e in estimates:
            ns = round(e.t * 1e9)
            fields = fm.estimate_fields(e, self.core.config)
            if fields is not None:
                self._write(topics.ESTIMATE, ns, fm.as_dict(fields, ns, fm.ESTIMATE_FRAME))
        self._identify(done)
        for state in changes:
            self.publish_diagnostics(state)

    def _periodic(self, ns: int) -> None:
        period = self.p["diagnostic_period_s"]
        if self._next_diag is None:
            self._next_diag = ns / 1e9 + period
        elif ns / 1e9 >= self._next_diag:
            self._next_diag += period * max(1, math.floor((ns / 1e9 - self._next_diag) / period))
            self.publish_diagnostics()

    def _identify(self, windows) -> None:
        for w in windows:
            reason = self.core.refusal(w)
            if reason is not None:  # lost samples: as the node, refused, never identified
                self.counts["failed_steps"] += 1
                self.counts["reported_steps"] += 1
                self.last_step = refused_status(w, reason, True, self.counts["reported_steps"])
                self.last_step.pop("_log")
                self.publish_diagnostics()
                continue
            t, xi, alpha = w.arrays()
            try:
                point, self.points, self.prediction = sweep_step(
                    self.points, w.speed, t, xi, alpha, self.p["sweep_bootstrap"]
                )
            except (ValueError, np.linalg.LinAlgError) as e:  # fmt: skip
                self.counts["failed_steps"] += 1
                self.counts["reported_steps"] += 1
                self.last_step = refused_status(w, str(e).splitlines()[0], False,
                                                self.counts["reported_steps"])  # fmt: skip
                self.last_step.pop("_log")
                self.publish_diagnostics()
                continue
            self.counts["identified_steps"] += 1
            self.counts["reported_steps"] += 1
            self.last_step = sweep_status(w, t, alpha, point, self.prediction,
                                          self.counts["reported_steps"])  # fmt: skip
            self.last_step.pop("_log")
            pred = self.prediction
            fields = fm.prediction_fields(pred, w.speed, self.core.config) if pred else None
            if fields is not None:
                ns = round(t[-1] * 1e9)
                self._write(topics.PREDICTION, ns, fm.as_dict(fields, ns, fm.PREDICTION_FRAME))
            self.publish_diagnostics()

    def publish_diagnostics(self, state: dict | None = None) -> None:
        core, changed = self.core, state is not None
        state = state if changed else core.mon.state()
        extra = {**core.counts, **self.counts, "rejected_samples": core.mon.rejected,
                 **core.stream_values(), **prediction_values(self.prediction, len(self.points)),
                 **{f"sweep_{k}": v for k, v in core.tracker.counts.items()}}  # fmt: skip
        verdict = state["verdict"]
        level = "error" if verdict == UNSTABLE else "warn" if verdict == LIMIT_CYCLE else "ok"
        statuses = [("phase space", *phase_status(state, extra, level))]
        if self.last_step:
            statuses.append(("sweep", self.last_step["level"], self.last_step["message"],
                             self.last_step["values"]))  # fmt: skip
        t = state["verdict_time"] if changed else state["t_last"]
        if not math.isfinite(t):
            return  # nothing judged yet: the node would stamp it with its clock
        ns = round(t * 1e9)
        msg = {"header": _header(ns),
               "status": [{"level": _LEVEL[lv], "name": f"flutter_monitor: {task}", "message": m,
                           "hardware_id": "aeroelastic_ros",
                           "values": [{"key": str(k), "value": str(v)} for k, v in vals.items()]}
                          for task, lv, m, vals in statuses]}  # fmt: skip
        self._write(topics.DIAGNOSTICS, ns, msg)
