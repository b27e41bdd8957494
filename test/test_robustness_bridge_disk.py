"""The rerun bridge on a full disk (issue 19, reliability round 3, item 5): a tmpfs as the disk
(``mount -t tmpfs``, run as root here; skipped with the reason where mount is refused).

* filled while the bridge saves into it beside a running simulator (a filler file takes the
  rest): at SIGINT our one ERROR line naming the file, no traceback, exit 1 (as the recorder;
  rerun's logging calls do not fail on a dead file writer, only the stop's flush does);
  before: ``RuntimeError: File-writer thread shut down prematurely`` traceback on stop, exit 1.
* already (almost) full at start: refused in one line, exit 2; before: rerun's ``save()`` blocked
  in native code, deaf to SIGINT (still running 40 s after it on a full 64 KiB tmpfs).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_robustness_support import CONFIG

BIN = Path(sys.executable).parent
ATTACKS = [  # docs/robustness.md (test_robustness_table.py): attack, count tried, before, now
    ("the rerun bridge saving to a 2 MiB tmpfs filled while it runs, then SIGINT", 1,
     "'RuntimeError: File-writer thread shut down prematurely' traceback on stop, exit 1",
     "at the stop one ERROR line ('cannot write the recording (FILE): File-writer thread shut "
     "down prematurely ...'), no traceback, exit 1 (rerun's own 'No space left' lines beside "
     "it; the .rrd has no footer)",
     "test_robustness_bridge_disk"),
    ("the bridge started to save into a folder with less than 1 MiB free", 1,
     "blocked in rerun's save(), deaf to SIGINT (40 s)", "refused: exit 2, one line",
     "test_robustness_bridge_disk"),
]  # fmt: skip


@pytest.fixture
def tmpfs(tmp_path):
    mounted = []

    def make(size: str) -> Path:
        d = tmp_path / f"fs{len(mounted)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                           capture_output=True, text=True)  # fmt: skip
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(d)
        return d

    yield make
    for d in mounted:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def _wait(pred, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.5)
    return False


def test_a_disk_that_fills_while_the_bridge_saves_is_one_error_line(tmpfs, tmp_path):
    disk = tmpfs("2m")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    err = tmp_path / "bridge.err"
    sim = subprocess.Popen([str(BIN / "simulator"), "--ros-args", "--params-file",
                            str(CONFIG / "default.yaml")], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    with open(err, "w") as f:
        br = subprocess.Popen([str(BIN / "rerun_bridge"), "--ros-args", "-p", "mode:=save",
                               "-p", f"rrd_path:={disk / 'run.rrd'}"], env=env,
                              stdout=f, stderr=subprocess.STDOUT)  # fmt: skip
    try:
        assert _wait(lambda: "logging to rerun" in err.read_text(), 120), err.read_text()
        time.sleep(3.0)
        with open(disk / "filler", "wb") as f:  # the rest of the disk
            try:
                while True:
                    f.write(bytes(64 * 1024))
                    f.flush()
            except OSError:
                pass
        # rerun's own line says the disk is full; its logging calls do not fail, only the flush
        # at the stop does (so the bridge says it then)
        assert _wait(lambda: "No space left" in err.read_text(), 60), err.read_text()[-3000:]
        time.sleep(6.0)  # one more of the bridge's loggings into the dead sink (SAVE_PERIOD_S)
        br.send_signal(signal.SIGINT)
        rc = br.wait(timeout=60)
    finally:
        for p in (br, sim):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in (br, sim):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
    text = err.read_text()
    ours = [ln for ln in text.splitlines() if "[rerun_bridge]" in ln and "[ERROR]" in ln]
    assert rc == 1, (rc, text[-3000:])
    assert "Traceback" not in text, text[-3000:]
    assert len(ours) == 1 and str(disk / "run.rrd") in ours[0], ours


def test_a_save_into_a_full_folder_is_refused_at_start(tmpfs, tmp_path):
    disk = tmpfs("512k")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"))
    r = subprocess.run([str(BIN / "rerun_bridge"), "--ros-args", "-p", "mode:=save", "-p",
                        f"rrd_path:={disk / 'run.rrd'}"], env=env, capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "bytes free" in lines[0], r.stderr[-2000:]
    assert "Traceback" not in r.stderr
