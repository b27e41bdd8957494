"""The package's nodes and the launch arguments people change, in one ROS-free description.

``launch/demo.launch.py`` (``ros2 launch``) and ``aeroelastic-ros run`` (:mod:`.launcher`) both
build their nodes from :func:`plan`: the same names, parameters, namespace and remappings.

=================  ==========================================================================
``config``         parameter file (default: the package's ``config/default.yaml``; ``none``: no
                   file, every node on its own defaults, the embedded wing)
``namespace``      ``''`` or e.g. ``left``: every node, topic and service under ``/left``; sim time
                   then runs on the wing's own ``/left/clock`` (``/clock`` remapped to ``clock``),
                   so wings in one graph never share a clock
``viewer``         the rerun bridge's mode: ``spawn`` (a viewer; without a display it saves,
                   saying so in one line), ``serve``, ``save`` or ``none`` (no bridge)
``use_sim_time``   ``true``: every node but the simulator follows its clock
``rate_factor``    sim seconds per wall second (``''``: the config's, else 1)
``bag``            the recorder's bag folder, as ``ros2 bag record -o`` (``''``: the
                   recorder's ``bags/<UTC timestamp>[_<namespace>]``; a name taken gets ``-2``...)
=================  ==========================================================================

The launch's own parameters (sim time, hold, viewer, rate) come after the config, in a params
file whose section names the node exactly (as ``launch_ros`` writes a dict), so they win over
any section of the config.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["ARGUMENTS", "NODES", "NodeLaunch", "Options", "VIEWERS", "default_config",
           "options", "plan", "ros_args"]  # fmt: skip

NODES = ("simulator", "pulse_injector", "flutter_monitor", "recorder", "rerun_bridge")
CLOCK_SOURCE = "simulator"  # publishes the clock, so it runs on wall time
VIEWERS = ("spawn", "serve", "save", "none")
ARGUMENTS = {  # name -> (default text, description); the launch file declares these
    "config": (None, "parameter file ('none': every node on its defaults, the embedded wing)"),
    "namespace": ("", "namespace of the whole wing, e.g. left ('' = none); sim time then on "
                      "<namespace>/clock"),
    "viewer": ("spawn", "rerun bridge: spawn (save without a display), serve, save or none"),
    "use_sim_time": ("true", "every node but the simulator follows its clock (true, false)"),
    "rate_factor": ("", "sim seconds per wall second ('' = the config's, else 1; 0 = free-run)"),
    "bag": ("", "the recorder's bag folder, as ros2 bag record -o ('' = bags/<UTC "
                "timestamp>_<namespace>; a name taken gets -2, -3 ...)"),
}  # fmt: skip
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def default_config() -> str:
    """The package's ``config/default.yaml``: installed (ament index) or beside the sources."""
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("aeroelastic_ros")) / "config" / "default.yaml"
        if share.is_file():
            return str(share)
    except (ImportError, LookupError, ValueError):
        pass
    here = Path(__file__).resolve().parent.parent / "config" / "default.yaml"
    return str(here) if here.is_file() else ""


@dataclass(frozen=True)
class Options:
    """The launch arguments, checked."""

    config: str = ""  # '' = no params file ('none' as an argument)
    namespace: str = ""  # '' or '/left'
    viewer: str = "spawn"
    use_sim_time: bool = True
    rate_factor: float | None = None
    bag: str = ""  # the recorder's output ('' = its own default)


def _namespace(text: str) -> str:
    tokens = [t for t in text.strip().split("/") if t] if text.strip() not in ("", "/") else []
    bad = [t for t in tokens if not _TOKEN.fullmatch(t)] or text.count("//")
    if bad:
        raise ValueError(f"namespace {text!r} is invalid: allowed names of letters, digits and "
                         "'_' (not starting with a digit), separated by '/'")  # fmt: skip
    return "/" + "/".join(tokens) if tokens else ""


def _bool(name: str, text) -> bool:
    if isinstance(text, bool):
        return text
    low = str(text).strip().lower()
    if low not in ("true", "false"):
        raise ValueError(f"{name} {text!r} is invalid: allowed true, false")
    return low == "true"


