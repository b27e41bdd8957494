"""The ``recorder`` node over real DDS: every message kept, bytes exact, file laid out as rosbag2's.

Processes are the installed console script ``recorder`` and this file run as a publisher
(``python test/test_recorder.py --duration 5``), which waits for the recorder's subscriptions
(``count_subscribers``) and then publishes deterministic payloads at 1 kHz per topic. The issue's
30 s run at 1 kHz is a benchmark; set ``AEROELASTIC_RECORD_TEST_S`` to run it here.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import wait_for

from aeroelastic_ros.bag.layout import storage_file

HERE = os.path.abspath(__file__)
JS_DIR = os.path.join(os.path.dirname(HERE), "js")  # Foxglove's readers, pinned in package.json
DURATION_S = float(os.environ.get("AEROELASTIC_RECORD_TEST_S", "5"))
RATE_HZ = 1000.0
JS, PT = "/wing/joint_states", "/wing/phase"
BIN = os.path.dirname(sys.executable)


# --- deterministic payloads, shared by the publisher process and the checks -------------------
# rclpy's serialize_message leaves alignment padding uninitialized (the bytes differ from call to
# call), so payloads are encoded with mcap_ros2's CDR encoder, which zeroes it.

_ENCODERS = {}


def encode(type_name: str, value: dict) -> bytes:
    if type_name not in _ENCODERS:
        from mcap_ros2._dynamic import serialize_dynamic

        from aeroelastic_ros.bag import definitions

        text = definitions.full_text(type_name).decode()
        _ENCODERS[type_name] = serialize_dynamic(type_name, text)[type_name]
    return _ENCODERS[type_name](value)


def _header(i: int, frame_id: str = "") -> dict:
    sec, nanosec = divmod(i * 1_000_000, 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def joint_state(i: int) -> bytes:
    return encode(
        "sensor_msgs/msg/JointState",
        {
            "header": _header(i),
            "name": ["plunge", "pitch"],
            "position": [i * 1e-3, -i * 2e-3],
            "velocity": [float(i), 0.5],
            "effort": [1.0, -float(i)],
        },
    )


def phase_point(i: int) -> bytes:
    return encode(
        "geometry_msgs/msg/PointStamped",
        {
            "header": _header(i, "phase_space"),
            "point": {"x": float(i), "y": 0.25, "z": 1.0 + i * 1e-6},
        },
    )


def big_joint_state(i: int) -> bytes:
    n = 2000
    return encode(
        "sensor_msgs/msg/JointState",
        {
            "header": _header(i),
            "name": ["j"] * n,
            "position": [float(i)] * n,
            "velocity": [1.0] * n,
            "effort": [2.0] * n,
        },
    )


PAYLOADS = {JS: joint_state, PT: phase_point}


def publisher_main(argv=None) -> int:
    """Publish raw payloads at ``rate`` per topic once every topic has a subscriber."""
    p = argparse.ArgumentParser()
    p.add_argument("--duration", type=float, default=DURATION_S)
    p.add_argument("--rate", type=float, default=RATE_HZ)
    p.add_argument("--topics", nargs="+", default=[JS, PT])
    p.add_argument("--big", action="store_true", help="2000-joint JointState on /wing/joint_states")
    args = p.parse_args(argv)

    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    types = {JS: JointState, PT: PointStamped}
    make = {JS: big_joint_state if args.big else joint_state, PT: phase_point}
    rclpy.init()
    node = rclpy.create_node("test_publisher")
    pubs = [(t, node.create_publisher(types[t], t, QoSProfile(depth=1000))) for t in args.topics]
    deadline = time.monotonic() + 60
    while any(node.count_subscribers(t) == 0 for t in args.topics):
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            return 3
        time.sleep(0.01)
    print("ready", flush=True)
    n = int(round(args.duration * args.rate))
    t0 = time.perf_counter() + 0.01
    for i in range(n):
        for k, (topic, pub) in enumerate(pubs):
            data = make[topic](i)
            target = t0 + (i + k / len(pubs)) / args.rate
            delay = target - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            pub.publish(data)
    for _, pub in pubs:
        pub.wait_for_all_acked(Duration(seconds=15))
    print("sent " + json.dumps({t: n for t in args.topics}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


# --- process helpers ----------------------------------------------------------------------------


def spawn(cmd, env, log_dir, name, preexec_fn=None) -> subprocess.Popen:
    out = open(os.path.join(log_dir, name + ".out"), "w")
    err = open(os.path.join(log_dir, name + ".err"), "w")
    proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=err, preexec_fn=preexec_fn)
    proc.out_path, proc.err_path = out.name, err.name
    out.close()
    err.close()
    return proc


def text(path) -> str:
    with open(path) as f:
        return f.read()


def start_recorder(env, log_dir, output, params=(), name="recorder", preexec_fn=None, extra=()):
    cmd = [os.path.join(BIN, "recorder"), "--ros-args", *extra, "-p", f"output:={output}"]
    for p in params:
        cmd += ["-p", p]
    return spawn(cmd, env, str(log_dir), name, preexec_fn)


# Fast DDS heartbeats every 3 s by default, so wait_for_all_acked takes up to 3 s; the test
# publisher's writers heartbeat every 50 ms instead (the recorder keeps the defaults).
FAST_HEARTBEAT_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="test_publisher_writer" is_default_profile="true">
    <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
  </data_writer>
</profiles>
"""


