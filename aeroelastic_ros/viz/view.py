"""``aeroelastic-ros view BAG [-o run.rrd]``: the bridge's views from a recorded MCAP bag.

BAG is an ``.mcap`` file or a rosbag2 folder holding them. Messages are decoded with
``mcap_ros2.reader.read_ros2_messages`` in log-time order, gathered by the same ``Collector`` as
the live bridge and logged in bulk (``rr.send_columns``). Without ``-o`` a viewer is spawned on
127.0.0.1.
"""

from __future__ import annotations

import argparse
import glob
import os
import struct
import sys

import rerun as rr

from .blueprint import make_blueprint
from .collector import TOPICS, Collector
from .sinks import close_sink, open_sink

MAX_PHASE_POINTS = 20000  # the 3-D line is decimated to about this many points


def bag_files(bag: str) -> list[str]:
    """The .mcap files of a bag (a file, or a rosbag2 folder), in name order."""
    if os.path.isdir(bag):
        files = sorted(glob.glob(os.path.join(bag, "*.mcap")))
        if not files:
            raise ValueError(f"{bag}: no .mcap file in this folder")
        return files
    if not os.path.isfile(bag):
        raise ValueError(f"{bag}: no such file or folder")
    with open(bag, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise ValueError(f"{bag}: not an MCAP file")
    return [bag]


def summary_of(path: str):
    """The MCAP summary section, or None for an unfinished file."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        try:
            return make_reader(f).get_summary()
        except (McapError, EOFError, ValueError, struct.error):
            return None


def count_phase(files: list[str]) -> int:
    """Number of /wing/phase messages from the summaries (0 if a file has none)."""
    total = 0
    for path in files:
        summary = summary_of(path)
        if summary is None or summary.statistics is None:
            return 0
        ids = [c.id for c in summary.channels.values() if c.topic == "/wing/phase"]
        total += sum(summary.statistics.channel_message_counts.get(i, 0) for i in ids)
    return total


def bag_messages(path: str):
    """(topic, decoded message) of the shown topics. A finished bag is read in log-time order;
    an unfinished one (recorder killed: no summary) in file order up to its broken tail."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.reader import read_ros2_messages

    if summary_of(path) is not None:
        for m in read_ros2_messages(path, topics=list(TOPICS)):
            yield m.channel.topic, m.ros_msg
        return
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for m in read_ros2_messages(reader, topics=list(TOPICS), log_time_order=False):
                yield m.channel.topic, m.ros_msg
        except (McapError, EOFError, ValueError, struct.error) as e:
            why = str(e) or type(e).__name__
            print(f"view: {path} ends early (unfinished recording?): {why}", file=sys.stderr)


def read_bag(files: list[str], collector: Collector) -> dict[str, int]:
    """Feed every message of the shown topics to the collector; returns counts per topic."""
    for path in files:
        for topic, msg in bag_messages(path):
            collector.add(topic, msg)
    return {t: n for t, n in collector.received.items() if n}


def collect(bag: str, *, color_by: str = "time", phase_stride: int | None = None) -> Collector:
    """Every shown message of the bag, gathered (not yet logged). Raises ValueError if the bag
    has none of the topics."""
    files = bag_files(bag)
    if phase_stride is None:
        phase_stride = max(1, -(-count_phase(files) // MAX_PHASE_POINTS))
    collector = Collector(phase_stride=phase_stride, color_by=color_by, color_span_s=None)
    if not read_bag(files, collector):
        raise ValueError(f"{bag}: none of the topics {', '.join(TOPICS)}")
    return collector


def blueprint_for(collector: Collector):
    """The default layout with every time series spanning the whole recording."""
    t0, t1 = collector.first_sim_time, collector.last_sim_time
    span = (t1 - t0) * 1.001 if t0 is not None and t1 is not None and t1 > t0 else None
    return make_blueprint(window_s=span)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="aeroelastic-ros view", description=__doc__.split("\n")[0])
    ap.add_argument("bag", help="an .mcap file or a rosbag2 folder")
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
        bag_files(args.bag)
    except ValueError as e:
        print(f"view: {e}", file=sys.stderr)
        return 2
    try:
        collector = collect(args.bag, color_by=args.color_by, phase_stride=args.phase_stride)
    except Exception as e:  # a corrupt bag can fail in the MCAP or CDR decoder
        print(f"view: {args.bag}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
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
