"""Flutter-map and start-up benchmarks (issue 12), model only, no ROS.

* ``map``: the 61-point sweep map of the Goland wing (Λ = −60…+30°, through the switch from
  divergence to flutter), continued, against 61 separate ``flutter()`` solves of the same wings
  in the same process (with ``divergence_speed``: the same outputs) and against the command line,
  ``aeroelastic-ros flutter config/goland.yaml --json --set sweep_deg=…`` per point (a few calls
  measured, scaled to 61); the p-k map against separate p-k solves (a few measured, scaled).
* ``startup``: ``aeroelastic-ros flutter config/goland.yaml --json`` as a whole process, wall and
  CPU time (children's rusage), median of 5, against the same command of the tree before this
  work (``git archive`` of :data:`BEFORE` into a temporary directory, run the same way) and the
  floor ``python -c "import numpy, yaml"``; the three interleaved, both trees byte-compiled.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

BEFORE = "3c69aa4"  # main before issue 12 (the flutter command then took 1.3-1.6 s of CPU)
RUN_CLI = "import sys; sys.path.insert(0, sys.argv.pop(1)); from aeroelastic_ros.cli import main; "
RUN_CLI += "sys.exit(main())"


def _process(args, cwd) -> tuple[float, float]:
    """Wall and CPU time (s) of one child process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(args, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def cli(src: str, root: str, *argv) -> tuple[float, float]:
    """``aeroelastic-ros ARGV`` with the package taken from ``src``."""
    return _process([sys.executable, "-c", RUN_CLI, src, *argv], root)


def compiled(src: str) -> None:
    """Byte-compile the package under ``src``, as an installation does (with
    PYTHONDONTWRITEBYTECODE set, every run would otherwise compile it from source)."""
    pkg = os.path.join(src, "aeroelastic_ros")
    subprocess.run([sys.executable, "-m", "compileall", "-q", pkg], check=True)


def map_timing(root: str, smoke: bool) -> dict:
    from aeroelastic_ros.model.config import load_wing
    from aeroelastic_ros.model.flutter import divergence_speed, flutter
    from aeroelastic_ros.model.flutter_map import Axis, flutter_map

    n = 7 if smoke else 61
    config = os.path.join(root, "config", "goland.yaml")
    wing, axis = load_wing(config), Axis("sweep_deg", np.linspace(-60.0, 30.0, n))
    best, fm = np.inf, None
    for _ in range(1 if smoke else 5):
        t = time.perf_counter()
        fm = flutter_map(wing, [axis])
        best = min(best, time.perf_counter() - t)
    wings = [p.wing for p in fm.points]
    t = time.perf_counter()
    sep = [(flutter(w, branches=False), divergence_speed(w)) for w in wings]
    t_sep = time.perf_counter() - t
    diff = max(abs(p.V_F / r.V_F - 1) for p, (r, _) in zip(fm.points, sep, strict=True))
    t = time.perf_counter()
    pk = flutter_map(wing, [axis], "pk")
    t_pk = time.perf_counter() - t
    some = np.unique(np.linspace(0, n - 1, 2 if smoke else 5).astype(int))
    t = time.perf_counter()
    for i in some:
        flutter(wings[i], "pk")
    t_pk_sep = (time.perf_counter() - t) / some.size * n
    compiled(root)
    calls = [cli(root, root, "flutter", config, "--json", "--set", f"sweep_deg={axis.values[i]}")
             for i in some]  # fmt: skip
    t_cli = float(np.median([c[0] for c in calls])) * n
    return {
        "points": n, "map_s": best, "ms_per_point": 1e3 * best / n, "continued": fm.continued,
        "full": fm.full, "switches": fm.switches(), "max_rel_diff_vs_separate": diff,
        "separate_s": t_sep, "cli_calls_measured": int(some.size), "cli_s_scaled": t_cli,
        "cli_cpu_per_call_s": float(np.median([c[1] for c in calls])),
        "pk_map_s": t_pk, "pk_continued": pk.continued, "pk_full": pk.full,
        "pk_separate_measured": int(some.size), "pk_separate_s_scaled": t_pk_sep,
        "separate_over_map": t_sep / best, "cli_over_map": t_cli / best,
        "pk_separate_over_pk_map": t_pk_sep / t_pk, "goal_ms_per_point": 5.0,
    }  # fmt: skip


def _archive(root: str, commit: str, into: str) -> bool:
    """The package and its config/ as of ``commit``, extracted into ``into``; False if git
    cannot."""
    try:
        tar = subprocess.run(["git", "-C", root, "archive", commit, "aeroelastic_ros", "config"],
                             capture_output=True, check=True).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", into], input=tar, check=True)
    except (OSError, subprocess.CalledProcessError):
        return False
    return True


def startup(root: str, smoke: bool) -> dict:
    reps = 1 if smoke else 5
    argv = ("flutter", os.path.join(root, "config", "goland.yaml"), "--json")
    floor = [sys.executable, "-c", "import numpy, yaml"]
    runs = {"after": [], "before": [], "floor": []}
    with tempfile.TemporaryDirectory() as tmp:
        old = _archive(root, BEFORE, tmp)
        compiled(root)
        if old:
            compiled(tmp)
        for _ in range(reps):
            runs["after"].append(cli(root, root, *argv))
            if old:
                # that tree's own config: a parameter renamed since is unknown to it
                runs["before"].append(
                    cli(tmp, root, *argv[:1], tmp + "/config/goland.yaml", *argv[2:])
                )
            runs["floor"].append(_process(floor, root))
    out: dict = {"repeats": reps, "before_commit": BEFORE if old else None}
    for k, v in runs.items():
        if v:
            out[f"{k}_wall_s"] = float(np.median([w for w, _ in v]))
            out[f"{k}_cpu_s"] = float(np.median([c for _, c in v]))
    if old:
        out["wall_after_over_before"] = out["after_wall_s"] / out["before_wall_s"]
        out["cpu_after_over_before"] = out["after_cpu_s"] / out["before_cpu_s"]
    return out


def rows(res: dict) -> list[str]:
    """The table rows of the map and startup groups."""
    out = []
    m = res.get("map")
    if m:
        sw = "".join(f"; switch at Λ = {s['at']:.2f}°" for s in m["switches"])
        out.append(
            f"| map, goland, Λ −60…30°, {m['points']} points (goal ≤ 5 ms/point) | "
            f"{1e3 * m['map_s']:.0f} ms, {m['ms_per_point']:.1f} ms/point; {m['continued']} "
            f"continued, {m['full']} full{sw}; max diff {m['max_rel_diff_vs_separate']:.0e} | "
            f"{m['points']} flutter() solves {m['separate_s']:.2f} s; {m['points']} CLI calls "
            f"{m['cli_s_scaled']:.0f} s ({m['cli_calls_measured']} measured, scaled) | "
            f"{m['separate_over_map']:.0f}× solves, {m['cli_over_map']:.0f}× CLI |"
        )
        out.append(
            f"| map by p-k, {m['points']} points | {m['pk_map_s']:.2f} s, "
            f"{1e3 * m['pk_map_s'] / m['points']:.0f} ms/point; {m['pk_continued']} continued, "
            f"{m['pk_full']} full | {m['points']} p-k solves {m['pk_separate_s_scaled']:.0f} s "
            f"({m['pk_separate_measured']} measured, scaled) | "
            f"{m['pk_separate_over_pk_map']:.0f}× solves |"
        )
    s = res.get("startup")
    if s:
        base = "floor `import numpy, yaml`: " + f"{s['floor_wall_s']:.2f} s wall"
        ratio = "–"
        if s.get("before_commit"):
            base = (f"before ({s['before_commit']}): wall {s['before_wall_s']:.2f} s, CPU "
                    f"{s['before_cpu_s']:.2f} s; " + base)  # fmt: skip
            ratio = (f"{s['wall_after_over_before']:.2f}× wall, "
                     f"{s['cpu_after_over_before']:.2f}× CPU")  # fmt: skip
        out.append(
            f"| start-up, `aeroelastic-ros flutter config/goland.yaml --json` (median of "
            f"{s['repeats']}) | wall {s['after_wall_s']:.2f} s, CPU {s['after_cpu_s']:.2f} s | "
            f"{base} | {ratio} |"
        )
    return out
