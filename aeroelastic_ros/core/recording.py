"""The recorder's choices without ROS: its parameters, which topics, where the bag goes."""

from __future__ import annotations

import datetime
import os

from .. import topics
from ..bag import layout
from ..model.params import Spec

__all__ = ["DEFAULT_TOPICS", "NODE_SPECS", "default_output", "resolve_output", "unique_outputs"]

COMPRESSIONS = ("lz4", "none", "zstd")
DEFAULT_CHUNK_SIZE = 768 * 1024  # the mcap C++ writer's default, which rosbag2 uses
DEFAULT_TOPICS = list(topics.RECORDED)
"""docs/interfaces.md, every topic and /clock (names relative to the node's namespace; a launch
with a namespace remaps /clock to the wing's own)."""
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
        Spec("output", "str", "bag folder ('' = bags/<UTC timestamp>_<namespace>; an existing "
             "folder: a bag in it; a path ending in .mcap: one bare file, the old layout; a "
             "name taken gets a suffix -2, -3 ...)", default=""),
        Spec("chunk_size", "int", "uncompressed bytes per chunk (a chunk is also closed every "
             "0.5 s)", "B", 1, 1 << 31, default=DEFAULT_CHUNK_SIZE),
        Spec("compression", "choice", "chunk compression", choices=COMPRESSIONS,
             default="zstd"),
    ]
}  # fmt: skip


MAX_SUFFIX = 1000  # bag names tried (NAME, NAME-2 ... NAME-1000) before the recorder gives up


def default_output(now: datetime.datetime | None = None, namespace: str = "") -> str:
    """``bags/<UTC timestamp>[_<namespace>]``: a bag folder, as ``ros2 bag record`` names one,
    carrying the node's namespace (``/left`` -> ``_left``, ``/a/b`` -> ``_a_b``) so that two
    wings started in the same second get two names."""
    now = now or datetime.datetime.now(datetime.UTC)
    tag = namespace.strip("/").replace("/", "_")
    stamp = now.strftime("%Y%m%dT%H%M%SZ")
    return os.path.join("bags", f"{stamp}_{tag}" if tag else stamp)


def resolve_output(output: str, namespace: str = "") -> str:
    """The bag for the ``output`` parameter: '' -> ``bags/<UTC timestamp>[_<namespace>]``; a
    folder that exists and holds no bag (or a path ending in '/'): such a bag folder in it; a
    path ending in ``.mcap``: that one file (the old layout); anything else: the bag folder
    itself. A name already taken is not refused here: :func:`unique_outputs` goes on from it."""
    if not output:
        return default_output(namespace=namespace)
    output = os.path.expanduser(output)
    if output.endswith(os.sep) or (os.path.isdir(output) and not layout.is_bag_folder(output)):
        return os.path.join(output, os.path.basename(default_output(namespace=namespace)))
    return output


def unique_outputs(path: str):
    """``path``, then ``path-2``, ``path-3`` ... (``run.mcap`` -> ``run-2.mcap``), up to
    :data:`MAX_SUFFIX` names: the recorder takes the first one it can create (creation is
    exclusive, so two recorders racing for one name get two)."""
    stem, ext = (path[:-5], ".mcap") if path.endswith(".mcap") else (path.rstrip(os.sep), "")
    yield path
    for i in range(2, MAX_SUFFIX + 1):
        yield f"{stem}-{i}{ext}"
