"""CPU of the pulse injector next to a running simulator, against a bare rclpy node on sim time.

The simulator runs ``config/default.yaml`` at rate 1 (``/clock`` every ``--clock-period`` s of
sim time); beside it the pulse injector as the launcher starts it (``use_sim_time:=true``, the
file's schedule; the simulator holds t0 until the followers are on ``/clock``, so the blast
at t = 2 s leaves inside the window) and, as baselines, bare rclpy nodes with
``use_sim_time:=true`` (rclpy's own ``/clock`` follower and nothing else) spun as ``runner.spin``
spins a node, on the default executor and on the EventsExecutor. CPU is utime + stime from
``/proc/<pid>/stat`` over ``--seconds`` of wall time, as a share of one core.

    python -m bench.injector_cpu [--seconds 60] [--clock-period 0.01] [--tree DIR]

``--tree DIR`` runs the injector of another source tree (the one before a change, e.g.
``mkdir /tmp/old && git archive a467105 | tar -x -C /tmp/old``) with this venv.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from aeroelastic_ros import launcher

from .nodes import BIN, CONFIG, Procs, _domain, cpu_s

_BARE = """
import sys, rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
rclpy.init(args=["x", "--ros-args", "-p", "use_sim_time:=true"])
node = rclpy.create_node(sys.argv[1])
ex = EventsExecutor() if sys.argv[1] == "bare_events" else SingleThreadedExecutor()
ex.add_node(node)
print("ready", flush=True)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except KeyboardInterrupt:
    pass
"""
BARES = {"bare_default": "bare rclpy node, sim time",
         "bare_events": "bare node, EventsExecutor, sim time"}  # fmt: skip


def _injector(tree: str | None) -> list:
    if tree is None:
        return [BIN / "pulse_injector"]
    code = (f"import sys; sys.path.insert(0, {str(Path(tree).resolve())!r}); "
            "from aeroelastic_ros.nodes.pulse_injector import main; sys.exit(main())")  # fmt: skip
    return [sys.executable, "-c", code]


def measure(seconds: float, clock_period: float, tmp: Path, tree: str | None = None) -> dict:
    with Procs(tmp, _domain(7)) as ps:
        procs = {
            "pulse_injector": ps.start(
                "pulse_injector",
                [*_injector(tree), "--ros-args", "--params-file", CONFIG,
                 "-p", "use_sim_time:=true"],
                wait="scheduled event",
            ),
            **{v: ps.start(k, [sys.executable, "-c", _BARE, k], wait="ready")
               for k, v in BARES.items()},
        }  # fmt: skip
        procs["simulator"] = ps.start(
            "simulator",
            [BIN / "simulator", "--ros-args", "--params-file", CONFIG,
             "-p", f"simulator:clock_period_s:={clock_period}",
             *launcher.hold_args(["pulse_injector", *BARES], 20.0)],
            wait="rate_factor =",
        )  # fmt: skip
        time.sleep(0.5)  # the schedule's blast (t = 2 s) leaves at t = 1 s, inside the window
        c0, w0 = {n: cpu_s(p.pid) for n, p in procs.items()}, time.monotonic()
        time.sleep(seconds)
        c1, w1 = {n: cpu_s(p.pid) for n, p in procs.items()}, time.monotonic()
        sent = "sent blast" in procs["pulse_injector"].log.read_text()
    wall = w1 - w0
    return {
        "seconds": wall,
        "clock_period_s": clock_period,
        "scheduled_event_sent": sent,
        "cpu_s": {n: c1[n] - c0[n] for n in procs},
        "cpu_percent": {n: 100 * (c1[n] - c0[n]) / wall for n in procs},
        "load_avg": os.getloadavg(),
        "injector": " ".join(map(str, _injector(tree))),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.injector_cpu", description=__doc__)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--clock-period", type=float, default=0.01, help="simulator clock_period_s")
    p.add_argument("--tree", help="run the injector of this source tree instead")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_injector_") as d:
        res = measure(a.seconds, a.clock_period, Path(d), a.tree)
    res["tree"] = a.tree or "this one"
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
