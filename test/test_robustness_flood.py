"""Events under a flood (issue 13, item 3; item 9's byte limit; item 2 for events): the installed
simulator, and the flutter monitor beside it, over real DDS.

* 12 000 malformed events from one publisher, interleaved with valid events from a second
  publisher (another id prefix) at 10/s, half the rate limit: every valid event is accepted, every
  malformed one is counted on ``/diagnostics`` (answered within its own budget, or not).
* The same against a flood harder than the simulator can take (three processes sending large
  malformed documents as fast as they can): still every valid event accepted, and every message
  sent either judged, counted as malformed, dropped by the intake's own buffer (counted) or
  counted as lost by DDS: ``events_received + events_lost`` equals what was sent.
* A flood of *valid* events from one sender cannot starve another sender's.

Before the change (issue 13's attack) 337 k of 349 k flooded events got no verdict and no count;
the DDS message-lost status counted none of what the simulator's depth-limited queue dropped.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from helpers import wait_for
from std_msgs.msg import String
from test_robustness_support import CONFIG, Probe, Proc, ros_args

from aeroelastic_ros.nodes import qos

SCHEMA = "aeroelastic_ros/event@1"
N_MALFORMED = 12_000
HARD = (4, 10_000)  # processes, malformed documents each (4 KB arrays of floats: slow to parse)
N_VALID_FLOOD = 10_000
STEADY_PER_S = 10.0  # half the simulator's max_events_per_s (20)
GARBAGE = [b"{not json", b"[1, 2, 3]", b"", b'{"schema": "x@1", "id": "g-1", "kind": "blast"}',
           b'{"schema": "aeroelastic_ros/event@1", "id": "g 2"}', b"\xff\xfe caf\xe9",
           b"[" * 2000 + b"]" * 2000, b'"' + b"\xf0\x9f\x98\x80" * 3000 + b'"']  # fmt: skip
ATTACKS = [
    (f"{N_MALFORMED} malformed events ({len(GARBAGE)} kinds, not UTF-8 among them) from one "
     "publisher, valid ones from another at 10/s", N_MALFORMED,
     "malformed events took the rate-limit tokens first: 20 garbage messages a second locked "
     "out every valid event (by the code)",
     "every valid event accepted; every malformed one counted (events_malformed), 20/s answered"),
    (f"a flood harder than the simulator takes: {HARD[0]} processes × {HARD[1]} 4 KB malformed "
     "documents, valid events beside them at 10/s", HARD[0] * HARD[1],
     "of 349,330 sent, 337 k got no verdict and no count; events_lost (DDS message-lost) "
     "counted none of the depth-limited queue's drops (measured: 16,569 of 40,169 unaccounted)",
     "every valid event accepted; received + lost = sent (the intake's own buffer drops from "
     "the longest sender queue and counts it: events_dropped)"),
    (f"{N_VALID_FLOOD} valid events from one sender, another sender at 10/s", N_VALID_FLOOD,
     "each refusal answered: the feedback flood pushed the other sender's verdicts out of the "
     "feedback writer's history; delayed events arrived bunched and were rate-limited",
     "the other sender's events all accepted; the flood rate-limited by send time, its "
     "refusals answered up to the rate and counted beyond"),
    ("one event of 3,900 four-byte characters (16 KB, under 4096 characters)", 1,
     "accepted: the limit counted characters", "refused: 'event is N bytes, larger than 4096'"),
]  # fmt: skip


@pytest.fixture(scope="module", autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def cdr_string(data: bytes) -> bytes:
    """A serialized std_msgs/String holding any bytes (rclpy would refuse non-UTF-8 text)."""
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data) + 1) + data + b"\x00"


def blast(eid: str, t_start: float, **extra) -> str:
    return json.dumps({"schema": SCHEMA, "id": eid, "kind": "blast", "amplitude": 1e-6,
                       "tau_p": 1.0, "t_start": t_start, **extra})  # fmt: skip


class Sim:
    """The simulator (with the monitor beside it) and a probe with two event publishers."""

    def __init__(self, tmp, env, monitor: bool):
        cfg = CONFIG / "paper_section.yaml"
        self.sim = Proc("simulator", ros_args(cfg, "max_event_lead_s:=1000000.0"), env, tmp)
        self.mon = Proc("flutter_monitor", ros_args(cfg), env, tmp) if monitor else None
        self.readers = 2 if monitor else 1
        self.pr = Probe("flood_probe")
        self.pr.subscribe("/wing/event_feedback", String, qos.EVENTS)
        self.pr.subscribe("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS_IN)
        self.pubs = [self.pr.node.create_publisher(String, qos.EVENTS_TOPIC, qos.EVENTS)
                     for _ in range(2)]  # fmt: skip
        wait_for(lambda: self.status().get("state") == "running", 90, "the simulator running")
        wait_for(lambda: all(p.get_subscription_count() >= self.readers for p in self.pubs), 30,
                 "matched")  # fmt: skip

    def status(self, name: str = "simulator: integration") -> dict:
        st = self.pr.statuses(name)
        return {kv.key: kv.value for kv in st[-1].values} if st else {}

    def counts(self) -> dict[str, int]:
        return {k: int(v) for k, v in self.status().items() if k.startswith("events_")}

    def settled(self, sent: int, timeout: float = 120.0) -> dict[str, int]:
        """The counts once every message sent is received or counted lost, none buffered."""

        def done():
            c = self.counts()
            ok = c and c["events_received"] + c["events_lost"] >= sent and not c["events_buffered"]
            return c if ok else None

        try:
            return wait_for(done, timeout, f"{sent} events received or counted lost")
        except AssertionError as e:
            raise AssertionError(f"{e}: {self.counts()}") from None

    def steady(self, prefix: str, stop: threading.Event, out: list) -> None:
        """Valid events from the second publisher at STEADY_PER_S until ``stop``."""
        while not stop.is_set():
            eid = f"{prefix}-{len(out):05d}"
            self.pubs[1].publish(String(data=blast(eid, 1e5 + len(out))))
            out.append(eid)
            time.sleep(1.0 / STEADY_PER_S)

    def verdicts(self, ids: list[str], timeout: float = 30.0) -> dict:
        want = set(ids)

        def got():
            fb = {f["id"]: f for f in self.pr.feedback() if f["id"] in want}
            return fb if len(fb) == len(want) else None

        try:
            return wait_for(got, timeout, "a verdict for every valid event")
        except AssertionError:
            have = {f["id"] for f in self.pr.feedback()}
            raise AssertionError(f"no verdict for {sorted(want - have)[:10]}") from None

    def close(self) -> None:
        self.pr.close()
        for p in (self.sim, self.mon) if self.mon else (self.sim,):
            rc = p.stop()
            assert rc == 0 and "Traceback" not in p.err, (p.name, rc, p.err[-2000:])


def _sim(tmp_path, monitor: bool):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    s = Sim(tmp_path, env, monitor)
    try:
        yield s
    finally:
        s.close()


@pytest.fixture
def sim(tmp_path):
    """The simulator and the flutter monitor beside it."""
    yield from _sim(tmp_path, True)


@pytest.fixture
def sim_alone(tmp_path):
    """The simulator alone: the monitor takes each event in a callback of its own, which would
    slow the flooders down more than the simulator."""
    yield from _sim(tmp_path, False)


def with_steady(sim: Sim, prefix: str, flood) -> tuple[list, dict]:
    """Run ``flood()`` while the second publisher sends valid events; (their ids, verdicts)."""
    ids, stop = [], threading.Event()
    t = threading.Thread(target=sim.steady, args=(prefix, stop, ids))
    t.start()
    try:
        time.sleep(0.5)
        flood()
        time.sleep(0.5)
    finally:
        stop.set()
        t.join()
    return ids, sim.verdicts(ids)


def check_steady(ids: list, fb: dict, counts: dict) -> None:
    assert len(ids) >= 10, ids
    refused = {i: fb[i]["reason"] for i in ids if not fb[i]["accepted"]}
    assert not refused, refused
    assert counts["events_accepted"] >= len(ids)


def test_malformed_flood_counts_every_one_and_lets_every_valid_event_through(sim):
    def flood():
        for i in range(N_MALFORMED):
            sim.pubs[0].publish(cdr_string(GARBAGE[i % len(GARBAGE)]))

    ids, fb = with_steady(sim, "steady", flood)
    c = sim.settled(N_MALFORMED + len(ids))
    print(f"malformed flood: {len(ids)} valid, counts {c}")
    check_steady(ids, fb, c)
    assert c["events_received"] + c["events_lost"] == N_MALFORMED + len(ids), c
    assert c["events_malformed"] + c["events_dropped"] + c["events_lost"] == N_MALFORMED, c
    answered = c["events_malformed"] - c["events_malformed_unanswered"]
    assert 0 < answered < N_MALFORMED // 10 and c["events_rate_limited"] == 0, c
    reasons = [f["reason"] for f in sim.pr.feedback() if not f["accepted"]]
    assert any(r.startswith("not UTF-8") for r in reasons), reasons[:10]  # item 2: events
    assert sim.mon.poll() is None and sim.status("flutter_monitor: phase space"), sim.mon.err


FLOODER = """
import json, os, sys, time
import rclpy
from std_msgs.msg import String
from aeroelastic_ros.nodes import qos
n, go = int(sys.argv[1]), sys.argv[2]
rclpy.init()
node = rclpy.create_node(f"flooder_{os.getpid()}")
pub = node.create_publisher(String, qos.EVENTS_TOPIC, qos.EVENTS)
while pub.get_subscription_count() < 1:
    time.sleep(0.02)
