"""Console entry points of the nodes: the stop handlers go in before the node's module (rclpy,
numpy, scipy, rerun: about a second) is imported, so a SIGINT/SIGTERM at any moment of start-up
stops the node quietly (:func:`aeroelastic_ros.nodes.runner.install_stop_handlers`)."""

from __future__ import annotations

import importlib

from . import runner


def _run(name: str) -> int:
    runner.install_stop_handlers()
    module = importlib.import_module(f"aeroelastic_ros.nodes.{name}")
    if runner.STOP.is_set():  # stopped while importing: nothing was started
        return 0
    return module.main()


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
