"""Stopping the composed system (issue 13, items 1 and 7): one SIGINT, SIGTERM or SIGHUP to
``aeroelastic-ros run`` or ``aeroelastic-ros flight-test`` stops every node it started, closes the
bag (``metadata.yaml``) and the .rrd, prints the summary so far (flight-test) and exits 128 + the
signal; a launcher killed with SIGKILL leaves no node behind (Linux's parent-death signal,
nodes/entry.py) and a closed bag; a Ctrl-C to the monitor's process group while it starts prints
no traceback from its worker process.

The signal goes to the command's process group, as a terminal's Ctrl-C does: the nodes run in
their own groups, so only the launcher gets it. Each node's stop time (signal to process gone) is
measured and printed; the assertion is that one signal is enough (no escalation), not a time.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import wait_for
from test_robustness_support import CONFIG, NODES, Proc, ros_args

BIN = Path(sys.executable).parent
BASELINE_RUN = "35 s after one SIGINT nothing had moved, five nodes at ~2 cores; a second gave "
BASELINE_RUN += "'rcl node's context is invalid'; SIGTERM left five orphans of init"
# The table of docs/robustness.md (test_robustness_table.py): attack, count tried, before, now.
RUN_SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
FLIGHT_CASES = [(signal.SIGINT, "flight"), (signal.SIGTERM, "flight"), (signal.SIGHUP, "start")]
# (from, s after it): the monitor's stop handlers in (its imports), its worker process started
STARTUP_CASES = [("handlers", 0.0), ("handlers", 0.5)]
STARTUP_CASES += [("worker", t) for t in (0.0, 0.02, 0.1, 0.3, 0.6, 1.0, 2.0)]
ATTACKS = [
    ("one SIGINT, SIGTERM or SIGHUP to the process group of `aeroelastic-ros run`",
     len(RUN_SIGNALS), BASELINE_RUN, "exit 130/143/129; every node gone, none needed a second "
     "signal; bag with metadata.yaml, .rrd verified; stop times printed by the test"),
    ("one SIGINT/SIGTERM during the flight, one SIGHUP during start-up, to `flight-test`",
     len(FLIGHT_CASES), BASELINE_RUN, "exit 130/143/129 with the summary so far; every node "
     "and the monitor's worker gone; bag with metadata.yaml, .rrd verified"),
    ("SIGKILL to the launcher of `run` and of `flight-test`", 2,
     "(parent-death signal not tested; with SIGTERM as that signal Linux sends it once per "
     "thread of the dying launcher: the second SIGTERM was the forced stop, the recorder died "
     "in its close by KeyboardInterrupt, no metadata.yaml)",
     "every node stops (SIGUSR1 as the parent-death signal, only sets the stop flag); bag "
     "closed with metadata.yaml"),
    ("Ctrl-C (SIGINT to the process group) to flutter_monitor while it imports and 0-2 s "
     "after its worker process started", len(STARTUP_CASES),
     "KeyboardInterrupt traceback from multiprocessing/spawn.py in 4 runs",
     "exit 0, no traceback, the worker gone"),
]  # fmt: skip


def _children(pid: int) -> list[int]:
    out = []
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{tid}/children") as f:
                out += [int(c) for c in f.read().split()]
    except OSError:
        pass
    return out


def descendants(pid: int) -> dict[int, str]:
    """{pid: executable name} of every process below ``pid``."""
    out, todo = {}, _children(pid)
    while todo:
        c = todo.pop()
        try:
            with open(f"/proc/{c}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
        except OSError:
            continue
        names = [Path(a.decode(errors="replace")).name for a in argv[:2]]
        out[c] = next((n for n in names if n in NODES), names[0])
        todo += _children(c)
    return out


def gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in "ZX"
    except OSError:
        return True


class Command:
    """An ``aeroelastic-ros`` command in its own process group (the terminal's foreground job),
    its output in a file; as a context manager, nothing of it outlives the test."""

    def __init__(self, args: list[str], tmp: Path, env: dict):
        self.log = tmp / "command.log"
        self._f = open(self.log, "w")
        self.p = subprocess.Popen([str(BIN / "aeroelastic-ros"), *args], env=env,
                                  stdin=subprocess.DEVNULL, stdout=self._f,
                                  stderr=subprocess.STDOUT, process_group=0)  # fmt: skip
        self.seen: dict[int, str] = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for pid in [*descendants(self.p.pid), *self.seen, self.p.pid]:
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)
        self.p.wait(timeout=30)
        self._f.close()

    @property
    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_for(self, words: str, timeout: float = 240.0) -> None:
        wait_for(lambda: words in self.text or self.p.poll() is not None, timeout, repr(words))
        assert self.p.poll() is None, f"exited {self.p.returncode} early:\n{self.text[-3000:]}"

    def stop(self, sig, group: bool = True) -> tuple[int, dict[str, float]]:
        """Send ``sig`` once; (exit code, {process: seconds until it was gone})."""
        tree = self.seen = descendants(self.p.pid)
        t0 = time.monotonic()
        os.killpg(self.p.pid, sig) if group else self.p.send_signal(sig)
        stopped: dict[int, float] = {}
        end = t0 + 60.0
        while time.monotonic() < end and (len(stopped) < len(tree) or self.p.poll() is None):
            for pid in tree:
                if pid not in stopped and gone(pid):
                    stopped[pid] = time.monotonic() - t0
            time.sleep(0.005)
        left = [tree[p] for p in tree if p not in stopped]
        assert not left, f"still running 60 s after {sig!r}: {left}\n{self.text[-3000:]}"
        rc = self.p.wait(timeout=30)
        times = {f"{tree[p]}[{p}]": round(t, 2) for p, t in stopped.items()}
        print(f"{sig!r}: stop times (s) {times}")
        return rc, times


def check_closed(bag: Path, rrd: Path | None, telemetry: bool | None = True) -> None:
    """The bag folder finished (metadata.yaml, every file with its summary), the .rrd valid."""
    from aeroelastic_ros.bag.reader import Bag

    b = Bag(str(bag))
    assert b.finished, b.note()
    if telemetry is not None:  # (None: stopped while the simulator starts; either may be)
        assert ("/wing/joint_states" in b.topics) == telemetry, b.topics
    if rrd is not None:
        r = subprocess.run([str(BIN / "rerun"), "rrd", "verify", str(rrd)],
                           capture_output=True, text=True)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]


def check_nodes(times: dict, text: str, started=NODES, killed_launcher: bool = False) -> None:
    assert {k.split("[")[0] for k in times} >= set(started), times
    if "flutter_monitor" in started:
        assert len(times) > len(started), times  # and its worker (and resource tracker)
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text[-4000:]
    if not killed_launcher:  # the launcher saw each honour its first signal
        assert "all stopped cleanly" in text and "still running" not in text, text[-3000:]


def run_args(tmp: Path) -> list[str]:
    return ["run", str(CONFIG / "default.yaml"), "--ros-args",
            "-p", f"recorder:output:={tmp / 'bag'}", "-p", "rerun_bridge:mode:=save",
            "-p", f"rerun_bridge:rrd_path:={tmp / 'run.rrd'}"]  # fmt: skip


@pytest.fixture
def env(tmp_path):
    return dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")


@pytest.mark.parametrize("sig", RUN_SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_one_signal_stops_run_its_nodes_and_closes_the_bag(sig, tmp_path, env):
    with Command(run_args(tmp_path), tmp_path, env) as cmd:
        cmd.wait_for("recording /wing/joint_states")  # the simulator publishes: sim time runs
        time.sleep(1.0)
        rc, times = cmd.stop(sig)
    assert rc == 128 + sig, (rc, cmd.text[-3000:])
    check_nodes(times, cmd.text)
    check_closed(tmp_path / "bag", tmp_path / "run.rrd")


def flight_args(tmp: Path) -> list[str]:
    return ["flight-test", str(CONFIG / "default.yaml"), "--bags", str(tmp), "--run", "r",
            "--step-s", "1.5"]  # fmt: skip


FLIGHT_IDS = [f"{signal.Signals(s).name}-{w}" for s, w in FLIGHT_CASES]


@pytest.mark.parametrize("sig,when", FLIGHT_CASES, ids=FLIGHT_IDS)
def test_one_signal_stops_the_flight_test_with_the_summary_so_far(sig, when, tmp_path, env):
    with Command(flight_args(tmp_path), tmp_path, env) as cmd:
        if when == "flight":
            cmd.wait_for("[flight-test] step 2/")
        else:  # the followers are starting; the launcher waits for them before the simulator
            cmd.wait_for("recording to")
        rc, times = cmd.stop(sig)
    text = cmd.text
    assert rc == 128 + sig, (rc, text[-3000:])
    assert f"[flight-test] stopped by {signal.Signals(sig).name}" in text, text[-3000:]
    started = NODES if when == "flight" else [n for n in NODES if f"[{n}]" in text]
    check_nodes(times, text, started)
    assert "computed flutter speed (state space)" in text, text[-3000:]  # the summary
    if when == "flight":
        assert "   1 " in text.split("step     speed")[-1], text[-2000:]  # step 1's row
    assert f"wrote {tmp_path / 'r'}/" in text, text[-2000:]
    bridge_up = "logging to rerun" in text
    assert bridge_up == (f"wrote {tmp_path / 'r.rrd'}" in text), text[-2000:]
    check_closed(tmp_path / "r", tmp_path / "r.rrd" if bridge_up else None,
                 telemetry=None if "simulator" in started else False)  # fmt: skip


@pytest.mark.parametrize("command", ["run", "flight-test"])
def test_a_launcher_killed_with_sigkill_leaves_no_node_and_a_closed_bag(command, tmp_path, env):
    args, bag = (run_args(tmp_path), "bag") if command == "run" else (flight_args(tmp_path), "r")
    with Command(args, tmp_path, env) as cmd:
        cmd.wait_for("recording /wing/joint_states")
        if command == "flight-test":
            cmd.wait_for("step 1/")
        time.sleep(1.0)
        rc, times = cmd.stop(signal.SIGKILL, group=False)  # the launcher alone
    assert rc == -signal.SIGKILL
    check_nodes(times, cmd.text, killed_launcher=True)
    logs = "".join(p.read_text(errors="replace") for p in (tmp_path / "ros_log").glob("*.log"))
    assert "[recorder]: closed" in logs, logs[-3000:]  # the node's own log file: its output
    assert "Traceback" not in logs, logs[-3000:]
    check_closed(tmp_path / bag, None)  # (the .rrd too, but the bridge does not log its close)


def _mask(pid: int, field: str) -> int:
    try:
        with open(f"/proc/{pid}/status") as f:
            return int(next(ln for ln in f if ln.startswith(field + ":")).split()[1], 16)
    except (OSError, StopIteration):
        return 0


def _bit(sig) -> int:
    return 1 << (sig - 1)


STARTUP_IDS = [f"{w}+{t}s" for w, t in STARTUP_CASES]


@pytest.mark.parametrize("when,offset_s", STARTUP_CASES, ids=STARTUP_IDS)
def test_ctrl_c_to_the_monitors_group_during_start_up_prints_no_traceback(when, offset_s, tmp_path,
                                                                          env):  # fmt: skip
    """The worker process is spawned in the monitor's constructor with SIGINT ignored from its
    exec on (core/sweep_worker.py); a SIGINT to the whole group (monitor and worker), while the
    monitor imports or while its worker starts, stops the monitor alone: exit 0, no traceback."""
    p = Proc("flutter_monitor", ros_args(CONFIG / "default.yaml", "use_sim_time:=true"), env,
             tmp_path, process_group=0)  # fmt: skip
    workers: dict = {}
    try:
        if when == "handlers":
            wait_for(lambda: _mask(p.pid, "SigCgt") & _bit(signal.SIGTERM) or p.poll() is not None,
                     60, "the stop handlers")  # fmt: skip
        else:  # the worker exists: it is importing multiprocessing, numpy, scipy
            workers = wait_for(lambda: descendants(p.pid) or p.poll() is not None, 120, "worker")
            assert p.poll() is None, p.err[-2000:]
            for w in workers:  # SIGINT ignored in the worker (or blocked), caught in the monitor
                assert (_mask(w, "SigBlk") | _mask(w, "SigIgn")) & _bit(signal.SIGINT), w
            assert _mask(p.pid, "SigCgt") & _bit(signal.SIGINT)
        time.sleep(offset_s)
        workers = {**workers, **descendants(p.pid)}
        os.killpg(p.pid, signal.SIGINT)
        p.p.wait(timeout=60)
        time.sleep(0.5)
    finally:
        rc = p.stop(signal.SIGKILL)  # (the code it exited with, unless it hung)
    text = p.err + p.out
    assert rc == 0, (rc, text[-3000:])
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text[-3000:]
    assert all(gone(w) for w in workers), workers
