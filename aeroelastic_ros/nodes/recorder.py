"""recorder: raw (serialized CDR) subscriptions to the project's topics, written to an MCAP bag.

Topics are discovered from the ROS graph every half second (a restarted simulator's are picked
up). Every subscription is polled: a timer takes everything queued every ``DRAIN_PERIOD_S`` and
writes it, so 4 kHz of telemetry costs no executor pass per message. ``log_time`` is the
receive time DDS reports; under ``use_sim_time`` it is the recorder's sim time at the take counted
from the wall time E at which the recorder started (``log_time = E + sim time``, E in its first
log line), so a sim-time bag's ``starting_time`` is a date, not 1970, and log times are spaced
in sim time exactly (``ros2 bag record --use-sim-time`` logs bare sim time); the header stamps
and the recorded ``/clock`` carry the sim time itself. ``publish_time`` is the send time. The
telemetry topics are counted against their stamps (``/diagnostics``: received, lost). The open
chunk is closed twice a second, so a killed recorder leaves a file readable up to its last
complete chunk; SIGINT / SIGTERM finish the bag.
"""

from __future__ import annotations

import bisect
import os
import re
import signal
import sys
import time

from ..bag import definitions
from ..bag.qos import subscription_qos
from ..bag.writer import BagWriter
from ..contracts import parse_config
from ..core.loss import worse
from ..core.recording import (
    DISCOVERY_PERIOD_S,
    DRAIN_PERIOD_S,
    FLUSH_PERIOD_S,
    MAX_SUFFIX,
    NODE_SPECS,
    SUBSCRIPTION_DEPTH,
    resolve_output,
    unique_outputs,
)
from ..core.telemetry import StampCounter, read_stamps, read_string
from . import qos, runner
from .base import AeroNode

REORDER_NS = 20_000_000  # sends this recent wait a drain for their peers on other topics


class ConfigError(ValueError):
    """A parameter value the recorder cannot work with."""


