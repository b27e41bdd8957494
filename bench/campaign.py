"""Campaign benchmarks (issue 18): ``python -m bench.campaign [--cases 200] [--duration 60]``.

* **flights**: a Monte Carlo campaign of ``--cases`` flights of ``--duration`` s of
  config/default.yaml with the monitor (three blasts, speed and GJ scattered,
  ``monitor.sweep_bootstrap`` 20), run three times into fresh folders: a process pool of 1
  worker, a process pool of 2, a Dask LocalCluster of 2 workers. The three ``results.csv`` are
  compared byte for byte. Speed-up: wall(1 worker) / wall(2); since the machine may be shared,
  also the CPU time the cases took (each worker's ``time.process_time``), so that the speed-up
  can be read against the CPU the runs got. Scheduling overhead: the workers' time not spent in
  cases, 1 − Σ case wall / (wall × workers), and per case.
* **tuned gust**: campaigns/goland_tuned_gust.yaml (3 speeds × 20 gradients) on the process pool;
  the worst H and peak loads per speed, and its first case against the command line
  ``aeroelastic-ros simulate`` of the same gust (peak N, lift, moment).
* **scale**: cases per core-hour (from the CPU per case) and what 1e5 cases need on N cores.

Writes bench/results/campaign.json and prints the rows for bench/README.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

FLIGHTS = """
campaign: bench-flights
config: {root}/config/default.yaml
compute: flight
settings: {{duration_s: {duration}, monitor: true}}
pulse: {{kind: blast, amplitude: 0.02, tau_p: 15.0, t_start_s: {starts}}}
cases:
  product:
    monitor.sweep_bootstrap: [20]
  monte_carlo:
    n: {n}
    seed: 18
    scatter:
      speed_m_s: {{uniform: [60.0, 110.0]}}
      torsional_stiffness: {{normal: [0.987e+6, 0.03e+6]}}