open(go + ".ready", "w").close()
while not os.path.exists(go):
    time.sleep(0.005)
msg = String(data="[" + ",".join(["1.5e3"] * 680) + "]")
for _ in range(n):
    pub.publish(msg)
time.sleep(2.0)  # the reliable writer's last samples are acknowledged before it goes
"""


def test_a_flood_beyond_what_the_simulator_takes_is_counted_and_starves_no_one(sim_alone, tmp_path):
    sim = sim_alone
    go = tmp_path / "go"
    env = dict(os.environ, PYTHONUNBUFFERED="1")

    def flood():
        procs = [subprocess.Popen([sys.executable, "-c", FLOODER, str(HARD[1]), f"{go}{k}"],
                                  env=env) for k in range(HARD[0])]  # fmt: skip
        wait_for(lambda: all(os.path.exists(f"{go}{k}.ready") for k in range(HARD[0])), 90,
                 "the flooders matched")  # fmt: skip
        for k in range(HARD[0]):
            open(f"{go}{k}", "w").close()
        for p in procs:
            assert p.wait(timeout=300) == 0

    ids, fb = with_steady(sim, "steady", flood)
    sent = HARD[0] * HARD[1] + len(ids)
    c = sim.settled(sent)
    print(f"hard flood: {sent} sent, counts {c}")
    assert c["events_dropped"] > 0, c  # it was harder than the simulator takes
    check_steady(ids, fb, c)
    assert c["events_received"] + c["events_lost"] == sent, c  # nothing vanished uncounted
    assert c["events_malformed"] + c["events_dropped"] + c["events_lost"] == sent - len(ids), c


def test_a_valid_flood_from_one_sender_cannot_starve_another(sim):
    def flood():
        for i in range(N_VALID_FLOOD):
            sim.pubs[0].publish(String(data=blast(f"flooder-{i}", 2e5 + i)))

    t0 = time.monotonic()
    ids, fb = with_steady(sim, "steady", flood)
    span = time.monotonic() - t0
    c = sim.settled(N_VALID_FLOOD + len(ids))
    print(f"valid flood over {span:.1f} s: counts {c}")
    check_steady(ids, fb, c)
    flooder = c["events_accepted"] - len(ids)
    assert 0 < flooder <= 20 * span + 20, c  # its rate by send time: 20/s and a burst of 20
    limited = c["events_rate_limited"] + c["events_dropped"] + c["events_lost"]
    assert limited == N_VALID_FLOOD - flooder, c
    answered = c["events_rate_limited"] - c["events_rate_limited_unanswered"]
    assert answered <= 20 * span + 100, c  # refusals answered up to the rate, then counted


def test_an_event_over_4096_bytes_of_four_byte_characters_is_refused(sim):
    text = json.dumps(
        {"schema": SCHEMA, "id": "wide-1", "note": "\U0001f600" * 3900}, ensure_ascii=False
    )
    assert len(text) < 4096 < len(text.encode())
    sim.pubs[1].publish(String(data=text))
    (f,) = wait_for(lambda: [f for f in sim.pr.feedback() if f["id"] is None], 20, "the verdict")
    assert f["accepted"] is False and "larger than 4096" in f["reason"], f
