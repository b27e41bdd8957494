"""The ``recorder`` node over real DDS: every message kept, bytes exact, file laid out as rosbag2's.

Processes are the installed console script ``recorder`` and this file run as a publisher
(``python test/test_recorder.py --duration 5``), which waits for the recorder's subscriptions
(``count_subscribers``) and then publishes deterministic payloads at 1 kHz per topic. The issue's
30 s run at 1 kHz is a benchmark; set ``AEROELASTIC_RECORD_TEST_S`` to run it here.
"""

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time

import pytest

HERE = os.path.abspath(__file__)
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
    deadline = time.monotonic() + timeout
    while word not in text(proc.out_path):
        assert proc.poll() is None, f"{proc.args} exited: {text(proc.err_path)[-2000:]}"
        assert time.monotonic() < deadline, f"no {word!r} from {proc.args}"
        time.sleep(0.02)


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
    bag = tmp / "run.mcap"
    rec = start_recorder(env, tmp, bag)
    try:
        pub = start_publisher(env, tmp, duration=DURATION_S)
        sent = finish_publisher(pub, timeout=DURATION_S * 3 + 90)
        rc = stop(rec)
    finally:
        if rec.poll() is None:
            rec.kill()
    return {"path": str(bag), "sent": sent, "rc": rc, "stderr": text(rec.err_path)}


