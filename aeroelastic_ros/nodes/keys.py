"""The parameters each node takes in its own section of a params file, without ROS: the commands
(``flutter``, ``simulate``, ``run``, ``flight-test``) refuse what the nodes refuse, before
anything runs, with the nodes' own one-line message.

A node refuses a start-up key of its section that it did not declare, unless it is a wing key
(``SPECS``: they reach every node from ``/**``); its message lists ``allowed``, the set it hands
to :func:`aeroelastic_ros.nodes.runner.unknown_keys`. ``NODE_KEYS`` reads those sets from the
nodes' own Spec tables; test/test_robustness_input.py starts each node and compares its message
with the commands' word for word.
"""

from __future__ import annotations

from ..core import bridge, injector, monitor, recording, simulation
from ..model.config import ConfigError, param_lines, read_sections
from ..model.params import RENAMED, SPECS, renamed

ROS_KEYS = frozenset({"use_sim_time", "start_type_description_service"})  # rclpy declares them
NODE_KEYS: dict[str, frozenset[str]] = {  # node -> the ``allowed`` of its refusal
    "simulator": frozenset({*SPECS, *simulation.NODE_SPECS}),
    "pulse_injector": frozenset(injector.SPECS),
    "flutter_monitor": frozenset({*monitor.MONITOR_SPECS, *monitor.NODE_SPECS}),
    "recorder": frozenset(recording.NODE_SPECS),
    "rerun_bridge": frozenset(bridge.NODE_SPECS),
}
"""From the nodes' own Spec tables (ROS-free, in :mod:`aeroelastic_ros.core`)."""


def refusal(key: str, where: str, node: str, allowed) -> str:
    """The nodes' one line for an unknown key (``where``: ' (FILE:LINE)' or '')."""
    if key in RENAMED:
        return f"{renamed(key)}{where}"
    return f"unknown parameter '{key}'{where} for {node}: allowed {', '.join(sorted(allowed))}"


def _leaves(params: dict, prefix: str = "") -> list[str]:
    """Parameter names as rcl makes them: nested mappings joined by '.'."""
    out = []
    for k, v in params.items():
        name = f"{prefix}{k}"
        out += _leaves(v, name + ".") if isinstance(v, dict) and v else [name]
    return out


def check_node_sections(path: str) -> None:
    """ConfigError (the nodes' message, FILE:LINE) for a key that a node would refuse in its own
    section ('simulator:', '/simulator:', '/**/simulator:', '/left/simulator:'; the
    alphabetically first, as the node picks it); sections of other nodes are left alone, as rcl
    leaves them."""
    sections, _ = read_sections(path)
    for section, params in sections.items():
        node = section.rsplit("/", 1)[-1]
        if node not in NODE_KEYS:
            continue
        allowed = NODE_KEYS[node]
        bad = sorted(k for k in _leaves(params) if k not in {*allowed, *SPECS, *ROS_KEYS})
        if bad:
            line = param_lines(path).get("/" + section.lstrip("/"), {}).get(bad[0], 1)
            raise ConfigError(refusal(bad[0], f" ({path}:{line})", node, allowed))
