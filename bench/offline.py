"""The ``offline`` row (issue 12): a ten-minute 1 kHz flight with 60 events into a bag folder by
``fly``, against the live path's best lossless rate measured in the same run.

* figure: ``aeroelastic_ros.offline.fly`` of config/default.yaml for 600 s of sim time, 60
  scheduled events (blasts, sonic booms, 1-cosine gusts, one every 10 s), zstd chunks as the
  recorder writes them; wall time, CPU time of the process (both threads), real-time factor;
* the same flight with a sharp-edged gust from t = 5 s on (a step that never ends, so every step
  goes through the stepper's forcing path);
* baseline: the simulator into the recorder over DDS (``bench.nodes.sim_recorder``) up the
  ladder of rate factors, 20 s of sim time per step; its best lossless rate.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import yaml

from .nodes import CONFIG, RATES, _domain, ladder, sim_recorder

KINDS = (("blast", 0.02, 15.0), ("sonic_boom", -0.01, 10.0), ("gust_1cos", 0.3, 20.0))


def schedule(path: Path, n: int = 60, every_s: float = 10.0, sharp: bool = False) -> Path:
    rows = [(*KINDS[i % 3][:1], 5.0 + every_s * i, *KINDS[i % 3][1:]) for i in range(n)]
    if sharp:  # the 1-cosine gusts give way: one gust function (τ_w) at a time
        rows = [("gust_sharp", 5.0, 0.02, 1.0)] + [r for r in rows if r[0] != "gust_1cos"]
    p = {"schedule_kind": [r[0] for r in rows], "schedule_t_start": [r[1] for r in rows],
         "schedule_amplitude": [r[2] for r in rows], "schedule_tau_p": [r[3] for r in rows],
         "schedule_tau_w": [1.0] * len(rows)}  # fmt: skip
    path.write_text(yaml.safe_dump({"pulse_injector": {"ros__parameters": p}}))
    return path


def flight(tmp: Path, duration_s: float, sharp: bool) -> dict:
    from aeroelastic_ros.offline import fly, load_setup

    sched = schedule(tmp / f"schedule{'_sharp' * sharp}.yaml", sharp=sharp)
    setup = load_setup(str(CONFIG), str(sched))
    bag = tmp / f"flight{'_sharp' * sharp}"
    c0 = time.process_time()
    r = fly(setup, duration_s, str(bag))
    cpu = time.process_time() - c0
    size = sum(f.stat().st_size for f in bag.iterdir())
    return {"sim_s": r.sim_s, "wall_s": r.wall_s, "cpu_s": cpu, "messages": r.messages,
            "events": r.events, "real_time_factor": r.sim_s / r.wall_s,
            "bag_bytes": size}  # fmt: skip


def run(smoke: bool) -> dict:
    duration, sim_s = (20.0, 4.0) if smoke else (600.0, 20.0)
    with tempfile.TemporaryDirectory(prefix="bench_offline_") as d:
        tmp = Path(d)
        res = {"flight": flight(tmp, duration, False), "sharp": flight(tmp, duration, True)}
        rates = (1,) if smoke else RATES
        res["live"] = ladder(lambda r: sim_recorder(tmp, _domain(9), r, sim_s / r), rates,
                             retry=0 if smoke else 1)  # fmt: skip
    f, live = res["flight"], res["live"]["best"]
    res["ratio_vs_live"] = f["real_time_factor"] / live if live else float("nan")
    res["table"] = table(res)
    return res


def table(res: dict) -> list[str]:
    f, s, live = res["flight"], res["sharp"], res["live"]
    last = live["runs"][-1]
    tail = "" if last["ok"] else (
        f"; at {last['rate_factor']:g}×: {last['achieved_rate_factor']:.1f}× achieved, "
        f"{last['lost']} lost")  # fmt: skip
    return [
        f"| offline flight, {f['sim_s']:.0f} s at 1 kHz, {f['events']['sent']} events, into a bag "
        f"folder (goal ≥ 200×, 600 s in ≤ 3 s) | {f['real_time_factor']:.0f}× real time: "
        f"{f['wall_s']:.2f} s wall, {f['cpu_s']:.2f} s CPU, {f['messages']:,} messages, "
        f"{f['bag_bytes'] / 1e6:.0f} MB; with a sharp-edged gust acting throughout "
        f"{s['real_time_factor']:.0f}× | live simulator + recorder: {live['best']:g}× "
        f"lossless{tail} | {res['ratio_vs_live']:.0f}× live |"
    ]


def main(argv=None) -> int:
    """``python -m bench.offline [--repeat N] [--sharp]``: the flight alone, N times."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m bench.offline", description=main.__doc__)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--sharp", action="store_true", help="the sharp-edged gust throughout")
    a = p.parse_args(argv)
    for i in range(a.repeat):
        with tempfile.TemporaryDirectory(prefix="bench_offline_") as d:
            f = flight(Path(d), 600.0, a.sharp)
        print(f"run {i + 1}: {f['wall_s']:.2f} s wall, {f['cpu_s']:.2f} s CPU, "
              f"{f['real_time_factor']:.0f}x real time", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
