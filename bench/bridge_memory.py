"""Where the rerun bridge's memory goes: its logging path without ROS, faster than real time.

The soak found the bridge's RSS growing ~8-14 MiB per minute at 1 kHz (docs/robustness.md). This
feeds the bridge's own :class:`~aeroelastic_ros.viz.collector.Collector` synthetic 1 kHz joint
states and phase points as the node does (whole batches of arrays, a flush every
``--flush-s`` of sim time, the series decimated to ``--series-hz``: the node's defaults, 0.25 s
and 200/s; ``--flush-s 0.05 --series-hz 0`` is the bridge of the first soaks), and prints the RSS
per simulated minute for one variant:

- ``save``: into a rerun ``save`` stream, as the bridge in mode save; ``save-nofooter``: the same
  with ``write_footer=False`` (rerun keeps a manifest entry per chunk for the RRD footer);
- ``disabled``: the same calls into a disabled recording (rerun converts and keeps nothing);
- ``series``: save, time series only (no phase line); ``phase``: save, phase line only;
- ``minimal``: no Collector: five 1 kHz scalar series straight through ``rr.send_columns``.

    python -m bench.bridge_memory save --minutes 4 [--realtime] [--flush-s S] [--series-hz H]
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

VARIANTS = ("save", "save-nofooter", "disabled", "series", "phase", "minimal")
DT = 1e-3  # 1 kHz


def _batch(collector: Collector, k0: int, n: int) -> None:
    """n samples from k0 on, as the bridge hands them over (RerunBridge._take_joint/_phase)."""
    t = np.arange(k0, k0 + n) * DT
    s, c = np.sin(60 * t), np.cos(60 * t)
    collector.add_joint_arrays(t, 0.02 * s, np.full(n, -1.0), np.full(n, 0.1))
    collector.add_phase_arrays(t, 0.01 * s, 0.6 * c, 1.0 + 0.1 * s)


def run(variant: str, minutes: int, rrd: Path, realtime: bool = False, flush_s: float = 0.25,
        series_hz: float | None = 200.0) -> list[tuple[int, float, float]]:  # fmt: skip
    """[(sim minute, RSS MiB, Python heap MiB)]; ``realtime`` paces sim time to wall time."""
    per_flush = max(1, round(flush_s / DT))
    rec = rr.RecordingStream("aeroelastic_ros", default_enabled=variant != "disabled")
    if variant != "disabled":
        bp = make_blueprint(window_s=30.0, phase_window_s=0.0)
        rec.save(str(rrd), default_blueprint=bp, write_footer=variant != "save-nofooter")
    if variant == "series":
        vl.log_phase_trajectory = lambda *a, **k: 0
    if variant == "phase":
        vl.log_series = lambda *a, **k: 0
    collector = Collector(phase_stride=4, series_hz=series_hz or None)
    tracemalloc.start()
    rows, k, start = [], 0, time.monotonic()
    for minute in range(minutes + 1):
        rows.append((minute, rss_mb(os.getpid()), tracemalloc.get_traced_memory()[0] / 2**20))
        print(f"{minute:3d} sim min  RSS {rows[-1][1]:7.1f} MiB  Python heap "
              f"{rows[-1][2]:5.2f} MiB", flush=True)  # fmt: skip
        if minute == minutes:
            break
        for _ in range(int(60 / (per_flush * DT))):
            if variant == "minimal":
                t = np.arange(k, k + per_flush) * DT
                for key in ("xi", "alpha", "N", "lift", "moment"):
                    vl.log_series(rec, key, t, np.sin(60 * t))
            else:
                _batch(collector, k, per_flush)
                collector.flush(rec)
            k += per_flush
            if realtime:
                time.sleep(max(0.0, start + k * DT - time.monotonic()))
    rec.flush()
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("variant", choices=VARIANTS)
    p.add_argument("--minutes", type=int, default=4, help="simulated minutes (default 4)")
    p.add_argument("--realtime", action="store_true", help="pace sim time to wall time")
    p.add_argument("--flush-s", type=float, default=0.25, help="sim seconds per flush")
    p.add_argument("--series-hz", type=float, default=200.0, help="decimation (0: none)")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "bridge_memory.rrd"
        t0 = time.perf_counter()
        rows = run(a.variant, a.minutes, rrd, a.realtime, a.flush_s, a.series_hz)
        size = rrd.stat().st_size / 2**20 if rrd.exists() else 0.0
    m = np.array(rows)
    slope = np.polyfit(m[1:, 0], m[1:, 1], 1)[0] if len(m) > 2 else float("nan")
    wall = time.perf_counter() - t0
    print(f"{a.variant}: RSS slope {slope:.1f} MiB per sim minute after the first; .rrd "
          f"{size / a.minutes:.1f} MiB per sim minute; {wall:.0f} s wall")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
