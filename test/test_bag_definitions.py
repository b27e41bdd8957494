"""Message definitions, type hashes and QoS metadata exactly as rosbag2 (jazzy) writes them."""

import json
import os

import pytest
import rclpy
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.duration import Duration, Infinite
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from aeroelastic_ros.bag import definitions
from aeroelastic_ros.bag.qos import parse_profiles, profiles_to_yaml, replay_qos, subscription_qos
from aeroelastic_ros.bag.reader import Bag
from aeroelastic_ros.bag.writer import BagWriter

SEP = b"\n" + b"=" * 80 + b"\n"


def msg_file(package: str, name: str) -> bytes:
    path = os.path.join(get_package_share_directory(package), "msg", name + ".msg")
    with open(path, "rb") as f:
        return f.read()


def expected(root: tuple[str, str], *deps: tuple[str, str]) -> bytes:
    """rosbag2's layout, assembled by hand: root text, then per dependency a separator block."""
    text = msg_file(*root)
    for package, name in deps:
        text += SEP + f"MSG: {package}/{name}\n".encode() + msg_file(package, name)
    return text


# Dependency order worked out by hand from the .msg files: sorted names, depth-first, once each.
CASES = {
    "sensor_msgs/msg/JointState": expected(
        ("sensor_msgs", "JointState"),
        ("std_msgs", "Header"),
        ("builtin_interfaces", "Time"),
    ),
    "geometry_msgs/msg/PointStamped": expected(
        ("geometry_msgs", "PointStamped"),
        ("geometry_msgs", "Point"),
        ("std_msgs", "Header"),
        ("builtin_interfaces", "Time"),
    ),
    "geometry_msgs/msg/WrenchStamped": expected(
        ("geometry_msgs", "WrenchStamped"),
        ("geometry_msgs", "Wrench"),
        ("geometry_msgs", "Vector3"),
        ("std_msgs", "Header"),
        ("builtin_interfaces", "Time"),
    ),
    "diagnostic_msgs/msg/DiagnosticArray": expected(
        ("diagnostic_msgs", "DiagnosticArray"),
        ("diagnostic_msgs", "DiagnosticStatus"),
        ("diagnostic_msgs", "KeyValue"),
        ("std_msgs", "Header"),
        ("builtin_interfaces", "Time"),
    ),
}


@pytest.mark.parametrize("type_name", sorted(CASES))
def test_full_text_equals_rosbag2_layout(type_name):
    assert definitions.full_text(type_name) == CASES[type_name]


def test_joint_state_literal_structure():
    text = definitions.full_text("sensor_msgs/msg/JointState").decode()
    root = msg_file("sensor_msgs", "JointState").decode()
    assert text.startswith(root)
    rest = text[len(root) :]
    assert rest.startswith("\n" + "=" * 80 + "\nMSG: std_msgs/Header\n# Standard metadata")
    blocks = rest.split("\n" + "=" * 80 + "\n")
    assert blocks[0] == ""
    assert [b.splitlines()[0] for b in blocks[1:]] == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert "builtin_interfaces/Time stamp" in blocks[1]
    assert blocks[2].rstrip().endswith("uint32 nanosec")


def test_both_spellings_give_same_text_and_schema_name():
    assert definitions.full_text("std_msgs/Header") == definitions.full_text("std_msgs/msg/Header")
    assert definitions.schema_name("std_msgs/Header") == "std_msgs/msg/Header"


def test_dependency_regex_as_rosbag2():
    # rosbag2's own test case: a package-qualified field type.
    assert definitions.dependencies(b"rosbag2_test_msgdefs/BasicMsg b\n", "x") == [
        b"rosbag2_test_msgdefs/BasicMsg"
    ]
    text = b"# Foo bar\nbyte OK=0\nfloat64[3] v\nPoint[] pts\nint32[<=4] small\nstd_msgs/Header h\n"
    assert definitions.dependencies(text, "geometry_msgs") == [
        b"geometry_msgs/Point",
        b"std_msgs/Header",
    ]


