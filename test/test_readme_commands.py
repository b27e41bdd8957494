"""Every ``aeroelastic-ros`` command that README.md and docs/*.md show in a code block, run as
written from a folder holding the repository's ``config/``, so a documented command that fails
is caught. Offline commands run to their end; ``run`` starts the nodes and is stopped with one
Ctrl-C once they are up (exit 130, "all stopped cleanly"). Changes to what is shown, each said
here: ``--duration 600`` of the 10-minute flight runs 20 s (the same code path, a test's time);
``bags/<run>`` is the bag that flight wrote; ``my_events.yaml`` is config/default.yaml's
``/**/pulse_injector`` section. The ``ros2 ...`` lines need the ``ros2`` tool (not on this
machine: skipped when absent; test_colcon and test_run_arguments run their equivalents).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import wait_for

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
EXTRA = ["aeroelastic-ros run --viewer save"]  # issue 19: exited 'mode save needs rrd_path'


def shown(tool: str) -> list[str]:
    """The ``tool ...`` lines of the fenced code blocks of README.md and docs/*.md, without
    their comments, in order, each once."""
    out = []
    for path in DOCS:
        fenced, held = False, ""
        for line in path.read_text().splitlines():
            if line.lstrip().startswith("```"):
                fenced, held = not fenced, ""
                continue
            text = held + line.strip()
            held = ""
            if fenced and text.endswith("\\"):  # continued on the next line
                held = text[:-1]
                continue
            words = text.split()
            output = len(words) > 1 and words[1].endswith(":")  # "tool cmd: error: ..." printed
            if fenced and text.startswith(tool + " ") and not output:
                text = text.split("  #")[0].split(" # ")[0].strip()
                out.append(text)
    return list(dict.fromkeys(out))


COMMANDS = shown("aeroelastic-ros") + EXTRA
ROS2 = shown("ros2")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A user's folder (no bags/ yet): config/, campaigns/, my_events.yaml, bags/run from a short
    flight."""
    tmp = tmp_path_factory.mktemp("readme")
    (tmp / "config").symlink_to(ROOT / "config")
    shutil.copytree(ROOT / "campaigns", tmp / "campaigns")  # a campaign writes beside its file
    text = (ROOT / "config" / "default.yaml").read_text()
    section = text[text.index("/**/pulse_injector:") :].split("\n/**/flutter_monitor:")[0]
    (tmp / "my_events.yaml").write_text(section + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(ROS_LOG_DIR=str(tmp / "ros_log"), PYTHONUNBUFFERED="1")
    r = subprocess.run([str(BIN / "aeroelastic-ros"), "fly", "config/default.yaml", "--schedule",
                        "config/default.yaml", "--duration", "10", "--bag", "bags/run"], cwd=tmp,
                       env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return tmp, env


def _argv(command: str) -> list[str]:
    command = command.replace("--duration 600", "--duration 20").replace("<run>", "run")
    argv = shlex.split(command)
    return [str(BIN / argv[0]), *argv[1:]]


def test_the_documents_show_commands():
    assert len(COMMANDS) >= 15, COMMANDS
    assert any(c.startswith("aeroelastic-ros fly config/default.yaml --schedule config/default")
               for c in COMMANDS)  # fmt: skip


@pytest.mark.parametrize("command", COMMANDS)
def test_a_documented_command_runs(folder, command):
    tmp, env = folder
    argv = _argv(command)
    if argv[1] != "run":
        r = subprocess.run(argv, cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{command}: exit {r.returncode}: {r.stderr[-2000:]}"
        assert "Traceback" not in r.stderr, r.stderr[-2000:]
        for out in re.findall(r"(?:--csv|--rrd|-o|--bag) (\S+)", command.replace("<run>", "run")):
            if out != "-":
                assert (tmp / out).exists(), (command, out)
        return
    log = tmp / f"run-{abs(hash(command))}.log"
    with open(log, "w") as f:
        p = subprocess.Popen(argv, cwd=tmp, env=env, stdout=f, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL)  # fmt: skip
    try:
        before = set(tmp.glob("bags/*/*.mcap"))

        def flying():  # samples in a new bag (the recorder flushes a chunk every 0.5 s)
            return p.poll() is not None or any(
                f.stat().st_size > 200_000 for f in set(tmp.glob("bags/*/*.mcap")) - before
            )

        wait_for(flying, 300, lambda: f"{command}: samples in its bag: {log.read_text()[-2000:]}")
        assert p.poll() is None, log.read_text()[-3000:]
        time.sleep(5.0)  # a few seconds of flight
        assert p.poll() is None, log.read_text()[-3000:]
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    text = log.read_text()
    assert rc == 128 + signal.SIGINT and "all stopped cleanly" in text, (rc, text[-3000:])
    assert "Traceback" not in text, text[-3000:]


@pytest.mark.skipif(shutil.which("ros2") is None, reason="no ros2 tool on this machine")
@pytest.mark.parametrize("command", [c for c in ROS2 if c.startswith("ros2 launch") and
                                     c.endswith("--show-args")])  # fmt: skip
def test_a_documented_ros2_command_runs(command):
    r = subprocess.run(shlex.split(command), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
