"""Replay a bag: every channel republished raw with its recorded QoS and recorded timing.

``aeroelastic-ros replay BAG [--rate R] [--clock] [--topics T ...] [--loop] [--ros-args ...]``,
or ``python -m aeroelastic_ros.bag.replay BAG``. Message ``i`` goes out at
``start + (log_time_i - log_time_0) / rate`` on the wall clock; with ``--clock``, ``/clock``
carries the bag's log time at 100 Hz (``--clock-hz``; each ``--loop`` pass starts it over).
BAG is a rosbag2 folder or an ``.mcap`` file (the old layout); a bag that did not finish plays up
to its last complete chunk, after one line saying so. Messages go out in file order (the
recorder's receive order); a reader thread decodes ahead, so decoding a chunk never holds up the
pacing.
"""

import argparse
import math
import os
import sys
import threading
import time

from aeroelastic_ros.bag import definitions
from aeroelastic_ros.bag.layout import BagError
from aeroelastic_ros.bag.qos import replay_qos
from aeroelastic_ros.bag.reader import Bag, read_ahead

ACK_TIMEOUT_S = 5.0
# The reader thread gives up the GIL at least this often, so the player wakes on time even while
# a chunk is being decoded (the interpreter's default is 5 ms).
SWITCH_INTERVAL_S = 0.0002


