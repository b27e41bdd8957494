"""fly without DDS: the batch paths are the per-sample ones bit for bit, the bag holds what the live
simulator, injector and recorder would write, and independent readers open it.

The reference flight below is the live simulator's loop written out plainly (one
``SimulationCore.advance`` and ``telemetry`` per sample, ``/clock`` every ⌈period/dt⌉ samples, the
injector's ``Dispatcher`` asked at every ``/clock``, each event submitted at once); the offline
flight must write exactly its messages. test_offline_live.py compares with a real live run.
"""

from __future__ import annotations

import os
import pty
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from aeroelastic_ros import topics
from aeroelastic_ros.contracts import feedback, make_event
from aeroelastic_ros.core.flutter_points import FlutterPoints
from aeroelastic_ros.core.injector import Dispatcher, clock_seconds
from aeroelastic_ros.core.simulation import Limits, SimulationCore
from aeroelastic_ros.core.telemetry import ENCAPSULATION, TelemetryCDR, cdr_string
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.loads import Blast, Gust1Cos, GustSharp
from aeroelastic_ros.model.statespace import build
from aeroelastic_ros.model.stepping import Stepper
from aeroelastic_ros.model.verdicts import QUIET, STABLE
from aeroelastic_ros.offline import fly, load_setup

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "config" / "default.yaml"
BIN = Path(sys.executable).parent
ROWS = [  # kind, t_start, amplitude, tau_p, tau_w: every kind; the traveling gust is refused
    ("gust_1cos", 0.0, 0.2, 20.0, 1.0),  # (another τ_w than the sharp gust, still acting)
    ("blast", 0.3, 0.02, 15.0, 1.0),
    ("sonic_boom", 0.8, -0.01, 10.0, 1.0),
    ("gust_sharp", 1.6, 0.05, 1.0, 1.0),
    ("gust_traveling", 2.2, 0.1, 1.0, 0.5),
]


def schedule_file(path: Path, rows=ROWS, **extra) -> Path:
    cols = {f"schedule_{f}": [r[i] for r in rows]
            for i, f in enumerate(("kind", "t_start", "amplitude", "tau_p", "tau_w"))}  # fmt: skip
    doc = {"pulse_injector": {"ros__parameters": {**cols, "send_ahead_s": 0.25, **extra}}}
    path.write_text(yaml.safe_dump(doc))
    return path


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.int64)


# ---- the batch paths against the per-sample ones ------------------------------------------
@pytest.mark.parametrize("config", ["default.yaml", "paper_section.yaml"])
def test_stepper_run_is_advance_bit_for_bit(config):
    wing = load_wing(str(ROOT / "config" / config))
    model, h = build(wing), 0.05

    def fresh():
        st = Stepper(model, h)
        st.add_load(Blast(amplitude=0.02, tau_p=15.0, r=1.0, tau0=3.3 * h))
        st.add_load(Gust1Cos(amplitude=0.3, tau_p=20.0, tau0=500 * h))
        st.add_load(GustSharp(amplitude=0.1, tau0=2500 * h))  # a step: it never ends
        return st

    a, b = fresh(), fresh()
    ref = [(a.advance().copy(), a.outputs()) for _ in range(3000)]
    X, Y = (np.concatenate(p) for p in zip(*(b.run(n) for n in (7, 500, 1, 2000, 492)),
                                           strict=True))  # fmt: skip
    assert np.array_equal(bits(X), bits([x for x, _ in ref]))
    assert np.array_equal(bits(Y), bits([y for _, y in ref]))
    assert (a.tau, len(a.loads.loads)) == (b.tau, len(b.loads.loads))


def test_stepper_run_steps_a_cubic_wing_through_advance():
    wing = load_wing(str(ROOT / "config" / "paper_section.yaml")).replace(cubic_pitch=20.0)
    model = build(wing)
    a, b = (Stepper(model, 0.05, x0=np.full(model.n, 1e-2)) for _ in range(2))
    ref = np.array([a.advance().copy() for _ in range(200)])
    assert np.array_equal(bits(b.run(200)[0]), bits(ref))


def _events(core, kinds=(("blast", 0.0105), ("gust_1cos", 0.5), ("sonic_boom", 0.9))):
    for i, (kind, t) in enumerate(kinds):
        assert core.submit(make_event(id=f"e{i}", kind=kind, amplitude=0.02, t_start=t,
                                      tau_p=15.0)).accepted  # fmt: skip


