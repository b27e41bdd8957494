"""``bench/run --smoke``: every benchmark group runs end to end and writes its JSON.

Checks the plumbing (real nodes over DDS in private domains, bags read back, ratios computed),
never the numbers: no timing threshold is asserted.
"""

from __future__ import annotations

import json
import math
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULT = os.path.join(ROOT, "bench", "results", "smoke.json")


def test_smoke_run_writes_every_group():
    if os.path.exists(RESULT):
        os.remove(RESULT)
    only = "integrator,flutter,map,startup,nodes,offline"
    cmd = [os.path.join(ROOT, "bench", "run"), "--smoke", "--only", only]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=560)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    with open(RESULT) as f:
        res = json.load(f)
    assert res["smoke"] is True
    groups = {"integrator", "flutter", "map", "startup", "nodes", "offline"}
    assert groups | {"machine", "table", "wall_s"} <= set(res)
    m = res["map"]
    assert m["points"] == 7 and m["continued"] + m["full"] == 7 and m["pk_continued"] >= 1
    assert m["max_rel_diff_vs_separate"] < 1e-8  # the map's points are the separate solves'
    assert [sw["kinds"] for sw in m["switches"]] == [["divergence", "flutter"]]
    for k in ("separate_over_map", "cli_over_map", "pk_separate_over_pk_map"):
        assert isinstance(m[k], float) and math.isfinite(m[k]) and m[k] > 0, k
    st = res["startup"]
    assert st["after_cpu_s"] > 0 and st["floor_wall_s"] > 0
    if st["before_commit"]:  # a git checkout: the tree before issue 12 ran too
        assert math.isfinite(st["cpu_after_over_before"])
    for row in ("| map, goland", "| map by p-k", "| start-up, "):
        assert row in res["table"] and row in p.stdout, row
    nodes = res["nodes"]
    keys = {"simulator", "timer", "faster", "recorder", "bare", "memory", "writers", "ratios"}
    assert keys <= set(nodes)
    ratios = nodes["ratios"]
    assert set(ratios) == {
        "jitter_p99_vs_timer",
        "cpu_vs_timer",
        "latency_p50_vs_echo",
        "rate_factor_vs_bare_pair",
        "recorder_vs_bare_subscriber",
        "recorder_vs_mcap_raw",
        "bag_vs_payload",
        "rss_end_over_start_worst",
    }
    assert all(isinstance(v, float) and math.isfinite(v) for v in ratios.values()), ratios

    sim = nodes["simulator"]
    assert sim["samples"] > 0 and sim["received"]["/wing/aero_load"] > 0
    assert isinstance(sim["missed"], int) and sim["missed"] >= 0
    assert sim["latency"]["events"] + sim["latency"]["failures"] == 3
    assert 0 < sim["cpu_percent"] < 200  # one process on a 2-core machine
    run = nodes["faster"]["runs"][0]
    assert (
        run["received"] > 0 and 0 < run["bag_bytes_per_sim_min"] < run["payload_bytes_per_sim_min"]
    )  # zstd compresses the telemetry
    mem = nodes["memory"]["nodes"]
    assert {"simulator", "recorder", "bare rclpy node"} <= set(mem)
    assert all(v["start_mb"] > 0 and v["end_mb"] > 0 for v in mem.values())

    rows = nodes["table"]
    assert len(rows) == 6 and all(r.startswith("| ") and r.count(" | ") == 3 for r in rows)
    assert all(r in res["table"] and r in p.stdout for r in rows)

    off = res["offline"]
    for f in (off["flight"], off["sharp"]):
        assert f["sim_s"] == 20.0 and f["messages"] > 4 * 20_000 and f["bag_bytes"] > 0
    assert off["flight"]["events"]["accepted"] == 2 and off["live"]["runs"]
    assert math.isfinite(off["ratio_vs_live"]) or off["live"]["best"] == 0
    (row,) = off["table"]
    assert row.count(" | ") == 3 and row in res["table"] and row in p.stdout