def fast_heartbeat_env(env, log_dir) -> dict:
    path = os.path.join(str(log_dir), "fast_heartbeat.xml")
    with open(path, "w") as f:
        f.write(FAST_HEARTBEAT_XML)
    return {**env, "FASTRTPS_DEFAULT_PROFILES_FILE": path}


def start_publisher(env, log_dir, name="publisher", **kw) -> subprocess.Popen:
    env = fast_heartbeat_env(env, log_dir)
    cmd = [sys.executable, HERE]
    for key, value in kw.items():
        flag = "--" + key.replace("_", "-")
        if value is True:
            cmd.append(flag)
        elif isinstance(value, list | tuple):
            cmd += [flag, *value]
        else:
            cmd += [flag, str(value)]
    return spawn(cmd, env, str(log_dir), name)


def wait_for_line(proc, word, timeout=60.0) -> None:
    def seen():
        if word in text(proc.out_path):
            return True
        assert proc.poll() is None, f"{proc.args} exited: {text(proc.err_path)[-2000:]}"
        return False

    wait_for(seen, timeout, f"{word!r} from {proc.args}")


def finish_publisher(proc, timeout) -> dict:
    assert proc.wait(timeout=timeout) == 0, text(proc.out_path) + text(proc.err_path)[-2000:]
    line = [ln for ln in text(proc.out_path).splitlines() if ln.startswith("sent ")][-1]
    return json.loads(line[5:])


def stop(proc, sig=signal.SIGINT, timeout=30.0) -> int:
    proc.send_signal(sig)
    return proc.wait(timeout=timeout)


def child_env(log_dir) -> dict:
    """What conftest's ``ros_env`` gives, for module-scoped fixtures."""
    env = dict(os.environ)
    env["ROS_LOG_DIR"] = str(log_dir / "ros_log")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def by_topic(messages) -> dict:
    out: dict[str, list] = {}
    for m in messages:
        out.setdefault(m.channel.topic, []).append(m)
    return out


# --- one recording with the default topic selection, shared by the checks below -------------


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("recording")
    env = child_env(tmp)
    bag = tmp / "run"  # a bag folder, as ros2 bag record -o run
    rec = start_recorder(env, tmp, bag)
    try:
        pub = start_publisher(env, tmp, duration=DURATION_S)
        sent = finish_publisher(pub, timeout=DURATION_S * 3 + 90)
        rc = stop(rec)
    finally:
        if rec.poll() is None:
            rec.kill()
    mcap = storage_file(str(bag))
    return {"path": str(bag), "mcap": mcap, "sent": sent, "rc": rc, "stderr": text(rec.err_path)}


