"""Soak benchmark: the five nodes at 1 kHz for N minutes, zero lost messages and flat memory.

    python -m bench.soak --minutes 10 [--out bench/results/soak.json]

Runs simulator (config/default.yaml, dt 1 ms, rate 1, a 0.02 blast every 5 s from the injector),
pulse_injector, flutter_monitor, recorder and rerun_bridge (save mode) as their installed
executables on loopback, in a private ROS domain (``--domain``, default 232: clear of the
tests' 1-101 and of bench/nodes.py's 215-231, with its RTPS ports above Linux's ephemeral
range, which 214 still reaches). Measures:

* lost messages: the recorder's bag must hold every sample of the four telemetry topics
  (stamps on the k*dt grid without a gap from first to last), and a reliable probe subscriber
  in this process must see every /wing/phase sample;
* memory: VmRSS of each node from /proc every 10 s; after a 30 s warm-up, the first, last and
  largest sample and the slope of a line fitted to the second half (MiB per minute);
* the simulator's own counters (late ticks caught up, resyncs) from /diagnostics.

Not a test: no assertion on timing; it prints a table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
NODES = ("flutter_monitor", "recorder", "rerun_bridge", "pulse_injector", "simulator")
WORKER = "flutter_monitor worker"  # its sweep worker and multiprocessing's resource tracker
WARMUP_S = 30.0  # RSS figures start after this (imports, DDS discovery, first buffers)
TELEMETRY = ("/wing/joint_states", "/wing/phase", "/wing/load_factor", "/wing/aero_load")


def rss_mib(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def gaps(stamps_ns: np.ndarray, dt_ns: int) -> dict:
    s = np.sort(stamps_ns)
    d = np.diff(s)
    expected = int((s[-1] - s[0]) // dt_ns) + 1 if len(s) else 0
    return {
        "received": int(len(s)),
        "expected_first_to_last": expected,
        "lost": int(expected - len(np.unique(s))),
        "duplicates": int(len(s) - len(np.unique(s))),
        "off_grid": int(np.count_nonzero(d % dt_ns)) if len(d) else 0,
    }


class Probe:
    """Reliable /wing/phase subscriber and /diagnostics listener in this process."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.experimental import EventsExecutor

        from aeroelastic_ros.nodes import qos

        rclpy.init()
        self.node = rclpy.create_node("soak_probe")
        self.stamps: list[int] = []
        self.sim_status: dict = {}
        self.bridge_times: list[float] = []  # arrival of each rerun_bridge diagnostics message
        self.bridge_status: dict = {}
        self.node.create_subscription(PointStamped, "/wing/phase", self._phase, qos.TELEMETRY)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diag, qos.DIAGNOSTICS)
        self.ex = EventsExecutor()
        self.ex.add_node(self.node)
        self.halt = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.halt.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def _phase(self, m):
        self.stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)

    def _diag(self, m):
        bridge = False
        for s in m.status:
            if s.name == "simulator: integration":
                self.sim_status = {kv.key: kv.value for kv in s.values}
            elif s.name.startswith("rerun_bridge:"):
                bridge = True
                self.bridge_status[s.name] = {kv.key: kv.value for kv in s.values}
        if bridge:
            self.bridge_times.append(time.monotonic())

    def close(self):
        import rclpy

        self.halt.set()
        self.thread.join(timeout=5)
        self.ex.shutdown(timeout_sec=2)
        self.node.destroy_node()
        rclpy.try_shutdown()


def descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            for tid in os.listdir(f"/proc/{p}/task"):
                kids = [int(k) for k in Path(f"/proc/{p}/task/{tid}/children").read_text().split()]
                out += kids
                todo += kids
        except OSError:
            pass
    return out


def rss_all(procs: dict) -> dict:
    """{node: RSS MiB}, and the monitor's worker processes summed."""
    out = {n: rss_mib(p.pid) for n, p in procs.items()}
    kids = [r for r in map(rss_mib, descendants(procs["flutter_monitor"].pid)) if r is not None]
    out[WORKER] = sum(kids) if kids else None
    return out