def test_clean_stop_on_sigint(recording):
    assert recording["rc"] == 0
    assert "Traceback" not in recording["stderr"]
    from mcap.reader import make_reader

    with open(recording["path"], "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics.message_count > 0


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
    theirs = list(read_ros2_messages(recording["path"]))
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

    with open(recording["path"], "rb") as f:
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
    assert values[-1]["file"] == os.path.abspath(recording["path"])
    written = [int(v["messages_written"]) for v in values]
    assert written == sorted(written) and written[-1] > 2 * DURATION_S * RATE_HZ * 0.5
    assert all(s.level == DiagnosticStatus.OK for s in statuses[1:])


def rerun_mcap_check_available() -> str | None:
    exe = os.path.join(BIN, "rerun")
    if not os.access(exe, os.X_OK):
        return None
    probe = subprocess.run([exe, "mcap", "check", "--help"], capture_output=True, timeout=60)
    return exe if probe.returncode == 0 else None


def test_rerun_mcap_check_passes(recording):
    exe = rerun_mcap_check_available()
    if exe is None:
        pytest.skip("no rerun binary with an 'mcap check' subcommand in the venv")
    done = subprocess.run(
        [exe, "mcap", "check", "--full", recording["path"]],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    for topic in (JS, PT, "/diagnostics"):
        assert any(ln.startswith("ok") and topic in ln for ln in done.stdout.splitlines())


# --- crash, stop, restart, errors, full disk ----------------------------------------------------


def read_complete_chunks(path):
    """Chunks one by one with CRC checks, up to the first incomplete record."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    chunks, topics, messages = 0, {}, []
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except McapError:
                break  # the truncated tail
            except StopIteration:
                raise AssertionError("a killed recorder's file should have no footer") from None
            if isinstance(record, Chunk):
                chunks += 1
                for r in breakup_chunk(record, validate_crc=True):
                    if isinstance(r, Channel):
                        topics[r.id] = r.topic
                    elif isinstance(r, Message):
                        messages.append((topics[r.channel_id], r.data))
    return chunks, messages


def test_sigkilled_recorder_leaves_readable_chunks(tmp_path, ros_env):
    from aeroelastic_ros.bag.reader import Bag

    bag = tmp_path / "killed.mcap"
    rec = start_recorder(ros_env, tmp_path, bag)
    pub = start_publisher(ros_env, tmp_path, duration=4.0)
    try:
        wait_for_line(pub, "ready")
        time.sleep(2.0)  # let ~2 s of data (and at least two chunk flushes) reach the file
        rec.kill()
        assert rec.wait(timeout=10) == -signal.SIGKILL
    finally:
        for p in (rec, pub):
            if p.poll() is None:
                p.kill()
                p.wait()
    chunks, messages = read_complete_chunks(bag)
    assert chunks >= 1
    recovered = {t: [d for topic, d in messages if topic == t] for t in PAYLOADS}
    assert recovered[JS], "no JointState in the complete chunks"
    for topic, make in PAYLOADS.items():  # a gap-free prefix of what was published
        assert recovered[topic] == [make(i) for i in range(len(recovered[topic]))]
    ours = Bag(str(bag))
    assert not ours.finished
    assert [(m.channel.topic, m.data) for m in ours.messages()] == messages
    exe = rerun_mcap_check_available()
    if exe:
        done = subprocess.run([exe, "mcap", "check", "--recover", str(bag)], capture_output=True)
        assert done.returncode == 0, done.stderr


def test_sigterm_finishes_and_restarted_publishers_are_picked_up(tmp_path, ros_env):
    from mcap.reader import make_reader

    from aeroelastic_ros.bag.reader import Bag

    bag = tmp_path / "restart.mcap"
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
        ("exists", [], "already exists"),
        # the house's one refusal (the Spec table): name, value, allowed range
        ("bad_compression", ["compression:=gzip"], "'compression' = 'gzip' is invalid: allowed"),
        ("bad_chunk", ["chunk_size:=0"], "'chunk_size' = 0 is invalid: allowed [1,"),
        ("bad_regex", ["topic_regex:='('"], "is not a regular expression"),
    ],
)
def test_bad_configuration_is_one_line_and_exit_2(tmp_path, ros_env, case, params, message):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    output = tmp_path / "out.mcap"
    if case == "under_a_file":
        output = blocker / "sub" / "out.mcap"
    if case == "exists":
        output = blocker
    rec = start_recorder(ros_env, tmp_path, output, params)
    assert rec.wait(timeout=60) == 2
    lines = text(rec.err_path).strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("recorder: ") and message in lines[0]
    assert blocker.read_text() == "x"
    assert not (tmp_path / "out.mcap").exists()


def test_full_disk_reports_on_diagnostics_and_keeps_running(tmp_path, ros_env):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from aeroelastic_ros.bag.reader import Bag

    limit = 2 * 1024 * 1024  # a file-size limit fails writes with EFBIG, like a full disk

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / "full.mcap"
    rec = start_recorder(
        ros_env,
        tmp_path,
        bag,
        params=[f"topics:=['{JS}']", "topic_regex:=''", "compression:=none"],
        preexec_fn=limit_file_size,
    )
    rclpy.init()
    statuses = []
    try:
        node = rclpy.create_node("diagnostics_probe")
        node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda m: statuses.extend(s for s in m.status if s.name == "recorder: bag"),
            10,
        )
        pub = start_publisher(ros_env, tmp_path, duration=1.0, rate=200, topics=[JS], big=True)
        deadline = time.monotonic() + 60
        while not any(s.level == DiagnosticStatus.ERROR for s in statuses):
            assert time.monotonic() < deadline, "no ERROR diagnostics"
            assert rec.poll() is None, text(rec.err_path)
            rclpy.spin_once(node, timeout_sec=0.1)
        finish_publisher(pub, 90)
        seen = len(statuses)
        while len(statuses) < seen + 1:  # still alive and reporting
            assert time.monotonic() < deadline + 30
            rclpy.spin_once(node, timeout_sec=0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown()
    assert rec.poll() is None, f"recorder died: {text(rec.err_path)[-2000:]}"
    assert stop(rec) == 1  # stopped cleanly, but the bag could not be finished
    err = text(rec.err_path)
    assert "Traceback" not in err and "File too large" in err
    last = statuses[-1]
    assert last.level == DiagnosticStatus.ERROR and "recording stopped" in last.message
    assert os.path.getsize(bag) <= limit
    recovered = [m.data for m in Bag(str(bag)).messages([JS])]
    assert recovered == [big_joint_state(i) for i in range(len(recovered))]


if __name__ == "__main__":
    sys.exit(publisher_main())