def test_clean_stop_on_sigint(recording):
    assert recording["rc"] == 0
    assert "Traceback" not in recording["stderr"]
    from mcap.reader import make_reader

    with open(recording["mcap"], "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    assert sorted(os.listdir(recording["path"])) == ["metadata.yaml", "run_0.mcap"]


def test_every_message_recorded_with_exact_bytes(recording):
    from aeroelastic_ros.bag.reader import Bag

    topics = by_topic(Bag(recording["path"]).messages())
    for topic, make in PAYLOADS.items():
        n = recording["sent"][topic]
        assert n == int(round(DURATION_S * RATE_HZ))
        got = [m.data for m in topics[topic]]
        assert len(got) == n, f"{topic}: {len(got)} recorded of {n} published"
        assert got == [make(i) for i in range(n)]


def test_messages_decode_with_rclpy_and_mcap_ros2(recording):
    from mcap_ros2.reader import read_ros2_messages
    from rclpy.serialization import deserialize_message

    from aeroelastic_ros.bag import definitions
    from aeroelastic_ros.bag.reader import Bag

    bag = Bag(recording["path"])
    ours = list(bag.messages())
    theirs = list(read_ros2_messages(recording["mcap"]))
    assert len(theirs) == len(ours)
    assert {c.topic for c in bag.channels.values()} >= {JS, PT, "/diagnostics"}
    counters = {JS: 0, PT: 0}
    for mine, other in zip(ours, theirs, strict=True):
        assert other.channel.topic == mine.channel.topic
        assert other.log_time_ns == mine.log_time
        msg = deserialize_message(mine.data, definitions.message_class(mine.channel.type))
        if mine.channel.topic == JS:
            i = counters[JS]
            assert list(msg.position) == list(other.ros_msg.position) == [i * 1e-3, -i * 2e-3]
            assert list(other.ros_msg.name) == ["plunge", "pitch"]
        elif mine.channel.topic == PT:
            i = counters[PT]
            assert msg.point.x == other.ros_msg.point.x == float(i)
            assert other.ros_msg.header.frame_id == "phase_space"
        else:
            assert [s.name for s in msg.status] == [s.name for s in other.ros_msg.status]
        if mine.channel.topic in counters:
            counters[mine.channel.topic] += 1


def test_file_layout_is_rosbag2s(recording):
    import yaml
    from mcap.reader import make_reader

    from aeroelastic_ros.bag import definitions

    with open(recording["mcap"], "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        times = [(m.log_time, m.publish_time) for _, _, m in reader.iter_messages()]
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) >= {
        "sensor_msgs/msg/JointState",
        "geometry_msgs/msg/PointStamped",
        "diagnostic_msgs/msg/DiagnosticArray",
    }
    for name, schema in schemas.items():
        assert schema.encoding == "ros2msg"
        assert schema.data == definitions.full_text(name)
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        name = summary.schemas[ch.schema_id].name
        assert ch.metadata["topic_type_hash"] == definitions.type_hash(name)
        profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert len(profiles) == 1
        p = profiles[0]
        assert (p["reliability"], p["durability"]) == ("reliable", "volatile")
        assert set(p) == {
            "history",
            "depth",
            "reliability",
            "durability",
            "deadline",
            "lifespan",
            "liveliness",
            "liveliness_lease_duration",
            "avoid_ros_namespace_conventions",
        }
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    spans = [(c.message_end_time - c.message_start_time) / 1e9 for c in summary.chunk_indexes]
    assert len(spans) >= DURATION_S  # flushed at least once per second
    # Flushed every 0.5 s of wall time. A recorder starved of CPU by other processes can stretch
    # one chunk; more than one chunk over 1 s (or any over 3 s) means the flush timer is broken.
    assert sum(span > 1.0 for span in spans) <= 1 and max(spans) < 3.0, spans
    # publish_time is the send time DDS reports, log_time the receive time (rosbag2's meaning)
    assert all(pub <= log for log, pub in times)
    lat = sorted(log - pub for log, pub in times)
    assert lat[len(lat) // 2] < 50_000_000  # median delivery well under 50 ms
    assert all(0 < log < 2**63 for log, _ in times)


def test_own_diagnostics_recorded(recording):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import deserialize_message

    from aeroelastic_ros.bag.reader import Bag

    statuses = [
        s
        for m in Bag(recording["path"]).messages(["/diagnostics"])
        for s in deserialize_message(m.data, DiagnosticArray).status
        if s.name == "recorder: bag"
    ]
    assert len(statuses) >= DURATION_S - 1  # about 1 Hz
    values = [{kv.key: kv.value for kv in s.values} for s in statuses]
    assert {"messages_written", "bytes", "file"} <= set(values[-1])
    assert values[-1]["file"] == os.path.abspath(recording["mcap"])
    written = [int(v["messages_written"]) for v in values]
    assert written == sorted(written) and written[-1] > 2 * DURATION_S * RATE_HZ * 0.5
    assert all(s.level == DiagnosticStatus.OK for s in statuses[1:])


def rerun_mcap_check_available() -> str | None:
    exe = os.path.join(BIN, "rerun")
    if not os.access(exe, os.X_OK):
        return None
    probe = subprocess.run([exe, "mcap", "check", "--help"], capture_output=True, timeout=60)
    return exe if probe.returncode == 0 else None


def foxglove_read(path) -> dict:
    """Foxglove's JS readers (@mcap/core indexed reader, @foxglove/rosmsg2-serialization) on one
    .mcap file: messages per topic and first values (test/js; ``npm ci`` there on first use)."""
    if not os.path.isdir(os.path.join(JS_DIR, "node_modules")):
        cmd = ["npm", "ci", "--no-audit", "--no-fund"]
        subprocess.run(cmd, cwd=JS_DIR, check=True, capture_output=True, timeout=600)
    cmd = ["node", os.path.join(JS_DIR, "read_bag.mjs"), str(path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


def test_foxglove_js_readers_decode_every_message(recording):
    from aeroelastic_ros.bag.reader import Bag

    got = foxglove_read(recording["mcap"])
    ours = by_topic(Bag(recording["path"]).messages())
    assert got["profile"] == "ros2"
    assert got["counts"] == {t: len(v) for t, v in ours.items()}
    assert got["first"][JS] == [0.0, 0.0] and got["first"][PT] == {"x": 0.0, "y": 0.25, "z": 1.0}


def test_rerun_mcap_check_passes(recording):
    exe = rerun_mcap_check_available()
    if exe is None:
        pytest.skip("no rerun binary with an 'mcap check' subcommand in the venv")
    done = subprocess.run(
        [exe, "mcap", "check", "--full", recording["mcap"]],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    for topic in (JS, PT, "/diagnostics"):
        assert any(ln.startswith("ok") and topic in ln for ln in done.stdout.splitlines())


def test_folder_opens_in_rosbags_with_every_message_deserialized(recording):
    """The independent PyPI reader opens the bag as a folder (it refuses one without
    metadata.yaml) and decodes every message with its own ROS 2 Jazzy type store."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from aeroelastic_ros.bag.reader import Bag

    store = get_typestore(Stores.ROS2_JAZZY)
    ours = by_topic(Bag(recording["path"]).messages())
    theirs: dict[str, list] = {}
    with AnyReader([Path(recording["path"])], default_typestore=store) as reader:
        assert {c.topic for c in reader.connections} == set(ours)
        for conn in reader.connections:
            assert conn.digest == store.hash_rihs01(conn.msgtype), conn.topic
            assert conn.msgcount == len(ours[conn.topic])
        for conn, _, raw in reader.messages():
            theirs.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
    assert {t: len(v) for t, v in theirs.items()} == {t: len(v) for t, v in ours.items()}
    n = recording["sent"][JS]
    assert [list(m.position) for m in theirs[JS]] == [[i * 1e-3, -i * 2e-3] for i in range(n)]
    assert [m.point.x for m in theirs[PT]] == [float(i) for i in range(n)]
    assert all(s.name for m in theirs["/diagnostics"] for s in m.status)


def test_metadata_yaml_is_rosbag2s(recording):
    """The fields of rosbag2_storage/yaml.hpp (jazzy), in its order, with this bag's numbers."""
    import yaml
    from mcap.reader import make_reader

    with open(os.path.join(recording["path"], "metadata.yaml")) as f:
        doc = yaml.safe_load(f)
    info = doc["rosbag2_bagfile_information"]
    assert list(info) == [
        "version", "storage_identifier", "duration", "starting_time", "message_count",
        "topics_with_message_count", "compression_format", "compression_mode",
        "relative_file_paths", "files", "custom_data", "ros_distro",
    ]  # fmt: skip
    assert (info["version"], info["storage_identifier"], info["ros_distro"]) == (9, "mcap", "jazzy")
    assert info["relative_file_paths"] == ["run_0.mcap"]
    with open(recording["mcap"], "rb") as f:
        summary = make_reader(f).get_summary()
    stats = summary.statistics
    assert info["message_count"] == stats.message_count
    assert info["starting_time"] == {"nanoseconds_since_epoch": stats.message_start_time}
    span = stats.message_end_time - stats.message_start_time
    assert info["duration"] == {"nanoseconds": span}
    assert info["files"] == [
        {
            "path": "run_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": stats.message_start_time},
            "duration": {"nanoseconds": span},
            "message_count": stats.message_count,
        }
    ]
    channels = {c.topic: c for c in summary.channels.values()}
    for entry in info["topics_with_message_count"]:
        t = entry["topic_metadata"]
        ch = channels[t["name"]]
        assert list(t) == [
            "name", "type", "serialization_format", "offered_qos_profiles",
            "type_description_hash",
        ]  # fmt: skip
        assert t["type"] == summary.schemas[ch.schema_id].name
        assert t["serialization_format"] == "cdr"
        assert t["type_description_hash"] == ch.metadata["topic_type_hash"]
        # version 9: a YAML list of QoS maps, the same list the channel keeps as a string
        assert t["offered_qos_profiles"] == yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert entry["message_count"] == stats.channel_message_counts.get(ch.id, 0)
    assert {e["topic_metadata"]["name"] for e in info["topics_with_message_count"]} == set(channels)


# --- crash, stop, restart, errors, full disk ----------------------------------------------------


def test_sigterm_finishes_and_restarted_publishers_are_picked_up(tmp_path, ros_env):
    from mcap.reader import make_reader

    from aeroelastic_ros.bag.reader import Bag

    bag = tmp_path / "restart.mcap"  # a path ending in .mcap: the old single-file layout
    rec = start_recorder(
        ros_env, tmp_path, bag, params=[f"topics:=['{JS}','{PT}']", "topic_regex:=''"]
    )
    try:
        first = finish_publisher(
            start_publisher(ros_env, tmp_path, "pub1", duration=0.5, topics=[JS]), 90
        )
        # a "restarted simulator": a new process, and a topic that was not there before
        second = finish_publisher(start_publisher(ros_env, tmp_path, "pub2", duration=0.5), 90)
        rc = stop(rec, signal.SIGTERM)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rc == 0
    assert "Traceback" not in text(rec.err_path)
    assert bag.is_file() and os.listdir(tmp_path).count("metadata.yaml") == 0
    with open(bag, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    total = first[JS] + second[JS] + second[PT]
    assert summary.statistics.message_count == total
    topics = by_topic(Bag(str(bag)).messages())
    assert set(topics) == {JS, PT}  # the topics parameter, nothing else (no /diagnostics)
    expected_js = [joint_state(i) for i in range(first[JS])]
    expected_js += [joint_state(i) for i in range(second[JS])]
    assert [m.data for m in topics[JS]] == expected_js
    assert [m.data for m in topics[PT]] == [phase_point(i) for i in range(second[PT])]


@pytest.mark.parametrize(
    "case, params, message",
    [
        ("under_a_file", [], "cannot write the bag"),
        # the house's one refusal (the Spec table): name, value, allowed range
        ("bad_compression", ["compression:=gzip"], "'compression' = 'gzip' is invalid: allowed"),
        ("bad_chunk", ["chunk_size:=0"], "'chunk_size' = 0 is invalid: allowed [1,"),
        ("bad_regex", ["topic_regex:='('"], "is not a regular expression"),
    ],
)
def test_bad_configuration_is_one_line_and_exit_2(tmp_path, ros_env, case, params, message):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    output = tmp_path / "out"
    if case == "under_a_file":
        output = blocker / "sub" / "out"
    rec = start_recorder(ros_env, tmp_path, output, params)
    assert rec.wait(timeout=60) == 2
    lines = text(rec.err_path).strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("recorder: ") and message in lines[0]
    assert blocker.read_text() == "x"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["a_file", "a_bag_folder", "a_bag_file", "both_taken"])
def test_a_name_taken_gets_a_suffix_and_nothing_is_overwritten(tmp_path, ros_env, case):
    """A recorder never exits for a name: what exists is left as it was, the bag goes to the
    next free NAME-2, NAME-3 ... and the console says where."""
    output, first = tmp_path / "old", "old-2"
    if case == "a_file":
        output.write_text("x")
    if case in ("a_bag_folder", "both_taken"):  # a bag is never written into (or over) another
        output.mkdir()
        (output / "old_0.mcap").write_text("x")
    if case == "both_taken":
        (tmp_path / "old-2").write_text("x")
        first = "old-3"
    if case == "a_bag_file":
        output, first = tmp_path / "old.mcap", "old-2.mcap"
        output.write_text("x")
    before = {p.name: p.read_text() for p in tmp_path.rglob("*") if p.is_file()}
    rec = start_recorder(ros_env, tmp_path, output)
    wait_for(lambda: "recording to" in text(rec.err_path) or rec.poll() is not None, 60,
             "the recorder's first line")  # fmt: skip
    assert stop(rec) == 0, text(rec.err_path)
    log = text(rec.err_path)
    assert f"{output} already exists (not overwritten): recording to {tmp_path / first}" in log
    bag = tmp_path / first
    assert bag.is_file() if first.endswith(".mcap") else (bag / "metadata.yaml").is_file()
    after = {p.name: p.read_text() for p in tmp_path.rglob("*") if p.name in before}
    assert after == before


if __name__ == "__main__":
    sys.exit(publisher_main())
