"""Benchmarks of the running nodes over real DDS (issue 5, items 2-5 and 7).

Every figure has a baseline measured in the same run on the same machine:
* pacing (simulator at dt = 1 ms, rate 1): drift, jitter of receive times against the ideal
  grid, missed samples, CPU share; baseline a bare rclpy 1 kHz timer publishing the same four
  messages (default executor);
* faster than real time: highest ``rate_factor`` at which simulator + recorder lose nothing;
  baseline a bare publisher/raw-subscriber pair of the same types (highest lossless rate);
* latency: event published -> first perturbed sample received; baseline a ping -> pong echo;
* recorder capacity: highest lossless message rate into the bag; baselines the bare subscriber
  (same QoS, EventsExecutor) and the raw ``mcap`` writer in a loop; bag size per sim minute;
* memory: RSS of each node at start and after a while (``BENCH_MEMORY_S``, default 600 s).

Receive times are CLOCK_MONOTONIC in the receiving process. Each experiment runs in a private
ROS domain (215-231, not the tests' 1-101 nor the soak's 232) on loopback; every process
started is stopped.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ._probe import _STAMP, TELEMETRY

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
CONFIG = ROOT / "config" / "default.yaml"
PROBE = [sys.executable, "-m", "bench._probe"]
DT_NS = 1_000_000
MSGS_PER_SAMPLE = len(TELEMETRY)
GOALS = {"drift_ms": 1.0, "jitter_p99_ms": 2.0, "cpu_percent": 25.0, "rate_factor": 10.0}
RATES = (1, 2, 3, 5, 7, 10, 14, 20, 28)  # rate factors (x 4000 msg/s for the message ladders)
_TICK = os.sysconf("SC_CLK_TCK")
BARE_NODE = "bare rclpy node"
REANCHOR_NS = 10_000_000_000  # jitter reference: the best lag of the following 10 s
_RUN = itertools.count()  # a fresh directory (and bag) for every run, retries included


FIFO = ("chrt", "-f", "10")  # SCHED_FIFO priority 10: what the pacing does when not preempted


def _fifo_ok() -> bool:
    try:
        return subprocess.run([*FIFO, "true"], capture_output=True).returncode == 0
    except OSError:
        return False


def _domain(i: int = 0) -> int:
    return 215 + (os.getpid() + i) % 17  # 215-231: clear of the tests' 1-101 and the soak's 232


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICK


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class Procs:
    """Child processes in one private domain; each is stopped (SIGINT, then SIGKILL) at exit."""

    def __init__(self, tmp: Path, domain: int):
        self.tmp = Path(tmp)
        self.tmp.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ)
        self.env.update(
            ROS_DOMAIN_ID=str(domain),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            ROS_LOG_DIR=str(self.tmp / "ros_log"),
            PYTHONUNBUFFERED="1",
        )
        self.env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
        self.procs: list[subprocess.Popen] = []

    def start(self, name: str, cmd: list, wait: str | None = None, timeout: float = 60.0):
        """Start ``cmd``; with ``wait``, return once that text is in its output."""
        log = self.tmp / f"{name}.log"
        with open(log, "w") as f:
            p = subprocess.Popen(
                [str(c) for c in cmd], cwd=ROOT, env=self.env, stdout=f,
                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            )  # fmt: skip
        p.log = log
        self.procs.append(p)
        end = time.monotonic() + timeout
        while wait and wait not in log.read_text():
            if p.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"{name} did not start: {log.read_text()[-2000:]}")
            time.sleep(0.02)
        return p

    @staticmethod
    def stop(p, timeout: float = 15.0) -> int:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return p.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for p in reversed(self.procs):
            self.stop(p)


def _sim(*args) -> list:
    return [BIN / "simulator", "--ros-args", "--params-file", CONFIG, *args]


def _load(path: Path) -> dict:
    return json.loads(Path(path).read_text())


# ---- analysis ------------------------------------------------------------------------------
def grid_stats(stamps: np.ndarray) -> dict:
    """Samples missing between the first and last stamp (must be 0), repeats, off-grid."""
    s = np.asarray(stamps, dtype=np.int64)
    if s.size == 0:
        return {"received": 0, "missed": 0, "repeated": 0, "off_grid": 0}
    u = np.unique(s)
    return {
        "received": int(s.size),
        "missed": int((u[-1] - u[0]) // DT_NS + 1 - u.size),
        "repeated": int(s.size - u.size),
        "off_grid": int(np.count_nonzero(s % DT_NS)),
    }


def forward_min(t: np.ndarray, x: np.ndarray, span: int) -> np.ndarray:
    """min of x over [t_i, t_i + span] for every i (t ascending)."""
    out = np.empty_like(x)
    q: list = []  # indices, x increasing; a monotonic deque run backwards in time
    head = 0
    for i in range(len(x) - 1, -1, -1):
        while len(q) > head and x[q[-1]] >= x[i]:
            q.pop()
        q.append(i)
        while t[q[head]] > t[i] + span:
            head += 1
        out[i] = x[q[head]]
        if head > 4096:  # keep the list short
            q, head = q[head:], 0
    return out


def pacing_stats(rec: dict, w0: int, w1: int) -> dict:
    """Jitter, drift and missed samples in [w0, w1].

    Jitter: each sample's receive time minus its stamp, less the smallest such lag of the next
    10 s: lateness against the ideal grid, re-anchored where the simulator re-anchors (after a
    stall of more than 1 s); those show as drift. ``jitter_from_start_p99_ms`` keeps one grid."""
    out = {"window_s": (w1 - w0) / 1e9}
    missed = 0
    for t in TELEMETRY:
        rt, st = (np.asarray(rec["topics"][t][k], dtype=np.int64) for k in ("recv", "stamp"))
        sel = (rt >= w0) & (rt <= w1)
        g = grid_stats(st[sel])
        missed += g["missed"] + g["repeated"] + g["off_grid"]
        out.setdefault("received", {})[t] = g["received"]
        if t == TELEMETRY[0]:  # jitter and drift of the first message of each sample
            r, s = rt[sel], st[sel]
    lag = r - s  # receive time minus sim time: constant on the ideal grid
    late = (lag - forward_min(r, lag, REANCHOR_NS)) / 1e6
    first, last = r < r[0] + 1_000_000_000, r > r[-1] - 1_000_000_000
    out.update(
        samples=int(r.size),
        missed=missed,
        jitter_p50_ms=float(np.percentile(late, 50)),
        jitter_p99_ms=float(np.percentile(late, 99)),
        jitter_max_ms=float(late.max()),
        jitter_from_start_p99_ms=float(np.percentile(lag - lag.min(), 99)) / 1e6,
        # sim time minus wall time, last second against first second of the window
        drift_ms=float(np.median(lag[first]) - np.median(lag[last])) / 1e6,
        sim_over_wall=float((s[-1] - s[0]) / (r[-1] - r[0])),
    )
    return out


def read_bag(path: Path) -> dict:
    """Per telemetry topic: stamps and log times; the simulator's last diagnostics; sizes."""
    from diagnostic_msgs.msg import DiagnosticArray
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    stamps = {t: [] for t in TELEMETRY}
    logs = {t: [] for t in TELEMETRY}
    payload, diag = 0, {}
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages():
            if ch.topic in stamps:
                sec, nsec = _STAMP.unpack_from(m.data, 4)
                stamps[ch.topic].append(sec * 1_000_000_000 + nsec)
                logs[ch.topic].append(m.log_time)
                payload += len(m.data)
            elif ch.topic == "/diagnostics":
                for st in deserialize_message(m.data, DiagnosticArray).status:
                    if st.name == "simulator: integration":
                        diag = {kv.key: kv.value for kv in st.values}
    return {
        "stamps": {t: np.array(v, dtype=np.int64) for t, v in stamps.items()},
        "log": {t: np.array(v, dtype=np.int64) for t, v in logs.items()},
        "payload_bytes": payload,
        "file_bytes": Path(path).stat().st_size,
        "diagnostics": diag,
    }