def _many(core, end: int, block: int):
    stamps, ys = [], []
    while core.k < end and not core.stopped:
        s, y = core.advance_many(min(block, end - core.k))
        if s.size == 0:
            one = core.advance()
            if one is None:
                break
            s, y = np.array([one[0]]), one[1][None]
        stamps.append(s)
        ys.append(y)
    return np.concatenate(stamps), np.concatenate(ys)


@pytest.mark.parametrize("limits", [Limits(), Limits(xi=5e-4, alpha=0.5)])
def test_advance_many_is_advance_bit_for_bit_with_events_and_the_stop(limits):
    wing = load_wing(str(DEFAULT))
    a, b = SimulationCore(wing, 1_000_000, limits=limits), SimulationCore(wing, 1_000_000,
                                                                        limits=limits)  # fmt: skip
    _events(a)
    _events(b)
    ref = [s for s in (a.advance() for _ in range(1500)) if s is not None]
    stamps, ys = _many(b, 1500, 333)
    assert stamps.tolist() == [ns for ns, _ in ref]
    assert np.array_equal(bits(ys), bits([y for _, y in ref]))
    assert (a.k, a.stopped, a.applied) == (b.k, b.stopped, b.applied)
    assert (limits.xi < 1) == bool(a.stopped)  # the small limit stops the blast's response


def test_telemetry_rows_are_pack_byte_for_byte():
    cdr = TelemetryCDR()
    stamps = np.array([0, 999_999_999, 1_000_000_000, 12_345_678_901_234], dtype=np.int64)
    v = np.random.default_rng(3).normal(size=(4, 9))
    v[0] = [0.0, -0.0, 1e-310, -1e308, np.inf, -np.inf, 0.5, -0.0, 0.0]
    rows = cdr.rows(stamps, v)
    for i, ns in enumerate(stamps.tolist()):
        packed = cdr.pack(*divmod(ns, 10**9), *v[i].tolist())
        assert [r[i].tobytes() for r in rows] == list(packed)


def test_cdr_string_is_padded_as_the_rmw_sends_it():
    """Encapsulation, the length with the NUL, the bytes, the NUL, zeros to a multiple of 4
    (as a live std_msgs/String arrives at the recorder: 'abcd' takes 16 bytes, not 13)."""
    assert cdr_string("abc") == ENCAPSULATION + struct.pack("<I", 4) + b"abc\0"
    assert cdr_string("abcd") == ENCAPSULATION + struct.pack("<I", 5) + b"abcd\0\0\0\0"
    assert cdr_string("ξ") == ENCAPSULATION + struct.pack("<I", 3) + "ξ".encode() + b"\0" + b"\0"


