"""Reading bags back, finished or not, on the ``mcap`` library's public readers.

A bag is a rosbag2 folder (``metadata.yaml`` and its ``.mcap`` files) or one ``.mcap`` file (the
old layout). A finished file is read through its summary and chunk indexes (``SeekingReader``).
A file without one (the recorder was killed, or the disk filled up) is read linearly
(``StreamReader``, CRCs checked) up to its last complete record: a read that runs into the end of
the file mid-record is the expected end of such a file, and :attr:`Bag.incomplete` says so in one
line; anything else that fails to parse is a :class:`BagError` naming the byte, never a quiet end.
"""

import os
import queue
import struct
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import zstandard
from mcap.exceptions import EndOfFile, McapError, RecordLengthLimitExceeded
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from aeroelastic_ros.bag import metadata as bag_metadata
from aeroelastic_ros.bag.layout import MAGIC, METADATA_FILE, BagError, check_mcap_file, folder_files

MAX_CHUNK_BYTES = 64 * 1024 * 1024  # a chunk's uncompressed size at most (the recorder: 768 KiB)
READ_AHEAD = 20000  # messages decoded ahead of a paced consumer by :func:`read_ahead`
# What a damaged record raises inside the mcap reader (CRCValidationError is a ValueError).
_DAMAGED = (McapError, struct.error, ValueError, zstandard.ZstdError)
# What running out of bytes mid-record raises (RecordLengthLimitExceeded: the record is longer
# than the whole file, with the limit set to the file's size).
_TRUNCATED = (EndOfFile, struct.error, RecordLengthLimitExceeded)


