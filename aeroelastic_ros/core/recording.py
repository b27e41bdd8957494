"""The recorder's choices without ROS: its parameters, which topics, where the bag goes."""

from __future__ import annotations

import datetime
import os

from .. import topics
from ..bag import layout
from ..model.params import Spec

__all__ = ["DEFAULT_TOPICS", "NODE_SPECS", "default_output", "resolve_output"]

COMPRESSIONS = ("lz4", "none", "zstd")
DEFAULT_CHUNK_SIZE = 768 * 1024  # the mcap C++ writer's default, which rosbag2 uses
DEFAULT_TOPICS = list(topics.RECORDED)
"""docs/interfaces.md, every topic except /clock (names relative to the node's namespace)."""
SUBSCRIPTION_DEPTH = 10000
DRAIN_PERIOD_S = 0.1  # a wake-up of the executor costs about 1 ms: 10 a second
DISCOVERY_PERIOD_S = 0.5
FLUSH_PERIOD_S = 0.5

NODE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("topics", "str_array", "exact topic names to record (plus those matching "
             "topic_regex; relative names are in the node's namespace)", default=DEFAULT_TOPICS),
        Spec("topic_regex", "str", "record every topic whose full name matches this regex ('' = "
             "none; a relative one is in the node's namespace)", default="wing/.*"),
        Spec("output", "str", "bag folder ('' = bags/<UTC timestamp>; an existing folder: a bag "
             "in it; a path ending in .mcap: one bare file, the old layout)", default=""),
        Spec("chunk_size", "int", "uncompressed bytes per chunk (a chunk is also closed every "
             "0.5 s)", "B", 1, 1 << 31, default=DEFAULT_CHUNK_SIZE),
        Spec("compression", "choice", "chunk compression", choices=COMPRESSIONS,
             default="zstd"),
    ]
}  # fmt: skip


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