def options(config=None, namespace="", viewer="spawn", use_sim_time="true", rate_factor="", bag=""):
    """:class:`Options` from the arguments as text (launch configurations are strings);
    ValueError in one line for a bad one. ``config`` None: :func:`default_config`; 'none' or ''
    (``ros2 launch`` cannot pass an empty value): no file."""
    from .core.simulation import NODE_SPECS

    config = default_config() if config is None else str(config).strip()
    config = "" if config.lower() == "none" else config
    if config and not Path(config).exists():
        raise ValueError(f"config file {config} not found")
    if config:  # what is wrong with it, in one line: a FIFO, a device, too large, no YAML ...
        from .model.config import check_file

        check_file(config)
    if viewer not in VIEWERS:
        raise ValueError(f"viewer {viewer!r} is invalid: allowed {', '.join(VIEWERS)}")
    rate = None
    if str(rate_factor).strip():
        try:
            rate = NODE_SPECS["rate_factor"].check(float(rate_factor))
        except ValueError:
            spec = NODE_SPECS["rate_factor"]
            raise ValueError(f"rate_factor {rate_factor!r} is invalid: allowed "
                             f"{spec.range_text()}") from None  # fmt: skip
    bag = str(bag).strip()
    if "\n" in bag or "\x00" in bag:
        raise ValueError(f"bag {bag!r} is invalid: one path on one line")
    opts = Options(config, _namespace(str(namespace)), viewer, _bool("use_sim_time", use_sim_time),
                   rate, bag)  # fmt: skip
    if opts.namespace and opts.config:
        _check_sections_reach(opts.config, opts.namespace)
    return opts


def _check_sections_reach(config: str, namespace: str) -> None:
    """A section named for one node exactly ('simulator:') does not reach /left/simulator: rcl
    matches the fully qualified name. Refused rather than silently ignored."""
    from .model.config import read_sections

    for section in read_sections(config)[0]:
        if section.lstrip("/") in NODES:
            raise ValueError(
                f"{config}: section '{section}:' does not reach {namespace}/{section.lstrip('/')}"
                f" (rcl matches the full name): write '/**/{section.lstrip('/')}:' instead"
            )


@dataclass
class NodeLaunch:
    """One node as launched: its parameters beyond the config, namespace and remappings."""

    name: str
    namespace: str = ""
    params: dict = field(default_factory=dict)
    remaps: list = field(default_factory=list)

    @property
    def fqn(self) -> str:
        return f"{self.namespace}/{self.name}"


def plan(opts: Options, nodes=NODES, hold_timeout: float = 20.0) -> list[NodeLaunch]:
    """The nodes to start (the bridge only with a viewer), followers first, the clock last; the
    simulator holds sim time at t0 until the followers are matched (at most ``hold_timeout``
    s; 0: no hold)."""
    names = [n for n in nodes if not (n == "rerun_bridge" and opts.viewer == "none")]
    remaps = [("/clock", "clock")] if opts.namespace else []
    followers = [n for n in names if n != CLOCK_SOURCE]
    out = []
    for name in [*followers, *[n for n in names if n == CLOCK_SOURCE]]:
        params: dict = {}
        if name == CLOCK_SOURCE:
            if opts.rate_factor is not None:
                params["rate_factor"] = opts.rate_factor
            if followers and hold_timeout > 0:
                params["wait_for_nodes"] = followers
                params["wait_for_clock_nodes"] = len(followers) if opts.use_sim_time else 0
                params["wait_for_clock_timeout_s"] = float(hold_timeout)
        else:
            params["use_sim_time"] = opts.use_sim_time
        if name == "rerun_bridge":
            params["mode"] = opts.viewer
        if name == "recorder" and opts.bag:
            params["output"] = opts.bag
        out.append(NodeLaunch(name, opts.namespace, params, list(remaps)))
    return out


def params_document(node: NodeLaunch) -> dict:
    """The node's parameters as a params file, its section the node's exact name."""
    return {node.fqn: {"ros__parameters": dict(node.params)}}


def ros_args(node: NodeLaunch, config: str = "", overrides: str | None = None) -> list[str]:
    """``--ros-args`` of one node: the config, then its parameters (``overrides``, a file
    holding :func:`params_document`, or else ``-p`` each), namespace, remappings."""
    args = ["--ros-args"]
    if config:
        args += ["--params-file", str(Path(config).resolve())]
    if overrides:
        args += ["--params-file", str(overrides)]
    else:
        for k, v in node.params.items():
            args += ["-p", f"{k}:={json.dumps(v)}"]
    if node.namespace:
        args += ["-r", f"__ns:={node.namespace}"]
    for a, b in node.remaps:
        args += ["-r", f"{a}:={b}"]
    return args
