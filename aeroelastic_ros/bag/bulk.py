"""A bag written in bulk: rows of fixed-size message records formed by numpy, whole chunks at once.

:class:`~aeroelastic_ros.bag.writer.BagWriter` hands each message to mcap's ``Writer`` (about
10 µs each, ``bench/run --only nodes``); a ten-minute 1 kHz flight has 2.4 million. The offline
flight writes the same bag with :class:`BulkWriter`: the same folder layout, header, schemas and
channel metadata (:func:`~aeroelastic_ros.bag.writer.channel_metadata`), chunks of message
records each followed by its message indexes, the summary section that mcap's ``Writer.finish``
writes (schemas, channels, statistics, chunk indexes, summary offsets, footer CRC) and
``metadata.yaml`` from the finished file (:func:`~aeroelastic_ros.bag.writer.write_metadata`).
The records around the messages are mcap's own classes; only the message records of a block of
samples are formed at once, as a structured array whose rows are ``[op, length, channel,
sequence, log_time, publish_time, data]`` for each message of a sample.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections import defaultdict, deque
from concurrent.futures import ThreadPoolExecutor

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Schema,
    Statistics,
    SummaryOffset,
)

from aeroelastic_ros import __version__
from aeroelastic_ros.bag import layout
from aeroelastic_ros.bag.writer import DEFAULT_CHUNK_SIZE, channel_metadata, write_metadata

__all__ = ["BulkWriter"]

_QUEUE = 4  # chunks that may wait for the writer thread
_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time: the record's fixed part
_MESSAGE = struct.Struct("<BQHIQQ")
_INDEX = struct.Struct("<BQHI")
_COMPRESS = {
    "zstd": zstandard.ZstdCompressor(level=1).compress,
    "lz4": lambda data: lz4.frame.compress(data, compression_level=0),
    "none": bytes,
}


def _widen(span: list[int], lo: int, hi: int) -> list[int]:
    return [min(span[0], lo), max(span[1], hi)] if span else [lo, hi]


def _record(record) -> bytes:
    rb = RecordBuilder()
    record.write(rb)
    return rb.end()


class BulkWriter:
    """One bag (a folder, or a path ending in ``.mcap`` for that file alone), written once.

    Register every channel first (:meth:`add_channel`), then add messages in time order per
    channel (:meth:`add_rows` for blocks of fixed-size messages, :meth:`add` for one), then
    :meth:`close`. Sequence numbers count per channel from 1, as the recorder's.
    """

    def __init__(self, bag: str, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 library: str = f"aeroelastic_ros/{__version__} fly"):  # fmt: skip
        if compression not in _COMPRESS:
            raise ValueError(f"compression must be one of {sorted(_COMPRESS)}, not {compression!r}")
        self.folder = None if layout.is_file_layout(bag) else bag
        self.path = layout.storage_file(bag) if self.folder else bag
        self.compression, self.chunk_size = compression, int(chunk_size)
        if self.folder:
            os.mkdir(self.folder)  # FileExistsError: never into an existing bag
        self._f = open(self.path, "xb")
        self._f.write(layout.MAGIC + _record(Header(profile="ros2", library=library)))
        self._schemas: dict[str, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._seq: dict[int, int] = {}
        self.counts: dict[int, int] = defaultdict(int)
        self.times: list[int] = []  # first and last log time
        self._chunk_indexes: list[ChunkIndex] = []
        self._pieces: list[bytes] = []
        self._size = 0
        self._index: dict[int, list] = defaultdict(list)
        self._span: list[int] = []
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="bag-chunks")
        self._jobs: deque = deque()

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def add_channel(self, topic: str, type_name: str, offered_qos: list) -> int:
        """A channel of ``type_name`` with the publishers' offered QoS; its id."""
        if any(self._seq.values()):
            raise RuntimeError("BulkWriter: every channel is added before the first message")
        name, text, metadata = channel_metadata(type_name, offered_qos)
        out = b""
        if name not in self._schemas:
            sid = len(self._schemas) + 1
            self._schemas[name] = Schema(id=sid, name=name, encoding="ros2msg", data=text)
            out += _record(self._schemas[name])
        cid = len(self._channels) + 1
        self._channels[cid] = Channel(
            id=cid,
            topic=topic,
            message_encoding="cdr",
            metadata=metadata,
            schema_id=self._schemas[name].id,
        )
        self._seq[cid] = 0
        self._f.write(out + _record(self._channels[cid]))
        return cid

    # ---- messages -------------------------------------------------------------------------
    def _sequence(self, channel: int, n: int) -> np.ndarray:
        first = self._seq[channel] + 1
        self._seq[channel] += n
        return np.arange(first, first + n, dtype=np.uint32)

    def add(self, channel: int, log_time: int, data: bytes, publish_time: int | None = None):
        """One message (any size)."""
        seq = int(self._sequence(channel, 1)[0])
        pub = log_time if publish_time is None else publish_time
        rec = _MESSAGE.pack(Opcode.MESSAGE, _HEAD + len(data), channel, seq, log_time, pub)
        self._piece(rec + data, {channel: (np.array([log_time]), np.zeros(1, np.int64))})

    def add_rows(self, channels: list[int], log_times: np.ndarray, dtypes: list[np.dtype],
                 fill) -> list[np.ndarray]:  # fmt: skip
        """Row i: one message on each of ``channels``, all logged (and published) at
        ``log_times[i]``; the payloads of channel j have the fixed-size structured dtype
        ``dtypes[j]``. ``fill(views)`` writes them in place into the zeroed records (``views[j]``:
        channel j's payloads, a strided view); the views are returned."""
        log_times = np.asarray(log_times, dtype=np.int64)
        n = log_times.size
        fields = []
        for j, d in enumerate(dtypes):
            fields += [(f"op{j}", "u1"), (f"len{j}", "<u8"), (f"ch{j}", "<u2"),
                       (f"seq{j}", "<u4"), (f"log{j}", "<u8"), (f"pub{j}", "<u8"),
                       (f"data{j}", d)]  # fmt: skip
        rows = np.zeros(n, dtype=np.dtype(fields))
        for j, (ch, d) in enumerate(zip(channels, dtypes, strict=True)):
            rows[f"op{j}"], rows[f"len{j}"], rows[f"ch{j}"] = Opcode.MESSAGE, _HEAD + d.itemsize, ch
            rows[f"seq{j}"] = self._sequence(ch, n)
            rows[f"log{j}"] = rows[f"pub{j}"] = log_times
        views = [rows[f"data{j}"] for j in range(len(dtypes))]
        fill(views)
        width = rows.dtype.itemsize
        starts = [rows.dtype.fields[f"op{j}"][1] for j in range(len(channels))]
        per = max(1, self.chunk_size // width)
        for a in range(0, n, per):
            part = rows[a : a + per]
            at = np.arange(part.size, dtype=np.int64) * width
            logs = log_times[a : a + per]
            index = {ch: (logs, at + s) for ch, s in zip(channels, starts, strict=True)}
            self._piece(part.view(np.uint8).data, index)  # no copy: the array is kept
        return views

    def _piece(self, data: bytes, index: dict) -> None:
        base = self._size
        self._pieces.append(data)
        self._size += len(data)
        for ch, (logs, offsets) in index.items():  # counted once in a chunk (Ctrl-C safe)
            self._index[ch].append((logs, offsets + base))
            self.counts[ch] += len(logs)
            self._span = _widen(self._span, int(logs.min()), int(logs.max()))
        if self._size >= self.chunk_size:
            self.end_chunk()

    def end_chunk(self) -> None:
        """Hand the open chunk (if any) to the writer thread: it compresses it (the GIL
        released, so beside the caller's next block on a second core), writes it and its
        message indexes, in order. At most :data:`_QUEUE` chunks wait."""
        if not self._pieces:
            return
        job = (self._pieces, self._index, self._span)
        self._pieces, self._size, self._index, self._span = [], 0, defaultdict(list), []
        self._jobs.append(self._pool.submit(self._write_chunk, *job))
        while len(self._jobs) > _QUEUE:
            self._jobs.popleft().result()  # an I/O error surfaces here

    def _write_chunk(self, pieces: list, index: dict, span: list[int]) -> None:
        data = b"".join(pieces)
        packed = _COMPRESS[self.compression](data)
        start, end = span
        name = "" if self.compression == "none" else self.compression
        chunk = _record(Chunk(compression=name, data=packed, message_start_time=start,
                              message_end_time=end, uncompressed_crc=zlib.crc32(data),
                              uncompressed_size=len(data)))  # fmt: skip
        at = self._f.tell()
        offsets, indexes = {}, []
        pos = at + len(chunk)
        for ch, parts in index.items():
            logs = np.concatenate([p[0] for p in parts])
            entries = np.column_stack([logs, np.concatenate([p[1] for p in parts])])
            body = entries.astype("<u8").tobytes()
            offsets[ch] = pos
            indexes.append(_INDEX.pack(Opcode.MESSAGE_INDEX, 6 + len(body), ch, len(body)) + body)
            pos += len(indexes[-1])
        self._f.write(chunk + b"".join(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=at,
            chunk_length=len(chunk), message_index_offsets=offsets,
            message_index_length=pos - at - len(chunk), compression=name,
            compressed_size=len(packed), uncompressed_size=len(data)))  # fmt: skip
        self.times = _widen(self.times, start, end)

    # ---- the end ----------------------------------------------------------------------------
    def close(self) -> str:
        """Finish the file (summary, footer) and a folder's ``metadata.yaml``; the bag's path."""
        self.end_chunk()
        self._pool.shutdown(wait=True)
        while self._jobs:
            self._jobs.popleft().result()
        f = self._f
        f.write(_record(DataEnd(0)))
        summary_start = f.tell()
        stats = Statistics(
            message_count=self.messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0, metadata_count=0,
            chunk_count=len(self._chunk_indexes),
            message_start_time=self.times[0] if self.times else 0,
            message_end_time=self.times[1] if self.times else 0,
            channel_message_counts=dict(self.counts),
        )  # fmt: skip
        groups = [(Opcode.SCHEMA, list(self._schemas.values())),
                  (Opcode.CHANNEL, list(self._channels.values())),
                  (Opcode.STATISTICS, [stats]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, [])]  # fmt: skip
        body, offsets = b"", []
        for opcode, records in groups:  # as mcap's Writer.finish: a summary offset per group
            group = b"".join(_record(r) for r in records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(body),
                                         group_length=len(group)))  # fmt: skip
            body += group
        offset_start = summary_start + len(body)
        body += b"".join(_record(o) for o in offsets)
        crc = zlib.crc32(body)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), crc)
        footer = Footer(summary_start=summary_start, summary_offset_start=offset_start,
                        summary_crc=crc)  # fmt: skip
        f.write(body + _record(footer) + layout.MAGIC)
        f.close()
        if self.folder:
            write_metadata(self.folder, [self.path])
        return self.folder or self.path

    def discard(self) -> None:
        """Close without finishing (an error): the file stays, unfinished, as a crashed one."""
        self._pool.shutdown(wait=True, cancel_futures=True)
        if not self._f.closed:
            self._f.close()
