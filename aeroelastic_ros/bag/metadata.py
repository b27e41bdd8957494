"""``metadata.yaml`` of a bag folder, as rosbag2 jazzy writes it (format version 9).

The fields and their nesting are those of ``rosbag2_storage/yaml.hpp`` (``convert<BagMetadata>``,
``TopicInformation``, ``FileInformation``): times as ``{nanoseconds: ...}`` and
``{nanoseconds_since_epoch: ...}``; since version 9 ``offered_qos_profiles`` is a YAML sequence
of QoS maps (the MCAP channel keeps the same list as a string). A bag without messages has
``starting_time`` = INT64_MAX, as ``SequentialWriter::init_metadata`` leaves it. The text is laid
out as yaml-cpp emits it: block style, sequences indented under their key, ``""`` and ``~``.

Everything is derived from the MCAP summaries of the bag's files, so the recorder's close and
``bag reindex`` write the same document for the same data.
"""

import os

import yaml

from aeroelastic_ros.bag.layout import METADATA_FILE, BagError
from aeroelastic_ros.bag.qos import parse_profiles

VERSION = 9
ROS_DISTRO = "jazzy"
KEY = "rosbag2_bagfile_information"
NO_MESSAGE_START = 2**63 - 1  # std::chrono::nanoseconds::max()


def file_entry(path: str, summary) -> tuple[dict, dict[str, dict]]:
    """One ``files`` entry and the file's topics (name -> topics_with_message_count entry)."""
    stats = summary.statistics
    counts = stats.channel_message_counts if stats else {}
    count = stats.message_count if stats else 0
    start = stats.message_start_time if count else NO_MESSAGE_START
    duration = stats.message_end_time - stats.message_start_time if count else 0
    topics: dict[str, dict] = {}
    for channel in sorted(summary.channels.values(), key=lambda c: c.id):
        schema = summary.schemas.get(channel.schema_id)
        entry = topics.setdefault(
            channel.topic,
            {
                "topic_metadata": {
                    "name": channel.topic,
                    "type": schema.name if schema else "",
                    "serialization_format": channel.message_encoding,
                    "offered_qos_profiles": parse_profiles(
                        channel.metadata.get("offered_qos_profiles", "")
                    ),
                    "type_description_hash": channel.metadata.get("topic_type_hash", ""),
                },
                "message_count": 0,
            },
        )
        entry["message_count"] += counts.get(channel.id, 0)
    info = {
        "path": os.path.basename(path),
        "starting_time": {"nanoseconds_since_epoch": start},
        "duration": {"nanoseconds": duration},
        "message_count": count,
    }
    return info, topics


def build(files: list[tuple[str, object]]) -> dict:
    """The whole document for ``[(path, mcap Summary), ...]`` in file order."""
    entries, topics = [], {}
    for path, summary in files:
        info, file_topics = file_entry(path, summary)
        entries.append(info)
        for name, entry in file_topics.items():
            if name in topics:
                topics[name]["message_count"] += entry["message_count"]
            else:
                topics[name] = entry
    counted = [e for e in entries if e["message_count"]]
    start = min((e["starting_time"]["nanoseconds_since_epoch"] for e in counted), default=None)
    end = max(
        (e["starting_time"]["nanoseconds_since_epoch"] + e["duration"]["nanoseconds"])
        for e in counted
    ) if counted else None  # fmt: skip
    return {
        KEY: {
            "version": VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start if counted else 0},
            "starting_time": {"nanoseconds_since_epoch": start if counted else NO_MESSAGE_START},
            "message_count": sum(e["message_count"] for e in entries),
            "topics_with_message_count": list(topics.values()),
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [e["path"] for e in entries],
            "files": entries,
            "custom_data": None,
            "ros_distro": ROS_DISTRO,
        }
    }


class _Dumper(yaml.SafeDumper):
    """yaml-cpp's block layout: a sequence is indented under its key."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


def _str(dumper, value: str):
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"' if not value else None)


_Dumper.add_representer(str, _str)
_Dumper.add_representer(type(None), lambda d, _: d.represent_scalar("tag:yaml.org,2002:null", "~"))


def dump(document: dict) -> str:
    return yaml.dump(document, Dumper=_Dumper, sort_keys=False, width=10**6)


def write(folder: str, document: dict) -> str:
    """Write ``folder/metadata.yaml`` via a temporary file (never half a file). Returns its path."""
    path = os.path.join(folder, METADATA_FILE)
    tmp = path + ".tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(dump(document))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


MAX_METADATA_BYTES = 4 * 1024 * 1024


def load(folder: str) -> dict | None:
    """The ``rosbag2_bagfile_information`` map of ``folder/metadata.yaml``; None if it has none."""
    from aeroelastic_ros.model.config import ConfigError, read_bytes

    path = os.path.join(folder, METADATA_FILE)
    if not os.path.lexists(path):
        return None
    try:  # a regular file of at most 4 MiB: a FIFO or a link to /dev/zero is refused, not read
        text = read_bytes(path, MAX_METADATA_BYTES, METADATA_FILE).decode("utf-8")
    except ConfigError as exc:
        raise BagError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise BagError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagError(f"{path}: not YAML: {str(exc).splitlines()[0]}") from None
    info = data.get(KEY) if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: no '{KEY}' map")
    paths = info.get("relative_file_paths", [])
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise BagError(f"{path}: relative_file_paths is not a list of file names")
    return info