class Recorder(AeroNode):
    """Subscribes raw to every selected topic as it appears and writes what arrives."""

    def __init__(self):
        try:
            super().__init__("recorder", NODE_SPECS)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        p, ns = self.p, self.get_namespace().rstrip("/")
        self._topics = {self.resolve_topic_name(t) for t in p["topics"]}
        regex = p["topic_regex"]
        if regex and not regex.startswith("/"):
            regex = re.escape(ns) + "/" + regex
        try:
            self._regex = re.compile(regex) if regex else None
        except re.error as exc:
            raise ConfigError(f"topic_regex {regex!r} is not a regular expression: {exc}") from None
        wanted = path = resolve_output(p["output"], ns)
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            for path in unique_outputs(wanted):  # a name taken is never a reason to stop
                try:
                    self.writer = BagWriter(path, chunk_size=p["chunk_size"],
                                            compression=p["compression"])  # fmt: skip
                    break
                except FileExistsError:
                    continue
            else:
                raise ConfigError(f"output {wanted} and its {MAX_SUFFIX - 1} suffixed names "
                                  "are all taken")  # fmt: skip
        except OSError as exc:
            raise ConfigError(f"cannot write the bag {path}: {exc.strerror or exc}") from None
        if path != wanted:
            self.get_logger().warning(f"{wanted} already exists (not overwritten): recording "
                                      f"to {path}")  # fmt: skip
        self._subs: dict[str, tuple] = {}  # topic -> (subscription, channel id)
        self._skipped: set[str] = set()
        self._error_logged = False
        self.received = 0
        self._last_log = 0  # log_time never goes back
        self._held: list = []  # the newest sends, written by the next drain
        self.finished = False
        self._config_topic = self.resolve_topic_name(qos.CONFIG)
        self.counters = {self.resolve_topic_name(t): StampCounter() for t in qos.TELEMETRY_TOPICS}
        self.watch_loss(self.counters)
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self.sim_epoch_ns = time.time_ns() if self._sim_time else 0
        since = f"; log_time = sim time + {self.sim_epoch_ns} ns" if self._sim_time else ""
        self.get_logger().info(f"recording to {path}{since}")

    def start(self) -> None:
        """Begin discovery, draining, chunk flushing and diagnostics."""
        self.create_timer(DISCOVERY_PERIOD_S, self.discover, clock=self.steady)
        self.create_timer(DRAIN_PERIOD_S, self.drain, clock=self.steady)
        self.create_timer(FLUSH_PERIOD_S, self._flush, clock=self.steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=self.steady)
        self.discover()

    def selected(self, topic: str) -> bool:
        return topic in self._topics or bool(self._regex and self._regex.fullmatch(topic))

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and no subscription yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self.selected(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # the offered QoS is not known until a publisher shows up
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has types {types}; recording {type_name}")
            offers = [p.qos_profile for p in publishers if p.topic_type == type_name]
            try:
                msg_type = definitions.message_class(type_name)
                channel = self.writer.add_channel(topic, type_name, offers)
            except definitions.DefinitionError as exc:
                self.get_logger().error(f"not recording {topic}: {exc}")
                self._skipped.add(topic)
                continue
            sub = self.create_polled_subscription(
                msg_type, topic, subscription_qos(offers, SUBSCRIPTION_DEPTH)
            )
            self._subs[topic] = (sub, channel)
            self.get_logger().info(f"recording {topic} ({type_name})")

    def drain(self, final: bool = False) -> None:
        """Write what the subscriptions hold, in the order it was sent: the topics interleaved
        as they were published, so a replay reproduces them. Two topics' samples a few µs apart
        can arrive in the other order, one of them a drain later, so the newest
        ``REORDER_NS`` of sends wait for the next drain (``final``: none wait). ``log_time`` is
        the receive time, made non-decreasing in that order."""
        now = self.sim_epoch_ns + self.get_clock().now().nanoseconds if self._sim_time else None
        got = self._held
        for topic, (sub, channel) in list(self._subs.items()):
            taken = self.take(sub, info=True)
            if not taken:
                continue
            self.received += len(taken)
            count = self.counters.get(topic)
            if count is not None:
                count.add_many(read_stamps([data for data, _ in taken]))
            if topic == self._config_topic:
                self._on_config(taken[-1][0])
            got += [(info["source_timestamp"], info["received_timestamp"], channel, data)
                    for data, info in taken]  # fmt: skip
        if not got:
            return
        got.sort(key=lambda g: g[0])
        cut = len(got) if final else bisect.bisect_left(got, got[-1][0] - REORDER_NS,
                                                         key=lambda g: g[0])  # fmt: skip
        self._held = got[cut:]
        write, last = self.writer.write, self._last_log
        for sent, received, channel, data in got[:cut]:
            last = max(last, now if now is not None else received)
            if not write(channel, data, last, sent):
                self._report_failure()
                break
        self._last_log = last

    def _on_config(self, data: bytes) -> None:
        try:
            dt_ns = parse_config(read_string(data)).dt_ns
        except ValueError:
            return
        for c in self.counters.values():
            c.dt_ns = dt_ns or c.dt_ns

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

    def _publish_diagnostics(self) -> None:
        w = self.writer
        if w.error:
            level, message = "error", f"recording stopped: {w.error}"
        elif not self._subs:
            level, message = "warn", "no topic to record yet"
        else:
            level, message = "ok", f"recording {len(self._subs)} topics"
        loss_level, lost, loss = self.loss_status()
        if lost:  # loss is loud: the bag's own status says it too
            level, message = worse(level, loss_level), f"{message}; {lost}"
        values = {"messages_written": w.messages, "payload_bytes": w.payload_bytes,
                  "bytes": w.file_bytes, "file": os.path.abspath(w.path),
                  "topics": " ".join(sorted(self._subs))}  # fmt: skip
        for topic, c in self.counters.items():
            values.update(c.as_dict(f"{topic.rsplit('/', 1)[-1]}_"))
        self.publish_status(self.status("bag", level, message, values), loss)

    def close(self) -> bool:
        """Write what is still queued and finish the bag (summary section). True if complete."""
        end = time.monotonic() + 1.0  # what DDS is still delivering: until 50 ms without any
        while time.monotonic() < end:
            before = self.received
            self.drain()
            if self.received == before:
                break
            time.sleep(0.05)
        self.drain(final=True)
        finished = self.finished = self.writer.close()
        w = self.writer
        if finished:
            self.get_logger().info(f"closed {w.path}: {w.messages} messages, {w.file_bytes} bytes")
        else:
            self.get_logger().error(f"{w.path} is incomplete: {w.error}")
        return finished


def main(args=None) -> int:
    """Console entry point ``recorder``.

    Exit 0 when stopped by SIGINT/SIGTERM with a finished bag, 1 if writing had failed (the file
    then ends at its last complete chunk), 2 on a configuration error (nothing subscribed).
    """
    # A file-size limit then fails writes like a full disk instead of killing the process.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    rc, node = runner.run_node("recorder", args, Recorder, refused=(ConfigError,),
                               describe=str, on_start=Recorder.start, on_stop=Recorder.close,
                               exit_code=lambda n: 0 if n.finished else 1)  # fmt: skip
    return rc


if __name__ == "__main__":
    sys.exit(main())
