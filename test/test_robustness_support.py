"""Helpers shared by the robustness tests (test_robustness_*.py): processes, a DDS probe, a
service call (polling through the shared :func:`helpers.wait_for`).

No tests here. Nodes run as their installed executables; the probe is a real rclpy node in the
test process, spun by an EventsExecutor in a thread.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from helpers import wait_for

BIN = Path(sys.executable).parent
NODES = ("simulator", "pulse_injector", "flutter_monitor", "recorder", "rerun_bridge")
ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"


class Proc:
    """A node process with its stdout/stderr in files."""

    def __init__(self, name: str, args, env: dict, log_dir: Path, tag: str = "", **popen):
        self.name = name
        log_dir.mkdir(parents=True, exist_ok=True)
        stem = log_dir / f"{name}{tag}"
        self.out_path, self.err_path = Path(f"{stem}.out"), Path(f"{stem}.err")
        self._out, self._err = open(self.out_path, "w"), open(self.err_path, "w")
        cmd = [str(BIN / name), *args]
        self.p = subprocess.Popen(
            cmd, env=env, stdin=subprocess.DEVNULL, stdout=self._out, stderr=self._err, **popen
        )
        self.pid = self.p.pid

    def poll(self):
        return self.p.poll()

    def stop(self, sig=signal.SIGINT, timeout: float = 20.0) -> int:
        """Send ``sig`` (if still running) and wait; SIGKILL after ``timeout`` (then raise)."""
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            rc = self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
            raise AssertionError(f"{self.name} ignored {sig!r} for {timeout} s") from None
        finally:
            self._out.close()
            self._err.close()
        return rc

    def kill(self):
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()
        self._out.close()
        self._err.close()

    @property
    def err(self) -> str:
        return self.err_path.read_text(errors="replace")

    @property
    def out(self) -> str:
        return self.out_path.read_text(errors="replace")


def ros_args(config: str | Path | None = None, *params: str) -> list[str]:
    """``--ros-args [--params-file F] -p a:=b ...``."""
    args = ["--ros-args"]
    if config is not None:
        args += ["--params-file", str(config)]
    for p in params:
        args += ["-p", p]
    return args


class Probe:
    """A test node: records messages per topic (with receive time), publishes events."""

    def __init__(self, name: str = "probe"):
        import rclpy
        from rclpy.experimental import EventsExecutor

        self.node = rclpy.create_node(f"{name}_{os.getpid()}_{int(time.monotonic() * 1e3)}")
        self.got: dict[str, list] = {}
        self.lock = threading.Lock()
        self.ex = EventsExecutor()
        self.ex.add_node(self.node)
        self.halt = threading.Event()
        self._pub_events = None
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.halt.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def subscribe(self, topic: str, msg_type, qos):
        self.got.setdefault(topic, [])
        out = self.got[topic]
        self.node.create_subscription(
            msg_type, topic, lambda m: out.append((time.monotonic(), m)), qos
        )

    def msgs(self, topic: str) -> list:
        return [m for _, m in list(self.got.get(topic, []))]

    def count(self, topic: str) -> int:
        return len(self.got.get(topic, []))

    def publish_event(self, text: str):
        from std_msgs.msg import String

        from aeroelastic_ros.nodes import qos

        if self._pub_events is None:
            self._pub_events = self.node.create_publisher(String, "/wing/events", qos.EVENTS)
            # events are volatile: one published before the simulator's subscription matched
            # this new publisher is lost (seen under load), so give the match up to 10 s
            end = time.monotonic() + 10.0
            while self._pub_events.get_subscription_count() == 0 and time.monotonic() < end:
                time.sleep(0.02)
        self._pub_events.publish(String(data=text))

    def event(self, **fields):
        self.publish_event(json.dumps({"schema": "aeroelastic_ros/event@1", **fields}))

    def feedback(self) -> list[dict]:
        return [json.loads(m.data) for m in self.msgs("/wing/event_feedback")]

    def statuses(self, name: str) -> list:
        return [s for m in self.msgs("/diagnostics") for s in m.status if s.name == name]

    def close(self):
        self.halt.set()
        self.thread.join(timeout=5.0)
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


def call(future, timeout: float = 10.0):
    """The result of an rclpy future (the probe's executor completes it)."""
    wait_for(future.done, timeout, "a service response")
    return future.result()


def one_line_error(stderr: str, prefix: str) -> str:
    """The single non-empty stderr line, which must start with ``prefix``; AssertionError else."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr, stderr[-3000:]
    assert len(lines) == 1, lines
    assert lines[0].startswith(prefix), lines
    return lines[0]
