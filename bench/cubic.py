"""The cubic-stiffness row (issue 20): ``python -m bench.cubic [--smoke]``.

* figure: ``aeroelastic_ros.offline.fly`` of config/goland.yaml with ``cubic_pitch: 30`` for 60 s
  of sim time at 1 kHz with six blasts (one every 10 s from 5 s), into a bag folder, at 100 m/s
  (below flutter) and 145 m/s (in its limit cycle): the real-time factor;
* baseline: the same flight of the linear wing (``cubic_pitch: 0``) at 100 m/s in the same
  process, interleaved, best of ``repeat``, after a discarded warm-up flight (past flutter the
  linear wing grows to the amplitude limit and stops, so it is no baseline there); the ratio
  linear / cubic is the result.

Writes ``bench/results/cubic.json`` (``cubic_smoke.json`` with ``--smoke``).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
SPEEDS = (100.0, 145.0)
CUBIC = 30.0


def _files(tmp: Path, speed: float, cubic: float) -> tuple[str, str]:
    cfg = yaml.safe_load((ROOT / "config" / "goland.yaml").read_text())
    cfg["/**"]["ros__parameters"].update(speed_m_s=speed, cubic_pitch=cubic)
    wing = tmp / f"wing_{speed:g}_{cubic:g}.yaml"
    wing.write_text(yaml.safe_dump(cfg))
    t0 = [5.0 + 10.0 * i for i in range(6)]
    p = {"schedule_kind": ["blast"] * 6, "schedule_t_start": t0, "schedule_amplitude": [0.02] * 6,
         "schedule_tau_p": [15.0] * 6, "schedule_tau_w": [1.0] * 6}  # fmt: skip
    sched = tmp / "schedule.yaml"
    sched.write_text(yaml.safe_dump({"pulse_injector": {"ros__parameters": p}}))
    return str(wing), str(sched)


def flight(tmp: Path, speed: float, cubic: float, duration_s: float, i: str) -> dict:
    from aeroelastic_ros.offline import fly, load_setup

    setup = load_setup(*_files(tmp, speed, cubic))
    c0 = time.process_time()
    r = fly(setup, duration_s, str(tmp / f"bag_{speed:g}_{cubic:g}_{i}"))
    return {"sim_s": r.sim_s, "wall_s": r.wall_s, "cpu_s": time.process_time() - c0,
            "real_time_factor": r.sim_s / r.wall_s}  # fmt: skip


def run(smoke: bool, repeat: int = 3) -> dict:
    duration = 5.0 if smoke else 60.0
    repeat = 1 if smoke else repeat
    out: dict = {"duration_s": duration, "cubic_pitch": CUBIC, "repeat": repeat,
                 "load_before": os.getloadavg()}  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="bench_cubic_") as d:
        tmp = Path(d)
        flight(tmp, SPEEDS[-1], CUBIC, 1.0, "warm-up")  # imports, caches: paid by neither
        for speed in SPEEDS:
            runs: dict = {"linear": [], "cubic": []}
            for i in range(repeat):  # interleaved: both see the same machine
                for name, v, c in (("linear", SPEEDS[0], 0.0), ("cubic", speed, CUBIC)):
                    runs[name].append(flight(tmp, v, c, duration, f"{speed:g}_{i}"))
            best = {k: max(r["real_time_factor"] for r in v) for k, v in runs.items()}
            out[f"{speed:g}"] = {"runs": runs, "best": best,
                                 "linear_over_cubic": best["linear"] / best["cubic"]}  # fmt: skip
    out["load_after"] = os.getloadavg()
    out["table"] = table(out)
    return out


def table(res: dict) -> list[str]:
    rows = []
    for speed in SPEEDS:
        r = res[f"{speed:g}"]
        rows.append(
            f"| fly, Goland with cubic_pitch {res['cubic_pitch']:g} at {speed:g} m/s, "
            f"{res['duration_s']:g} s, six blasts | {r['best']['cubic']:.0f}× real time | "
            f"linear wing at {SPEEDS[0]:g} m/s: {r['best']['linear']:.0f}× | "
            f"{r['linear_over_cubic']:.2f}× slower |"
        )
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.cubic", description=__doc__.split("\n")[0])
    p.add_argument("--smoke", action="store_true")
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    res = run(a.smoke, a.repeat)
    name = "cubic_smoke" if a.smoke else "cubic"
    (ROOT / "bench" / "results" / f"{name}.json").write_text(json.dumps(res, indent=1) + "\n")
    print("\n".join(res["table"]))
    print(f"(load average before {res['load_before'][0]:.1f}, after {res['load_after'][0]:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
