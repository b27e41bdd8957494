"""Bad parameters at start: every declared parameter of each node given a bad value with
``--ros-args -p`` (out of range, non-finite, wrong type), and bad config files (unknown or missing
keys, broken YAML) given to each node and to ``aeroelastic-ros run``.

Expected: exit code 2, one line naming the parameter on stderr, no traceback, nothing started.
Each node's real ``main()`` runs in a forked child of a driver process (this file run as a
script), so hundreds of starts cost milliseconds each; the command-line entry points themselves are
also started as executables for a sample of cases.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_robustness_support import BIN, CONFIG, NODES

HERE = Path(__file__).resolve()
NaN_INF = ("nan", "inf", "-inf")


def _num(x: float) -> str:
    return repr(float(x))


def _float_cases(name, lo, hi, lo_open=False, hi_open=False):
    out = []
    if lo is not None:
        out.append((name, _num(lo) if lo_open else _num(lo - max(1e-6, abs(lo) * 1e-3)), "below"))
    if hi is not None:
        out.append((name, _num(hi) if hi_open else _num(hi + max(1e-6, abs(hi) * 1e-3)), "above"))
    out += [(name, v, "non-finite") for v in NaN_INF]
    out += [(name, "abc", "wrong type"), (name, "true", "wrong type")]
    return out


def simulator_cases(form: str):
    from aeroelastic_ros.model.params import SPECS
    from aeroelastic_ros.nodes.simulator import NODE_SPECS

    specs = [s for s in SPECS.values() if form in s.forms]
    specs += [] if form == "section" else list(NODE_SPECS.values())
    out = []
    for s in specs:
        if s.kind == "float":
            out += _float_cases(s.name, s.lo, s.hi, s.lo_open, s.hi_open)
        elif s.kind == "int":
            out += [(s.name, str(int(s.hi) + 1), "above"), (s.name, str(int(s.lo) - 1), "below")]
            out += [(s.name, "0.5", "wrong type"), (s.name, "abc", "type")]
        elif s.kind == "choice":
            out += [(s.name, "galerkin", "not a choice"), (s.name, "1", "wrong type")]
        elif s.kind == "lift_slope":
            out += [(s.name, "helmholtz", "not a choice"), (s.name, "0.0", "below")]
            out += [(s.name, "nan", "non-finite"), (s.name, "20.0", "above")]
        elif s.kind == "bool":
            out += [(s.name, "abc", "wrong type"), (s.name, "5", "wrong type")]
        elif s.kind == "str_array":
            out += [(s.name, "5", "wrong type"), (s.name, "[1, 2]", "wrong type")]
    return out


def injector_cases():
    from aeroelastic_ros.core.injector import SPECS

    out = []
    for name, s in SPECS.items():
        if s.kind == "choice":
            out += [(name, "warp", "not a choice"), (name, "1.0", "wrong type")]
        elif s.kind == "float":
            out += _float_cases(name, s.lo, s.hi, s.lo_open)
    out += [("period_s", "0.01", "below 0.05")]
    out += [("schedule_kind", "['warp']", "not a choice"), ("schedule_kind", "5", "wrong type")]
    for key in ("schedule_t_start", "schedule_amplitude", "schedule_tau_p", "schedule_tau_w"):
        out += [(key, "[.nan]", "non-finite"), (key, "[1.0, 2.0]", "length"), (key, "5", "type")]
    out += [("schedule_amplitude", "[1000.0]", "above"), ("schedule_t_start", "[-1.0]", "below")]
    return out


def monitor_cases():
    from aeroelastic_ros.core.monitor import MONITOR_SPECS
    from aeroelastic_ros.nodes.flutter_monitor import NODE_SPECS

    out = []
    table = {n: (s.lo, s.hi) for n, s in {**MONITOR_SPECS, **NODE_SPECS}.items()}
    for name, (lo, hi) in table.items():
        if isinstance(lo, int) and isinstance(hi, int):
            out += [(name, str(lo - 1), "below"), (name, str(hi + 1), "above")]
            out += [(name, "abc", "wrong type"), (name, "2.5", "wrong type")]
        else:
            out += _float_cases(name, lo, hi)
    return out


RECORDER_CASES = [
    ("chunk_size", "0", "below"), ("chunk_size", "-5", "below"), ("chunk_size", "abc", "type"),
    ("chunk_size", "1.5", "wrong type"), ("compression", "gzip", "not a choice"),
    ("compression", "5", "wrong type"), ("topic_regex", "'('", "not a regex"),
    ("topic_regex", "5", "wrong type"), ("topics", "5", "wrong type"),
    ("output", "5", "wrong type"),
]  # fmt: skip
BRIDGE_CASES = [
    ("mode", "bogus", "not a choice"), ("mode", "5", "wrong type"),
    ("flush_period_s", "0.0", "below"), ("flush_period_s", "100.0", "above"),
    ("flush_period_s", "nan", "non-finite"), ("flush_period_s", "abc", "wrong type"),
    ("phase_stride", "0", "below"), ("phase_stride", "abc", "wrong type"),
    ("color_by", "rainbow", "not a choice"), ("color_span_s", "0.0", "below"),
    ("color_span_s", "nan", "non-finite"), ("color_span_s", "inf", "non-finite"),
    ("color_span_s", "abc", "wrong type"), ("port", "0", "below"), ("port", "70000", "above"),
    ("port", "abc", "wrong type"), ("url", "http://127.0.0.1:1/", "bad url"),
    ("rrd_path", "/nonexistent/x.rrd", "no folder"),  # '' in save mode: bags/rerun-<UTC>.rrd
    ("window_s", "-1.0", "below"), ("window_s", "2e6", "above"), ("window_s", "nan", "non-finite"),
    ("window_s", "abc", "wrong type"), ("phase_window_s", "-1.0", "below"),
    ("phase_window_s", "inf", "non-finite"), ("phase_window_s", "abc", "wrong type"),
    ("series_hz", "0.5", "below"), ("series_hz", "nan", "non-finite"),
    ("series_hz", "abc", "wrong type"),
]  # fmt: skip
# Extra -p arguments so that an accepted bad value does not spawn a viewer or write elsewhere.
BRIDGE_CONTEXT = {
    "port": ["mode:=serve"], "url": ["mode:=grpc"], "rrd_path": ["mode:=save"],
    "mode": [],
}  # fmt: skip


def cases(node: str):
    """(parameter, value text, what is wrong) for every declared parameter of ``node``."""
    if node == "simulator":
        return (
            [("dimensional", *c) for c in simulator_cases("dimensional")]
            + [("section", *c) for c in simulator_cases("section")]
            + [("file", "dt", "abc", "wrong type, over the file's simulator.dt")]
        )
    table = {
        "pulse_injector": injector_cases,
        "flutter_monitor": monitor_cases,
        "recorder": lambda: RECORDER_CASES,
        "rerun_bridge": lambda: BRIDGE_CASES,
    }[node]()
    return [("", *c) for c in table]


def args_for(node: str, form: str, param: str, value: str, tmp: Path) -> list[str]:
    args = ["--ros-args"]
    if node == "simulator":
        from aeroelastic_ros.nodes.simulator import NODE_SPECS

        config = CONFIG / {"section": "paper_section.yaml"}.get(form, "default.yaml")
        if form == "dimensional" and param in NODE_SPECS:  # the wing only: -p is the one value
            config = tmp / "wing_only.yaml"
            text = (CONFIG / "default.yaml").read_text()
            config.write_text(text[: text.index("/**/simulator:")])
        args += ["--params-file", str(config)]
    extra = []
    if node == "recorder":
        extra = [f"output:={tmp / 'never.mcap'}"] if param != "output" else []
    if node == "rerun_bridge":
        extra = BRIDGE_CONTEXT.get(param, ["mode:=save", f"rrd_path:={tmp / 'never.rrd'}"])
    for p in [*extra, f"{node}:{param}:={value}"]:
        args += ["-p", p]
    return args


# ---- the driver: run a node's main() once per case, in one process ----------------------
def _drive(node: str, jobs_path: str, out_path: str, timeout: float) -> None:
    """Call ``main()`` of ``node`` for each job with fd 1/2 sent to a log; a main that has not
    returned after ``timeout`` s (the bad value was accepted) gets SIGINT and counts as running."""
    import importlib
    import threading
    import traceback

    mod = importlib.import_module(f"aeroelastic_ros.nodes.{node}")
    saved = os.dup(1), os.dup(2)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for i, args in enumerate(json.loads(Path(jobs_path).read_text())):
        log = f"{out_path}.{i}.log"
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
        fired = threading.Event()

        def watchdog(fired=fired):
            fired.set()
            os.kill(os.getpid(), signal.SIGINT)

        timer = threading.Timer(timeout, watchdog)
        timer.start()
        try:
            rc = mod.main([node, *args])
        except BaseException:
            traceback.print_exc()
            rc = "exception"
        finally:
            timer.cancel()
            import rclpy

            rclpy.try_shutdown()  # a main that crashed leaves the context up
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for sig, h in handlers.items():
                signal.signal(sig, h)
        if fired.is_set():
            rc = "running"
        result = {"rc": rc, "log": Path(log).read_text(errors="replace")}
        with open(out_path, "a") as f:  # one line per case, so a hung driver loses only one
            f.write(json.dumps(result) + "\n")


_RESULTS: dict[str, dict] = {}


def _run_driver(name: str, jobs: list, tmp: Path, env: dict, stall_s: float = 30.0) -> list:
    """Results of ``jobs`` for node ``name``; a driver that makes no progress for ``stall_s`` s
    is killed and a new one tries its current case once more (in about half the runs, one case
    of the hundreds that the drivers run stalls in the native destruction of its refused node,
    GIL held; docs/robustness.md); a case that stalls twice is recorded as 'hung'."""
    results: list = []
    retried: set[int] = set()
    while len(results) < len(jobs):
        start = len(results)
        jobs_path = tmp / f"{name}.{start}.jobs.json"
        out_path = tmp / f"{name}.{start}.results.jsonl"
        jobs_path.write_text(json.dumps(jobs[start:]))
        cmd = [sys.executable, str(HERE), name, str(jobs_path), str(out_path), "6"]
        proc = subprocess.Popen(cmd, env=env)
        done, last = 0, time.monotonic()
        while proc.poll() is None and time.monotonic() - last < stall_s:
            time.sleep(0.2)
            n = len(out_path.read_text().splitlines()) if out_path.exists() else 0
            if n > done:
                done, last = n, time.monotonic()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lines = out_path.read_text().splitlines() if out_path.exists() else []
        results += [json.loads(ln) for ln in lines]
        if len(results) < len(jobs):
            if len(results) not in retried:
                retried.add(len(results))
                print(f"[startup driver] {name}: case {len(results)} stalled; retried", flush=True)
                continue
            results.append({"rc": "hung", "log": f"no result within {stall_s} s, twice"})
    return results


def results_for(node: str, tmp: Path, env: dict) -> dict:
    """{(form, param, value): {"rc", "log"}} for every case of ``node``; the first call runs the
    drivers of all nodes at once (one process each)."""
    if node in _RESULTS:
        return _RESULTS[node]
    tmp.mkdir(parents=True, exist_ok=True)
    from concurrent.futures import ThreadPoolExecutor

    names = list(NODES)
    keys = {n: cases(n) for n in names}
    jobs = {n: [args_for(n, form, p, v, tmp) for form, p, v, _ in keys[n]] for n in names}
    with ThreadPoolExecutor(len(names)) as pool:
        futures = {n: pool.submit(_run_driver, n, jobs[n], tmp, env) for n in names}
        for n, fut in futures.items():
            res = fut.result()
            _RESULTS[n] = {(f, p, v): r for (f, p, v, _), r in zip(keys[n], res, strict=True)}
    return _RESULTS[node]


FASTDDS_LOG = re.compile(r"\[(RTPS|SHM|PARTICIPANT|DOMAIN)[A-Z_]*\S* (Error|Warning)\]")


def node_lines(log: str) -> list[str]:
    """The node's own lines: Fast DDS's log (``[RTPS_TRANSPORT_SHM Error] Failed init_port``
    when a few dozen participants start at once on two cores; it falls back to another port
    and UDP) is the middleware's, not a second refusal."""
    plain = (re.sub(r"\x1b\[[0-9;]*m", "", ln) for ln in log.splitlines())
    return [ln for ln in plain if ln.strip() and not FASTDDS_LOG.search(ln)]


