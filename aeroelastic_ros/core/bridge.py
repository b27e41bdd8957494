"""The rerun bridge's choices without ROS: its parameters, and where it logs without a display."""

from __future__ import annotations

import os

from ..model.params import Spec

__all__ = ["MODES", "NODE_SPECS", "default_rrd", "has_display"]

MODES = ("spawn", "grpc", "save", "serve")
NODE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("mode", "choice", "where the recording goes (spawn without a display: save)",
             choices=MODES, default="spawn"),
        Spec("url", "str", "gRPC address of a viewer or server (mode grpc)",
             default="rerun+http://127.0.0.1:9876/proxy"),
        Spec("rrd_path", "str", ".rrd file to write (mode save; a spawn without a display "
             "falls back to it; '' = bags/rerun-<UTC>_<namespace>.rrd)",
             default=""),
        Spec("port", "int", "port on 127.0.0.1 (modes spawn, serve)", "-", 1, 65535,
             default=9876),
        Spec("flush_period_s", "float", "period of the bulk logging", "s", 0.005, 10.0,
             default=0.25),
        Spec("series_hz", "float", "min/max points per second kept in the time series (what a "
             "screen shows; the bag has every sample)", "1/s", 1.0, 1e5, default=200.0),
        Spec("phase_stride", "int", "keep every n-th sample in the 3-D line", "-", 1, 1000,
             default=4),
        Spec("color_by", "choice", "colour of the 3-D line", choices=("time", "verdict"),
             default="time"),
        Spec("color_span_s", "float", "sim time over which the time colours run once", "s", 0,
             1e6, True, default=60.0),
        Spec("window_s", "float", "time series show this long before the cursor (0: all)", "s",
             0, 1e6, default=30.0),
        Spec("phase_window_s", "float", "the 3-D line shows this long before the cursor "
             "(0: all)", "s", 0, 1e6, default=0.0),
    ]
}  # fmt: skip


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def default_rrd(namespace: str = "") -> str:
    """``bags/rerun-<UTC timestamp>[_<namespace>].rrd``, as the recorder names its bag, with
    ``-2``, ``-3`` ... when taken; the name is claimed (an empty file created exclusively) so that
    two bridges started in one second never write one file."""
    from .recording import default_output, unique_outputs

    stem = os.path.join("bags", "rerun-" + os.path.basename(default_output(namespace=namespace)))
    os.makedirs("bags", exist_ok=True)
    for path in unique_outputs(stem + ".mcap"):
        path = path[: -len(".mcap")] + ".rrd"
        try:
            with open(path, "x"):
                return path
        except FileExistsError:
            continue
    raise ValueError(f"{stem}.rrd and its suffixed names are all taken")
