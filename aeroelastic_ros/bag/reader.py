"""Reading bags back: finished files through their index, unfinished ones chunk by chunk.

A recorder killed with SIGKILL leaves no summary and maybe a truncated last record; such a
file is read linearly with CRC checks and yields every message of its complete chunks.
"""

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import BinaryIO

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader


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


def iter_stream(stream: BinaryIO) -> Iterator[tuple[ChannelInfo, Message]]:
    """Every message up to the first incomplete or corrupt record, in file order."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, ChannelInfo] = {}
    records = StreamReader(stream, validate_crcs=True).records
    while True:
        try:
            record = next(records)
        except StopIteration:
            return
        except (McapError, struct.error, EOFError, ValueError):
            return  # truncated tail of an unfinished file (or a corrupt chunk): stop here
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = _info(record, schemas.get(record.schema_id))
        elif isinstance(record, Message) and record.channel_id in channels:
            yield channels[record.channel_id], record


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
        # Every channel record before the first incomplete one (a linear scan).
        found: dict[int, ChannelInfo] = {}
        schemas: dict[int, Schema] = {}
        with open(self.path, "rb") as f:
            records = StreamReader(f, validate_crcs=True).records
            while True:
                try:
                    record = next(records)
                except (StopIteration, McapError, struct.error, EOFError, ValueError):
                    return found
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    found[record.id] = _info(record, schemas.get(record.schema_id))

    @property
    def topics(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order (finished bag) or file order (unfinished bag)."""
        wanted = None if topics is None else set(topics)
        with open(self.path, "rb") as f:
            if self.finished:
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
