"""Console entry points of the nodes: the stop handlers go in before the node's module (rclpy,
numpy, scipy, rerun: about a second) is imported, so a SIGINT/SIGTERM at any moment of start-up
stops the node quietly (:func:`aeroelastic_ros.nodes.runner.install_stop_handlers`)."""

from __future__ import annotations

import importlib
import os
import signal
import sys

from . import runner


def _follow_parent() -> None:
    """Started by aeroelastic_ros's launcher (``AEROELASTIC_PARENT_PID``): a SIGTERM when it dies,
    even by SIGKILL (Linux's parent-death signal), which stops the node as any SIGTERM does."""
    want = os.environ.get("AEROELASTIC_PARENT_PID", "")
    if not want.isdigit() or not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != int(want):  # the launcher died before the prctl
        os.kill(os.getpid(), signal.SIGTERM)


def _run(name: str) -> int:
    runner.install_stop_handlers()
    _follow_parent()
    module = importlib.import_module(f"aeroelastic_ros.nodes.{name}")
    if runner.STOP.is_set():  # stopped while importing: nothing was started
        return 0
    rc = module.main()
    # Python's exit puts SIG_DFL back for a Python handler (not for SIG_IGN): a repeated Ctrl-C
    # (ros2 launch forwards the terminal's) would then kill the finished node with -2
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return rc


def simulator() -> int:
    return _run("simulator")


def pulse_injector() -> int:
    return _run("pulse_injector")


def flutter_monitor() -> int:
    return _run("flutter_monitor")


def recorder() -> int:
    return _run("recorder")


def rerun_bridge() -> int:
    return _run("rerun_bridge")
