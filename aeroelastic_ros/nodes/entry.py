"""Console entry points of the nodes. While the node's module (rclpy, numpy, scipy, rerun: about a
second, much more on a loaded machine) is imported, nothing is started yet, so a SIGINT/SIGTERM
ends the process at once; from then on the stop handlers only set a flag, so a signal at any later
moment of start-up stops the node quietly (:func:`.runner.install_stop_handlers`). Once ``main()``
has shut the node down, the process ends without the interpreter's teardown."""

from __future__ import annotations

import importlib
import os
import signal
import sys

from . import runner

PARENT_DIED = signal.SIGUSR1  # Linux's parent-death signal, as the nodes ask for it


def _on_parent_died(signum, frame) -> None:
    runner.STOP.set()  # never the forced stop: Linux sends it again for each parent thread


def _quit_at_once(signum, frame) -> None:
    os._exit(0)  # while the node's module is imported: nothing is started, nothing to close


def _follow_parent() -> bool:
    """Started by aeroelastic_ros's launcher (``AEROELASTIC_PARENT_PID``): stop when it dies, even
    by SIGKILL, as on a SIGTERM. Linux's parent-death signal is sent each time the child is handed
    to another thread of the dying parent (one per thread: the launcher's output readers), so it
    is a signal of its own that only sets the stop flag; a repeated SIGTERM would be the forced
    stop (:func:`.runner._on_signal`) and break the bag's close. False: the launcher is gone."""
    want = os.environ.get("AEROELASTIC_PARENT_PID", "")
    if not want.isdigit() or not sys.platform.startswith("linux"):
        return True
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, PARENT_DIED, 0, 0, 0)
    return os.getppid() == int(want)  # else it died before the prctl


def _exit(code: int) -> None:
    """End the process once ``main()`` has shut the node down (its bag or .rrd closed, its DDS
    participant deleted): the other threads joined and the atexit handlers run, as at a normal
    exit, but without the interpreter's teardown of every module and object, about 0.5 s of CPU
    per node, which five nodes stopping at once on a loaded machine spend together."""
    import atexit
    import threading

    for t in threading.enumerate():
        if t is not threading.main_thread() and not t.daemon:
            t.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _run(name: str) -> int:
    for sig in (signal.SIGINT, signal.SIGTERM, PARENT_DIED):
        signal.signal(sig, _quit_at_once)
    # started by the launcher with them blocked (launcher.STOP_SIGNALS): one that came during
    # the interpreter's start-up is pending and is taken now, by the handler above
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
    if not _follow_parent():
        return 0
    # one BLAS thread (before numpy loads OpenBLAS; the monitor's worker inherits it): the model's
    # matrices are small, and OpenBLAS threads spin against the 1 kHz loops on a shared machine
    # (a bootstrapped identification took 1.6 s of CPU with them, 0.25 s without)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    module = importlib.import_module(f"aeroelastic_ros.nodes.{name}")
    runner.install_stop_handlers()
    signal.signal(PARENT_DIED, _on_parent_died)
    _exit(int(module.main() or 0))
    return 0  # not reached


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