class ReplayError(ValueError):
    """Bad arguments or an unusable bag."""


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, not {text}")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, not {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="aeroelastic-ros replay",
        description="Republish a recorded MCAP bag with its QoS and timing.",
    )
    p.add_argument("bag", help="a rosbag2 bag folder or an .mcap file")
    p.add_argument("--rate", type=_positive, default=1.0, help="playback speed factor (1.0)")
    p.add_argument("--clock", action="store_true", help="publish /clock from the bag's log time")
    p.add_argument("--clock-hz", type=_positive, default=100.0, help="/clock rate in Hz (100)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    p.add_argument("--loop", action="store_true", help="start over at the end until stopped")
    p.add_argument(
        "--wait-subscribers",
        type=_non_negative,
        default=0.0,
        metavar="S",
        help="wait up to S seconds until every topic has a subscriber (0: do not wait)",
    )
    p.add_argument(
        "--delay", type=_non_negative, default=0.0, metavar="S", help="sleep S s before playing"
    )
    return p


class Player:
    """Publishers for a bag's channels and the timed loop that feeds them."""

    def __init__(self, node, bag: Bag, args, stop: threading.Event | None = None):
        from rosgraph_msgs.msg import Clock

        from ..nodes import qos

        self.node = node
        self.bag = bag
        self.args = args
        self.stop = stop if stop is not None else threading.Event()
        self.published = 0
        self.late_1ms = 0
        self.max_late_ns = 0
        self.publishers = {}
        for info in sorted(bag.channels.values(), key=lambda c: c.id):
            if args.topics and info.topic not in args.topics:
                continue
            if args.clock and info.topic == qos.CLOCK_TOPIC:
                continue  # --clock publishes its own, from the log times
            if info.topic in self.publishers:
                continue
            msg_type = definitions.message_class(info.type)
            offer = replay_qos(info.metadata.get("offered_qos_profiles", ""))
            self.publishers[info.topic] = node.create_publisher(msg_type, info.topic, offer)
        self.clock_pub = None
        self._clock_msg = Clock
        if args.clock:
            self.clock_pub = node.create_publisher(Clock, qos.CLOCK_TOPIC, qos.CLOCK)

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not self.stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return False

    def _publish_clock(self, bag_ns: int) -> None:
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def _sleep_until(self, target_ns: int, start_ns: int, first_log: int) -> None:
        """Sleep until ``target_ns`` (monotonic), publishing /clock ticks on the way."""
        rate = self.args.rate
        clock_period = int(1e9 / self.args.clock_hz)
        while not self.stop.is_set():
            now = time.monotonic_ns()
            if self.clock_pub is not None and now >= self._next_clock:
                self._publish_clock(first_log + int((now - start_ns) * rate))
                self._next_clock += clock_period * ((now - self._next_clock) // clock_period + 1)
                continue
            wake = target_ns if self.clock_pub is None else min(target_ns, self._next_clock)
            if now >= target_ns:
                return
            time.sleep(min(max(wake - now, 0), 100_000_000) / 1e9)

    def play_once(self) -> bool:
        """One pass over the bag, in file (= receive) order. False if stopped early."""
        rate = self.args.rate
        first_log = None
        start_ns = 0
        for m in read_ahead(self.bag.messages(list(self.publishers), file_order=True), self.stop):
            if first_log is None:
                first_log = m.log_time
                start_ns = time.monotonic_ns()
                self._next_clock = start_ns
            target = start_ns + int((m.log_time - first_log) / rate)
            self._sleep_until(target, start_ns, first_log)
            if self.stop.is_set():
                return False
            self.publishers[m.channel.topic].publish(m.data)
            late = time.monotonic_ns() - target
            self.max_late_ns = max(self.max_late_ns, late)
            self.late_1ms += late > 1_000_000
            self.published += 1
        return not self.stop.is_set()

    def wait_acked(self, timeout_s: float) -> None:
        from rclpy.duration import Duration
        from rclpy.qos import ReliabilityPolicy

        deadline = time.monotonic() + timeout_s
        for pub in self.publishers.values():
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                continue
            left = deadline - time.monotonic()
            if left <= 0:
                return
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def _open(args) -> Bag:
    try:
        bag = Bag(args.bag)
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    if args.topics:
        missing = sorted(set(args.topics) - set(bag.topics))
        if missing:
            raise ReplayError(f"not in {args.bag}: {' '.join(missing)}")
    for info in bag.channels.values():
        if args.topics and info.topic not in args.topics:
            continue
        if info.message_encoding != "cdr":
            raise ReplayError(f"{info.topic}: message encoding {info.message_encoding!r} != cdr")
        try:
            definitions.message_class(info.type)
        except definitions.DefinitionError as exc:
            raise ReplayError(f"{info.topic}: {exc}") from None
    if not bag.channels:
        raise ReplayError(f"{args.bag} has no channels")
    return bag


def main(argv=None) -> int:
    """``aeroelastic-ros replay``: 0 when played (or stopped by a signal), 2 on bad input."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in argv:  # e.g. remappings: everything from --ros-args on goes to rclpy
        ros_args = argv[argv.index("--ros-args") :]
        argv = argv[: argv.index("--ros-args")]
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        bag = _open(args)
    except ReplayError as exc:
        print(f"replay: {exc}", file=sys.stderr, flush=True)
        return 2
    if bag.note():
        print(f"replay: {bag.note()}", file=sys.stderr, flush=True)
    sys.setswitchinterval(SWITCH_INTERVAL_S)

    import rclpy

    from ..nodes import runner

    # Fast DDS publishes asynchronously by default: a lagging sender thread then batches each
    # writer's samples and the topics' relative order on the wire is lost. Synchronous
    # publishing sends in the bag's order, at the time the player chose (override: set it).
    os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")

    def play(node, executor, stop) -> int:
        player = Player(node, bag, args, stop)
        log = node.get_logger()
        if args.wait_subscribers > 0 and not player.wait_for_subscribers(args.wait_subscribers):
            if not stop.is_set():
                log.warning(f"not every topic has a subscriber after {args.wait_subscribers} s")
        if args.delay > 0:
            stop.wait(args.delay)
        log.info(f"replaying {args.bag}: {' '.join(sorted(player.publishers))}")
        while not stop.is_set():
            try:
                finished = player.play_once()
            except BagError as exc:  # damaged beyond a cut tail: found only while reading
                log.error(str(exc))
                return 2  # bad input (docs/robustness.md)
            if not finished or not args.loop:
                break
        player.wait_acked(ACK_TIMEOUT_S)
        log.info(
            f"replayed {player.published} messages; {player.late_1ms} sent > 1 ms late, "
            f"worst {player.max_late_ns / 1e6:.1f} ms"
        )
        return 0

    return runner.run_node("replay", ["replay", *ros_args], lambda: rclpy.create_node("replay"),
                           main_loop=play)[0]  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
