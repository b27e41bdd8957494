"""recorder: raw (serialized CDR) subscriptions to the project's topics, written to an MCAP bag.

Topics are discovered from the ROS graph every half second, so topics that appear later (a
restarted simulator) are picked up. The open chunk is closed twice a second, so a killed
recorder leaves a file readable up to its last complete chunk; Ctrl-C / SIGTERM finish the file.
"""

import datetime
import os
import re
import signal
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from aeroelastic_ros.bag import definitions, layout
from aeroelastic_ros.bag.qos import subscription_qos
from aeroelastic_ros.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagWriter
from aeroelastic_ros.nodes import runner

# docs/interfaces.md, every topic except /clock.
DEFAULT_TOPICS = [
    "/wing/joint_states",
    "/wing/phase",
    "/wing/load_factor",
    "/wing/aero_load",
    "/wing/config",
    "/wing/events",
    "/wing/event_feedback",
    "/wing/flutter_estimate",
    "/wing/flutter_prediction",
    "/diagnostics",
]
DEFAULT_REGEX = "/wing/.*"
SUBSCRIPTION_DEPTH = 10000
DISCOVERY_PERIOD_S = 0.5
FLUSH_PERIOD_S = 0.5
DIAGNOSTICS_PERIOD_S = 1.0
STATUS_NAME = "recorder: bag"


class ConfigError(ValueError):
    """A parameter value the recorder cannot work with."""


def default_output(now: datetime.datetime | None = None) -> str:
    """``bags/<UTC timestamp>``: a bag folder, as ``ros2 bag record`` names one."""
    now = now or datetime.datetime.now(datetime.UTC)
    return os.path.join("bags", now.strftime("%Y%m%dT%H%M%SZ"))


def resolve_output(output: str) -> str:
    """The bag for the ``output`` parameter: '' -> ``bags/<UTC timestamp>``; a folder that exists
    and holds no bag (or a path ending in '/'): a timestamped bag folder in it; a path ending in
    ``.mcap``: that one file (the old layout); anything else: the bag folder itself."""
    if not output:
        return default_output()
    output = os.path.expanduser(output)
    if output.endswith(os.sep) or (os.path.isdir(output) and not layout.is_bag_folder(output)):
        return os.path.join(output, os.path.basename(default_output()))
    return output


