"""The offline flight against a live recording of the same flight, byte for byte.

The real ``simulator`` (rate_factor 5), ``pulse_injector`` and ``recorder`` run over DDS on
config/default.yaml with one schedule of every kind of event (the traveling gust is refused
while the sharp gust acts); then ``fly`` flies the same config and schedule, with the live
injector's id prefix, to the live bag's last sample. The events start from t = 5.3 s and leave
5 s ahead (1 s of wall time): after the hold, so that the recorder has subscribed to
``wing/events`` (events are volatile), and early enough that an injector short of CPU on a
loaded machine still sends them in time (one sent too late is refused, and the live flight is
then another flight: the injector's timing, tested in test_pulse_injector and
test_injector_core, not what this test compares). Both bags are read with ``mcap`` and decoded
with ``mcap_ros2`` (neither is the house's reader or writer). Every telemetry message the live
bag holds must be in the offline bag with the same header stamp and the same bytes, and so must
the config, the events and their feedback; the channels must carry the same schemas, type
hashes and offered QoS. The live recorder may lose samples on a loaded machine (issue 14): the
comparison covers those it kept, and the test asks for samples after the last event starts, so
that every event's load is in what is compared. The second test flies the same in severe von
Kármán turbulence (seeded, config/default.yaml with the simulator's turbulence keys): the gust
velocities on ``wing/gust`` are compared too.
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import yaml
from test_offline import DEFAULT, ROWS, schedule_file

from aeroelastic_ros import launcher, topics
from aeroelastic_ros.core.telemetry import read_point_stamped
from aeroelastic_ros.offline import fly, load_setup

RATE = 5.0
SHIFT = 5.3  # s: the schedule of test_offline, later
TELEMETRY = ["/" + t for t in topics.TELEMETRY]
STAMPED = [*TELEMETRY, "/" + topics.GUST]  # read by header stamp


def read(folder: Path) -> dict:
    """{"channels": {topic: (schema name, schema bytes, metadata)}, topic: {stamp|i: bytes}}."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = folder.glob("*.mcap")
    out: dict = {"channels": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            s = summary.schemas[ch.schema_id]
            out["channels"][ch.topic] = (s.name, s.data, dict(ch.metadata))
        for _, ch, msg, decoded in reader.iter_decoded_messages(log_time_order=False):
            got = out.setdefault(ch.topic, {})
            if ch.topic in STAMPED:
                st = decoded.header.stamp
                got[st.sec * 1_000_000_000 + st.nanosec] = msg.data
            else:
                got[len(got)] = msg.data
    return out


def live_run(tmp: Path, sched: Path, env: dict, config: Path = DEFAULT) -> tuple[Path, str]:
    """Record the live flight of ``config``; (the bag, the injector's id prefix)."""
    env = launcher.child_env(env)
    procs, logs = {}, {}

    def start(name, extra):
        logs[name] = open(tmp / f"{name}.log", "w")
        procs[name] = subprocess.Popen(launcher.command(name, config, extra), env=env,
                                       stdout=logs[name], stderr=subprocess.STDOUT)  # fmt: skip

    bag = tmp / "live"
    try:
        start("recorder", ["-p", f"output:={bag}"])
        start("pulse_injector", ["--params-file", str(sched)])
        start("simulator", ["-p", f"simulator:rate_factor:={RATE}",
                            *launcher.hold_args(["pulse_injector", "recorder"], 60.0)])  # fmt: skip
        log = tmp / "pulse_injector.log"
        end = time.monotonic() + 120
        while log.read_text().count("]: sent ") < len(ROWS) and time.monotonic() < end:
            time.sleep(0.1)
        tails = "\n".join((tmp / f"{n}.log").read_text()[-1500:] for n in procs)
        assert log.read_text().count("]: sent ") == len(ROWS), tails
        time.sleep(3.0)  # about another 15 s of sim time
    finally:
        for name in ("simulator", "pulse_injector", "recorder"):  # the recorder drains last
            p = procs.get(name)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        for f in logs.values():
            f.close()
    assert {n: p.returncode for n, p in procs.items()} == dict.fromkeys(procs, 0)
    prefix = re.search(r"ids (inj-[0-9a-f]{6}-)NNNN", log.read_text()).group(1)
    return bag, prefix


def test_an_offline_bag_is_the_live_recording_byte_for_byte(tmp_path, ros_env):
    compare(tmp_path, ros_env, DEFAULT, TELEMETRY)


def test_the_same_in_turbulence(tmp_path, ros_env):
    doc = yaml.safe_load(DEFAULT.read_text())
    doc["/**/simulator"]["ros__parameters"].update(
        turbulence="von_karman", turbulence_preset="severe", turbulence_seed=20
    )
    config = tmp_path / "turbulent.yaml"
    config.write_text(yaml.safe_dump(doc))
    live, off = compare(tmp_path, ros_env, config, STAMPED)
    w = np.array([read_point_stamped(b)[3] for b in live["/wing/gust"].values()])
    assert w.std() > 1.0 and np.isfinite(w).all()  # severe: σ_w 7 m/s (a short record)


def compare(tmp_path, ros_env, config, stamped):
    rows = [(kind, t + SHIFT, *rest) for kind, t, *rest in ROWS]
    sched = schedule_file(tmp_path / "schedule.yaml", rows=rows, send_ahead_s=5.0)
    bag, prefix = live_run(tmp_path, sched, ros_env, config)
    live = read(bag)
    last = max(max(live[t]) for t in TELEMETRY)
    setup = load_setup(str(config), str(sched))
    fly(setup, last / 1e9, str(tmp_path / "offline"), prefix=prefix)
    off = read(tmp_path / "offline")

    for topic in stamped:
        kept = live[topic]
        assert kept and set(kept) <= set(off[topic]), topic
        differ = sorted(s for s in kept if kept[s] != off[topic][s])
        assert not differ, (topic, len(differ), differ[:5])
    for topic in stamped:  # compared while the pulses act, and after all loads are in
        kept = sorted(live[topic])
        assert any(0.3e9 < s - SHIFT * 1e9 < 1.6e9 for s in kept), (topic, "none in the pulses")
        assert sum(s > (1.7 + SHIFT) * 1e9 for s in kept) > 100, (topic, "few after the events")
    assert live["/wing/config"] == off["/wing/config"]
    for topic in ("/wing/events", "/wing/event_feedback"):
        assert live.get(topic), f"no {topic} in the live bag"
        assert set(live[topic].values()) <= set(off[topic].values()), topic
    for topic, channel in live["channels"].items():
        if topic in off["channels"]:
            assert channel == off["channels"][topic], topic
    assert set(off["channels"]) - set(live["channels"]) <= {"/clock"}  # the recorder skips it
    return live, off