"""


def _load() -> str:
    return " ".join(open("/proc/loadavg").read().split()[:3])


def _run(spec: str, out: str, scheduler: str, workers: int) -> dict:
    from aeroelastic_ros.campaign.run import run

    t = time.perf_counter()
    load0 = _load()
    code = run(spec, scheduler, workers, out, plots=False, quiet=True)
    wall = time.perf_counter() - t
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    r = s["run"]
    n = r["cases_run"]
    return {"scheduler": scheduler, "workers": workers, "exit": code, "cases": n,
            "wall_s": wall, "campaign_wall_s": r["wall_s"], "case_cpu_s": r["case_cpu_s"],
            "case_wall_s": r["case_wall_s"], "cpu_per_case_s": r["case_cpu_s"] / n,
            "overhead_fraction": 1.0 - r["case_wall_s"] / (r["wall_s"] * workers),
            "overhead_per_case_s": (r["wall_s"] * workers - r["case_wall_s"]) / n,
            "main_cpu_per_case_s": r.get("main_cpu_s", float("nan")) / n,
            "main_cpu_over_case_cpu": r.get("main_cpu_s", float("nan")) / r["case_cpu_s"],
            "load_before": load0, "load_after": _load(),
            "errors": s["errors"]}  # fmt: skip


def flights(n: int, duration: float, tmp: str) -> dict:
    starts = [2.0, round(duration / 3, 3) + 2.0, round(2 * duration / 3, 3) + 2.0]
    spec = os.path.join(tmp, "flights.yaml")
    with open(spec, "w") as f:
        f.write(FLIGHTS.format(root=ROOT, duration=duration, starts=starts, n=n))
    runs = []
    for sched, w in (("processes", 1), ("processes", 2), ("dask-local", 2)):
        out = os.path.join(tmp, f"flights-{sched}-{w}")
        runs.append(_run(spec, out, sched, w))
        runs[-1]["table"] = open(os.path.join(out, "results.csv"), "rb").read()
        print(f"  {sched} x{w}: {runs[-1]['wall_s']:.1f} s", file=sys.stderr)
    same = runs[0]["table"] == runs[1]["table"] == runs[2]["table"]
    rows = runs[0]["table"].count(b"\n") - 1
    for r in runs:
        r.pop("table")
    one, two = runs[0], runs[1]
    return {"cases": n, "duration_s": duration, "rows": rows, "bit_identical": same,
            "runs": runs, "speedup_wall": one["campaign_wall_s"] / two["campaign_wall_s"],
            "speedup_dask_wall": one["campaign_wall_s"] / runs[2]["campaign_wall_s"],
            "cpu_per_case_1_s": one["cpu_per_case_s"],
            "cpu_per_case_2_s": two["cpu_per_case_s"]}  # fmt: skip


def tuned_gust(tmp: str) -> dict:
    from aeroelastic_ros.campaign.run import run

    spec = os.path.join(ROOT, "campaigns", "goland_tuned_gust.yaml")
    out = os.path.join(tmp, "gust")
    t = time.perf_counter()
    run(spec, "processes", 2, out, plots=True, quiet=True)
    wall = time.perf_counter() - t
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    rows = list(csv.DictReader(open(os.path.join(out, "results.csv"))))
    r0 = rows[0]
    speed = float(r0["speed_m_s [m/s]"])
    b = 1.8288 / 2
    sim = os.path.join(tmp, "direct.csv")
    cmd = [sys.executable, "-m", "aeroelastic_ros.cli", "simulate",
           os.path.join(ROOT, "config", "goland.yaml"), "--pulse", "gust_1cos",
           "--amplitude", r0["w0 [-]"], "--tau-p", r0["tau_p [-]"],
           "--tau-end", repr(3.0 * speed / b), "--h", "0.05", "--csv", sim,
           "--set", f"speed_m_s={speed!r}"]  # fmt: skip
    subprocess.run(cmd, check=True)
    d = list(csv.DictReader(open(sim)))
    direct = {k: [float(x[k]) for x in d] for k in ("N", "l_a", "m_a", "xi", "alpha")}
    check = {"case": 0, "speed_m_s": speed, "H_m": float(r0["pulse.H_m [m]"]),
             "command": " ".join(os.path.relpath(c, ROOT) if c.startswith(ROOT) else c
                                 for c in cmd[2:]),
             "N_max_campaign": float(r0["N_max [-]"]), "N_max_direct": max(direct["N"]),
             "N_min_campaign": float(r0["N_min [-]"]), "N_min_direct": min(direct["N"]),
             "xi_min_campaign": float(r0["xi_min [-]"]), "xi_min_direct": min(direct["xi"]),
             "alpha_max_campaign": float(r0["alpha_max [rad]"]),
             "alpha_max_direct": max(direct["alpha"])}  # fmt: skip
    cpu = s["run"]["case_cpu_s"] / max(1, s["run"]["cases_run"])
    return {"cases": s["finished"], "errors": s["errors"], "wall_s": wall,
            "cpu_per_case_s": cpu, "search": s["tuned_gust_search"], "check": check}  # fmt: skip


def overhead(tmp: str) -> dict:
    """The 60 small cases of the tuned-gust search on a pool of 2 and on Dask 2: the scheduling
    CPU of the campaign's own process per case (submit, results, journal; Dask's scheduler runs
    in it too), which the machine's load does not inflate the way wall times are."""
    spec = os.path.join(ROOT, "campaigns", "goland_tuned_gust.yaml")
    runs, tables = [], []
    for sched in ("serial", "processes", "dask-local"):
        out = os.path.join(tmp, f"ovh-{sched}")
        runs.append(_run(spec, out, sched, 1 if sched == "serial" else 2))
        tables.append(open(os.path.join(out, "results.csv"), "rb").read())
    return {"runs": runs, "bit_identical": tables[0] == tables[1] == tables[2]}


