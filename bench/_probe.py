"""Helper processes of the node benchmarks: ``python -m bench._probe MODE --out FILE ...``.

Modes (each a separate process, so that its cost and its clock are its own):
* ``listen``: raw subscriptions to telemetry topics; for every message the receive time
  (CLOCK_MONOTONIC, shared by all processes on the host) and the header stamp; plus the last
  ``/diagnostics`` values per status name.
* ``timer``: the baseline a user would write instead of the simulator: an rclpy timer at 1 kHz on
  the default executor publishing the four telemetry messages, stamped with tick count · dt.
* ``pub``: the four telemetry messages at a fixed total rate (capacity source), stamps k · 1 ms.
* ``echo``: replies to each ``/bench/ping`` with a JointState on ``/bench/pong`` (latency floor).
* ``latency``: reset, send an event (or a ping), time the first perturbed sample (or the pong).

Every mode writes its result (JSON, arrays as lists) to ``--out`` when it ends (SIGINT/SIGTERM
or its own end), and prints ``ready`` on stdout once its entities exist.
"""

from __future__ import annotations

import argparse
import json
import signal
import struct
import sys
import time

import numpy as np

TELEMETRY = ["/wing/joint_states", "/wing/phase", "/wing/load_factor", "/wing/aero_load"]
DT_NS = 1_000_000
_STAMP = struct.Struct("<iI")  # header.stamp right after the 4-byte CDR encapsulation header


def _types():
    from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
    from sensor_msgs.msg import JointState

    kinds = (JointState, PointStamped, Vector3Stamped, WrenchStamped)
    return dict(zip(TELEMETRY, kinds, strict=True))


def _deep(depth: int):
    from aeroelastic_ros.nodes import qos

    q = qos.profile(depth)
    return q