def loss_stats(stamps: dict, published: int | None = None) -> dict:
    """Messages lost on the four topics: gaps between first and last stamp, and (if known)
    the published count not received."""
    lost = sum(grid_stats(s)["missed"] + grid_stats(s)["repeated"] for s in stamps.values())
    received = sum(int(s.size) for s in stamps.values())
    if published is not None:
        lost = max(lost, published - received)
    return {"received": received, "lost": int(lost)}


# ---- experiments ---------------------------------------------------------------------------
def _wait_log(p, text: str, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while text not in p.log.read_text():
        if p.poll() is not None or time.monotonic() > end:
            raise RuntimeError(f"no '{text}' from {p.args[:3]}: {p.log.read_text()[-2000:]}")
        time.sleep(0.02)


def _latency(ps: Procs, events: int, target: list) -> dict:
    lf = ps.tmp / "latency.json"
    p = ps.start("latency", [*PROBE, "latency", "--out", lf, "--n", events, *target])
    p.wait(60 + 2 * events)
    d = _load(lf)
    ms = np.array(d["latency_ns"]) / 1e6
    q = (lambda f: float(f(ms))) if ms.size else (lambda f: float("nan"))
    return {
        "events": int(ms.size),
        "failures": d["failures"],
        "p50_ms": q(lambda x: np.percentile(x, 50)),
        "p99_ms": q(lambda x: np.percentile(x, 99)),
        "max_ms": q(np.max),
    }


def realtime(
    tmp: Path, domain: int, kind: str, seconds: float, events: int, warmup: float, prefix=()
):
    """Pacing (a listener process times every sample) and latency of the simulator
    (``kind`` = "simulator") or of the baselines (``kind`` = "timer": the rclpy timer, then
    the echo node). ``prefix``: a command (e.g. ``chrt -f 10``) both the simulator and the
    listener run under."""
    with Procs(tmp / (kind + "_rt" * bool(prefix)), domain) as ps:
        f = ps.tmp / "listen.json"
        lis = ps.start("listen", [*prefix, *PROBE, "listen", "--out", f], wait="ready")
        if kind == "simulator":
            src = ps.start("simulator", [*prefix, *_sim()], wait="rate_factor =")
        else:
            src = ps.start("timer", [*PROBE, "timer", "--out", ps.tmp / "timer.json"], "ready")
        _wait_log(lis, "receiving")
        time.sleep(warmup)
        c0, w0 = cpu_s(src.pid), time.monotonic_ns()
        time.sleep(seconds)
        c1, w1 = cpu_s(src.pid), time.monotonic_ns()
        rss = rss_mb(src.pid)
        ps.stop(lis)
        rec = _load(f)
        res = pacing_stats(rec, w0, w1)
        res["cpu_percent"] = 100 * (c1 - c0) / ((w1 - w0) / 1e9)
        res["rss_mb"] = rss
        if kind == "simulator":
            d = rec["diagnostics"].get("simulator: integration", {})
            res["late_ticks_caught_up"] = int(d.get("late_ticks_caught_up", -1))
            res["resyncs"] = int(d.get("resyncs", -1))
            res["latency"] = _latency(ps, events, [])
        else:
            ps.stop(src)
            t = _load(ps.tmp / "timer.json")
            res["ticks_per_s"] = t["ticks"] / (t["wall_ns"] / 1e9)
            ps.start("echo", [*PROBE, "echo", "--out", ps.tmp / "echo.json"], wait="ready")
            res["latency"] = _latency(ps, events, ["--target", "echo"])
    return res


def sim_recorder(tmp: Path, domain: int, rate: float, seconds: float) -> dict:
    """Simulator at ``rate_factor`` = rate (0: free-run) into the recorder; losses counted in
    the bag: gaps in the stamps of each topic, and samples the simulator's last diagnostics
    (also in the bag) report that the bag does not hold."""
    with Procs(tmp / f"sim_rec_{rate:g}_{next(_RUN)}", domain) as ps:
        bag = ps.tmp / "run.mcap"
        rec = ps.start("recorder", [BIN / "recorder", "--ros-args", "-p", f"output:={bag}"],
                       wait="recording to")  # fmt: skip
        sim = ps.start("simulator", _sim("-p", f"simulator:rate_factor:={float(rate)}"),
                       wait="rate_factor =")  # fmt: skip
        _wait_log(rec, "recording /wing/aero_load")
        time.sleep(0.5)
        c0, r0, w0 = cpu_s(sim.pid), cpu_s(rec.pid), time.monotonic()
        time.sleep(seconds)
        c1, r1, w1 = cpu_s(sim.pid), cpu_s(rec.pid), time.monotonic()
        ps.stop(sim)
        time.sleep(0.5)
        ps.stop(rec)
    b = read_bag(bag)
    js, lg = b["stamps"][TELEMETRY[0]], b["log"][TELEMETRY[0]]
    loss = loss_stats(b["stamps"])
    diag_samples = int(b["diagnostics"].get("samples", 0))
    tail_lost = max(0, diag_samples - 1 - int(max(s.max() for s in b["stamps"].values()) // DT_NS))
    sim_s = (js.max() - js.min()) / 1e9
    achieved = sim_s / ((lg.max() - lg.min()) / 1e9)
    lost = loss["lost"] + tail_lost
    return {
        "rate_factor": rate,
        "achieved_rate_factor": float(achieved),
        "received": loss["received"],
        "lost": int(lost),
        "ok": bool(lost == 0 and (rate == 0 or achieved >= 0.9 * rate)),
        "sim_cpu_percent": 100 * (c1 - c0) / (w1 - w0),
        "recorder_cpu_percent": 100 * (r1 - r0) / (w1 - w0),
        "bag_bytes_per_sim_min": 60 * b["file_bytes"] / sim_s,
        "payload_bytes_per_sim_min": 60 * b["payload_bytes"] / sim_s,
    }


def pub_sink(tmp: Path, domain: int, msgs_per_s: float, seconds: float, sink: str) -> dict:
    """The ``pub`` probe at msgs_per_s over the four topics into the recorder (a bag) or the
    bare raw subscriber (``listen``, EventsExecutor, the recorder's QoS and depth)."""
    with Procs(tmp / f"pub_{sink}_{msgs_per_s:g}_{next(_RUN)}", domain) as ps:
        if sink == "recorder":
            bag = ps.tmp / "run.mcap"
            cmd = [BIN / "recorder", "--ros-args", "-p", f"output:={bag}"]
            dst = ps.start("recorder", cmd, wait="recording to")
        else:
            lf = ps.tmp / "listen.json"
            cmd = [*PROBE, "listen", "--out", lf, "--depth", "10000"]
            dst = ps.start("listen", cmd, wait="ready")
        pf = ps.tmp / "pub.json"
        cmd = [*PROBE, "pub", "--out", pf, "--rate", msgs_per_s, "--duration", seconds]
        c0 = cpu_s(dst.pid)
        src = ps.start("pub", cmd, wait="ready")
        src.wait(60 + seconds)
        c1 = cpu_s(dst.pid)
        ps.stop(dst)
    p = _load(pf)
    if sink == "recorder":
        stamps = read_bag(bag)["stamps"]
    else:
        stamps = {t: np.array(v["stamp"]) for t, v in _load(lf)["topics"].items()}
    loss = loss_stats(stamps, p["messages"])
    achieved = p["messages"] / p["wall_s"]
    return {
        "target_msgs_per_s": msgs_per_s,
        "achieved_msgs_per_s": achieved,
        "published": p["messages"],
        **loss,
        "ok": bool(loss["lost"] == 0 and achieved >= 0.9 * msgs_per_s),
        "source_limited": bool(achieved < 0.9 * msgs_per_s),
        "sink_cpu_us_per_msg": 1e6 * (c1 - c0) / max(1, p["messages"]),
    }


def ladder(fn, steps, figure: str | None = None, retry: int = 1) -> dict:
    """Run ``fn(step)`` up the steps until a step fails ``1 + retry`` times in a row (the
    machine is shared: one stall can fail a run); ``best`` is the last passing step (or,
    with ``figure``, the largest value of that key in a lossless run)."""
    runs, best = [], 0.0
    for s in steps:
        for _ in range(1 + retry):
            r = fn(s)
            runs.append(r)
            if figure and r["lost"] == 0:
                best = max(best, r[figure])
            if r["ok"]:
                break
        if not r["ok"]:
            break
        if not figure:
            best = s
    return {"best": best, "runs": runs}


def writer_rates(tmp: Path, n: int, repeat: int = 3) -> dict:
    """In-process: ``mcap.writer.Writer.add_message`` of the same telemetry bytes in a loop,
    against the project's ``BagWriter.write`` (zstd, default chunk size, both); best of
    ``repeat`` alternating runs (the machine is shared)."""
    from mcap.writer import CompressionType, IndexType, Writer

    from aeroelastic_ros.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter
    from aeroelastic_ros.core.telemetry import TelemetryCDR

    msgs = TelemetryCDR().pack(12, 345, 0.1, 0.01, -0.2, 0.03, 0.05, -0.004, 1.2, 150.0, -20.0)
    types = ["sensor_msgs/msg/JointState", "geometry_msgs/msg/PointStamped",
             "geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/WrenchStamped"]  # fmt: skip

    def raw(path):
        with open(path, "wb") as f:
            w = Writer(f, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD,
                       index_types=IndexType.ALL)  # fmt: skip
            w.start(profile="ros2", library="bench")
            sid = w.register_schema("x", "ros2msg", b"")
            chans = [w.register_channel(t, "cdr", sid) for t in TELEMETRY]
            t0 = time.perf_counter()
            for i in range(n):
                c = i % 4
                w.add_message(chans[c], i, msgs[c], i, i)
            w.finish()
            return n / (time.perf_counter() - t0)

    def bag(path):
        bw = BagWriter(str(path))
        chans = [bw.add_channel(t, ty, []) for t, ty in zip(TELEMETRY, types, strict=True)]
        t0 = time.perf_counter()
        for i in range(n):
            c = i % 4
            bw.write(chans[c], msgs[c], i, i)
        bw.close()
        return n / (time.perf_counter() - t0)

    best = {"mcap_raw_msgs_per_s": 0.0, "bagwriter_msgs_per_s": 0.0}
    for i in range(repeat):
        for key, fn in (("mcap_raw_msgs_per_s", raw), ("bagwriter_msgs_per_s", bag)):
            best[key] = max(best[key], fn(tmp / f"{key}_{i}.mcap"))
    return best


def memory(tmp: Path, domain: int, seconds: float, settle: float = 10.0) -> dict:
    """RSS of every node (and of a bare rclpy node) ``settle`` s after its start and after
    ``seconds`` more, and the slope over the second half (MB/min)."""
    from aeroelastic_ros import launcher

    extra = {
        "recorder": ["-p", f"output:={tmp / 'memory' / 'run.mcap'}"],
        "rerun_bridge": ["-p", "mode:=save", "-p", f"rrd_path:={tmp / 'memory' / 'run.rrd'}"],
        "pulse_injector": ["-p", "pulse_injector:period_s:=2.0"],
    }
    with Procs(tmp / "memory", domain) as ps:
        procs = {}
        for name in launcher.NODES:
            if launcher.missing(name) is None:
                cmd = launcher.command(name, CONFIG, extra.get(name, ()))
                procs[name] = ps.start(name, cmd)
        procs[BARE_NODE] = ps.start(
            "bare", [*PROBE, "echo", "--out", ps.tmp / "echo.json"], wait="ready"
        )
        time.sleep(settle)
        start = {n: rss_mb(p.pid) for n, p in procs.items()}
        trace, t0 = [], time.monotonic()
        while time.monotonic() - t0 < seconds:
            time.sleep(min(10.0, max(0.5, seconds / 20)))
            trace.append([time.monotonic() - t0, *(rss_mb(p.pid) for p in procs.values())])
        dead = [n for n, p in procs.items() if p.poll() is not None]
        if dead:
            raise RuntimeError(f"{dead[0]} exited: {procs[dead[0]].log.read_text()[-2000:]}")
    tr = np.array(trace)
    out = {"seconds": seconds, "nodes": {}}
    for i, n in enumerate(procs):
        half = tr[tr[:, 0] >= tr[-1, 0] / 2]
        slope = np.polyfit(half[:, 0], half[:, 1 + i], 1)[0] * 60 if len(half) > 1 else 0.0
        out["nodes"][n] = {
            "start_mb": start[n],
            "end_mb": float(tr[-1, 1 + i]),
            "end_over_start": float(tr[-1, 1 + i] / start[n]),
            "second_half_mb_per_min": float(slope),
        }
    return out


# ---- the group -----------------------------------------------------------------------------
def run(smoke: bool) -> dict:
    """All node benchmarks; ``result["table"]`` holds the markdown rows for the suite."""
    with tempfile.TemporaryDirectory(prefix="bench_nodes_") as d:
        tmp = Path(d)
        if smoke:  # each in its own domain, side by side: checks the plumbing, not the numbers
            secs, n_ev, warm, runs, mem_s = 3.0, 3, 0.3, 1.0, 5.0
            doms = [_domain(i) for i in range(6)]
        else:
            secs, n_ev, warm, runs = 60.0, 20, 1.0, 4.0
            mem_s = float(os.environ.get("BENCH_MEMORY_S", 600))
            doms = [_domain(0)] * 6
        rates, retry = ([1], 0) if smoke else (RATES, 1)
        msgs = [MSGS_PER_SAMPLE * 1000 * r for r in rates]
        cap = "achieved_msgs_per_s"
        jobs = {
            "simulator": lambda: realtime(tmp, doms[0], "simulator", secs, n_ev, warm),
            "timer": lambda: realtime(tmp, doms[1], "timer", secs, n_ev, warm),
            "faster": lambda: ladder(
                lambda r: sim_recorder(tmp, doms[2], r, runs), rates, retry=retry
            ),
            "recorder": lambda: ladder(
                lambda m: pub_sink(tmp, doms[3], m, runs, "recorder"), msgs, cap, retry
            ),
            "bare": lambda: ladder(
                lambda m: pub_sink(tmp, doms[4], m, runs, "bare"), msgs, cap, retry
            ),
            "memory": lambda: memory(tmp, doms[5], mem_s, 1.0 if smoke else 10.0),
        }
        if not smoke:  # next to the runs they compare with, under about the same load
            jobs["free_run"] = lambda: sim_recorder(tmp, doms[2], 0.0, runs)
            if _fifo_ok():
                jobs["simulator_fifo"] = lambda: realtime(
                    tmp, doms[0], "simulator", secs, n_ev, warm, FIFO
                )
            order = ["simulator", "simulator_fifo", "timer", "faster", "free_run"]
            jobs = {k: jobs[k] for k in [*order, *jobs] if k in jobs}
        walls: dict = {}

        def timed(k, f):
            t, load = time.monotonic(), os.getloadavg()[0]
            try:
                return f()
            finally:
                walls[k] = {"wall_s": time.monotonic() - t, "load_1min": [load, os.getloadavg()[0]]}

        with ThreadPoolExecutor(len(jobs) if smoke else 1) as pool:
            futs = {k: pool.submit(timed, k, f) for k, f in jobs.items()}
            res = {k: f.result() for k, f in futs.items()}
        res["jobs"] = walls  # wall time and 1-min load average before/after each experiment
        res["writers"] = writer_rates(tmp, 5_000 if smoke else 50_000)
        res["load_avg_after"] = os.getloadavg()
    res["ratios"] = ratios(res)
    res["table"] = table(res)
    return res


def ratios(res: dict) -> dict:
    """The headline ratios (figure over baseline), all from this run."""
    s, b = res["simulator"], res["timer"]
    bare_rate = res["bare"]["best"] / (MSGS_PER_SAMPLE * 1000)
    m = res["memory"]["nodes"]
    return {
        "jitter_p99_vs_timer": _ratio(s["jitter_p99_ms"], b["jitter_p99_ms"]),
        "cpu_vs_timer": _ratio(s["cpu_percent"], b["cpu_percent"]),
        "latency_p50_vs_echo": _ratio(s["latency"]["p50_ms"], b["latency"]["p50_ms"]),
        "rate_factor_vs_bare_pair": _ratio(res["faster"]["best"], bare_rate),
        "recorder_vs_bare_subscriber": _ratio(res["recorder"]["best"], res["bare"]["best"]),
        "recorder_vs_mcap_raw": _ratio(
            res["recorder"]["best"], res["writers"]["mcap_raw_msgs_per_s"]
        ),
        "bag_vs_payload": _ratio(
            res["faster"]["runs"][0]["bag_bytes_per_sim_min"],
            res["faster"]["runs"][0]["payload_bytes_per_sim_min"],
        ),
        "rss_end_over_start_worst": max(
            v["end_over_start"] for n, v in m.items() if n != BARE_NODE
        ),
    }


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b else float("nan")


def table(res: dict) -> list[str]:
    """Markdown rows ``| benchmark | figure | baseline | ratio |`` for the suite's table."""
    rows, r = [], res["ratios"]
    s, b = res["simulator"], res["timer"]
    rows.append(
        f"| pacing, dt 1 ms, {s['window_s']:.0f} s (goal: drift < 1 ms, p99 < 2 ms, CPU < 25 %) "
        f"| drift {s['drift_ms']:+.3f} ms; jitter p50 {s['jitter_p50_ms']:.2f} / p99 "
        f"{s['jitter_p99_ms']:.2f} / max {s['jitter_max_ms']:.1f} ms; missed {s['missed']}, "
        f"re-anchored {s['resyncs']}×; CPU {s['cpu_percent']:.1f} % | rclpy 1 kHz timer: "
        f"{b['ticks_per_s']:.0f} ticks/s, "
        f"missed {b['missed']}; p99 {b['jitter_p99_ms']:.2f} ms; CPU {b['cpu_percent']:.1f} % "
        f"| p99 {r['jitter_p99_vs_timer']:.2f}×, CPU {r['cpu_vs_timer']:.2f}× timer |"
    )
    if "simulator_fifo" in res:
        q = res["simulator_fifo"]
        rows.append(
            f"| pacing as above, simulator + listener under `chrt -f 10` (SCHED_FIFO) | drift "
            f"{q['drift_ms']:+.3f} ms; jitter p50 {q['jitter_p50_ms']:.2f} / p99 "
            f"{q['jitter_p99_ms']:.2f} / max {q['jitter_max_ms']:.1f} ms; missed {q['missed']}; "
            f"CPU {q['cpu_percent']:.1f} % | the same at normal priority (row above) | p99 "
            f"{_ratio(q['jitter_p99_ms'], s['jitter_p99_ms']):.2g}× normal |"
        )
    ls, lb = s["latency"], b["latency"]
    rows.append(
        f"| latency, event → first perturbed sample ({ls['events']} events) | p50 "
        f"{ls['p50_ms']:.2f} / p99 {ls['p99_ms']:.2f} ms | ping → pong echo: p50 "
        f"{lb['p50_ms']:.2f} / p99 {lb['p99_ms']:.2f} ms | {r['latency_p50_vs_echo']:.2f}× echo |"
    )
    f, bare = res["faster"], res["bare"]
    last, fr = f["runs"][-1], res.get("free_run")  # the last run is the failed one, if any
    tail = "" if last["ok"] else (
        f"; at {last['rate_factor']:g}×: {last['achieved_rate_factor']:.1f}× achieved, "
        f"{last['lost']} lost"
    )  # fmt: skip
    free = f"; free-run {fr['achieved_rate_factor']:.1f}×, {fr['lost']} lost" if fr else ""
    rows.append(
        f"| faster than real time, simulator + recorder, 1 kHz (goal ≥ 10×) | "
        f"{f['best']:g}× lossless{tail}{free} | bare pub/sub pair: "
        f"{bare['best'] / (MSGS_PER_SAMPLE * 1000):.1f}× ({bare['best']:,.0f} msg/s) | "
        f"{r['rate_factor_vs_bare_pair']:.2f}× bare |"
    )
    rec, w = res["recorder"], res["writers"]
    us = rec["runs"][0]["sink_cpu_us_per_msg"], bare["runs"][0]["sink_cpu_us_per_msg"]
    rows.append(
        f"| recorder capacity, 4 telemetry topics | {rec['best']:,.0f} msg/s lossless "
        f"({us[0]:.0f} µs CPU/msg) | bare subscriber {bare['best']:,.0f} msg/s ({us[1]:.0f} "
        f"µs/msg); mcap add_message {w['mcap_raw_msgs_per_s']:,.0f} msg/s, BagWriter.write "
        f"{w['bagwriter_msgs_per_s']:,.0f} | {r['recorder_vs_bare_subscriber']:.2f}× bare, "
        f"{r['recorder_vs_mcap_raw']:.2f}× mcap |"
    )
    run0 = f["runs"][0]
    rows.append(
        f"| bag size, 1 kHz, zstd | {run0['bag_bytes_per_sim_min'] / 1e6:.2f} MB per sim minute "
        f"| CDR payload {run0['payload_bytes_per_sim_min'] / 1e6:.2f} MB/min | "
        f"{r['bag_vs_payload']:.2f}× payload |"
    )
    m = res["memory"]["nodes"]
    base = m[BARE_NODE]
    nodes = ", ".join(
        f"{n} {v['start_mb']:.0f}→{v['end_mb']:.0f}" for n, v in m.items() if n != BARE_NODE
    )
    rows.append(
        f"| memory, RSS MB after {res['memory']['seconds']:.0f} s (should be flat) | {nodes} | "
        f"bare rclpy node {base['start_mb']:.0f}→{base['end_mb']:.0f} | worst "
        f"{r['rss_end_over_start_worst']:.2f}× (bare {base['end_over_start']:.2f}×) |"
    )
    return rows