def test_unknown_types_are_clear_errors():
    with pytest.raises(definitions.DefinitionError, match="not a message type"):
        definitions.full_text("no slash")
    with pytest.raises(definitions.DefinitionError, match="not installed"):
        definitions.full_text("no_such_pkg_xyz/msg/Thing")
    with pytest.raises(definitions.DefinitionError, match="no .msg definition"):
        definitions.full_text("std_msgs/msg/NoSuchType")


@pytest.mark.parametrize("type_name", sorted(CASES))
def test_type_hash_from_json_matches_rclpy(type_name):
    package, name = type_name.split("/msg/")
    with open(os.path.join(get_package_share_directory(package), "msg", name + ".json")) as f:
        hashes = {h["type_name"]: h["hash_string"] for h in json.load(f)["type_hashes"]}
    assert definitions.type_hash(type_name) == hashes[type_name]
    assert definitions.type_hash(type_name).startswith("RIHS01_")
    # rclpy computes the same hash from its own type support.
    rclpy.init()
    try:
        node = rclpy.create_node("hash_probe")
        node.create_publisher(definitions.message_class(type_name), "/hash_probe", 1)
        (info,) = node.get_publishers_info_by_topic("/hash_probe")
        assert str(info.topic_type_hash) == definitions.type_hash(type_name)
        node.destroy_node()
    finally:
        rclpy.shutdown()


RELIABLE_1000 = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)

# What yaml-cpp's YAML::Dump makes of rosbag2's QoS node (block style, 2-space indent, no final
# newline), for a keep_last 1000 reliable volatile profile with default durations.
RELIABLE_1000_YAML = """- history: keep_last
  depth: 1000
  reliability: reliable
  durability: volatile
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: system_default
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false"""


