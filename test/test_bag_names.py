"""Bag names that never collide: the README's two-wing recipe started from one folder in the same
second (``--namespace left`` and ``--namespace right``, no bag named) gives two complete bags and
two ``.rrd`` files, each named with its namespace; a name taken gets ``-2`` (never an exit), and
``--bag`` / ``bag:=`` name the recorder's folder as ``ros2 bag record -o`` does.
"""

from __future__ import annotations

import datetime
import os
import re
import signal
import time

import pytest
import yaml
from helpers import wait_for
from test_robustness_support import Proc

from aeroelastic_ros import bringup
from aeroelastic_ros.core.recording import default_output, resolve_output, unique_outputs

NODES = "simulator,recorder,rerun_bridge"


def test_default_names_carry_the_namespace():
    now = datetime.datetime(2026, 12, 21, 23, 0, 56, tzinfo=datetime.UTC)
    assert default_output(now) == os.path.join("bags", "20261221T230056Z")
    assert default_output(now, "/left") == os.path.join("bags", "20261221T230056Z_left")
    assert default_output(now, "/a/b") == os.path.join("bags", "20261221T230056Z_a_b")
    assert resolve_output("", "/right").endswith("Z_right")
    assert list(unique_outputs("x/run"))[:3] == ["x/run", "x/run-2", "x/run-3"]
    assert list(unique_outputs("x/run.mcap"))[:2] == ["x/run.mcap", "x/run-2.mcap"]


def test_the_bag_argument_names_the_recorders_output():
    opts = bringup.options("none", "left", "none", "true", "", "flight7")
    nodes = {n.name: n for n in bringup.plan(opts)}
    assert nodes["recorder"].params["output"] == "flight7"
    assert all("output" not in n.params for k, n in nodes.items() if k != "recorder")
    assert (
        "output"
        not in {n.name: n for n in bringup.plan(bringup.options("none"))}["recorder"].params
    )
    with pytest.raises(ValueError, match="one path on one line"):
        bringup.options("none", bag="a\nb")


