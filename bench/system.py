"""The whole main job as the unit: CPU of every process, pacing, losses and the result (issue 14).

Runs ``aeroelastic-ros flight-test`` (the README's ``scripts/main``) as a subprocess, optionally
beside CPU hogs (one busy loop per core), and samples ``/proc`` every 0.2 s for every process
of its tree: the flight test itself (launcher + director), the five nodes and the monitor's
worker. Beside it, in the same run, a bare rclpy node (an empty node spinning) is measured as
the baseline. From the flight test's own output it takes the instrument's health (resyncs,
lateness, samples lost per consumer), the per-step table and the predicted flutter speed.

CPU is in shares of one core (1.0 = one core busy), over the flight (from the first speed step
to the end of the last one: the instrument at work) and over the whole run (start-up, the wait
for the last identifications and shutdown included).

    python -m bench.system [--runs N] [--hogs N] [--out bench/results/system.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
TICK = os.sysconf("SC_CLK_TCK")
NODES = ("simulator", "pulse_injector", "flutter_monitor", "recorder", "rerun_bridge")
BARE = (
    "import rclpy, rclpy.node; rclpy.init(); n = rclpy.node.Node('bare')\n"
    "try:\n    rclpy.spin(n)\nexcept KeyboardInterrupt:\n    pass"
)


def _stat(pid: int) -> tuple[str, int, float] | None:
    """(name, ppid, CPU seconds) of a process, or None if it is gone."""
    try:
        raw = Path(f"/proc/{pid}/stat").read_text()
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    rest = raw[raw.rindex(")") + 2 :].split()
    name = next((n for n in NODES if any(a.endswith(n.encode()) for a in cmd[:2])), None)
    if name is None:
        name = "flight-test" if b"flight-test" in cmd else raw[raw.index("(") + 1 : raw.rindex(")")]
    return name, int(rest[1]), (int(rest[11]) + int(rest[12])) / TICK


class Tree:
    """CPU seconds of every process below ``root``, sampled until stopped."""

    def __init__(self, root: int, extra: dict[str, int]):
        self.root, self.extra = root, extra
        self.cpu: dict[int, tuple[str, float]] = {}
        self.marks: dict[str, dict[int, float]] = {}
        self._halt = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def sample(self) -> None:
        procs = {}
        for d in os.listdir("/proc"):
            if d.isdigit() and (s := _stat(int(d))):
                procs[int(d)] = s
        tree, todo = set(), [self.root]
        while todo:
            p = todo.pop()
            tree.add(p)
            todo += [q for q, s in procs.items() if s[1] == p and q not in tree]
        for p in tree | set(self.extra.values()):
            if p in procs:
                name = procs[p][0]
                if p in self.extra.values():
                    name = next(k for k, v in self.extra.items() if v == p)
                elif procs.get(procs[p][1], ("",))[0] == "flutter_monitor":
                    name = "flutter_monitor worker"
                self.cpu[p] = (name, procs[p][2])

    def mark(self, label: str) -> None:
        self.sample()
        self.marks[label] = {p: c for p, (_, c) in self.cpu.items()}

    def _run(self) -> None:
        while not self._halt.wait(0.2):
            self.sample()

    def stop(self) -> None:
        self._halt.set()
        self.thread.join()

    def shares(self, since: str | None, until: str | None, seconds: float) -> dict[str, float]:
        """CPU (shares of one core) by process name between two marks (None: start, end)."""
        out: dict[str, float] = {}
        for p, (name, c1) in self.cpu.items():
            a = self.marks.get(since, {}).get(p, 0.0) if since else 0.0
            b = self.marks.get(until, {}).get(p, c1) if until else c1
            out[name] = out.get(name, 0.0) + (b - a) / seconds
        return out


def one_run(tmp: Path, hogs: int, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    hog_procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(hogs)]
    bare = subprocess.Popen([sys.executable, "-c", BARE], env=env)
    cmd = [str(BIN / "aeroelastic-ros"), "flight-test", str(ROOT / "config" / "default.yaml"),
           "--bags", str(tmp), "--run", "run"]  # fmt: skip
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=ROOT)  # fmt: skip
    tree = Tree(proc.pid, {"bare rclpy node": bare.pid})
    lines, times = [], {}
    for line in proc.stdout:
        lines.append(line)
        if "step 1/" in line and "flight" not in times:
            tree.mark("flight")
            times["flight"] = time.monotonic()
        if "[flight-test]   →" in line:  # a step ends: the flight is what the last one ends
            tree.mark("stop")
            times["stop"] = time.monotonic()
    rc = proc.wait()
    t_end = time.monotonic()
    tree.sample()
    tree.stop()
    for p in (bare, *hog_procs):
        p.send_signal(signal.SIGINT if p is bare else signal.SIGKILL)
        p.wait()
    text = "".join(lines)
    summary_path = tmp / "run.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    flight_s = times.get("stop", t_end) - times.get("flight", t0)
    out = {
        "rc": rc, "hogs": hogs, "wall_s": round(t_end - t0, 2), "flight_s": round(flight_s, 2),
        "cpu_flight": tree.shares("flight", "stop", flight_s),
        "cpu_run": tree.shares(None, None, t_end - t0),
        "summary": summary,
    }  # fmt: skip
    for k in ("cpu_flight", "cpu_run"):
        bare_share = out[k].pop("bare rclpy node", 0.0)
        out[k] = {n: round(v, 4) for n, v in sorted(out[k].items(), key=lambda kv: -kv[1])}
        out[k + "_total"] = round(sum(out[k].values()), 4)
        out[k + "_bare_node"] = round(bare_share, 4)
    if rc != 0:
        out["tail"] = text[-3000:]
    if rc != 0 or not summary.get("prediction"):  # what the monitor and the director said
        out["monitor_log"] = [ln for ln in lines if "flutter_monitor]" in ln or "test]" in ln]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench.system", description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument(
        "--hogs", type=int, default=0, help="busy loops beside the job (2 = both cores)"
    )
    ap.add_argument("--out", default=None, help="JSON file for the results")
    ap.add_argument("--domain", type=int, default=229)
    a = ap.parse_args(argv)
    import tempfile

    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.runs):
            r = one_run(Path(tmp) / f"run{i}", a.hogs, a.domain)
            results.append(r)
            h = r["summary"].get("health") or {}
            pred = r["summary"].get("prediction")
            names = ("flutter_monitor", "recorder", "rerun_bridge")
            lost = {k: (h.get(k) or {}).get("lost") for k in names}
            print(f"run {i + 1}: rc {r['rc']}, flight {r['flight_s']} s, CPU flight "
                  f"{r['cpu_flight_total']:.3f} (bare node {r['cpu_flight_bare_node']:.4f}), run "
                  f"{r['cpu_run_total']:.3f}; sim {h.get('simulator')}; lost {lost}; "
                  f"prediction {pred}", flush=True)  # fmt: skip
            print("   flight CPU by process: " + ", ".join(
                f"{n} {v:.3f}" for n, v in r["cpu_flight"].items()), flush=True)  # fmt: skip
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps({"runs": results, "load_avg": os.getloadavg()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
