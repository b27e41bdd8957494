"""A bag that did not finish: a recorder SIGKILLed mid-run, or stopped by a full disk.

The recorder runs as its real node process over DDS, fed by test_recorder.py's publisher. What
its complete chunks hold is read by an independent linear reader (mcap's ``StreamReader`` and
``breakup_chunk``); then the package's reader, ``view`` and ``replay`` must read exactly that
from the crashed folder, and after ``aeroelastic-ros bag reindex`` the indexed ``mcap`` reader
(summary), ``rerun mcap check``, Foxglove's indexed JS reader and the ``rosbags`` folder reader
must read every one of those messages, and nothing else.
"""

import hashlib
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

from test_recorder import (
    JS,
    PAYLOADS,
    big_joint_state,
    finish_publisher,
    foxglove_read,
    rerun_mcap_check_available,
    start_publisher,
    start_recorder,
    stop,
    text,
    wait_for_line,
)

from aeroelastic_ros import cli
from aeroelastic_ros.bag.layout import storage_file


def read_complete_chunks(path):
    """Chunks one by one with CRC checks, up to the first incomplete record."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    chunks, topics, messages = 0, {}, []
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except (McapError, struct.error):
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


def per_topic(pairs) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    for topic, data in pairs:
        out.setdefault(topic, []).append(data)
    return out


def crashed_folder_reads_directly(bag: Path, messages: list, tmp_path: Path, env) -> None:
    """Before any repair: our reader, view and replay open the folder and say it is incomplete."""
    from aeroelastic_ros.bag.reader import Bag

    assert os.listdir(bag) == [os.path.basename(storage_file(str(bag)))]  # no metadata.yaml
    ours = Bag(str(bag))
    assert not ours.finished and "bag reindex" in ours.note()
    assert [(m.channel.topic, m.data) for m in ours.messages()] == messages
    rrd = tmp_path / "crashed.rrd"
    done = subprocess.run(
        [sys.executable, "-m", "aeroelastic_ros.viz.view", str(bag), "-o", str(rrd)],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert done.returncode == 0 and rrd.exists(), done.stderr
    assert [ln for ln in done.stderr.splitlines() if "is incomplete" in ln], done.stderr
    play = subprocess.run(
        [sys.executable, "-m", "aeroelastic_ros.bag.replay", str(bag), "--rate", "20"],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert play.returncode == 0, play.stderr
    assert play.stderr.splitlines()[0].startswith(f"replay: {bag} is incomplete"), play.stderr
    assert f"replayed {len(messages)} messages" in play.stderr


def repair_and_check(bag: Path, messages: list) -> None:
    """``bag reindex``, then three independent readers see exactly ``messages`` per topic."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    mcap = storage_file(str(bag))
    with open(mcap, "rb") as f:
        original = hashlib.sha256(f.read()).hexdigest()
    assert cli.main(["bag", "reindex", str(bag)]) == 0
    assert sorted(os.listdir(bag)) == sorted(
        ["metadata.yaml", os.path.basename(mcap), os.path.basename(mcap) + ".crashed"]
    )
    with open(mcap + ".crashed", "rb") as f:  # the original, byte for byte
        assert hashlib.sha256(f.read()).hexdigest() == original
    expected = per_topic(messages)
    with open(mcap, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(messages)
        got = per_topic((ch.topic, m.data) for _, ch, m in reader.iter_messages())
    assert got == expected
    exe = rerun_mcap_check_available()
    assert exe, "the rerun binary with 'mcap check' is in the venv"
    done = subprocess.run([exe, "mcap", "check", "--full", mcap], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    for topic in expected:
        assert any(ln.startswith("ok") and topic in ln for ln in done.stdout.splitlines())
    counts = {t: len(v) for t, v in expected.items()}
    assert foxglove_read(mcap)["counts"] == counts  # Foxglove's indexed reader
    store = get_typestore(Stores.ROS2_JAZZY)
    theirs: dict[str, list[bytes]] = {}
    with AnyReader([bag], default_typestore=store) as r:
        for conn, _, raw in r.messages():
            store.deserialize_cdr(raw, conn.msgtype)  # every message decodes
            theirs.setdefault(conn.topic, []).append(bytes(raw))
    assert theirs == expected
    assert cli.main(["bag", "reindex", str(bag)]) == 0  # a second run changes nothing
    with open(mcap + ".crashed", "rb") as f:
        assert hashlib.sha256(f.read()).hexdigest() == original


def test_sigkilled_recorder_reindexed(tmp_path, ros_env):
    bag = tmp_path / "killed"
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
    chunks, messages = read_complete_chunks(storage_file(str(bag)))
    assert chunks >= 1
    recovered = {t: [d for topic, d in messages if topic == t] for t in PAYLOADS}
    assert recovered[JS], "no JointState in the complete chunks"
    for topic, make in PAYLOADS.items():  # a gap-free prefix of what was published
        assert recovered[topic] == [make(i) for i in range(len(recovered[topic]))]
    crashed_folder_reads_directly(bag, messages, tmp_path, ros_env)
    repair_and_check(bag, messages)


def test_full_disk_reports_on_diagnostics_and_keeps_running(tmp_path, ros_env):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    limit = 2 * 1024 * 1024  # a file-size limit fails writes with EFBIG, like a full disk

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / "full"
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
    mcap = storage_file(str(bag))
    assert os.path.getsize(mcap) <= limit
    _, messages = read_complete_chunks(mcap)
    recovered = [d for _, d in messages]
    assert recovered and recovered == [big_joint_state(i) for i in range(len(recovered))]
    repair_and_check(bag, messages)