@dataclass(frozen=True)
class ChannelInfo:
    """One recorded topic."""

    id: int
    topic: str
    type: str
    message_encoding: str
    schema_encoding: str
    metadata: dict = field(hash=False, compare=False)
    schema: Schema | None = field(default=None, hash=False, compare=False, repr=False)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: its channel, times (ns) and serialized bytes."""

    channel: ChannelInfo
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


def _info(channel: Channel, schema: Schema | None) -> ChannelInfo:
    return ChannelInfo(
        id=channel.id,
        topic=channel.topic,
        type=schema.name if schema else "",
        message_encoding=channel.message_encoding,
        schema_encoding=schema.encoding if schema else "",
        metadata=dict(channel.metadata),
        schema=schema,
    )


class McapFile:
    """One ``.mcap`` file. ``summary`` is None when the file has no footer (it did not finish)
    or no summary section; ``incomplete`` is then why, once the file has been scanned."""

    def __init__(self, path: str, salvage: bool = False):
        self.path = path
        self.size = check_mcap_file(path)
        self._check_header()
        self.finished, self.summary = self._read_summary()
        self.incomplete = ""
        self.end_of_data = self.size  # where the last complete record ends
        self.scan_counts: dict[int, int] = {}  # messages per channel seen by a linear read
        if self.summary is not None:
            self.channels = {
                cid: _info(ch, self.summary.schemas.get(ch.schema_id))
                for cid, ch in self.summary.channels.items()
            }
        else:  # every channel declared before the end of the data: one linear pass
            self.channels = {}
            for _ in self._linear(set(), salvage):
                pass

    def _read_summary(self):
        with open(self.path, "rb") as f:
            f.seek(max(self.size - 8, 0))
            if self.size < 2 * len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
                return False, None
            f.seek(0)
            try:
                summary = SeekingReader(f, record_size_limit=self.size).get_summary()
            except (*_DAMAGED, *_TRUNCATED, OSError) as exc:  # (OSError: a seek off the file)
                raise BagError(f"{self.path}: damaged footer or summary: {exc}") from None
        for ix in summary.chunk_indexes if summary is not None else ():
            self._check_chunk_size(ix.uncompressed_size, ix.chunk_start_offset)
        return True, summary

    def _check_header(self) -> None:
        """BagError unless a complete Header record follows the magic (``head -c 9``, ``-c 17``
        or the magic and then text are not bags: there is nothing to repair)."""
        with open(self.path, "rb") as f:
            f.seek(len(MAGIC))
            head = f.read(9)
        length = struct.unpack_from("<Q", head, 1)[0] if len(head) == 9 else 0
        if len(head) < 9 or head[0] != 0x01 or len(MAGIC) + 9 + length > self.size:
            raise BagError(f"{self.path}: no complete MCAP header record after the magic "
                           f"({self.size} bytes): not a bag, or one cut at its start")  # fmt: skip

    def _check_chunk_size(self, n: int, where: int) -> None:
        """BagError for a chunk that would decompress to more than :data:`MAX_CHUNK_BYTES` (a
        1.7 MB file can hold a zstd chunk of 1.5 GiB of zeros), before it is decompressed."""
        if n > MAX_CHUNK_BYTES:
            raise BagError(f"{self.path}: the chunk at byte {where} would decompress to {n} "
                           f"bytes, more than the {MAX_CHUNK_BYTES} a chunk may have")  # fmt: skip

    def _records(self, salvage: bool = False) -> Iterator:
        """Records in file order (chunks broken up, each checked against
        :data:`MAX_CHUNK_BYTES` first) up to the end of the data; a read that runs out of file
        mid-record ends them and sets ``incomplete``; other damage is a BagError. ``salvage``: a
        chunk that does not read (CRC, decompression) is counted in ``damaged_chunks`` and
        skipped, as ``mcap recover`` does, instead."""
        self.damaged_chunks = []  # (byte offset, why) of the chunks skipped by a salvage
        with open(self.path, "rb") as f:
            records = StreamReader(f, validate_crcs=True, record_size_limit=self.size,
                                   emit_chunks=True).records  # fmt: skip
            while True:
                start = f.tell()
                try:
                    record = next(records)
                    if isinstance(record, Chunk):
                        self._check_chunk_size(record.uncompressed_size, start)
                        try:
                            yield from breakup_chunk(record, validate_crc=True)
                        except _DAMAGED as exc:
                            if not salvage:
                                raise
                            self.damaged_chunks.append((start, " ".join(str(exc).split())))
                        continue
                    yield record
                except StopIteration:
                    return
                except _TRUNCATED as exc:
                    if not isinstance(exc, RecordLengthLimitExceeded) and f.tell() < self.size:
                        raise BagError(f"{self.path}: damaged record near byte {start}") from None
                    self.end_of_data = start
                    cut = f"the last {self.size - start} bytes are a cut record"
                    self.incomplete = (
                        f"{self.path} has no summary (the recording did not finish): "
                        f"read up to byte {start} of {self.size}"
                        + (f"; {cut}" if start < self.size else ", a record boundary")
                    )
                    return
                except BagError:
                    raise
                except _DAMAGED as exc:
                    raise BagError(f"{self.path}: damaged near byte {start}: {exc}") from None

    def _linear(self, wanted: set[str] | None, salvage: bool = False):
        """``(ChannelInfo, Message)`` of the wanted topics in file order; counts every message
        per channel in ``scan_counts``."""
        schemas: dict[int, Schema] = {}
        counts = self.scan_counts = {}
        for record in self._records(salvage):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels.setdefault(record.id, _info(record, schemas.get(record.schema_id)))
            elif isinstance(record, Message):
                info = self.channels.get(record.channel_id)
                if info is None:
                    raise BagError(
                        f"{self.path}: a message on channel {record.channel_id} undeclared"
                    )
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                if wanted is None or info.topic in wanted:
                    yield info, record

    def messages(self, wanted: set[str] | None, file_order: bool,
                 salvage: bool = False) -> Iterator[BagMessage]:  # fmt: skip
        """The messages; ``salvage``: a linear read that skips the chunks that do not read
        (``damaged_chunks``), for :func:`~aeroelastic_ros.bag.reindex.reindex`."""
        if salvage or self.summary is None or not self.summary.chunk_indexes:
            source = self._linear(wanted, salvage)
        else:
            source = self._indexed(wanted, file_order)
        for info, msg in source:
            yield BagMessage(info, msg.log_time, msg.publish_time, msg.data, msg.sequence)

    def _indexed(self, wanted, file_order: bool) -> Iterator[tuple[ChannelInfo, Message]]:
        with open(self.path, "rb") as f:
            reader = SeekingReader(f, validate_crcs=True, record_size_limit=self.size)
            topics = None if wanted is None else sorted(wanted)
            try:
                for _, ch, msg in reader.iter_messages(topics, log_time_order=not file_order):
                    yield self.channels[ch.id], msg
            except _DAMAGED as exc:
                raise BagError(f"{self.path}: damaged chunk: {exc}") from None


class Bag:
    """A recorded bag: a rosbag2 folder or one ``.mcap`` file, finished or not.

    ``channels`` maps each topic to its first declaration. ``finished`` is True when every file
    has its summary and a folder its ``metadata.yaml``; otherwise ``incomplete`` says, in one
    line, what is missing. Raises :class:`BagError` for a path that is not a readable bag.
    """

    def __init__(self, path: str, salvage: bool = False):
        """``salvage``: a file without a summary is opened even with damaged chunks (they are
        skipped and counted; for :func:`~aeroelastic_ros.bag.reindex.reindex`)."""
        self.path = path
        self.folder = path if os.path.isdir(path) else None
        self.metadata = bag_metadata.load(path) if self.folder else None
        if self.folder:
            listed = (self.metadata or {}).get("relative_file_paths")
            paths = folder_files(path, listed)
        else:
            paths = [path]
        self.files = [McapFile(p, salvage) for p in paths]
        self.header = self._header(paths[0])
        self.channels: dict[str, ChannelInfo] = {}
        for f in self.files:
            for info in sorted(f.channels.values(), key=lambda c: c.id):
                self.channels.setdefault(info.topic, info)
        notes = [f.incomplete or f"{f.path} has no summary" for f in self.files if not f.finished]
        if self.folder and self.metadata is None:
            notes.insert(0, f"{path} has no {METADATA_FILE}")
        self.finished = not notes
        self.incomplete = "; ".join(notes)

    @staticmethod
    def _header(path: str) -> Header | None:
        with open(path, "rb") as f:
            try:
                size = os.fstat(f.fileno()).st_size
                return SeekingReader(f, record_size_limit=max(size, 1)).get_header()
            except (*_TRUNCATED, *_DAMAGED):
                return None

    def note(self) -> str:
        """One line for a bag that did not finish ('' for one that did)."""
        if self.finished:
            return ""
        repair = f"'aeroelastic-ros bag reindex {self.path}' repairs it"
        return f"{self.path} is incomplete: {self.incomplete}; {repair}"

    @property
    def topics(self) -> list[str]:
        return sorted(self.channels)

    def message_counts(self) -> dict[str, int] | None:
        """Messages per topic: from the summaries' statistics, or counted in the linear scan of
        a file without one; None if an indexed file has no statistics."""
        counts: dict[str, int] = {}
        for f in self.files:
            stats = f.summary.statistics if f.summary else None
            if f.summary is not None and stats is None:
                return None
            per_channel = stats.channel_message_counts if stats else f.scan_counts
            for cid, n in per_channel.items():
                topic = f.channels[cid].topic
                counts[topic] = counts.get(topic, 0) + n
        return counts

    def messages(
        self, topics: Iterable[str] | None = None, file_order: bool = False
    ) -> Iterator[BagMessage]:
        """Messages file by file: in log-time order where a file is indexed, else (or asked) in
        file order, which is the recorder's receive order."""
        wanted = None if topics is None else set(topics)
        for f in self.files:
            yield from f.messages(wanted, file_order)


def read_ahead(messages, stop: threading.Event, depth: int = READ_AHEAD):
    """``messages`` pulled by a daemon thread into a bounded queue; its exception re-raised here."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    end = object()

    def pull():
        try:
            for m in messages:
                while not stop.is_set():
                    try:
                        q.put(m, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put(end)
        except BaseException as exc:  # handed to the consuming thread, raised there
            q.put(exc)

    threading.Thread(target=pull, name="bag-read-ahead", daemon=True).start()
    while True:
        try:
            item = q.get(timeout=0.1)
        except queue.Empty:
            if stop.is_set():
                return
            continue
        if item is end:
            return
        if isinstance(item, BaseException):
            raise item
        yield item
