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
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ..model.params import Spec
from ..viz.blueprint import make_blueprint
from ..viz.collector import Collector
from ..viz.sinks import MODES, close_sink, open_sink
from . import ros_params, runner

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


NODE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("mode", "choice", "where the recording goes", choices=MODES, default="spawn"),
        Spec("url", "str", "gRPC address of a viewer or server (mode grpc)",
             default="rerun+http://127.0.0.1:9876/proxy"),
        Spec("rrd_path", "str", ".rrd file to write (mode save)", default=""),
        Spec("port", "int", "port on 127.0.0.1 (modes spawn, serve)", "-", 1, 65535,
             default=9876),
        Spec("flush_period_s", "float", "period of the bulk logging", "s", 0.005, 10.0,
             default=0.05),
        Spec("phase_stride", "int", "keep every n-th sample in the 3-D line", "-", 1, 1000,
             default=4),
        Spec("color_by", "choice", "colour of the 3-D line", choices=("time", "verdict"),
             default="time"),
        Spec("color_span_s", "float", "sim time over which the time colours run once", "s", 0,
             1e6, True, default=60.0),
        Spec("window_s", "float", "time series show this long before the cursor (0: all)", "s",
             0, 1e6, default=30.0),
        Spec("phase_window_s", "float", "the 3-D line shows this long before the cursor "
             "(0: all)", "s", 0, 1e6, default=0.0),
    ]
}  # fmt: skip


class RerunBridge(Node):
    """Thin shell: ROS callbacks feed a Collector, a timer flushes it to the recording."""

    def __init__(self, argv=None):
        super().__init__("rerun_bridge")
        p = ros_params.declare_specs(self, NODE_SPECS)
        refusal = runner.unknown_keys(self, NODE_SPECS, argv)
        if refusal:
            raise ValueError(refusal)
        self.collector = Collector(
            phase_stride=p["phase_stride"], color_by=p["color_by"], color_span_s=p["color_span_s"]
        )
        self.mode = p["mode"]
        self.rec = rr.RecordingStream("aeroelastic_ros")
        bp = make_blueprint(window_s=p["window_s"], phase_window_s=p["phase_window_s"])
        self._proc = open_sink(self.rec, self.mode, bp, url=p["url"], rrd_path=p["rrd_path"],
                               port=p["port"])  # fmt: skip
        self.logged: dict[str, int] = {}
        for topic, kind, qos in SUBSCRIPTIONS:
            self.create_subscription(kind, topic, self._callback(topic), qos)
        self._diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(p["flush_period_s"], self.flush)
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


def _executor():
    """The EventsExecutor where the wheels have it (spun with ``spin_once``: its ``spin()``
    ignores the stop flag)."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return rclpy.executors.SingleThreadedExecutor()
    return EventsExecutor()


def main(args=None) -> int:
    """Console script ``rerun_bridge``: run until SIGINT/SIGTERM (exit 0); bad input exits 2
    with one line on stderr."""
    return runner.run_node(
        "rerun_bridge", args, lambda: RerunBridge(args), executor=_executor,
        on_stop=RerunBridge.close,
    )[0]  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