def scale(cpu_per_case: float, overhead_per_case: float) -> dict:
    per = cpu_per_case + max(0.0, overhead_per_case)
    return {
        "cases_per_core_hour": 3600.0 / per,
        "hours_for_1e5": {str(n): 1e5 * per / n / 3600.0 for n in (2, 16, 64, 256, 1024)},
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cases", type=int, default=200)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--parts", default="flights,gust,overhead")
    a = p.parse_args(argv)
    parts = a.parts.split(",")
    if parts == ["overhead"]:
        with tempfile.TemporaryDirectory() as tmp:
            res = {"load": _load(), "overhead": overhead(tmp), "load_end": _load()}
        with open(os.path.join(ROOT, "bench", "results", "campaign_overhead.json"), "w") as fh:
            json.dump(res, fh, indent=1)
        for r in res["overhead"]["runs"]:
            print(f"| {r['scheduler']} × {r['workers']} | {r['cases']} cases | CPU/case "
                  f"{1e3 * r['cpu_per_case_s']:.1f} ms | main CPU/case "
                  f"{1e3 * r['main_cpu_per_case_s']:.2f} ms "
                  f"({100 * r['main_cpu_over_case_cpu']:.1f} %) | wall "
                  f"{r['campaign_wall_s']:.2f} s |")  # fmt: skip
        print(f"| bit-identical: {res['overhead']['bit_identical']} | load {res['load']} |")
        return 0
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    res = {"machine": {"nproc": os.cpu_count(), "load_start": _load()}}
    with tempfile.TemporaryDirectory() as tmp:
        print("flights ...", file=sys.stderr)
        res["flights"] = flights(a.cases, a.duration, tmp)
        print("tuned gust ...", file=sys.stderr)
        res["tuned_gust"] = tuned_gust(tmp)
    f = res["flights"]
    two = f["runs"][1]
    res["scale_flight"] = scale(f["cpu_per_case_1_s"], two["overhead_per_case_s"])
    res["scale_loads"] = scale(res["tuned_gust"]["cpu_per_case_s"], two["overhead_per_case_s"])
    res["machine"]["load_end"] = _load()
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(os.path.join(ROOT, "bench", "results", "campaign.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    print(
        f"| {f['cases']} flights of {f['duration_s']:g} s + monitor | bit-identical "
        f"1 worker / 2 processes / Dask 2: {f['bit_identical']} ({f['rows']} rows) |"
    )
    for r in f["runs"]:
        print(f"| {r['scheduler']} × {r['workers']} | wall {r['campaign_wall_s']:.1f} s | CPU/case "
              f"{r['cpu_per_case_s']:.3f} s | overhead {100 * r['overhead_fraction']:.2f} % "
              f"({1e3 * r['overhead_per_case_s']:.1f} ms/case) | load {r['load_before']} → "
              f"{r['load_after']} |")  # fmt: skip
    print(f"| speed-up 2 processes / 1 worker: {f['speedup_wall']:.2f}×, Dask 2 / 1 worker: "
          f"{f['speedup_dask_wall']:.2f}× |")  # fmt: skip
    for g in res["tuned_gust"]["search"]:
        print(f"| {g['speed_m_s']:g} m/s | worst H {g['worst_H_m']:.4g} m | |ΔN| "
              f"{g['dN_abs_max']:.4g} | |lift| {g['lift_abs_max']:.5g} N/m at H "
              f"{g['worst_H_lift_m']:.4g} m | |moment| {g['moment_abs_max']:.5g} N·m/m at H "
              f"{g['worst_H_moment_m']:.4g} m |")  # fmt: skip
    c = res["tuned_gust"]["check"]
    print(f"| check case 0 vs simulate | N_max {c['N_max_campaign']!r} vs {c['N_max_direct']!r} |")
    for k in ("scale_flight", "scale_loads"):
        s = res[k]
        print(
            f"| {k} | {s['cases_per_core_hour']:.0f} cases/core-hour | 1e5 cases: "
            + ", ".join(f"{h:.2f} h on {n}" for n, h in s["hours_for_1e5"].items())
            + " |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
