"""ROS messages -> arrays for the views, then logged in bulk: one path for live and bag data.

``Collector.add(topic, msg)`` accepts rclpy messages and the dynamic ones ``mcap_ros2`` decodes
(same field names); the live bridge hands over whole batches of telemetry as arrays
(:meth:`Collector.add_joint_arrays`, :meth:`Collector.add_phase_arrays`). ``flush(rec)`` logs
everything gathered since the last flush with the functions of ``viz.logging`` and clears it.

With ``series_hz`` the 1 kHz time series are decimated to what a screen shows: in each bucket of
2/series_hz seconds the minimum and the maximum are kept (the envelope of an oscillation and its
peaks survive; every sample stays in the bag). ``view`` draws a bag at full resolution.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import rerun as rr

from ..contracts import WingConfig, parse_config
from ..flutter_messages import ESTIMATE_TYPE, PREDICTION_TYPE, estimate_values, prediction_values
from . import logging as vl
from .colors import time_colors, verdict_colors
from .diagram import Diagram, flutter_diagram
from .paths import LEVELS, MONITOR_STATUS, STATE_COLORS

TOPICS = {
    "/wing/joint_states": "sensor_msgs/msg/JointState",
    "/wing/phase": "geometry_msgs/msg/PointStamped",
    "/wing/config": "std_msgs/msg/String",
    "/wing/flutter_estimate": ESTIMATE_TYPE,  # older bags: geometry_msgs/msg/Vector3Stamped
    "/wing/flutter_prediction": PREDICTION_TYPE,
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
TOPIC_OF = {"joint": "/wing/joint_states", "phase": "/wing/phase"}
STAMP_TOLERANCE_S = 10.0  # a diagnostics stamp farther than this from sim time is not sim time


def envelope(t: np.ndarray, v: np.ndarray, bucket_s: float) -> np.ndarray:
    """Indices (in time order) of the minimum and maximum of v in each bucket of ``bucket_s``
    seconds of t (t increasing): a decimation that keeps every peak."""
    ok = np.isfinite(v)
    idx = np.flatnonzero(ok)
    if idx.size <= 2:
        return idx
    b = np.floor(t[idx] / bucket_s).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
    ends = np.r_[starts[1:], idx.size]
    vi = v[idx]
    keep = []
    for a, e in zip(starts.tolist(), ends.tolist(), strict=True):
        seg = vi[a:e]
        keep += [a + int(np.argmin(seg)), a + int(np.argmax(seg))]
    return idx[np.unique(keep)]


def stamp_s(msg) -> float:
    """Header stamp in seconds."""
    s = msg.header.stamp
    return float(s.sec) + 1e-9 * float(s.nanosec)


def level_of(value) -> int:
    """DiagnosticStatus.level as int (rclpy gives bytes, mcap_ros2 an int)."""
    if isinstance(value, bytes | bytearray):
        return value[0] if value else 3
    return int(value)


class Collector:
    """Buffers of every view's samples, flushed to a recording stream."""

    def __init__(
        self,
        *,
        phase_stride: int = 1,
        seg_len: int = 64,
        color_by: str = "time",
        color_span_s: float | None = 60.0,
        diagram: Callable[[dict, float | None], Diagram] = flutter_diagram,
        series_hz: float | None = None,
        monitor_status: str = MONITOR_STATUS,
    ):
        self.monitor_status = monitor_status  # "<ns>/flutter_monitor: phase space" in a namespace
        if color_by not in ("time", "verdict"):
            raise ValueError(f"color_by = {color_by!r} is invalid: allowed 'time' or 'verdict'")
        if int(phase_stride) < 1:
            raise ValueError(f"phase_stride = {phase_stride!r} is invalid: allowed >= 1")
        if series_hz is not None and not (math.isfinite(series_hz) and series_hz > 0):
            raise ValueError(f"series_hz = {series_hz!r} is invalid: allowed > 0")
        self.series_hz = series_hz
        self._cols: dict[str, list[np.ndarray]] = {}
        self.phase_stride = int(phase_stride)
        self.seg_len = int(seg_len)
        self.color_by = color_by
        self.color_span_s = color_span_s
        self._diagram_fn = diagram
        self._buf: dict[str, list] = {}
        self._verdict_t: list[float] = []
        self._verdict_state: list[str] = []
        self._phase_count = 0
        self._phase_tail: tuple[float, np.ndarray] | None = None  # last point already logged
        self._t0: float | None = None
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        self._lo = np.full(3, np.inf)
        self._hi = np.full(3, -np.inf)
        self._config: WingConfig | None = None
        self._diagrams: dict = {}  # the last wing structure's diagram (V-g branches)
        self._styled = False
        self.first_sim_time: float | None = None  # extent of the telemetry seen (s)
        self.last_sim_time: float | None = None
        self.received = dict.fromkeys(TOPICS, 0)
        self.errors: list[str] = []

    # ---- input ---------------------------------------------------------------------------
    def _push(self, name: str, *values) -> None:
        self._buf.setdefault(name, []).append(values)

    def _sim(self, t: float) -> None:
        if math.isfinite(t):
            self.last_sim_time = t if self.last_sim_time is None else max(self.last_sim_time, t)
            self.first_sim_time = t if self.first_sim_time is None else min(self.first_sim_time, t)

    def add(self, topic: str, msg) -> str | None:
        """Take one message of a known topic; returns an error text if it was refused."""
        handler = {
            "/wing/joint_states": self.add_joint_states,
            "/wing/phase": self.add_phase,
            "/wing/config": self.add_config,
            "/wing/flutter_estimate": self.add_estimate,
            "/wing/flutter_prediction": self.add_prediction,
            "/diagnostics": self.add_diagnostics,
        }.get(topic)
        if handler is None:
            return f"topic {topic} is not shown"
        self.received[topic] += 1
        return handler(msg)

    def add_joint_states(self, msg) -> str | None:
        t = stamp_s(msg)
        names = list(msg.name)
        try:
            i_pitch = names.index("pitch") if names else 1
            i_plunge = names.index("plunge") if names else 0
            alpha = float(msg.position[i_pitch])
        except (ValueError, IndexError):
            return "joint_states without a pitch position"
        effort = list(msg.effort)
        lift = -float(effort[i_plunge]) if len(effort) > max(i_plunge, i_pitch) else math.nan
        moment = float(effort[i_pitch]) if len(effort) > max(i_plunge, i_pitch) else math.nan
        self._push("joint", t, math.degrees(alpha), lift, moment)
        self._sim(t)
        return None

    def add_joint_arrays(self, t, alpha_rad, lift, moment) -> None:
        """A batch of joint states: sim times (s), α (rad), lift and moment per span."""
        self._cols.setdefault("joint", []).append(
            np.column_stack([t, np.degrees(alpha_rad), lift, moment])
        )
        self.received[TOPIC_OF["joint"]] += len(t)
        if len(t):
            self._sim(float(np.min(t)))
            self._sim(float(np.max(t)))

    def add_phase_arrays(self, t, xi, xi_dot, N) -> None:
        """A batch of phase points: sim times (s), ξ, ξ', N."""
        self._cols.setdefault("phase", []).append(np.column_stack([t, xi, xi_dot, N]))
        self.received[TOPIC_OF["phase"]] += len(t)
        if len(t):
            self._sim(float(np.min(t)))
            self._sim(float(np.max(t)))

    def add_phase(self, msg) -> str | None:
        t = stamp_s(msg)
        p = msg.point
        self._push("phase", t, float(p.x), float(p.y), float(p.z))
        self._sim(t)
        return None

    def add_estimate(self, msg) -> str | None:
        self._push("estimate", stamp_s(msg), *estimate_values(msg))
        return None

    def add_prediction(self, msg) -> str | None:
        self._push("prediction", stamp_s(msg), *prediction_values(msg))
        return None

    def add_diagnostics(self, msg) -> str | None:
        t = stamp_s(msg)
        if self.last_sim_time is None:
            return None  # no telemetry yet: the stamp may be wall time, nothing to place it on
        if abs(t - self.last_sim_time) > STAMP_TOLERANCE_S:
            t = self.last_sim_time  # a wall-clock stamp: place it at the newest sim time
        for status in msg.status:
            if status.name == self.monitor_status:
                level = level_of(status.level)
                values = {kv.key: kv.value for kv in status.values}
                state = values.get("verdict") or (
                    status.message if status.message in STATE_COLORS else LEVELS.get(level, "STALE")
                )
                self._push("verdict", t, state, level, str(status.message))
        return None

    def add_config(self, msg) -> str | None:
        try:
            self._config = parse_config(msg.data)
        except ValueError as e:
            return f"/wing/config is not a usable config document: {str(e).splitlines()[0]}"
        return None

    # ---- output --------------------------------------------------------------------------
    def _take(self, name: str, width: int) -> list[np.ndarray]:
        rows = self._buf.pop(name, [])
        blocks = self._cols.pop(name, [])
        if rows:
            blocks.append(np.asarray(rows, dtype=float).reshape(-1, width))
        if not blocks:
            return [np.empty(0) for _ in range(width)]
        a = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
        return [a[:, i] for i in range(width)]

    def _series(self, rec, key: str, t: np.ndarray, v: np.ndarray) -> int:
        if self.series_hz is not None and t.size:
            keep = envelope(t, v, 2.0 / self.series_hz)
            t, v = t[keep], v[keep]
        return vl.log_series(rec, key, t, v)

    def flush(self, rec: rr.RecordingStream) -> dict:
        """Log everything buffered; returns rows logged per view."""
        n: dict[str, int] = {}
        if not self._styled:
            vl.log_styles(rec)
            self._styled = True
        rows = self._buf.pop("verdict", [])
        if rows:
            t, state, level, msg = zip(*rows, strict=True)
            n["verdict"] = vl.log_verdicts(rec, t, state, level, msg)
            self._verdict_t += list(t)
            self._verdict_state += list(state)
        t, xi, xip, N = self._take("phase", 4)
        n["xi"] = self._series(rec, "xi", t, xi)
        n["N"] = self._series(rec, "N", t, N)
        n["phase"] = self._flush_phase(rec, t, np.column_stack([xi, xip, N]))
        t, alpha, lift, moment = self._take("joint", 4)
        for key, v in (("alpha", alpha), ("lift", lift), ("moment", moment)):
            n[key] = self._series(rec, key, t, v)
        t, zeta, omega, amp = self._take("estimate", 4)
        for key, v in (("zeta", zeta), ("omega", omega), ("amplitude", amp)):
            n[key] = vl.log_series(rec, key, t, v)
        t, uf, lo, hi = self._take("prediction", 4)
        for key, v in (("U_F", uf), ("U_F_lo", lo), ("U_F_hi", hi)):
            n[key] = vl.log_series(rec, key, t, v)
        if self._config is not None:
            n["diagram"] = self._flush_config(rec, self._config)
            self._config = None
        return n

    def _flush_phase(self, rec, t: np.ndarray, p: np.ndarray) -> int:
        ok = np.isfinite(t) & np.isfinite(p).all(axis=1)
        t, p = t[ok], p[ok]
        keep = (self._phase_count + np.arange(t.size)) % self.phase_stride == 0
        self._phase_count += t.size
        t, p = t[keep], p[keep]
        if t.size == 0:
            return 0
        if self._t0 is None:
            self._t0 = float(t[0])
        self._lo = np.minimum(self._lo, p.min(axis=0))
        self._hi = np.maximum(self._hi, p.max(axis=0))
        if self._box is None or np.any(self._lo < self._box[0]) or np.any(self._hi > self._box[1]):
            vl.log_phase_axes(rec, self._lo, self._hi)
            self._box = vl.phase_box(self._lo, self._hi)
        if self._phase_tail is not None:
            t = np.concatenate([[self._phase_tail[0]], t])
            p = np.vstack([self._phase_tail[1], p])
        self._phase_tail = (float(t[-1]), p[-1].copy())
        if self.color_by == "verdict":
            colors = verdict_colors(t, self._verdict_t, self._verdict_state)
        else:
            span = self.color_span_s if self.color_span_s else float(t[-1] - self._t0)
            colors = time_colors(t, self._t0, span)
        return vl.log_phase_trajectory(rec, t, p, colors, self.seg_len)

    def _flush_config(self, rec, cfg: WingConfig) -> int:
        V_F = cfg.positive("V_F")
        params, derived = cfg.params, cfg.derived
        key = (json.dumps({k: v for k, v in params.items() if k not in ("speed", "speed_m_s")},
                          sort_keys=True), V_F)  # fmt: skip
        V = derived.get("V")
        d = self._diagrams.get(key)
        if d is not None and isinstance(V, int | float) and 0 < V <= d.V[-1] / 1.2:
            d = replace(d, current_V=float(V))  # the branches do not depend on the speed flown
        else:
            try:
                d = self._diagram_fn(params, V_F)
            except (ValueError, ImportError) as e:
                self.errors.append(f"flutter diagram not drawn: {e}")
                return 0
            self._diagrams = {key: d}  # one wing structure at a time
        vl.log_flutter_diagram(
            rec,
            d.V,
            d.damping,
            d.omega,
            d.V_F,
            d.current_V,
            damping_label="ζ (−), < 0 unstable",
            branch_names=d.names,
        )
        return 1