def test_qos_yaml_literal_and_parse():
    assert profiles_to_yaml([RELIABLE_1000]) == RELIABLE_1000_YAML
    assert profiles_to_yaml([]) == "[]"
    two = profiles_to_yaml([RELIABLE_1000, RELIABLE_1000])
    assert yaml.safe_load(two) == [yaml.safe_load(RELIABLE_1000_YAML)[0]] * 2
    latched = QoSProfile(
        depth=1,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        deadline=Infinite,
        lifespan=Duration(seconds=1, nanoseconds=5),
    )
    (p,) = yaml.safe_load(profiles_to_yaml([latched]))
    assert p["durability"] == "transient_local"
    assert p["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert p["lifespan"] == {"sec": 1, "nsec": 5}


def test_replay_qos_follows_rosbag2_fallbacks():
    fallback = replay_qos("")
    assert (fallback.reliability, fallback.durability, fallback.depth) == (
        ReliabilityPolicy.RELIABLE,
        DurabilityPolicy.VOLATILE,
        10,
    )
    assert replay_qos("not: [valid").depth == 10
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    q = replay_qos(profiles_to_yaml([latched]))
    assert (q.durability, q.depth, q.history) == (
        DurabilityPolicy.TRANSIENT_LOCAL,
        1,
        HistoryPolicy.KEEP_LAST,
    )
    best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert replay_qos(profiles_to_yaml([best_effort])).reliability == ReliabilityPolicy.BEST_EFFORT
    mixed = profiles_to_yaml([latched, best_effort])
    assert len(parse_profiles(mixed)) == 2
    assert replay_qos(mixed).durability == DurabilityPolicy.VOLATILE  # mixed: rosbag2 default
    # Discovery reports history unknown / depth 0: volatile topics get a deep queue.
    unknown = profiles_to_yaml([RELIABLE_1000]).replace("keep_last", "unknown")
    assert replay_qos(unknown.replace("depth: 1000", "depth: 0")).depth == 1000


def test_subscription_qos_adapts_to_offers():
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    q = subscription_qos([latched], 10000)
    assert (q.reliability, q.durability, q.depth) == (
        ReliabilityPolicy.RELIABLE,
        DurabilityPolicy.TRANSIENT_LOCAL,
        10000,
    )
    q = subscription_qos([latched, best_effort], 10000)
    assert (q.reliability, q.durability) == (
        ReliabilityPolicy.BEST_EFFORT,
        DurabilityPolicy.VOLATILE,
    )


def test_writer_output_read_by_independent_readers(tmp_path):
    from geometry_msgs.msg import WrenchStamped

    path = str(tmp_path / "w.mcap")
    w = BagWriter(path, chunk_size=4096, compression="lz4")
    ch = w.add_channel("/wing/aero_load", "geometry_msgs/msg/WrenchStamped", [RELIABLE_1000])
    sent = []
    for i in range(300):
        m = WrenchStamped()
        m.header.frame_id = "wing_ea"
        m.wrench.force.z = float(i)
        data = serialize_message(m)
        sent.append(data)
        assert w.write(ch, data, 1_000_000_000 + i * 1000, 999_000_000 + i * 1000)
    assert w.close()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert {c.compression for c in summary.chunk_indexes} == {"lz4"}
        assert len(summary.chunk_indexes) > 1
        (schema,) = summary.schemas.values()
        assert (schema.name, schema.encoding) == ("geometry_msgs/msg/WrenchStamped", "ros2msg")
        assert schema.data == CASES["geometry_msgs/msg/WrenchStamped"]
        (channel,) = summary.channels.values()
        assert channel.message_encoding == "cdr"
        assert channel.metadata == {
            "offered_qos_profiles": RELIABLE_1000_YAML,
            "topic_type_hash": definitions.type_hash("geometry_msgs/msg/WrenchStamped"),
        }
        got = [(m.data, m.log_time, m.publish_time) for _, _, m in reader.iter_messages()]
    assert [g[0] for g in got] == sent
    assert got[5][1:] == (1_000_005_000, 999_005_000)
    decoded = [m.ros_msg.wrench.force.z for m in read_ros2_messages(path)]
    assert decoded == [float(i) for i in range(300)]
    assert [deserialize_message(d, WrenchStamped).wrench.force.z for d in sent[:3]] == [0, 1, 2]
    bag = Bag(path)
    assert bag.finished and bag.topics == ["/wing/aero_load"]
    assert [m.data for m in bag.messages()] == sent


def test_writer_refuses_to_overwrite_and_bad_settings(tmp_path):
    path = tmp_path / "exists.mcap"
    path.write_bytes(b"keep me")
    with pytest.raises(FileExistsError):
        BagWriter(str(path))
    assert path.read_bytes() == b"keep me"
    with pytest.raises(ValueError, match="compression"):
        BagWriter(str(tmp_path / "a.mcap"), compression="gzip")
    with pytest.raises(ValueError, match="chunk_size"):
        BagWriter(str(tmp_path / "b.mcap"), chunk_size=0)
    assert not (tmp_path / "a.mcap").exists() and not (tmp_path / "b.mcap").exists()


def test_truncated_writer_file_yields_complete_chunks(tmp_path):
    from std_msgs.msg import String

    path = str(tmp_path / "t.mcap")
    w = BagWriter(path, compression="zstd")
    ch = w.add_channel("/wing/events", "std_msgs/msg/String", [])
    sent = [serialize_message(String(data=f"event {i}")) for i in range(30)]
    sizes = []
    for i, data in enumerate(sent):
        w.write(ch, data, i, i)
        if i % 10 == 9:
            assert w.flush()  # three complete chunks
            sizes.append(os.path.getsize(path))
    w.close()
    with open(path, "r+b") as f:  # cut into the summary, as a crash mid-finish would
        f.truncate(sizes[-1] + 10)
    bag = Bag(path)
    assert not bag.finished
    assert [m.data for m in bag.messages()] == sent
    with open(path, "r+b") as f:  # and into the last chunk
        f.truncate((sizes[1] + sizes[2]) // 2)
    assert [m.data for m in Bag(path).messages()] == sent[:20]