def _stop_flag():
    stop = []

    def handler(signum, frame):
        stop.append(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def _ready():
    print("ready", flush=True)


def _write(path: str, doc: dict) -> None:
    with open(path + ".tmp", "w") as f:
        json.dump(doc, f, default=lambda a: a.tolist() if hasattr(a, "tolist") else float(a))
    import os

    os.replace(path + ".tmp", path)


def _init():
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def listen(a) -> int:
    rclpy = _init()
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

    from aeroelastic_ros.nodes import qos

    stop = _stop_flag()
    node = rclpy.create_node(f"bench_listen_{a.tag}")
    types = _types()
    topics = a.topics.split(",")
    recv = {t: [] for t in topics}
    stamps = {t: [] for t in topics}
    mono = time.monotonic_ns

    def cb(t):
        r, s = recv[t].append, stamps[t].append

        def on(data):
            r(mono())
            s(data[4:12])

        return on

    for t in topics:
        node.create_subscription(types[t], t, cb(t), _deep(a.depth), raw=True)
    diags: dict = {}

    def on_diag(msg):
        for st in msg.status:
            diags[st.name] = {kv.key: kv.value for kv in st.values} | {"_recv": mono()}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos.DIAGNOSTICS)
    ex = EventsExecutor()
    ex.add_node(node)
    _ready()
    never = Future()  # spin in C++ for 50 ms at a time, not one callback per Python call
    receiving = False
    while not stop:
        if a.spin_once:
            ex.spin_once(timeout_sec=0.05)
        else:
            ex.spin_until_future_complete(never, timeout_sec=0.05)
        if not receiving and all(recv.values()):
            receiving = True
            print("receiving", flush=True)
    out = {"diagnostics": diags, "topics": {}}
    for t in topics:
        b = b"".join(stamps[t])
        st = np.frombuffer(b, dtype=np.dtype([("s", "<i4"), ("n", "<u4")]))
        ns = st["s"].astype(np.int64) * 1_000_000_000 + st["n"].astype(np.int64)
        out["topics"][t] = {"recv": np.array(recv[t], dtype=np.int64), "stamp": ns}
    _write(a.out, out)
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def timer(a) -> int:
    """The baseline publisher: default executor, one timer, new messages in every callback.

    Each sample is stamped with the slot of rcl's timer grid it serves (rcl skips the slots
    it is too late for), so that gaps count missed ticks and receive times give the jitter."""
    rclpy = _init()
    from builtin_interfaces.msg import Time
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import SingleThreadedExecutor

    from aeroelastic_ros.nodes import qos

    stop = _stop_flag()
    node = rclpy.create_node("bench_timer")
    types = _types()
    pubs = [node.create_publisher(types[t], t, qos.TELEMETRY) for t in TELEMETRY]
    JS, PS, VS, WS = (types[t] for t in TELEMETRY)
    k = [0, None]  # ticks, first slot
    period = 1.0 / a.rate
    dt_ns = round(period * 1e9)

    def tick():
        slot = time.monotonic_ns() + tm.time_until_next_call() - dt_ns
        if k[1] is None:
            k[1] = slot
        k[0] += 1
        ns = round((slot - k[1]) / dt_ns) * dt_ns
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        js = JS(name=["plunge", "pitch"], position=[0.0, 0.0], velocity=[0.0, 0.0])
        js.effort = [0.0, 0.0]
        js.header.stamp = stamp
        pubs[0].publish(js)
        ph = PS()
        ph.header.stamp, ph.header.frame_id = stamp, "phase_space"
        pubs[1].publish(ph)
        n = VS()
        n.header.stamp, n.header.frame_id = stamp, "wing_ea"
        n.vector.z = 1.0
        pubs[2].publish(n)
        w = WS()
        w.header.stamp, w.header.frame_id = stamp, "wing_ea"
        pubs[3].publish(w)

    tm = node.create_timer(period, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    _ready()
    t0 = time.monotonic_ns()
    while not stop:
        ex.spin_once(timeout_sec=0.05)
    _write(a.out, {"ticks": k[0], "wall_ns": time.monotonic_ns() - t0})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def pub(a) -> int:
    """Publish ``rate`` messages/s in total over the four telemetry topics for ``duration`` s:
    the simulator's packed CDR bytes published raw (a source as cheap as rclpy allows)."""
    rclpy = _init()
    from aeroelastic_ros.core.telemetry import TelemetryCDR

    stop = _stop_flag()
    node = rclpy.create_node("bench_pub")
    types = _types()
    pubs = [node.create_publisher(types[t], t, _deep(1000)) for t in TELEMETRY]
    pack = TelemetryCDR().pack
    values = (0.1, 0.01, -0.2, 0.03, 0.05, -0.004, 1.2, 150.0, -20.0)
    _ready()
    end = time.monotonic() + 20.0
    while not stop and time.monotonic() < end:
        if all(p.get_subscription_count() >= a.subscribers for p in pubs):
            break
        time.sleep(0.01)
    time.sleep(a.settle)
    samples_per_s = a.rate / len(pubs)
    k, t0 = 0, time.monotonic()
    t_end = t0 + a.duration
    p0, p1, p2, p3 = (p.publish for p in pubs)
    while not stop:
        now = time.monotonic()
        if now >= t_end:
            break
        due = int((now - t0) * samples_per_s)
        if due <= k:
            time.sleep(min(0.0005, (k + 1) / samples_per_s - (now - t0)))
            continue
        for _ in range(due - k):
            k += 1
            b0, b1, b2, b3 = pack(k // 1000, (k % 1000) * DT_NS, *values)
            p0(b0)
            p1(b1)
            p2(b2)
            p3(b3)
    wall = time.monotonic() - t0
    time.sleep(a.linger)  # reliable: let the readers acknowledge the tail
    _write(a.out, {"samples": k, "messages": k * len(pubs), "wall_s": wall})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def echo(a) -> int:
    rclpy = _init()
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from aeroelastic_ros.nodes import qos

    stop = _stop_flag()
    node = rclpy.create_node("bench_echo")
    out = node.create_publisher(JointState, "/bench/pong", qos.TELEMETRY)

    def on_ping(msg):
        js = JointState(name=["plunge", "pitch"], position=[1.0, 0.0])
        out.publish(js)

    node.create_subscription(String, "/bench/ping", on_ping, qos.EVENTS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    _ready()
    while not stop:
        ex.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    _write(a.out, {})
    return 0


def latency(a) -> int:
    """``--target sim``: reset, wait for rest, send a blast now, time the first sample off rest.
    ``--target echo``: time ``/bench/ping`` → ``/bench/pong``."""
    rclpy = _init()
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from aeroelastic_ros.nodes import qos

    stop = _stop_flag()
    node = rclpy.create_node("bench_latency")
    sim = a.target == "sim"
    topic_in = "/wing/joint_states" if sim else "/bench/pong"
    topic_out = "/wing/events" if sim else "/bench/ping"
    got: list = []  # (recv ns, perturbed, stamp ns)

    def on(msg):
        off = any(msg.position) or any(msg.velocity) or any(msg.effort)
        s = msg.header.stamp
        got.append((time.monotonic_ns(), off, s.sec * 1_000_000_000 + s.nanosec))

    node.create_subscription(JointState, topic_in, on, _deep(10_000))
    pub_out = node.create_publisher(String, topic_out, qos.EVENTS)
    reset = node.create_client(Trigger, "/simulator/reset")
    ex = EventsExecutor()
    ex.add_node(node)
    _ready()

    def spin_until(cond, timeout):
        end = time.monotonic() + timeout
        while not stop and time.monotonic() < end:
            if cond():
                return True
            ex.spin_once(timeout_sec=0.002)
        return False

    lat, failures = [], 0
    ok = spin_until(lambda: pub_out.get_subscription_count() > 0, 20.0)
    if sim:
        ok = ok and spin_until(lambda: len(got) > 0 and reset.service_is_ready(), 20.0)
    spin_until(lambda: False, 0.5)
    for i in range(a.n if ok else 0):
        if stop:
            break
        if sim:
            fut = reset.call_async(Trigger.Request())
            if not spin_until(fut.done, 5.0):
                failures += 1
                continue
            mark = len(got)
            # at rest: a few samples after the reset that are exactly zero
            if not spin_until(lambda m=mark: sum(not g[1] for g in got[m:]) >= 20, 5.0):
                failures += 1
                continue
            doc = {
                "schema": "aeroelastic_ros/event@1",
                "id": f"bench-{a.tag}-{i}",
                "kind": "blast",
                "amplitude": 1.0,
                "tau_p": 15.0,
            }
            data = json.dumps(doc)
        else:
            data = str(i)
            spin_until(lambda: False, a.gap)
        mark = len(got)
        t_pub = time.monotonic_ns()
        pub_out.publish(String(data=data))
        if spin_until(lambda m=mark: any(g[1] for g in got[m:]), 2.0):
            first = next(g for g in got[mark:] if g[1])
            lat.append(first[0] - t_pub)
        else:
            failures += 1
    _write(a.out, {"latency_ns": lat, "failures": failures, "ready": ok})
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench._probe")
    p.add_argument("mode", choices=["listen", "timer", "pub", "echo", "latency"])
    p.add_argument("--out", required=True)
    p.add_argument("--tag", default="0")
    p.add_argument("--topics", default=",".join(TELEMETRY))
    p.add_argument("--depth", type=int, default=100_000)
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--duration", type=float, default=3.0)
    p.add_argument("--subscribers", type=int, default=1)
    p.add_argument("--settle", type=float, default=0.5)
    p.add_argument("--linger", type=float, default=1.0)
    p.add_argument("--target", choices=["sim", "echo"], default="sim")
    p.add_argument("--n", type=int, default=20)
    p.add_argument("--gap", type=float, default=0.05)
    p.add_argument("--spin-once", action="store_true", help="listen: spin_once per callback")
    a = p.parse_args(argv)
    return {"listen": listen, "timer": timer, "pub": pub, "echo": echo, "latency": latency}[a.mode](
        a
    )


if __name__ == "__main__":
    sys.exit(main())
