"""The recorder under ``use_sim_time`` logs on its node clock, as ``ros2 bag record
--use-sim-time``, counted from the wall time E at which it started: every message's ``log_time``
is E + sim time (the simulator's /clock), a little after E + its header stamp, so the bag's
starting_time is a date, not 1970; the bag then plays from the folder and from its file.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import yaml
from helpers import wait_for
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_robustness_support import Proc, ros_args

from aeroelastic_ros.bag.layout import metadata_path, storage_file

TELEMETRY = ["/wing/joint_states", "/wing/phase"]
CLOCK_PERIOD_S = 0.01


def test_log_time_is_sim_time_under_use_sim_time(tmp_path, record_property):
    since_ns = time.time_ns()
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    bag = tmp_path / "simbag"
    topics = "[" + ", ".join(f"'{t}'" for t in TELEMETRY) + "]"
    args = ["use_sim_time:=true", f"output:={bag}", f"topics:={topics}", "topic_regex:=''"]
    rec = Proc("recorder", ros_args(None, *args), env, tmp_path)
    sim = Proc("simulator", ros_args(None, f"clock_period_s:={CLOCK_PERIOD_S}",
                                     "wait_for_nodes:=['recorder']", "wait_for_clock_nodes:=1",
                                     "wait_for_clock_timeout_s:=60.0"), env, tmp_path)  # fmt: skip
    try:
        wait_for(lambda: "recording /wing/phase" in rec.out + rec.err or sim.poll() is not None,
                 60, "the recorder to subscribe")  # fmt: skip
        time.sleep(4.0)
        start_wall_ns = time.time_ns()
        # the source first: once stopped, the recorder's executor no longer takes /clock, and
        # what its last drain still receives would carry the clock of that moment
        assert sim.stop() == 0, sim.err[-3000:]
        assert rec.stop() == 0, rec.err[-3000:]
    finally:
        sim.kill()
        rec.kill()
    with open(metadata_path(str(bag))) as f:
        meta = yaml.safe_load(f)["rosbag2_bagfile_information"]
    epoch = int(re.search(r"log_time = sim time \+ (\d+) ns", rec.err).group(1))
    assert since_ns < epoch < start_wall_ns
    start = meta["starting_time"]["nanoseconds_since_epoch"]
    assert epoch <= start < epoch + 60e9  # E + sim time: a date of this test, not 1970
    lags, logs = [], []
    with open(storage_file(str(bag)), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, message, ros in reader.iter_decoded_messages(topics=TELEMETRY):
            stamp = ros.header.stamp.sec * 1_000_000_000 + ros.header.stamp.nanosec
            lags.append(message.log_time - epoch - stamp)
            logs.append(message.log_time - epoch)
    assert len(logs) > 1000, len(logs)
    assert max(logs) < 60e9  # sim time since E, which is seconds of this test
    assert logs == sorted(logs)  # the node clock at each drain, never going back
    # a message is logged when taken, at its node's sim time then: the last /clock its executor
    # took (one clock period old, or more when the executor was busy; -44 ms seen under load)
    # and a fraction of a second after its stamp (the drain period): sim time, never wall time
    record_property("log_minus_stamp_ms", [min(lags) / 1e6, max(lags) / 1e6])
    assert -0.5e9 < min(lags) and max(lags) < 0.5e9, (min(lags), max(lags))
    for arg in (bag, storage_file(str(bag))):  # replay takes the folder or the .mcap in it
        r = subprocess.run([sys.executable, "-m", "aeroelastic_ros.bag.replay", str(arg),
                            "--rate", "100"], env=env, capture_output=True, text=True,
                           timeout=120)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
