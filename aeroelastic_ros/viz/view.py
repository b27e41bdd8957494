"""``aeroelastic-ros view BAG [-o run.rrd]``: the bridge's views from a recorded MCAP bag.

BAG is a rosbag2 folder or an ``.mcap`` file (the old layout), finished or not (a bag that did
not finish is read up to its last complete chunk, with one line saying so). Messages come from
:class:`~aeroelastic_ros.bag.reader.Bag`, are decoded by ``mcap_ros2`` from the bag's own schemas,
gathered by the same ``Collector`` as the live bridge and logged in bulk (``rr.send_columns``).
Without ``-o`` a viewer is spawned on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys

import rerun as rr

from aeroelastic_ros.bag.layout import BagError
from aeroelastic_ros.bag.reader import Bag

from .blueprint import make_blueprint
from .collector import TOPICS, Collector
from .sinks import close_sink, open_sink

MAX_PHASE_POINTS = 20000  # the 3-D line is decimated to about this many points


def open_bag(path: str) -> Bag:
    """The bag (a rosbag2 folder or an .mcap file); one stderr line if it did not finish."""
    bag = Bag(path)
    if bag.note():
        print(f"view: {bag.note()}", file=sys.stderr)
    return bag


def bag_messages(bag: Bag):
    """(topic, decoded message) of the shown topics, decoded by mcap_ros2 from the bag's own
    schemas: in log-time order where a file is indexed, else in file (receive) order."""
    from mcap.exceptions import McapError
    from mcap_ros2.decoder import DecoderFactory

    decoders = {}
    for m in bag.messages(TOPICS):
        schema = m.channel.schema
        key = (schema.name, schema.data) if schema else m.channel.topic
        if key not in decoders:
            decoders[key] = DecoderFactory().decoder_for(m.channel.message_encoding, schema)
            if decoders[key] is None:
                raise BagError(f"{bag.path}: {m.channel.topic} is not CDR with a ros2msg schema")
        try:
            msg = decoders[key](m.data)
        except (ValueError, struct.error, McapError) as e:
            why = f"{type(e).__name__}: {e}"
            raise BagError(f"{bag.path}: {m.channel.topic} at {m.log_time} ns: {why}") from None
        yield m.channel.topic, msg


def collect(bag: Bag, *, color_by: str = "time", phase_stride: int | None = None) -> Collector:
    """Every shown message of the bag, gathered (not yet logged). Raises ValueError if the bag
    has none of the topics."""
    if phase_stride is None:
        phase = (bag.message_counts() or {}).get("/wing/phase", 0)
        phase_stride = max(1, -(-phase // MAX_PHASE_POINTS))
    collector = Collector(phase_stride=phase_stride, color_by=color_by, color_span_s=None)
    for topic, msg in bag_messages(bag):
        collector.add(topic, msg)
    if not any(collector.received.values()):
        raise ValueError(f"{bag.path}: none of the topics {', '.join(TOPICS)}")
    return collector


def blueprint_for(collector: Collector):
    """The default layout with every time series spanning the whole recording."""
    t0, t1 = collector.first_sim_time, collector.last_sim_time
    span = (t1 - t0) * 1.001 if t0 is not None and t1 is not None and t1 > t0 else None
    return make_blueprint(window_s=span)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="aeroelastic-ros view", description=__doc__.split("\n")[0])
    ap.add_argument("bag", help="a rosbag2 bag folder or an .mcap file")
    ap.add_argument("-o", "--output", help="write this .rrd instead of opening a viewer")
    ap.add_argument(
        "--color-by",
        choices=("time", "verdict"),
        default="time",
        help="colour of the phase-space line (default: time)",
    )
    ap.add_argument(
        "--phase-stride",
        type=int,
        default=None,
        help="keep every n-th point of the 3-D line (default: at most 20000 points)",
    )
    ap.add_argument("--port", type=int, default=9876, help="viewer port on 127.0.0.1")
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.phase_stride is not None and args.phase_stride < 1:
        print(f"view: --phase-stride {args.phase_stride} is invalid: allowed >= 1", file=sys.stderr)
        return 2
    try:
        bag = open_bag(args.bag)
    except BagError as e:
        print(f"view: {e}", file=sys.stderr)
        return 2
    try:
        collector = collect(bag, color_by=args.color_by, phase_stride=args.phase_stride)
    except ValueError as e:  # BagError (damaged beyond a cut tail, undecodable) or no topic
        print(f"view: {e}", file=sys.stderr)
        return 2  # bad input (docs/robustness.md)
    mode = "save" if args.output else "spawn"
    # write next to the target and rename on success: a failed run leaves no half file behind
    tmp = f"{args.output}.part" if args.output else ""
    rec = rr.RecordingStream("aeroelastic_ros")
    try:
        proc = open_sink(rec, mode, blueprint_for(collector), rrd_path=tmp, port=args.port)
    except ValueError as e:
        print(f"view: {e}", file=sys.stderr)
        return 2
    try:
        rows = collector.flush(rec)
    finally:
        close_sink(rec, proc, mode)
    for e in collector.errors:
        print(f"view: {e}", file=sys.stderr)
    if tmp:
        os.replace(tmp, args.output)
    shown = ", ".join(f"{k} {v}" for k, v in rows.items() if v)
    print(f"view: {args.bag} -> {args.output or 'viewer'} ({shown})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
