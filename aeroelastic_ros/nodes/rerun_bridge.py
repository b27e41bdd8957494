"""rerun_bridge: the live wing telemetry in rerun (time series, phase portrait, V-g / V-ω).

A thin shell around :class:`~aeroelastic_ros.viz.collector.Collector`: ``wing/joint_states`` and
``wing/phase`` are taken in bulk (reliable, every sample, counted against its stamps) every
``flush_period_s`` and logged as columns (``rr.send_columns``), the series decimated to
``series_hz`` min/max points per second (what a screen shows; the bag keeps every sample);
``wing/flutter_estimate``, ``wing/flutter_prediction``, ``wing/config`` and ``/diagnostics``
are taken at the same flush (the executor wakes only for its two timers). Into a file (mode
save) the gathered data is logged every :data:`SAVE_PERIOD_S` instead: rerun's file sink keeps
about 1 KiB per chunk for the .rrd's footer until the file is closed, and each logging makes one
chunk per view (1.4 MiB per minute at 0.25 s, bench/bridge_memory.py); nobody watches a file
live.

Parameters: ``mode`` spawn | grpc | save | serve (spawn without a display falls back to save,
saying so in one line), ``url`` (grpc), ``rrd_path`` (save), ``port`` (spawn, serve: 127.0.0.1
only), ``flush_period_s``, ``series_hz``, ``phase_stride``, ``color_by`` time | verdict,
``color_span_s``, ``window_s`` / ``phase_window_s`` (seconds shown before the time cursor).
"""

from __future__ import annotations

import os
import sys
import time

import rerun as rr
from aeroelastic_msgs.msg import FlutterEstimate, FlutterPrediction
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ..contracts import parse_config
from ..core.bridge import NODE_SPECS, default_rrd, has_display
from ..core.telemetry import StampCounter, read_joint_states, read_points
from ..viz.blueprint import make_blueprint
from ..viz.collector import Collector
from ..viz.paths import MONITOR_STATUS
from ..viz.sinks import close_sink, open_sink
from . import qos, runner
from .base import AeroNode

SAVE_PERIOD_S = 5.0  # mode save: seconds between two loggings (the takes stay every flush)
MESSAGES = [  # (topic, type, QoS, the Collector's name for it)
    (qos.ESTIMATE, FlutterEstimate, qos.EVENTS, "/wing/flutter_estimate"),
    (qos.DIAGNOSTICS_TOPIC, DiagnosticArray, qos.DIAGNOSTICS_IN, "/diagnostics"),
    (qos.CONFIG, String, qos.LATCHED, "/wing/config"),
    (qos.PREDICTION, FlutterPrediction, qos.LATCHED, "/wing/flutter_prediction"),
]


