"""rerun_bridge: the live wing telemetry in rerun (time series, phase portrait, V-g / V-ω).

Subscribes to the interface topics (docs/interfaces.md), telemetry best effort (REP 2003), the
latched ``/wing/config`` and ``/wing/flutter_prediction`` reliable + transient_local; buffers the
samples and logs them in bulk every ``flush_period_s`` (``rr.send_columns``).

Parameters: ``mode`` spawn | grpc | save | serve, ``url`` (grpc), ``rrd_path`` (save), ``port``
(spawn, serve: 127.0.0.1 only), ``flush_period_s``, ``phase_stride`` (keep every n-th point of
the 3-D line), ``color_by`` time | verdict, ``color_span_s`` (time colouring ramp length),
``window_s`` / ``phase_window_s`` (seconds shown before the time cursor in the series / the
phase portrait; 0 = the whole run).
"""

from __future__ import annotations

import sys

import rclpy
import rerun as rr
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ..viz.blueprint import make_blueprint
from ..viz.collector import Collector
from ..viz.sinks import MODES, close_sink, open_sink

# SensorDataQoS policies (best effort, volatile) with room for ~1 s of 1 kHz samples.
TELEMETRY_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
)
LATCHED_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
SUBSCRIPTIONS = [
    ("/wing/joint_states", JointState, TELEMETRY_QOS),
    ("/wing/phase", PointStamped, TELEMETRY_QOS),
    ("/wing/flutter_estimate", Vector3Stamped, TELEMETRY_QOS),
    ("/diagnostics", DiagnosticArray, TELEMETRY_QOS),
    ("/wing/config", String, LATCHED_QOS),
    ("/wing/flutter_prediction", Vector3Stamped, LATCHED_QOS),
]


class RerunBridge(Node):
    """Thin shell: ROS callbacks feed a Collector, a timer flushes it to the recording."""

    def __init__(self):
        super().__init__("rerun_bridge")
        p = {
            "mode": self.declare_parameter("mode", "spawn").value,
            "url": self.declare_parameter("url", "rerun+http://127.0.0.1:9876/proxy").value,
            "rrd_path": self.declare_parameter("rrd_path", "").value,
            "port": self.declare_parameter("port", 9876).value,
            "flush_period_s": self.declare_parameter("flush_period_s", 0.05).value,
            "phase_stride": self.declare_parameter("phase_stride", 4).value,
            "color_by": self.declare_parameter("color_by", "time").value,
            "color_span_s": self.declare_parameter("color_span_s", 60.0).value,
            "window_s": self.declare_parameter("window_s", 30.0).value,
            "phase_window_s": self.declare_parameter("phase_window_s", 0.0).value,
        }
        if p["mode"] not in MODES:
            raise ValueError(f"parameter 'mode' = {p['mode']!r} is invalid: allowed {MODES}")
        period = float(p["flush_period_s"])
        if not 0.005 <= period <= 10.0:
            raise ValueError(f"parameter 'flush_period_s' = {period!r} is invalid: [0.005, 10]")
        span = float(p["color_span_s"])
        if not span > 0:
            raise ValueError(f"parameter 'color_span_s' = {span!r} is invalid: > 0")
        for key in ("window_s", "phase_window_s"):
            if not 0.0 <= float(p[key]) <= 1e6:
                raise ValueError(f"parameter '{key}' = {p[key]!r} is invalid: [0, 1e6] (0: all)")
        self.collector = Collector(
            phase_stride=int(p["phase_stride"]), color_by=p["color_by"], color_span_s=span
        )
        self.mode = p["mode"]
        self.rec = rr.RecordingStream("aeroelastic_ros")
        self._proc = open_sink(
            self.rec,
            self.mode,
            make_blueprint(
                window_s=float(p["window_s"]), phase_window_s=float(p["phase_window_s"])
            ),
            url=p["url"],
            rrd_path=p["rrd_path"],
            port=int(p["port"]),
        )
        self.logged: dict[str, int] = {}
        for topic, kind, qos in SUBSCRIPTIONS:
            self.create_subscription(kind, topic, self._callback(topic), qos)
        self._diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(period, self.flush)
        self.create_timer(1.0, self._publish_diagnostics)
        where = {"save": p["rrd_path"], "grpc": p["url"]}.get(self.mode, f"127.0.0.1:{p['port']}")
        self.get_logger().info(f"logging to rerun ({self.mode}: {where})")

    def _callback(self, topic: str):
        def on_message(msg) -> None:
            error = self.collector.add(topic, msg)
            if error:
                self.get_logger().warning(error, throttle_duration_sec=5.0)

        return on_message

    def flush(self) -> None:
        for key, n in self.collector.flush(self.rec).items():
            self.logged[key] = self.logged.get(key, 0) + n
        while self.collector.errors:
            self.get_logger().warning(self.collector.errors.pop(0))

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name="rerun_bridge: logging",
            message=f"logging to rerun ({self.mode})",
            hardware_id="rerun",
        )
        status.values = [
            KeyValue(key=f"received {t}", value=str(n)) for t, n in self.collector.received.items()
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag.publish(msg)

    def close(self) -> None:
        """Log what is still buffered and close the recording (the .rrd gets its footer)."""
        self.flush()
        close_sink(self.rec, self._proc, self.mode)


def main(args=None) -> int:
    rclpy.init(args=args)
    try:
        node = RerunBridge()
    except ValueError as e:
        print(f"rerun_bridge: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 130
    try:
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    except ImportError:
        executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():  # EventsExecutor.spin() does not return on SIGINT; spin_once does
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
