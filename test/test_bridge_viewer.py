"""The rerun bridge when its viewer cannot start: one line on stderr, exit 2, and in it the
viewer's own words (here winit's, with a DISPLAY that no X server answers), without the colour
codes of its log. Without any display it saves instead (test_no_arguments.py)."""

import os
import re
import socket
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_viewer_that_fails_is_reported_with_its_own_words(tmp_path):
    port = _free_port()  # a viewer already listening there would be taken for ours
    env = dict(os.environ, DISPLAY=":97", ROS_LOG_DIR=str(tmp_path / "ros_log"))
    env.pop("WAYLAND_DISPLAY", None)
    r = subprocess.run([str(BIN / "rerun_bridge"), "--ros-args", "-p", "mode:=spawn", "-p",
                        f"port:={port}"], env=env, capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)  # fmt: skip
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "] [rcl]: " not in ln]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    line = lines[0]
    assert line.startswith("rerun_bridge: error: rerun exited with code 1 before listening on "
                           f"{port}: "), line  # fmt: skip
    assert "X server" in line or "winit" in line, line  # the viewer's own reason
    assert not re.search(r"\x1b\[", line), line
