"""Chunked, compressed MCAP bag writer laid out as ``ros2 bag record -s mcap`` writes it.

A bag folder ``NAME/`` holding ``NAME_0.mcap`` and, once closed, ``metadata.yaml`` (see
:mod:`~aeroelastic_ros.bag.layout`); a path ending in ``.mcap`` writes that one file instead (the
old layout, no ``metadata.yaml``). Profile ``ros2``; one ``ros2msg`` schema per type
(``pkg/msg/Type``, full definition text); channels ``cdr`` with ``offered_qos_profiles`` and
``topic_type_hash`` metadata. An I/O error (full disk) is kept in :attr:`BagWriter.error` and
every later call becomes a no-op.
"""

import os

from mcap.reader import SeekingReader
from mcap.writer import CompressionType, IndexType, Writer

from aeroelastic_ros import __version__
from aeroelastic_ros.bag import definitions, layout
from aeroelastic_ros.bag import metadata as bag_metadata
from aeroelastic_ros.bag.qos import profiles_to_yaml

COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
DEFAULT_CHUNK_SIZE = 768 * 1024  # the mcap C++ writer's default, which rosbag2 uses
LIBRARY = f"aeroelastic_ros/{__version__} recorder"


def discard(stream, path: str) -> None:
    """Close and remove a file we created and could not finish (closing may fail again)."""
    try:
        stream.close()
    except OSError:
        pass
    os.unlink(path)


def open_mcap(path: str, chunk_size: int, compression: str, library: str = ""):
    """A new MCAP file (never an existing one) with its header written: ``(stream, Writer)``."""
    stream = open(path, "xb")  # never overwrite a bag; OSError goes to the caller
    try:
        writer = Writer(
            stream,
            chunk_size=chunk_size,
            compression=COMPRESSIONS[compression],
            index_types=IndexType.ALL,
        )
        writer.start(profile="ros2", library=library or LIBRARY)
        writer.flush()
    except BaseException:
        discard(stream, path)
        raise
    return stream, writer


def channel_metadata(type_name: str, offered_qos: list) -> tuple[str, bytes, dict]:
    """(schema name, ``ros2msg`` definition, channel metadata) of a topic as rosbag2 writes
    them; DefinitionError for an unknown type."""
    name = definitions.schema_name(type_name)
    metadata = {
        "offered_qos_profiles": profiles_to_yaml(offered_qos),
        "topic_type_hash": definitions.type_hash(name),
    }
    return name, definitions.full_text(name), metadata


def write_metadata(folder: str, files: list[str]) -> str:
    """``folder/metadata.yaml`` from the summaries of the (finished) ``files``."""
    summaries = []
    for path in files:
        with open(path, "rb") as f:
            summaries.append((path, SeekingReader(f).get_summary()))
    return bag_metadata.write(folder, bag_metadata.build(summaries))


class BagWriter:
    """One bag: a folder (``bag`` = the folder, ``path`` = its ``.mcap``) or, for a ``bag``
    ending in ``.mcap``, that file alone. ``write`` returns False once it can no longer write.

    The folder must not exist (FileExistsError, as rosbag2 refuses it); its parent must.
    """

    def __init__(self, bag: str, chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = "zstd"):
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"compression must be one of {sorted(COMPRESSIONS)}, not {compression!r}"
            )
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, not {chunk_size}")
        self.bag = bag
        self.folder = None if layout.is_file_layout(bag) else bag
        self.path = layout.storage_file(bag) if self.folder else bag
        self.error: str | None = None
        self.messages = 0
        self.payload_bytes = 0
        self._schemas: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        if self.folder:
            os.mkdir(self.folder)
        try:
            self._stream, self._writer = open_mcap(self.path, chunk_size, compression)
        except BaseException:
            if self.folder:
                os.rmdir(self.folder)
            raise
        self._closed = False

    @property
    def ok(self) -> bool:
        return self.error is None and not self._closed

    @property
    def file_bytes(self) -> int:
        try:
            return os.path.getsize(self.path)
        except OSError:
            return 0

    def _fail(self, exc: BaseException) -> None:
        self.error = f"{type(exc).__name__}: {exc}"

    def add_channel(self, topic: str, type_name: str, offered_qos: list) -> int:
        """Register ``topic`` of ``type_name`` with the publishers' offered QoS profiles.

        Raises :class:`~aeroelastic_ros.bag.definitions.DefinitionError` for an unknown type.
        Returns 0 when the writer has failed.
        """
        name, text, metadata = channel_metadata(type_name, offered_qos)
        if not self.ok:
            return 0
        try:
            if name not in self._schemas:
                self._schemas[name] = self._writer.register_schema(name, "ros2msg", text)
            channel_id = self._writer.register_channel(topic, "cdr", self._schemas[name], metadata)
        except OSError as exc:
            self._fail(exc)
            return 0
        self._sequence[channel_id] = 0
        return channel_id

    def write(self, channel_id: int, data: bytes, log_time: int, publish_time: int) -> bool:
        """Append one serialized message (times in ns since the epoch)."""
        if not self.ok:
            return False
        self._sequence[channel_id] += 1
        try:
            self._writer.add_message(
                channel_id, log_time, data, publish_time, self._sequence[channel_id]
            )
        except OSError as exc:
            self._fail(exc)
            return False
        self.messages += 1
        self.payload_bytes += len(data)
        return True

    def flush(self) -> bool:
        """Close the open chunk (if it has messages) and hand everything to the OS."""
        if not self.ok:
            return False
        try:
            self._writer.flush()
        except OSError as exc:
            self._fail(exc)
            return False
        return True

    def close(self) -> bool:
        """Write the summary section, close the file, then write a folder's ``metadata.yaml``.
        True if the bag is complete."""
        if self._closed:
            return self.error is None
        finished = False
        if self.error is None:
            try:
                self._writer.finish()
                self._stream.flush()
                finished = True
            except OSError as exc:
                self._fail(exc)
        self._closed = True
        try:
            self._stream.close()
        except OSError as exc:
            if finished:
                self._fail(exc)
                finished = False
        if finished and self.folder:
            try:
                write_metadata(self.folder, [self.path])
            except OSError as exc:
                self._fail(exc)
                finished = False
        return finished
