"""Benchmark suite: ``bench/run [--smoke] [--name NAME] [--only GROUP,...]``.

Prints one table and writes ``bench/results/<name>.json``. Every figure sits next to the
baseline it is measured against in the same process, on the same machine; the ratios are the
result, the absolute numbers only say which machine this was.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import UTC, datetime

GROUPS = ("integrator", "flutter", "map", "startup", "nodes", "offline")
DEFAULT = ("integrator", "flutter", "map", "startup")  # the model only: no ROS


def _machine() -> dict:
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_avg": os.getloadavg(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def run(smoke: bool, only) -> dict:
    from aeroelastic_ros.model import build
    from aeroelastic_ros.model.config import load_wing

    from . import integrator

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    wings = {
        n: load_wing(os.path.join(root, "config", n + ".yaml")) for n in ("goland", "paper_section")
    }
    out: dict = {"machine": _machine(), "smoke": smoke}
    if "integrator" in only:
        n_steps, rep = (2_000, 2) if smoke else (50_000, 5)
        tau_end = 60.0 if smoke else 600.0
        out["integrator"] = {
            name: {
                "per_step": integrator.per_step(build(w), n_steps, rep),
                "batch": integrator.batch(build(w), tau_end, 0.05, 1 if smoke else 30),
            }
            for name, w in wings.items()
        }
    if "flutter" in only:
        out["flutter"] = {
            n: integrator.flutter_timing(w, 1 if smoke else 3) for n, w in wings.items()
        }
    if "map" in only or "startup" in only:
        from . import maps

        if "map" in only:
            out["map"] = maps.map_timing(root, smoke)
        if "startup" in only:
            out["startup"] = maps.startup(root, smoke)
    if "nodes" in only:
        from . import nodes

        out["nodes"] = nodes.run(smoke)
    if "offline" in only:
        from . import offline

        out["offline"] = offline.run(smoke)
    return out


def table(res: dict) -> str:
    rows = ["| benchmark | figure | baseline | ratio |", "|---|---|---|---|"]
    for name, r in res.get("integrator", {}).items():
        p, b = r["per_step"], r["batch"]
        rows.append(
            f"| per-step, {name} ({p['states']} states) | "
            f"{p['per_step_free_steps_per_s']:,.0f} steps/s "
            f"(blast active: {p['per_step_blast_steps_per_s']:,.0f}) | matvec floor "
            f"{p['matvec_floor_steps_per_s']:,.0f} /s | {p['free_vs_floor']:.2f}× floor |"
        )
        rows.append(
            f"| batch, {name}, {b['samples']} samples | {1e3 * b['batch_s']:.1f} ms, err "
            f"{b['batch_err_rel_peak']:.1e} | lsim {1e3 * b['lsim_s']:.1f} ms (err "
            f"{b['lsim_err_rel_peak']:.1e}); RK45 {1e3 * b['solve_ivp_rk45_s']:.0f} ms (err "
            f"{b['solve_ivp_rk45_err_rel_peak']:.1e}) | {b['lsim_over_batch']:.1f}× lsim "
            f"(CPU time {b['lsim_over_batch_cpu']:.1f}×), {b['ivp_over_batch']:.0f}× RK45 |"
        )
    for name, f in res.get("flutter", {}).items():
        rows.append(
            f"| flutter, {name} | state space {1e3 * f['statespace_s']:.0f} ms; V-g 200 speeds "
            f"{1e3 * f['vg_200_speeds_s']:.0f} ms | p-k {1e3 * f['pk_s']:.0f} ms; "
            f"k {1e3 * f['k_s']:.0f} ms "
            f"| p-k / state space {f['pk_s'] / f['statespace_s']:.1f}× |"
        )
    from .maps import rows as map_rows

    rows += map_rows(res)
    for group in ("nodes", "offline"):
        rows += res.get(group, {}).get("table", [])
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench/run", description=__doc__.split("\n")[0])
    p.add_argument("--smoke", action="store_true", help="a few seconds: checks the suite runs")
    p.add_argument("--name", default=None, help="results/<name>.json (default: latest or smoke)")
    p.add_argument("--only", default=",".join(DEFAULT), help=f"groups, of {', '.join(GROUPS)}")
    a = p.parse_args(argv)
    only = [g for g in a.only.split(",") if g]
    bad = [g for g in only if g not in GROUPS]
    if bad:
        print(
            f"bench/run: error: unknown group '{bad[0]}' (of {', '.join(GROUPS)})", file=sys.stderr
        )
        return 2
    t0 = time.perf_counter()
    res = run(a.smoke, only)
    res["wall_s"] = time.perf_counter() - t0
    name = a.name or ("smoke" if a.smoke else "latest")
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", name + ".json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    res["table"] = table(res)
    with open(path, "w") as f:
        json.dump(res, f, indent=2, default=float)
    print(res["table"])
    print(f"\nwrote {path} ({res['wall_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