def _complete(bag, since_ns, epoch_ns=None):
    """(message count, topics) of a finished bag folder, read by rosbags; metadata.yaml agrees,
    and its starting time (rosbags reads it from metadata.yaml) is a date of this test, not 1970.
    With ``epoch_ns`` (the recorder's E of log_time = E + sim time): the recorded /clock says so.
    """
    from rosbags.highlevel import AnyReader

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with AnyReader([bag]) as reader:
        n = sum(1 for _ in reader.messages())
        topics = {c.topic for c in reader.connections}
        assert since_ns <= reader.start_time <= time.time_ns(), (since_ns, reader.start_time)
        clock = [c for c in reader.connections if c.topic.endswith("/clock")]
        if epoch_ns is not None:
            lags = [t - epoch_ns - (m.clock.sec * 10**9 + m.clock.nanosec)
                    for c, t, raw in reader.messages(connections=clock)
                    for m in [reader.deserialize(raw, c.msgtype)]]  # fmt: skip
            # log_time is the recorder's node clock at the take (made non-decreasing): on a
            # quiet machine within 0.1 s of the /clock it records; at load 65 its executor was
            # up to 26 s late and a few log times 2.4 s ahead. Sim time, counted from E.
            # /clock is best effort (as the simulator offers it): at load 60 between 0 and 8 of
            # them reached a recorder in a run, so the channel is required, not a count
            assert clock, topics
            if lags:
                assert max(abs(x) for x in lags) < 60e9, lags
                assert sorted(abs(x) for x in lags)[len(lags) // 2] < 2e9, lags
    assert n == meta["message_count"] > 0, (bag, n, meta["message_count"])
    return n, topics


def _epoch(out: str) -> int:
    return int(re.search(r"log_time = sim time \+ (\d+) ns", out).group(1))


def test_two_wings_from_one_folder_give_two_complete_bags(tmp_path):
    since = time.time_ns()
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    args = ["--viewer", "save", "--nodes", NODES, "--rate-factor", "1"]
    runs = {ns: Proc("aeroelastic-ros", ["run", "--namespace", ns, *args], env, tmp_path / "logs",
                     f"-{ns}", cwd=tmp_path)
            for ns in ("left", "right")}  # fmt: skip
    every = runs
    try:
        for ns, p in every.items():
            wait_for(lambda p=p, ns=ns: f"recording /{ns}/wing/joint_states" in p.out
                     or p.poll() is not None, 180, f"{ns}'s recorder on its wing")  # fmt: skip
            assert p.poll() is None, p.out[-3000:]
        for ns, p in runs.items():  # and the bridge logging
            wait_for(lambda p=p: "logging to rerun" in p.out or p.poll() is not None, 120, ns)
        # samples flowing into every bag (a publisher seen is not yet a sample: the simulator
        # holds sim time until its followers match), then a few more seconds of flight
        for pattern in ("bags/*_left/*.mcap", "bags/*_right/*.mcap"):
            wait_for(
                lambda pat=pattern: any(f.stat().st_size > 200_000 for f in tmp_path.glob(pat)),
                300,
                pattern,
            )
        time.sleep(5.0)
        for p in every.values():
            p.p.send_signal(signal.SIGINT)
        for p in every.values():
            assert p.p.wait(90) == 128 + signal.SIGINT, p.out[-3000:]
            assert "all stopped cleanly" in p.out, p.out[-3000:]
            assert "already exists" not in p.out, p.out[-3000:]
    finally:
        for p in every.values():
            p.kill()
    bags = sorted(
        (d.name for d in (tmp_path / "bags").iterdir() if d.is_dir()),
        key=lambda n: n.rsplit("_", 1)[-1],
    )  # left, right (their seconds may differ)
    assert len(bags) == 2 and bags[0].endswith("Z_left") and bags[1].endswith("Z_right"), bags
    for name, ns in zip(bags, ("left", "right"), strict=True):
        _, topics = _complete(tmp_path / "bags" / name, since, _epoch(runs[ns].out))
        assert f"/{ns}/wing/joint_states" in topics and f"/{ns}/clock" in topics, topics
        assert not [t for t in topics if t.startswith("/" + ({"left", "right"} - {ns}).pop())]
    rrds = sorted(
        (p.name for p in (tmp_path / "bags").glob("rerun-*.rrd")),
        key=lambda n: n.rsplit("_", 1)[-1],
    )
    assert len(rrds) == 2 and rrds[0].endswith("Z_left.rrd") and rrds[1].endswith("Z_right.rrd")
    assert all((tmp_path / "bags" / r).stat().st_size > 0 for r in rrds)


def test_a_bag_name_that_is_taken_gets_a_suffix_and_the_recorder_runs_on(tmp_path):
    """Two recorders given one --bag name (as ros2 bag record -o): the second records into
    'flight-2' and says so; neither exits for the name. (Recorders only: two more wings at 1 kHz
    beside the two-wing test would load a 2-core machine past what the recorders keep up with.)
    """
    since = time.time_ns()
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    lean = ["--viewer", "none", "--nodes", "recorder"]
    named = {k: Proc("aeroelastic-ros", ["run", "--namespace", k, "--bag", "flight", *lean], env,
                     tmp_path / "logs", f"-{k}", cwd=tmp_path)
             for k in ("n1", "n2")}  # fmt: skip
    try:
        for k, p in named.items():
            wait_for(lambda p=p: "recording /diagnostics" in p.out or p.poll() is not None, 120,
                     f"{k}'s recorder")  # fmt: skip
            assert p.poll() is None, p.out[-3000:]
        time.sleep(5.0)  # the length of the recording: each bag gets the ~1 Hz /diagnostics
        for p in named.values():
            p.p.send_signal(signal.SIGINT)
        for p in named.values():
            assert p.p.wait(90) == 128 + signal.SIGINT, p.out[-3000:]
            assert "all stopped cleanly" in p.out, p.out[-3000:]
    finally:
        for p in named.values():
            p.kill()
    flights = sorted(d.name for d in tmp_path.iterdir() if d.name.startswith("flight"))
    assert flights == ["flight", "flight-2"], flights
    for name in flights:
        _complete(tmp_path / name, since)
    taken = [p for p in named.values() if "already exists (not overwritten)" in p.out]
    assert len(taken) == 1, [p.out[-2000:] for p in named.values()]