class RerunBridge(AeroNode):
    """ROS side: bulk telemetry and messages into a Collector, flushed to the recording."""

    def __init__(self):
        super().__init__("rerun_bridge", NODE_SPECS)
        p, ns = self.p, self.get_namespace().strip("/")
        self.collector = Collector(
            phase_stride=p["phase_stride"], color_by=p["color_by"],
            color_span_s=p["color_span_s"], series_hz=p["series_hz"],
            monitor_status=f"{ns}/{MONITOR_STATUS}" if ns else MONITOR_STATUS,
        )  # fmt: skip
        self.mode, rrd = p["mode"], p["rrd_path"]
        if self.mode == "spawn" and not has_display():
            self.mode, rrd = "save", rrd or default_rrd(ns)
            os.makedirs(os.path.dirname(os.path.abspath(rrd)), exist_ok=True)
            self.get_logger().warning(f"no display (DISPLAY and WAYLAND_DISPLAY unset): saving "
                                      f"to {rrd} instead; open it with `rerun {rrd}`")  # fmt: skip
        elif self.mode == "save" and not rrd:  # as the recorder's output: a name of its own
            rrd = default_rrd(ns)
            self.get_logger().info(f"saving to {rrd}; open it with `rerun {rrd}`")
        self.rec = rr.RecordingStream("aeroelastic_ros")
        bp = make_blueprint(window_s=p["window_s"], phase_window_s=p["phase_window_s"])
        self._proc = open_sink(self.rec, self.mode, bp, url=p["url"], rrd_path=rrd, port=p["port"])
        self.where = {"save": rrd, "grpc": p["url"]}.get(self.mode, f"127.0.0.1:{p['port']}")
        self.logged: dict[str, int] = {}
        self.failed = ""  # why the recording's sink failed ('' while it works)
        self._last_flush, self.max_gap_s, self.max_flush_s = None, 0.0, 0.0
        self._last_log = time.monotonic()
        self.counters = {qos.JOINT_STATES: StampCounter(), qos.PHASE: StampCounter()}
        self.watch_loss({self.resolve_topic_name(t): c for t, c in self.counters.items()})
        self.joint_sub = self.create_polled_subscription(JointState, qos.JOINT_STATES,
                                                         qos.TELEMETRY_IN)  # fmt: skip
        self.phase_sub = self.create_polled_subscription(PointStamped, qos.PHASE, qos.TELEMETRY_IN)
        self.message_subs = [(self.create_polled_subscription(kind, topic, q), kind, name)
                             for topic, kind, q, name in MESSAGES]  # fmt: skip
        self.create_timer(p["flush_period_s"], self.flush, clock=self.steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=self.steady)
        self.get_logger().info(f"logging to rerun ({self.mode}: {self.where})")

    def _take_messages(self) -> None:
        """The non-telemetry topics, taken at the flush too: the executor never wakes for them."""
        for sub, kind, name in self.message_subs:
            for data in self.take(sub):
                msg = deserialize_message(data, kind)
                if name == "/wing/config":
                    try:
                        dt_ns = parse_config(msg.data).dt_ns
                    except ValueError:
                        dt_ns = None
                    for c in self.counters.values():
                        c.dt_ns = dt_ns or c.dt_ns
                error = self.collector.add(name, msg)
                if error:
                    self.get_logger().warning(error, throttle_duration_sec=5.0)

    def _take_joint(self) -> None:
        t, alpha, effort = read_joint_states(self.take(self.joint_sub))
        if t.size:
            self.counters[qos.JOINT_STATES].add_many(t)
            self.collector.add_joint_arrays(t * 1e-9, alpha, -effort[:, 0], effort[:, 1])

    def _take_phase(self) -> None:
        t, v = read_points(self.take(self.phase_sub))
        if t.size:
            self.counters[qos.PHASE].add_many(t)
            self.collector.add_phase_arrays(t * 1e-9, v[:, 0], v[:, 1], v[:, 2])

    def flush(self, final: bool = False) -> None:
        """Take the queued telemetry and log everything gathered (into a file: every
        :data:`SAVE_PERIOD_S`, and at the end)."""
        t0 = time.monotonic()
        if self._last_flush is not None:
            self.max_gap_s = max(self.max_gap_s, t0 - self._last_flush)
        self._last_flush = t0
        self._take_joint()
        self._take_phase()
        self._take_messages()
        if self.mode == "save" and not final and t0 - self._last_log < SAVE_PERIOD_S:
            return
        self._last_log = t0
        if self.failed:  # the sink is gone (a full disk): taken and counted, no longer logged
            return
        try:
            flushed = self.collector.flush(self.rec)
        except (RuntimeError, OSError) as e:
            return self._sink_failed(e)
        for key, n in flushed.items():
            self.logged[key] = self.logged.get(key, 0) + n
        self.max_flush_s = max(self.max_flush_s, time.monotonic() - t0)
        while self.collector.errors:
            self.get_logger().warning(self.collector.errors.pop(0))

    def _publish_diagnostics(self) -> None:
        values = {f"received {t}": n for t, n in self.collector.received.items()}
        for topic, c in self.counters.items():
            values.update(c.as_dict(f"{topic.rsplit('/', 1)[-1]}_"))
        values.update({f"logged_{k}": v for k, v in sorted(self.logged.items())})
        values.update(max_flush_gap_ms=round(1e3 * self.max_gap_s),
                      max_flush_ms=round(1e3 * self.max_flush_s))  # fmt: skip
        level, lost, loss = self.loss_status()
        msg = lost or "logging"
        if self.failed:
            level, msg = "error", f"sink failed: {self.failed}"
        text = f"{msg} ({self.mode}: {self.where})"
        self.publish_status(self.status("logging", level, text, values), loss)

    def _sink_failed(self, e: Exception) -> None:
        """One ERROR line (and status) when the recording's sink fails, e.g. rerun's file writer
        on a full disk ("File-writer thread shut down prematurely"); the node runs on and exits
        1 at its stop, as the recorder does, instead of a traceback."""
        if self.failed:
            return
        self.failed = " ".join(str(e).split()) or type(e).__name__
        where = f" ({self.where})" if self.mode == "save" else ""
        self.get_logger().error(f"cannot write the recording{where}: {self.failed}; "
                                "no longer logging (disk full?)")  # fmt: skip
        self.publish_status(self.status("logging", "error", f"sink failed: {self.failed}", {}))

    def close(self) -> None:
        """Log what is still queued and close the recording (the .rrd gets its footer)."""
        self.flush(final=True)
        try:
            close_sink(self.rec, self._proc, self.mode)
        except (RuntimeError, OSError) as e:
            self._sink_failed(e)


def main(args=None) -> int:
    """Console script ``rerun_bridge``: run until SIGINT/SIGTERM (exit 0; 1 when the recording
    could not be written, e.g. a full disk, said in one ERROR line); bad input exits 2 with one
    line on stderr."""
    return runner.run_node("rerun_bridge", args, RerunBridge, on_stop=RerunBridge.close,
                           exit_code=lambda node: 1 if node.failed else 0)[0]  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