class Recorder(Node):
    """Subscribes raw to every selected topic as it appears and writes what arrives."""

    def __init__(self):
        super().__init__("recorder")
        try:
            topics = self._declare(
                "topics",
                DEFAULT_TOPICS,
                ParameterType.PARAMETER_STRING_ARRAY,
                "exact topic names to record (plus those matching topic_regex)",
            )
            regex = self._declare(
                "topic_regex",
                DEFAULT_REGEX,
                ParameterType.PARAMETER_STRING,
                "record every topic whose full name matches this regex ('' = none)",
            )
            output = self._declare(
                "output",
                "",
                ParameterType.PARAMETER_STRING,
                "bag folder ('' = bags/<UTC timestamp>; an existing folder: a bag in it;"
                " a path ending in .mcap: one bare file, the old layout)",
            )
            chunk_size = self._declare(
                "chunk_size",
                DEFAULT_CHUNK_SIZE,
                ParameterType.PARAMETER_INTEGER,
                "uncompressed bytes per chunk (a chunk is also closed every 0.5 s)",
            )
            compression = self._declare(
                "compression",
                "zstd",
                ParameterType.PARAMETER_STRING,
                "chunk compression: " + ", ".join(sorted(COMPRESSIONS)),
            )
        except ParameterException as exc:
            raise ConfigError(f"bad parameter: {exc}") from None
        refusal = runner.unknown_keys(self, self._parameters)
        if refusal:
            raise ConfigError(refusal)
        try:
            self._regex = re.compile(regex) if regex else None
        except re.error as exc:
            raise ConfigError(f"topic_regex {regex!r} is not a regular expression: {exc}") from None
        if chunk_size <= 0:
            raise ConfigError(f"chunk_size must be a positive number of bytes, not {chunk_size}")
        if compression not in COMPRESSIONS:
            raise ConfigError(
                f"compression must be one of {', '.join(sorted(COMPRESSIONS))}, not {compression!r}"
            )
        self._topics = set(topics)
        path = resolve_output(output)
        try:
            parent = os.path.dirname(os.path.abspath(path))
            os.makedirs(parent, exist_ok=True)
            self.writer = BagWriter(path, chunk_size=chunk_size, compression=compression)
        except FileExistsError:
            raise ConfigError(f"output {path} already exists; not overwriting it") from None
        except OSError as exc:
            raise ConfigError(f"cannot write the bag {path}: {exc.strerror or exc}") from None
        self._channels: dict[str, int] = {}
        self._recording: dict[str, object] = {}
        self._skipped: set[str] = set()
        self._error_logged = False
        self.received = 0
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.get_logger().info(f"recording to {path}")

    def _declare(self, name, default, ptype, description):
        descriptor = ParameterDescriptor(type=ptype, description=description, read_only=True)
        return self.declare_parameter(name, default, descriptor).value

    def start(self) -> None:
        """Begin discovery, periodic chunk flushing and diagnostics."""
        self.create_timer(DISCOVERY_PERIOD_S, self.discover)
        self.create_timer(FLUSH_PERIOD_S, self._flush)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self.discover()

    def selected(self, topic: str) -> bool:
        return topic in self._topics or bool(self._regex and self._regex.fullmatch(topic))

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and no subscription yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recording or topic in self._skipped or not self.selected(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # the offered QoS is not known until a publisher shows up
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(
                    f"{topic} has several types {types}; recording {type_name}"
                )
            offers = [p.qos_profile for p in publishers if p.topic_type == type_name]
            try:
                msg_type = definitions.message_class(type_name)
                channel = self.writer.add_channel(topic, type_name, offers)
            except definitions.DefinitionError as exc:
                self.get_logger().error(f"not recording {topic}: {exc}")
                self._skipped.add(topic)
                continue
            self._channels[topic] = channel
            self._recording[topic] = self.create_subscription(
                msg_type,
                topic,
                self._make_callback(channel),
                subscription_qos(offers, SUBSCRIPTION_DEPTH),
                raw=True,
            )
            self.get_logger().info(f"recording {topic} ({type_name})")

    def _make_callback(self, channel: int):
        write = self.writer.write

        def on_message(data: bytes) -> None:
            now = time.time_ns()  # rclpy's EventsExecutor gives no message info: send = receive
            self.received += 1
            if not write(channel, data, now, now):
                self._report_failure()

        return on_message

    def _report_failure(self) -> None:
        if self.writer.error and not self._error_logged:
            self._error_logged = True
            self.get_logger().error(
                f"writing {self.writer.path} failed, recording stopped: {self.writer.error}"
            )
            self._publish_diagnostics()

    def _flush(self) -> None:
        if not self.writer.flush():
            self._report_failure()

    def status(self) -> DiagnosticStatus:
        """The ``recorder: bag`` status: ERROR once writing failed, WARN while nothing to record."""
        w = self.writer
        if w.error:
            level, message = DiagnosticStatus.ERROR, f"recording stopped: {w.error}"
        elif not self._recording:
            level, message = DiagnosticStatus.WARN, "no topic to record yet"
        else:
            level, message = DiagnosticStatus.OK, f"recording {len(self._recording)} topics"
        values = {
            "messages_written": w.messages,
            "payload_bytes": w.payload_bytes,
            "bytes": w.file_bytes,
            "file": os.path.abspath(w.path),
            "topics": " ".join(sorted(self._recording)),
        }
        return DiagnosticStatus(
            level=level,
            name=STATUS_NAME,
            message=message,
            hardware_id="",
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._diagnostics.publish(msg)

    def drain(self, executor, idle_s: float = 0.05, limit_s: float = 1.0) -> None:
        """Write what DDS has already delivered: spin until no message for ``idle_s``."""
        end = time.monotonic() + limit_s
        last, count = time.monotonic(), self.received
        while time.monotonic() < end and time.monotonic() - last < idle_s:
            executor.spin_once(timeout_sec=idle_s / 5)
            if self.received != count:
                last, count = time.monotonic(), self.received

    def close(self) -> bool:
        """Finish the bag (summary section). True if the file is complete."""
        finished = self.writer.close()
        w = self.writer
        if finished:
            self.get_logger().info(f"closed {w.path}: {w.messages} messages, {w.file_bytes} bytes")
        else:
            self.get_logger().error(f"{w.path} is incomplete: {w.error}")
        return finished


def _complete(future: Future, value) -> None:
    if not future.done():
        future.set_result(value)


def main(args=None) -> int:
    """Console entry point ``recorder``.

    Exit 0 when stopped by SIGINT/SIGTERM with a finished bag, 1 if writing had failed (the file
    then ends at its last complete chunk), 2 on a configuration error (nothing subscribed).
    """
    stop = []
    stopped = Future()  # completes on the first signal: ends the C++ spin below at once

    def request_stop(signum, frame):
        stop.append(signum)
        # Not completed inside the handler, which may have interrupted this thread while it
        # holds the future's lock (the spin adds and removes a done-callback every 0.1 s).
        threading.Thread(target=_complete, args=(stopped, signum), daemon=True).start()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    if runner.STOP.is_set():  # stopped while the entry point imported this module
        return 0
    # A file-size limit then fails writes like a full disk instead of killing the process.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    if not runner.init("recorder", args, signal_handler_options=SignalHandlerOptions.NO):
        return 2
    try:
        try:
            node = Recorder()
        except ConfigError as exc:
            print(f"recorder: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = EventsExecutor()
        executor.add_node(node)
        node.start()
        finished = False
        try:
            while not stop:  # in C++ 0.1 s at a time, not one Python call per message
                executor.spin_until_future_complete(stopped, timeout_sec=0.1)
            node.drain(executor)
        finally:
            finished = node.close()
            executor.remove_node(node)
            node.destroy_node()
        return 0 if finished else 1
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
