"""Repair a bag that did not finish, as ``ros2 bag reindex`` does for rosbag2.

A recorder killed with SIGKILL, or stopped by a full disk, leaves ``.mcap`` files without a
summary (and a folder without ``metadata.yaml``): every message up to the last complete chunk is
there, but indexed readers refuse the file. :func:`reindex` rewrites each such file with the same
header, schemas, channels, messages (log/publish time, sequence, bytes) and chunk compression,
plus summary and indexes, keeps the original beside it as ``<file>.crashed``, and writes the
folder's ``metadata.yaml``. ``ros2 bag reindex`` only rewrites ``metadata.yaml``; this also
rewrites the file, so it needs free space for one copy of it. Every chunk of every file, finished
or not, is read first (CRC, decompression, :data:`~aeroelastic_ros.bag.reader.MAX_CHUNK_BYTES`):
a chunk that does not read is dropped and counted, what reads is kept, as ``mcap recover`` does,
and ``metadata.yaml`` is written to match. A finished bag whose chunks all read is left alone.
"""

import os
from dataclasses import dataclass, field

from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from aeroelastic_ros.bag.layout import CRASHED_SUFFIX, BagError
from aeroelastic_ros.bag.reader import Bag, McapFile
from aeroelastic_ros.bag.writer import (
    DEFAULT_CHUNK_SIZE,
    LIBRARY,
    discard,
    open_mcap,
    write_metadata,
)


@dataclass
class Repair:
    """What :func:`reindex` did to one file."""

    path: str
    kept_as: str
    messages: int
    dropped_bytes: int
    damaged_chunks: list = field(default_factory=list)  # (byte offset, why) of each one dropped


@dataclass
class Reindexed:
    """What :func:`reindex` did to a bag: the files it rewrote and the metadata it wrote."""

    bag: str
    repairs: list[Repair] = field(default_factory=list)
    metadata: str = ""


def _chunk_compression(path: str) -> str:
    """The compression of the file's first chunk ('none' without chunks)."""
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                return record.compression or "none"
    return "none"


def _damaged(f: McapFile) -> bool:
    """Whether a finished file has a chunk that does not read (a linear pass over all)."""
    for _ in f.messages(None, file_order=True, salvage=True):
        pass
    return bool(f.damaged_chunks)


def _rewrite(src: McapFile, header, dst: str) -> tuple[int, int]:
    """Copy ``src``'s schemas, channels and messages into a new finished file ``dst``.
    Returns (messages written, bytes of ``src`` after the last complete record)."""
    stream, writer = open_mcap(
        dst,
        DEFAULT_CHUNK_SIZE,
        _chunk_compression(src.path),
        library=header.library if header else LIBRARY,
    )
    try:
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for old_id, info in sorted(src.channels.items()):
            schema = info.schema
            if schema is not None and schema.id not in schema_ids:
                schema_ids[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            channel_ids[old_id] = writer.register_channel(
                info.topic,
                info.message_encoding,
                schema_ids[schema.id] if schema is not None else 0,
                info.metadata,
            )
        count = 0
        for m in src.messages(None, file_order=True, salvage=True):
            writer.add_message(
                channel_ids[m.channel.id], m.log_time, m.data, m.publish_time, m.sequence
            )
            count += 1
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
        stream.close()
    except BaseException:
        discard(stream, dst)
        raise
    return count, src.size - src.end_of_data


def reindex(path: str) -> Reindexed:
    """Repair the bag at ``path`` (a folder or an ``.mcap`` file). Raises BagError for what is
    not a bag or is damaged beyond a cut tail, OSError when the copy cannot be written (the
    original is then untouched)."""
    bag = Bag(path, salvage=True)
    result = Reindexed(path)
    todo = [f for f in bag.files if f.summary is None or _damaged(f)]
    for f in todo:
        kept = f.path + CRASHED_SUFFIX
        if os.path.exists(kept):
            raise BagError(f"{kept} is in the way (an earlier repair?); move it elsewhere first")
    for f in todo:
        tmp, kept = f.path + ".reindex", f.path + CRASHED_SUFFIX
        if os.path.exists(tmp):
            os.unlink(tmp)  # a leftover of an interrupted repair: ours, never the data
        count, dropped = _rewrite(f, bag.header, tmp)
        check = McapFile(tmp)
        if check.summary is None or check.summary.statistics.message_count != count:
            os.unlink(tmp)
            raise BagError(f"{tmp}: the rewritten file does not read back; original untouched")
        os.rename(f.path, kept)
        os.rename(tmp, f.path)
        result.repairs.append(Repair(f.path, kept, count, dropped, list(f.damaged_chunks)))
    if bag.folder and (result.repairs or bag.metadata is None):
        result.metadata = write_metadata(bag.folder, [f.path for f in bag.files])
    return result