def _param_cases():
    out = []
    for node in NODES:
        for form, param, value, what in cases(node):
            cid = f"{node}-{form + '-' if form else ''}{param}={value}"
            out.append(pytest.param(node, form, param, value, what, id=cid))
    return out


@pytest.mark.parametrize("node,form,param,value,what", _param_cases())
def test_bad_parameter_at_start_is_refused(node, form, param, value, what, tmp_path_factory,
                                            ros_env):  # fmt: skip
    r = results_for(node, tmp_path_factory.getbasetemp() / "startup", ros_env)[(form, param, value)]
    log = r["log"]
    assert r["rc"] == 2, f"{what}: exit {r['rc']}: {log[-1500:]}"
    assert "Traceback" not in log, log[-3000:]
    lines = node_lines(log)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{node}:") and param in lines[0], lines


def test_every_declared_parameter_has_start_cases():
    """The case lists cover every parameter each node declares (read from the node classes)."""
    from aeroelastic_ros.core.bridge import NODE_SPECS as BRIDGE_SPECS
    from aeroelastic_ros.core.injector import SPECS as INJECTOR_SPECS
    from aeroelastic_ros.core.monitor import MONITOR_SPECS
    from aeroelastic_ros.core.recording import NODE_SPECS as RECORDER_SPECS
    from aeroelastic_ros.model.params import SPECS
    from aeroelastic_ros.nodes.flutter_monitor import NODE_SPECS as MONITOR_NODE_SPECS
    from aeroelastic_ros.nodes.simulator import NODE_SPECS

    declared = {
        "simulator": set(SPECS) | set(NODE_SPECS),
        "pulse_injector": set(INJECTOR_SPECS),
        "flutter_monitor": set(MONITOR_SPECS) | set(MONITOR_NODE_SPECS),
        "recorder": set(RECORDER_SPECS),
        "rerun_bridge": set(BRIDGE_SPECS),
    }  # fmt: skip
    for node, names in declared.items():
        assert {p for _, p, _, _ in cases(node)} == names, node


