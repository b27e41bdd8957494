"""Where the rerun bridge's memory goes: its logging path without ROS, faster than real time.

The soak finds the bridge's RSS growing ~8-14 MiB per minute at 1 kHz (docs/robustness.md). This
feeds the bridge's own :class:`~aeroelastic_ros.viz.collector.Collector` synthetic 1 kHz joint
states and phase points, flushed every 50 ms of sim time as the node does, and prints the RSS
per simulated minute for one variant:

- ``save``: into a rerun ``save`` stream, as the bridge in mode save;
- ``disabled``: the same calls into a disabled recording (rerun converts and keeps nothing);
- ``series``: save, time series only (no phase line); ``phase``: save, phase line only;
- ``minimal``: no Collector: five 1 kHz scalar series straight through ``rr.send_columns``.

    python -m bench.bridge_memory save --minutes 4 [--realtime]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import rerun as rr

from aeroelastic_ros.viz import logging as vl
from aeroelastic_ros.viz.blueprint import make_blueprint
from aeroelastic_ros.viz.collector import Collector

from .nodes import rss_mb

VARIANTS = ("save", "disabled", "series", "phase", "minimal")
DT, FLUSH = 1e-3, 50  # 1 kHz; a flush every 50 samples (the bridge's flush_period_s)


def _messages(k0: int):
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState

    for k in range(k0, k0 + FLUSH):
        t = k * DT
        js, ps = JointState(), PointStamped()
        for m in (js, ps):
            m.header.stamp.sec, m.header.stamp.nanosec = int(t), round((t - int(t)) * 1e9)
        s, c = np.sin(60 * t), np.cos(60 * t)
        js.name = ["plunge", "pitch"]
        js.position, js.velocity, js.effort = [0.01 * s, 0.02 * s], [0.6 * c, 1.2 * c], [1.0, 0.1]
        ps.point.x, ps.point.y, ps.point.z = 0.01 * s, 0.6 * c, 1.0 + 0.1 * s
        yield js, ps


def run(
    variant: str, minutes: int, rrd: Path, realtime: bool = False
) -> list[tuple[int, float, float]]:
    """[(sim minute, RSS MiB, Python heap MiB)]; ``realtime`` paces sim time to wall time."""
    rec = rr.RecordingStream("aeroelastic_ros", default_enabled=variant != "disabled")
    if variant != "disabled":
        rec.save(str(rrd), default_blueprint=make_blueprint(window_s=30.0, phase_window_s=0.0))
    if variant == "series":
        vl.log_phase_trajectory = lambda *a, **k: 0
    if variant == "phase":
        vl.log_series = lambda *a, **k: 0
    collector = Collector(phase_stride=4)
    tracemalloc.start()
    rows, k, start = [], 0, time.monotonic()
    for minute in range(minutes + 1):
        rows.append((minute, rss_mb(os.getpid()), tracemalloc.get_traced_memory()[0] / 2**20))
        print(f"{minute:3d} sim min  RSS {rows[-1][1]:7.1f} MiB  Python heap "
              f"{rows[-1][2]:5.2f} MiB", flush=True)  # fmt: skip
        if minute == minutes:
            break
        for _ in range(int(60 / (FLUSH * DT))):
            if variant == "minimal":
                t = np.arange(k, k + FLUSH) * DT
                for key in ("xi", "alpha", "N", "lift", "moment"):
                    vl.log_series(rec, key, t, np.sin(60 * t))
            else:
                for js, ps in _messages(k):
                    collector.add("/wing/joint_states", js)
                    collector.add("/wing/phase", ps)
                collector.flush(rec)
            k += FLUSH
            if realtime:
                time.sleep(max(0.0, start + k * DT - time.monotonic()))
    rec.flush()
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("variant", choices=VARIANTS)
    p.add_argument("--minutes", type=int, default=4, help="simulated minutes (default 4)")
    p.add_argument("--realtime", action="store_true", help="pace sim time to wall time")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "bridge_memory.rrd"
        t0 = time.perf_counter()
        rows = run(a.variant, a.minutes, rrd, a.realtime)
        size = rrd.stat().st_size / 2**20 if rrd.exists() else 0.0
    m = np.array(rows)
    slope = np.polyfit(m[1:, 0], m[1:, 1], 1)[0] if len(m) > 2 else float("nan")
    wall = time.perf_counter() - t0
    print(f"{a.variant}: RSS slope {slope:.1f} MiB per sim minute after the first; .rrd "
          f"{size / a.minutes:.1f} MiB per sim minute; {wall:.0f} s wall")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