# ---- the flight against the plain per-sample loop ------------------------------------------
def reference(setup, duration_s: float, prefix: str) -> dict[str, list]:
    """{topic: [(log ns, bytes)]} of the live loop written out plainly."""
    core = SimulationCore(setup.wing, setup.dt_ns, setup.t0_ns, setup.limits, setup.max_lead_s)
    disp = Dispatcher(setup.plan, prefix)
    out: dict[str, list] = {}
    every = -(-setup.clock_period_ns // setup.dt_ns) or 1

    def put(topic, ns, data):
        out.setdefault(topic, []).append((ns, data))

    def sample(k, ns, y):
        for topic, data in zip(topics.TELEMETRY, core.telemetry(ns, y), strict=True):
            put(topic, ns, data)
        if k % every == 0:
            put(topics.CLOCK, ns, ENCAPSULATION + struct.pack("<iI", *divmod(ns, 10**9)))
            for ev in disp.at(clock_seconds(*divmod(ns, 10**9))).events:
                put(topics.EVENTS, ns, cdr_string(ev.to_json()))
                v = core.submit(ev)
                extra = {"t_start": v.t_start, "tau_start": v.tau_start} if v.accepted else {}
                put(topics.FEEDBACK, ns, cdr_string(feedback(ev.id, v.accepted, v.reason, **extra)))

    flutter = FlutterPoints(lambda *a: None).solve(setup.wing)
    put(topics.CONFIG, core.stamp_ns(), cdr_string(core.config(flutter)))
    sample(0, core.stamp_ns(), core.outputs())
    for k in range(1, round(duration_s * 1e9 / setup.dt_ns) + 1):
        got = core.advance()
        if got is None:
            break
        sample(k, *got)
    return out


def bag_topics(path) -> dict[str, list]:
    """{topic: [(log ns, bytes)]} read by mcap's own reader, CRCs checked, in log-time order."""
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with open(Path(path) / f"{Path(path).name}_0.mcap", "rb") as f:
        for _, ch, m in make_reader(f, validate_crcs=True).iter_messages(log_time_order=True):
            assert m.publish_time == m.log_time
            out.setdefault(ch.topic.lstrip("/") if ch.topic.startswith("/wing") else ch.topic,
                           []).append((m.log_time, m.data))  # fmt: skip
    return out


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fly")
    sched = schedule_file(tmp / "schedule.yaml", period_s=0.7, periodic_kind="blast",
                          periodic_amplitude=0.01, periodic_tau_p=5.0)  # fmt: skip
    setup = load_setup(str(DEFAULT), str(sched))
    result = fly(setup, 3.0, str(tmp / "bag"), prefix="t-")
    return {"setup": setup, "result": result, "bag": tmp / "bag", "schedule": sched, "tmp": tmp}


def test_the_flight_writes_what_the_live_loop_publishes(flight):
    ref = reference(flight["setup"], 3.0, "t-")
    got = bag_topics(flight["bag"])
    assert set(got) == set(ref)
    for topic in ref:
        assert got[topic] == ref[topic], topic
    r = flight["result"]
    clocks = round(3.0 * 1e9 / flight["setup"].clock_period_ns) + 1  # default.yaml: every 0.1 s
    assert r.samples == 3001 and len(got[topics.CLOCK]) == clocks == 31 and r.stopped is None
    assert r.events == {"sent": 9, "accepted": 8, "refused": 1, "skipped": 0}  # 5 + 4 periodic
    refused = [d for _, d in got[topics.FEEDBACK] if b'"accepted": false' in d]
    assert len(refused) == 1 and b"tau_w = 0.5 while a gust with tau_w = 1" in refused[0]


def test_events_leave_at_the_first_clock_after_start_minus_send_ahead(flight):
    from aeroelastic_ros.contracts import parse_event
    from aeroelastic_ros.core.telemetry import read_string

    period = flight["setup"].clock_period_ns / 1e9
    for ns, data in bag_topics(flight["bag"])[topics.EVENTS]:
        ev = parse_event(read_string(data))
        due = ev.t_start - 0.25
        assert ns / 1e9 >= due - 1e-12 and (ns / 1e9 - period < due or ns == 0), (ev, ns)


def test_channels_carry_the_recorders_metadata(flight):
    from mcap.reader import make_reader

    from aeroelastic_ros.bag import definitions
    from aeroelastic_ros.bag.qos import parse_profiles

    with open(flight["bag"] / "bag_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.metadata["topic_type_hash"] == definitions.type_hash(schema.name)
        assert schema.data == definitions.full_text(schema.name)
        (p,) = parse_profiles(ch.metadata["offered_qos_profiles"])
        assert (p["history"], p["depth"], p["liveliness"]) == ("unknown", 0, "automatic")
        assert p["deadline"] == {"sec": 9223372036, "nsec": 854775807}
        latched = ch.topic == "/wing/config"
        assert p["durability"] == ("transient_local" if latched else "volatile"), ch.topic
        assert p["reliability"] == ("best_effort" if ch.topic == "/clock" else "reliable")
    assert summary.statistics.message_count == flight["result"].messages


def test_the_bag_opens_in_rosbags_rerun_and_the_house_readers(flight):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from aeroelastic_ros.bag.reader import Bag

    bag = flight["bag"]
    ours = Bag(str(bag))
    assert not ours.note() and ours.message_counts()["/wing/phase"] == 3001
    store = get_typestore(Stores.ROS2_JAZZY)
    n, xi = 0, []
    with AnyReader([bag], default_typestore=store) as reader:
        for conn in reader.connections:
            assert conn.digest == store.hash_rihs01(conn.msgtype), conn.topic
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            n += 1
            if conn.topic == "/wing/phase":
                xi.append(msg.point.x)
    assert n == flight["result"].messages and len(xi) == 3001 and max(map(abs, xi)) > 0
    done = subprocess.run([str(BIN / "rerun"), "mcap", "check", "--full", str(bag / "bag_0.mcap")],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr


def test_view_draws_the_offline_bag(flight, capsys):
    from test_viz import rrd_contents, verify

    from aeroelastic_ros.viz import view

    out = flight["tmp"] / "fly.rrd"
    assert view.main([str(flight["bag"]), "-o", str(out)]) == 0
    verify(out)
    c = rrd_contents(str(out))
    assert c["/response/xi"]["rows"] == 3001 and c["/response/load_factor"]["rows"] == 3001
    assert np.isclose(c["/response/xi"]["t"][-1], 3.0)


# ---- the command -----------------------------------------------------------------------------
def run_cli(*args, stderr=subprocess.PIPE):
    cmd = [str(BIN / "aeroelastic-ros"), "fly", *map(str, args)]
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=stderr, text=True, timeout=300)


def test_cli_refuses_bad_input_in_one_line_and_writes_nothing(flight, tmp_path, capsys):
    from aeroelastic_ros.cli import main

    sched = flight["schedule"]
    bad = schedule_file(tmp_path / "bad.yaml", rows=[("blast", 0.3, 300.0, 15.0, 1.0)])
    empty = tmp_path / "none.yaml"
    empty.write_text("simulator:\n  ros__parameters: {}\n")
    ints = schedule_file(tmp_path / "ints.yaml", rows=[("blast", 1, 0.02, 15.0, 1.0)])
    cases = [
        ((DEFAULT, "--schedule", sched, "--duration", 1, "--bag", flight["bag"]), "exists"),
        ((DEFAULT, "--schedule", empty, "--duration", 1, "--bag", tmp_path / "b"), "section"),
        ((DEFAULT, "--schedule", bad, "--duration", 1, "--bag", tmp_path / "b"),
         f"{bad}:3: parameter 'schedule_amplitude[0]' = 300.0"),  # its file and line
        ((DEFAULT, "--schedule", ints, "--duration", 1, "--bag", tmp_path / "b"),
         "schedule_t_start[0]"),
        ((DEFAULT, "--schedule", sched, "--duration", -1, "--bag", tmp_path / "b"), "duration"),
        ((DEFAULT, "--schedule", sched, "--duration", 1, "--bag", tmp_path / "b",
          "--id-prefix", "a b"), "--id-prefix"),
        ((DEFAULT, "--schedule", sched, "--duration", 1, "--bag", bad / "no" / "b"),
         "no folder"),  # under a file: the folders above a bag are made where they can be
    ]  # fmt: skip
    for args, why in cases:
        rc = main(["fly", *map(str, args)])
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and why in lines[0], (args, err)
        assert lines[0].startswith("aeroelastic-ros fly: error: ") and out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "ints.yaml", "none.yaml"]


def test_progress_bar_only_on_a_terminal(flight, tmp_path):
    args = (DEFAULT, "--schedule", flight["schedule"], "--duration", 0.5)
    piped = run_cli(*args, "--bag", tmp_path / "piped")
    assert piped.returncode == 0 and piped.stderr == "", piped.stderr
    assert piped.stdout.startswith(f"wrote {tmp_path / 'piped'}: ")
    leader, follower = pty.openpty()
    tty = run_cli(*args, "--bag", tmp_path / "tty", stderr=follower)
    os.close(follower)
    text = os.read(leader, 1 << 16).decode()
    os.close(leader)
    assert tty.returncode == 0 and "fly: [" in text and "100 %" in text, text


def test_a_flight_past_flutter_stops_at_the_amplitude_limit(tmp_path):
    config = tmp_path / "fast.yaml"
    config.write_text(DEFAULT.read_text().replace("speed_m_s: 100.0", "speed_m_s: 150.0"))
    sched = schedule_file(tmp_path / "s.yaml", rows=[("blast", 0.05, 0.05, 15.0, 1.0)])
    done = run_cli(config, "--schedule", sched, "--duration", 30, "--bag", tmp_path / "b")
    assert done.returncode == 1 and "stopped early: amplitude limit" in done.stderr, done.stderr
    setup = load_setup(str(config), str(sched))
    ref = reference(setup, 30.0, "fly-")
    got = bag_topics(tmp_path / "b")
    assert got[topics.PHASE] == ref[topics.PHASE] and len(ref[topics.PHASE]) < 30_001


def test_monitor_judges_the_flight_and_reports_like_the_node(tmp_path):
    from aeroelastic_msgs.msg import FlutterEstimate
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from aeroelastic_ros.bag.reader import Bag
    from aeroelastic_ros.flight_report import least_damped

    sched = schedule_file(tmp_path / "s.yaml", rows=[("blast", 0.5, 0.02, 15.0, 1.0)])
    done = run_cli(DEFAULT, "--schedule", sched, "--duration", 3, "--bag", tmp_path / "b",
                   "--monitor")  # fmt: skip
    assert done.returncode == 0, done.stderr
    est, statuses = [], []
    for m in Bag(str(tmp_path / "b")).messages(["/wing/flutter_estimate", "/diagnostics"]):
        if m.channel.topic == "/diagnostics":
            statuses += deserialize_message(m.data, DiagnosticArray).status
        else:
            est.append(deserialize_message(m.data, FlutterEstimate))
    wing = load_wing(str(DEFAULT))
    zeta, omega = least_damped(wing, wing.V)  # the eigenvalue of A: an independent route
    assert len(est) >= 5 and abs(np.median([e.frequency for e in est]) / omega - 1) < 0.05
    names = {s.name for s in statuses}
    assert names == {"flutter_monitor: phase space", "flutter_monitor: sweep"}
    verdicts = [s.message.split(":")[0].split(",")[0] for s in statuses
                if s.name.endswith("phase space")]  # fmt: skip
    assert STABLE in verdicts and verdicts[-1] == QUIET  # the decay, then rest
    assert {s.level for s in statuses} == {b"\x00"}  # OK throughout


def test_ctrl_c_finishes_the_bag_so_far(flight, tmp_path):
    from aeroelastic_ros.bag.reader import Bag

    cmd = [str(BIN / "aeroelastic-ros"), "fly", str(DEFAULT), "--schedule", str(flight["schedule"]),
           "--duration", "600", "--bag", str(tmp_path / "b")]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    mcap = tmp_path / "b" / "b_0.mcap"
    while not (mcap.exists() and mcap.stat().st_size > 200_000) and time.monotonic() < deadline:
        time.sleep(0.02)  # until the first chunks are written: it is flying
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err, err
    bag = Bag(str(tmp_path / "b"))
    n = bag.message_counts()["/wing/phase"]
    assert not bag.note() and 0 < n < 600_001 and (tmp_path / "b" / "metadata.yaml").exists()
    assert [len(list(bag.messages([t]))) for t in ("/wing/phase",)] == [n]


def test_bulk_writer_writes_the_bag_that_bagwriter_writes(tmp_path):
    """The same messages through BulkWriter (numpy-formed records, small chunks) and through the
    recorder's BagWriter (mcap's Writer, one message at a time): the same messages with their
    times, sequence numbers and bytes, the same channels and metadata.yaml (names aside)."""
    from mcap.reader import make_reader

    from aeroelastic_ros.bag.bulk import BulkWriter
    from aeroelastic_ros.bag.writer import BagWriter
    from aeroelastic_ros.offline import TYPES

    cdr, n = TelemetryCDR(), 5000
    stamps = np.arange(n, dtype=np.int64) * 1_000_000
    v = np.random.default_rng(5).normal(size=(n, 9))
    rows = cdr.rows(stamps, v)
    names = [*topics.TELEMETRY, topics.EVENTS]
    bulk, ref = (
        BulkWriter(str(tmp_path / "bulk"), chunk_size=100_000),
        BagWriter(str(tmp_path / "ref")),
    )
    ch = [bulk.add_channel("/" + t, TYPES[t], []) for t in names]
    cr = [ref.add_channel("/" + t, TYPES[t], []) for t in names]
    event = cdr_string('{"x": 1}')

    def fill(views, a, b):
        for view, r in zip(views, rows, strict=True):
            view[:] = r[a:b]

    bulk.add_rows(ch[:4], stamps[:3000], cdr.dtypes, lambda views: fill(views, 0, 3000))
    bulk.add(ch[4], 2_999_000_000, event)
    bulk.add_rows(ch[:4], stamps[3000:], cdr.dtypes, lambda views: fill(views, 3000, n))
    bulk.close()
    for i in range(n):
        for j in range(4):
            ref.write(cr[j], rows[j][i].tobytes(), int(stamps[i]), int(stamps[i]))
        if i == 2999:
            ref.write(cr[4], event, 2_999_000_000, 2_999_000_000)
    assert ref.close()

    def content(name):
        with open(tmp_path / name / f"{name}_0.mcap", "rb") as f:
            r = make_reader(f, validate_crcs=True)
            s = r.get_summary()
            msgs = sorted((ch.topic, m.log_time, m.publish_time, m.sequence, m.data)
                          for _, ch, m in r.iter_messages())  # fmt: skip
            chans = sorted(
                (c.topic, s.schemas[c.schema_id].name, s.schemas[c.schema_id].data,
                 tuple(sorted(c.metadata.items())))
                for c in s.channels.values()
            )  # fmt: skip
            return msgs, chans, s.statistics.message_count, len(s.chunk_indexes)

    (mb, cb, nb, kb), (mr, cr_, nr, kr) = content("bulk"), content("ref")
    assert mb == mr and cb == cr_ and nb == nr == 4 * n + 1 and kb > kr
    meta = [
        (tmp_path / b / "metadata.yaml").read_text().replace(f"{b}_0", "X") for b in ("bulk", "ref")
    ]
    assert meta[0] == meta[1]
