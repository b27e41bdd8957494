"""Signals in a node's first milliseconds (issue 19, reliability round 3, item 3): SIGINT 20 ms
after exec gave "Fatal Python error: init_import_site" and a KeyboardInterrupt traceback, exit 1,
and the launcher's own stop landed in that window under load (4-5 tracebacks, "failed:
rerun_bridge (code 1)"). The launcher now starts each node with SIGINT and SIGTERM blocked (a
signal sent meanwhile stays pending over exec) and the entry point unblocks them once its own
handlers are in. Here the launcher's real start (``Launch._start``) and its real stop
(``Launch.stop``, SIGINT first), or a SIGTERM, at several moments after exec.
"""

from __future__ import annotations

import io
import os
import signal
import sys
import time
from pathlib import Path

import pytest
from test_robustness_support import CONFIG

from aeroelastic_ros.launcher import Launch

BIN = Path(sys.executable).parent
MOMENTS_S = (0.0, 0.005, 0.02, 0.05, 0.15, 0.4, 0.6, 0.8, 1.0, 1.5)  # after Popen returned
CASES = [("SIGINT", t) for t in MOMENTS_S] + [("SIGTERM", t) for t in (0.0, 0.02, 0.15)]
ATTACKS = [  # docs/robustness.md (test_robustness_table.py): attack, count tried, before, now
    ("the launcher's stop (SIGINT) to a node 0-1.5 s after exec: "
     + ", ".join(f"{t * 1000:g} ms" for t in MOMENTS_S), len(MOMENTS_S),
     "SIGINT at 20 ms: 'Fatal Python error: init_import_site' and a KeyboardInterrupt "
     "traceback, exit 1 (3 of 3 nodes); the main job's stop under load: 4-5 tracebacks",
     "exit 0, no traceback, the launcher says 'all stopped cleanly' (the signal waits, blocked, "
     "until the entry point's handlers are in)", "test_robustness_early_signals"),
    ("SIGTERM to a launched node 0, 20, 150 ms after exec", 3, "(not tried)",
     "exit 0, no traceback", "test_robustness_early_signals"),
]  # fmt: skip


@pytest.mark.parametrize(("sig", "after_s"), CASES, ids=[f"{s}-{t * 1000:g}ms" for s, t in CASES])
def test_a_signal_right_after_exec_stops_a_launched_node_cleanly(sig, after_s, tmp_path):
    """The launcher's start, then SIGINT (its own stop) or SIGTERM after ``after_s``."""
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    out = io.StringIO()
    launch = Launch(output=out)
    cmd = [str(BIN / "simulator"), "--ros-args", "--params-file", str(CONFIG / "default.yaml")]
    launch._start("simulator", cmd, env)
    proc = launch.procs["simulator"]
    time.sleep(after_s)
    if sig == "SIGTERM":
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    rc = launch.stop(sigint_timeout=60.0)
    text = out.getvalue()
    assert "Traceback" not in text and "Fatal Python error" not in text, text[-3000:]
    assert proc.returncode == 0, (proc.returncode, text[-3000:])
    assert rc == 0 and "all stopped cleanly" in text, text[-3000:]