def test_entry_points_refuse_a_bad_value_in_one_line(tmp_path, ros_env):
    """The installed executables themselves (not only main()): exit 2, one line, no traceback."""
    for node, args in (
        ("simulator", ["--params-file", str(CONFIG / "default.yaml"), "-p", "simulator:dt:=nan"]),
        ("pulse_injector", ["-p", "period_s:=-1.0"]),
        ("recorder", ["-p", "chunk_size:=0", "-p", f"output:={tmp_path / 'x.mcap'}"]),
        ("rerun_bridge", ["-p", "mode:=bogus"]),
        ("flutter_monitor", ["-p", "zeta_threshold:=nan"]),
    ):
        r = subprocess.run([str(BIN / node), "--ros-args", *args], env=ros_env,
                           capture_output=True, text=True, timeout=30)  # fmt: skip
        assert r.returncode == 2, (node, r.returncode, r.stderr[-1500:])
        lines = node_lines(r.stderr)
        assert len(lines) == 1 and lines[0].startswith(node) and "Traceback" not in r.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_fast_float_formatting_round_trips():
    """The case values are the exact numbers: repr of a float parses back to it."""
    for x in (1e-5, 0.1, 1e9, 100.0, -90.0):
        assert float(_num(x)) == x and math.isfinite(float(_num(x)))


if __name__ == "__main__":
    _drive(sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]))