def run(minutes: float, domain: int, workdir: Path) -> dict:
    from aeroelastic_ros.bag.reader import Bag
    from aeroelastic_ros.core.telemetry import read_stamp
    from aeroelastic_ros.launcher import start_nodes

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(workdir / "ros_log"), PYTHONUNBUFFERED="1",
               AMENT_PREFIX_PATH=os.environ.get("AMENT_PREFIX_PATH", sys.prefix))  # fmt: skip
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    cfg = ROOT / "config" / "default.yaml"
    bag, rrd = workdir / "soak", workdir / "soak.rrd"
    node_args = {  # as flight_test.main gives them, and a blast every 5 s
        "pulse_injector": ["period_s:=5.0", "periodic_amplitude:=0.02"],
        "recorder": [f"output:={bag}"],
        "rerun_bridge": ["mode:=save", f"rrd_path:={rrd}"],
    }
    node_args = {n: [x for a in v for x in ("-p", f"{n}:{a}")] for n, v in node_args.items()}
    probe = Probe()
    log = open(workdir / "launch.log", "w")
    launch = start_nodes(cfg, NODES, extra_args=node_args, env=env, output=log)
    procs = launch.procs
    try:
        if launch.skipped or not launch.alive():
            raise RuntimeError(f"not every node started: {launch.skipped or launch.returncodes()}")
        t_start = time.monotonic()
        end = t_start + 60.0 * minutes
        samples = []  # (t since start s, {node: rss MiB})
        while time.monotonic() < end:
            samples.append((time.monotonic() - t_start, rss_all(procs)))
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                raise RuntimeError(f"node(s) exited during the soak: {dead}")
            time.sleep(min(10.0, max(0.0, end - time.monotonic())))
        samples.append((time.monotonic() - t_start, rss_all(procs)))
        sim_status = dict(probe.sim_status)
        t_end = time.monotonic()
        time.sleep(1.0)
    finally:
        launch.stop()
        codes = launch.returncodes()
        log.close()
        probe.close()
    stamps = {t: [] for t in TELEMETRY}
    for m in Bag(str(bag)).messages(TELEMETRY):
        stamps[m.channel.topic].append(read_stamp(m.data))
    dt_ns = 1_000_000
    memory = {}
    warm = [s for s in samples if s[0] >= WARMUP_S] or samples
    t = np.array([s[0] for s in warm])
    for n in (*NODES, WORKER):
        v = np.array([s[1][n] for s in warm], dtype=float)
        half = t >= t[-1] / 2
        slope = float(np.polyfit(t[half] / 60.0, v[half], 1)[0]) if half.sum() >= 2 else None
        memory[n] = {
            "first_mib": round(float(v[0]), 1),
            "last_mib": round(float(v[-1]), 1),
            "max_mib": round(float(v.max()), 1),
            "slope_second_half_mib_per_min": None if slope is None else round(slope, 3),
        }
    return {
        "minutes": minutes,
        "rss_samples": len(samples),
        "exit_codes": codes,
        "bag": {t: gaps(np.array(s, dtype=np.int64), dt_ns) for t, s in stamps.items()},
        "probe_phase": gaps(np.array(probe.stamps, dtype=np.int64), dt_ns),
        "simulator": {
            k: sim_status.get(k)
            for k in ("samples", "late_ticks_caught_up", "resyncs", "events_applied", "state")
        },  # fmt: skip
        "memory": memory,
        "bridge_diagnostics": _bridge_diagnostics(probe, t_start, t_end),
        "bag_bytes": sum(f.stat().st_size for f in bag.glob("*.mcap")),
    }


def _bridge_diagnostics(probe, t_start: float, t_end: float) -> dict:
    """How often rerun_bridge's /diagnostics came, and whether they came to the end."""
    t = np.array([x for x in probe.bridge_times if t_start <= x <= t_end])
    gap = float(np.diff(t).max()) if t.size > 1 else None
    return {
        "messages": int(t.size),
        "max_gap_s": None if gap is None else round(gap, 3),
        "last_before_end_s": None if not t.size else round(float(t_end - t[-1]), 3),
        "last": probe.bridge_status,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.soak", description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--domain", type=int, default=232)
    ap.add_argument("--out", default=None, help="write the result JSON here")
    ap.add_argument("--keep", action="store_true", help="keep the work folder (bag, logs)")
    a = ap.parse_args(argv)
    if not (0 < a.minutes <= 24 * 60) or not (0 <= a.domain <= 232):
        ap.error("--minutes in (0, 1440], --domain in [0, 232]")
    work = Path(tempfile.mkdtemp(prefix="soak-"))
    res = run(a.minutes, a.domain, work)
    res["workdir"] = str(work) if a.keep else None
    print(f"soak {a.minutes:g} min, exit codes {res['exit_codes']}")
    print(f"{'topic (bag)':24} {'received':>9} {'lost':>5} {'dup':>4} {'off-grid':>8}")
    for t, g in [*res["bag"].items(), ("/wing/phase (probe)", res["probe_phase"])]:
        print(f"{t:24} {g['received']:9d} {g['lost']:5d} {g['duplicates']:4d} {g['off_grid']:8d}")
    print(f"{'node':22} {'RSS first':>9} {'last':>7} {'max':>7} {'slope 2nd half':>15} MiB(/min)")
    for n, m in res["memory"].items():
        print(f"{n:22} {m['first_mib']:9.1f} {m['last_mib']:7.1f} {m['max_mib']:7.1f} "
              f"{m['slope_second_half_mib_per_min']!s:>15}")  # fmt: skip
    print(f"simulator: {res['simulator']}; bag {res['bag_bytes'] / 1e6:.1f} MB")
    b = res["bridge_diagnostics"]
    print(
        f"rerun_bridge /diagnostics: {b['messages']} messages, largest gap {b['max_gap_s']} s, "
        f"the last {b['last_before_end_s']} s before the end; {b['last']}"
    )
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    if not a.keep:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    lost = sum(g["lost"] for g in res["bag"].values()) + res["probe_phase"]["lost"]
    return 0 if lost == 0 and all(c == 0 for c in res["exit_codes"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
