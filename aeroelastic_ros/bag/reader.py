"""Reading bags back: finished files through their index, unfinished ones chunk by chunk.

A recorder killed with SIGKILL leaves no summary and maybe a truncated last record; such a
file is read linearly with CRC checks and yields every message of its complete chunks.
"""

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import get_chunk_data_stream


@dataclass(frozen=True)
class ChannelInfo:
    """One recorded topic."""

    id: int
    topic: str
    type: str
    message_encoding: str
    schema_encoding: str
    metadata: dict = field(hash=False, compare=False)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: its channel, times (ns) and serialized bytes."""

    channel: ChannelInfo
    log_time: int
    publish_time: int
    data: bytes


def _info(channel: Channel, schema: Schema | None) -> ChannelInfo:
    return ChannelInfo(
        id=channel.id,
        topic=channel.topic,
        type=schema.name if schema else "",
        message_encoding=channel.message_encoding,
        schema_encoding=schema.encoding if schema else "",
        metadata=dict(channel.metadata),
    )


_MAGIC = b"\x89MCAP0\r\n"
_PARSED = {Opcode.CHUNK, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE}


def _file_records(stream: BinaryIO) -> Iterator:
    """Top-level Chunk/Schema/Channel/Message records, each read whole before it is parsed;
    indexes are skipped unparsed. Ends quietly at the footer or at a truncated record."""
    magic = stream.read(8)
    if magic != _MAGIC:
        raise InvalidMagic(magic)
    while True:
        head = stream.read(9)
        if len(head) < 9:
            return
        opcode, length = struct.unpack("<BQ", head)
        if opcode == Opcode.FOOTER:
            return
        if opcode not in _PARSED:
            stream.seek(length, 1)
            continue
        body = stream.read(length)
        if len(body) < length:
            return
        data = ReadDataStream(BytesIO(body))
        if opcode == Opcode.CHUNK:
            yield Chunk.read(data)
        elif opcode == Opcode.MESSAGE:
            yield Message.read(data, length)
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(data)
        else:
            yield Schema.read(data)


def _chunk_records(chunk: Chunk) -> Iterator:
    """The records of one chunk, parsed lazily after one decompression (CRC checked)."""
    stream, length = get_chunk_data_stream(chunk, validate_crc=True)
    while stream.count < length:
        opcode = stream.read1()
        size = stream.read8()
        if opcode == Opcode.MESSAGE:
            yield Message.read(stream, size)
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        else:
            stream.read(size)


def iter_stream(stream: BinaryIO, channels_only: bool = False) -> Iterator:
    """``(ChannelInfo, Message)`` for every message up to the first incomplete or corrupt
    record, in file order (``channels_only``: each ``ChannelInfo`` as it is declared).

    Chunks are decoded one record at a time, so a consumer that paces its output (the replay)
    pays one decompression per chunk, not a pause to parse the whole chunk.
    """
    schemas: dict[int, Schema] = {}
    channels: dict[int, ChannelInfo] = {}
    try:
        for record in _file_records(stream):
            inner = _chunk_records(record) if isinstance(record, Chunk) else (record,)
            for r in inner:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = _info(r, schemas.get(r.schema_id))
                    if channels_only:
                        yield channels[r.id]
                elif not channels_only and isinstance(r, Message) and r.channel_id in channels:
                    yield channels[r.channel_id], r
    except InvalidMagic:
        raise
    except Exception:  # a corrupt chunk (bad CRC, undecodable compression): the end of the data
        return


class Bag:
    """A recorded MCAP bag, finished (indexed) or not."""

    def __init__(self, path: str):
        self.path = path
        with open(path, "rb") as f:
            reader = SeekingReader(f)  # raises InvalidMagic for a non-MCAP file
            try:
                summary = reader.get_summary()
            except (McapError, struct.error, OSError, ValueError):
                summary = None
            self.header = reader.get_header()
        self.finished = summary is not None and bool(summary.chunk_indexes or summary.channels)
        if self.finished:
            self.channels = {
                cid: _info(ch, summary.schemas.get(ch.schema_id))
                for cid, ch in summary.channels.items()
            }
        else:
            self.channels = self._declared_channels()

    def _declared_channels(self) -> dict[int, ChannelInfo]:
        # Every channel declared before the first incomplete record (a linear scan).
        with open(self.path, "rb") as f:
            return {info.id: info for info in iter_stream(f, channels_only=True)}

    @property
    def topics(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    def messages(
        self, topics: Iterable[str] | None = None, file_order: bool = False
    ) -> Iterator[BagMessage]:
        """Messages in log-time order (finished bag) or file order (unfinished bag, or asked).

        A recorder writes in receive order, so file order is log-time order but for clock steps.
        """
        wanted = None if topics is None else set(topics)
        with open(self.path, "rb") as f:
            if self.finished and not file_order:
                source = (
                    (self.channels[ch.id], msg)
                    for _, ch, msg in SeekingReader(f, validate_crcs=True).iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True
                    )
                )
            else:
                source = iter_stream(f)
            for info, msg in source:
                if wanted is None or info.topic in wanted:
                    yield BagMessage(info, msg.log_time, msg.publish_time, msg.data)
