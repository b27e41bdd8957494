"""Bag folders and their files without DDS: layout, metadata.yaml against an independent writer,
the reader's refusals, and ``bag reindex`` on the cases a node run does not reach."""

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from aeroelastic_ros.bag.layout import BagError, storage_file
from aeroelastic_ros.bag.reader import Bag
from aeroelastic_ros.bag.writer import BagWriter
from aeroelastic_ros.nodes.recorder import resolve_output

EVENTS = "/wing/events"


def write_events(bag, n=30, flush_every=10, **kw):
    """``n`` String messages on /wing/events, a chunk closed every ``flush_every``; returns the
    payloads and the file size after each flush."""
    w = BagWriter(str(bag), **kw)
    ch = w.add_channel(EVENTS, "std_msgs/msg/String", [QoSProfile(depth=100)])
    sent, sizes = [], []
    for i in range(n):
        sent.append(serialize_message(String(data=f"event {i}")))
        assert w.write(ch, sent[-1], 10**18 + i * 1000, 10**18 + i * 1000 - 7)
        if i % flush_every == flush_every - 1:
            assert w.flush()
            sizes.append(os.path.getsize(w.path))
    return w, sent, sizes


def crash(bag: Path, sizes) -> str:
    """What SIGKILL leaves: the file cut inside its last chunk, no metadata.yaml."""
    path = str(bag) if str(bag).endswith(".mcap") else storage_file(str(bag))
    with open(path, "r+b") as f:
        f.truncate((sizes[-2] + sizes[-1]) // 2)
    if os.path.isdir(bag):
        os.unlink(bag / "metadata.yaml")
    return path


def test_output_parameter_names_the_bag_folder(tmp_path):
    assert resolve_output("").startswith("bags" + os.sep) and "." not in resolve_output("")
    assert resolve_output(str(tmp_path / "run")) == str(tmp_path / "run")
    assert resolve_output(str(tmp_path / "old.mcap")) == str(tmp_path / "old.mcap")
    inside = resolve_output(str(tmp_path))  # an existing folder that is not a bag
    assert os.path.dirname(inside) == str(tmp_path) and os.path.basename(inside).endswith("Z")
    (tmp_path / "done").mkdir()
    (tmp_path / "done" / "metadata.yaml").write_text("x")
    assert resolve_output(str(tmp_path / "done")) == str(tmp_path / "done")  # refused later


def test_writer_makes_the_folder_and_never_reuses_one(tmp_path):
    w, sent, _ = write_events(tmp_path / "run")
    assert w.path == str(tmp_path / "run" / "run_0.mcap") and w.close()
    assert sorted(os.listdir(tmp_path / "run")) == ["metadata.yaml", "run_0.mcap"]
    assert [m.data for m in Bag(str(tmp_path / "run")).messages()] == sent
    with pytest.raises(FileExistsError):
        BagWriter(str(tmp_path / "run"))
    assert sorted(os.listdir(tmp_path / "run")) == ["metadata.yaml", "run_0.mcap"]
    with pytest.raises(FileNotFoundError):
        BagWriter(str(tmp_path / "no" / "parent"))
    assert not (tmp_path / "no").exists()


def test_metadata_matches_the_rosbags_writer(tmp_path):
    """Our metadata.yaml and the one rosbags' own version-9 writer makes for the same messages
    have the same keys, nesting and numbers (ros_distro aside: theirs says 'rosbags')."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    w, sent, _ = write_events(tmp_path / "ours")
    assert w.close()
    qos = Bag(str(tmp_path / "ours")).metadata["topics_with_message_count"][0]["topic_metadata"]
    with Writer(tmp_path / "theirs", version=9, storage_plugin=StoragePlugin.MCAP) as theirs:
        from rosbags.rosbag2.metadata import parse_qos

        conn = theirs.add_connection(
            EVENTS,
            "std_msgs/msg/String",
            typestore=store,
            offered_qos_profiles=parse_qos(qos["offered_qos_profiles"]),
        )
        for i, data in enumerate(sent):
            theirs.write(conn, 10**18 + i * 1000, data)
    docs = []
    for name in ("ours", "theirs"):
        with open(tmp_path / name / "metadata.yaml") as f:
            info = yaml.safe_load(f)["rosbag2_bagfile_information"]
        info["relative_file_paths"] = ["-"]
        info["files"][0]["path"] = "-"
        info["ros_distro"] = "-"
        docs.append(info)
    ours, theirs_doc = docs
    assert sorted(ours) == sorted(theirs_doc)
    assert ours == theirs_doc


def test_empty_bag_metadata_is_rosbag2s_and_opens_in_rosbags(tmp_path):
    from rosbags.rosbag2 import Reader

    w = BagWriter(str(tmp_path / "empty"))
    w.add_channel(EVENTS, "std_msgs/msg/String", [])
    assert w.close()
    info = Bag(str(tmp_path / "empty")).metadata
    assert info["starting_time"] == {"nanoseconds_since_epoch": 2**63 - 1}  # as rosbag2 leaves it
    assert info["duration"] == {"nanoseconds": 0} and info["message_count"] == 0
    assert info["topics_with_message_count"][0]["message_count"] == 0
    with Reader(tmp_path / "empty") as r:
        assert r.message_count == 0 and [c.topic for c in r.connections] == [EVENTS]


def test_reader_refuses_what_is_not_a_bag_in_one_line(tmp_path):
    (tmp_path / "junk.mcap").write_text("not a bag")
    (tmp_path / "empty").mkdir()
    (tmp_path / "lists_missing").mkdir()
    (tmp_path / "lists_missing" / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  relative_file_paths: [gone_0.mcap]\n"
    )
    (tmp_path / "bad_yaml").mkdir()
    (tmp_path / "bad_yaml" / "metadata.yaml").write_text("a: [b\n")
    (tmp_path / "bad_yaml" / "bad_yaml_0.mcap").write_text("x")
    cases = {
        "missing.mcap": "no such file",
        "junk.mcap": "not an MCAP file",
        "empty": "no .mcap file",
        "lists_missing": "does not exist",
        "bad_yaml": "not YAML",
    }
    for name, why in cases.items():
        with pytest.raises(BagError, match=why) as info:
            Bag(str(tmp_path / name))
        assert "\n" not in str(info.value) and str(tmp_path / name) in str(info.value)


def test_damage_inside_the_data_is_an_error_not_an_end(tmp_path):
    w, sent, sizes = write_events(tmp_path / "run", compression="none")
    w.close()
    path = storage_file(str(tmp_path / "run"))
    data = bytearray(open(path, "rb").read())
    where = data.index(b"event 15")  # a payload in the second complete chunk: its CRC fails
    data[where : where + 8] = b"EVENT 15"
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    (crashed / "crashed_0.mcap").write_bytes(bytes(data[: sizes[-1] + 5]))  # and no summary
    with pytest.raises(BagError, match="damaged near byte"):
        Bag(str(crashed))
    (crashed / "crashed_0.mcap").write_bytes(bytes(data[: sizes[0] + 5]))  # before the damage
    bag = Bag(str(crashed))
    assert not bag.finished and [m.data for m in bag.messages()] == sent[:10]


def test_reindex_repairs_an_old_bare_file_in_place(tmp_path, capsys):
    from aeroelastic_ros import cli

    bag = tmp_path / "old.mcap"
    w, sent, sizes = write_events(bag)
    w.close()
    crash(bag, sizes)
    cut = bag.read_bytes()
    assert cli.main(["bag", "reindex", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "20 messages kept" in out and "old.mcap.crashed" in out
    assert sorted(os.listdir(tmp_path)) == ["old.mcap", "old.mcap.crashed"]  # no metadata.yaml
    assert (tmp_path / "old.mcap.crashed").read_bytes() == cut
    fixed = Bag(str(bag))
    assert fixed.finished and fixed.files[0].summary.chunk_indexes
    got = list(fixed.messages())
    assert [m.data for m in got] == sent[:20]
    assert [(m.log_time - m.publish_time, m.sequence) for m in got[:2]] == [(7, 1), (7, 2)]


def test_reindex_refuses_and_changes_nothing(tmp_path, capsys):
    from aeroelastic_ros import cli

    bag = tmp_path / "run"
    w, _, sizes = write_events(bag)
    w.close()
    mcap = crash(bag, sizes)
    (tmp_path / "run" / "run_0.mcap.crashed").write_bytes(b"an earlier repair")
    before = {p: p.read_bytes() for p in bag.iterdir()}
    assert cli.main(["bag", "reindex", str(bag)]) == 2
    assert "is in the way" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in bag.iterdir()} == before
    assert cli.main(["bag", "reindex", str(tmp_path / "nothing")]) == 2
    assert cli.main(["bag"]) == 2 and cli.main(["bag", "reindex"]) == 2
    os.unlink(mcap + ".crashed")
    before = {p: p.read_bytes() for p in bag.iterdir()}

    def no_room():  # the copy cannot be written: exit 1, the original untouched
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (600, 600))

    cmd = [sys.executable, "-m", "aeroelastic_ros.cli", "bag", "reindex", str(bag)]
    done = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=no_room, timeout=120)
    assert done.returncode == 1, done.stderr
    assert "cannot write the repaired copy" in done.stderr and "Traceback" not in done.stderr
    assert {p: p.read_bytes() for p in bag.iterdir()} == before


def test_reindex_writes_a_missing_metadata_yaml_only(tmp_path, capsys):
    from aeroelastic_ros import cli

    bag = tmp_path / "run"
    w, _, _ = write_events(bag)
    w.close()
    expected = (bag / "metadata.yaml").read_text()
    os.unlink(bag / "metadata.yaml")  # e.g. the disk filled up just after the file was finished
    mcap_bytes = Path(storage_file(str(bag))).read_bytes()
    assert not Bag(str(bag)).finished
    assert cli.main(["bag", "reindex", str(bag)]) == 0
    assert (bag / "metadata.yaml").read_text() == expected
    assert Path(storage_file(str(bag))).read_bytes() == mcap_bytes
    assert sorted(os.listdir(bag)) == ["metadata.yaml", "run_0.mcap"]
    assert cli.main(["bag", "reindex", str(bag)]) == 0
    assert "nothing changed" in capsys.readouterr().out
