"""Bad config files at start: unknown or missing keys and broken YAML, given to each node
executable and to ``aeroelastic-ros run``: exit code 2, one line naming the key and its line, no
traceback, nothing started (rcl's own ``[ERROR] [rcl]`` line for unparsable YAML aside).
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from test_robustness_support import BIN, CONFIG, NODES


def _default_lines() -> list[str]:
    return (CONFIG / "default.yaml").read_text().splitlines()


def config_file(kind: str, node: str, tmp: Path) -> tuple[Path, str | None, tuple | None]:
    """(file, offending key, its accepted line numbers) of a bad config from default.yaml."""
    lines = _default_lines()
    if kind == "broken":
        i = lines.index("/**:") + 2  # the first wing parameter
        lines.insert(i, "    speed_m_s: [100.0")
        key, line = None, (i + 1, i + 2)  # rcl names the broken line, PyYAML where it noticed
    elif kind == "unknown wing key":
        i = next(i for i, ln in enumerate(lines) if ln.strip().startswith("sweep_deg:"))
        lines.insert(i + 1, "    sweep_degs: 0.0")
        key, line = "sweep_degs", (i + 2,)
    elif kind == "missing wing key":
        i = next(i for i, ln in enumerate(lines) if ln.strip().startswith("chord_m:"))
        del lines[i]
        key, line = "chord_m", None
    elif kind == "bad value":
        key, value = BAD_VALUE[node]
        section = "/**" if key in ("speed_m_s",) else f"/**/{node}"
        i = lines.index(f"{section}:")
        if lines[i + 1].endswith("{}"):
            lines[i + 1] = "  ros__parameters:"
        lines = [ln for ln in lines if not (ln.strip().startswith(f"{key}:"))]
        lines.insert(i + 2, f"    {key}: {value}")
        line = None  # the value's reason names the key; rclpy gives no line
    else:  # unknown key in the node's own section
        section = node if node != "launcher" else "simulator"
        i = lines.index(f"/**/{section}:")
        if lines[i + 1].endswith("{}"):
            lines[i + 1] = "  ros__parameters:"
        lines.insert(i + 2, "    colour: 5")
        key, line = "colour", (i + 3,)
    if kind == "bad value":
        key = BAD_VALUE[node][0]
    path = tmp / f"{kind.replace(' ', '_')}_{node}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path, key, line


CONFIG_KINDS = ["broken", "unknown wing key", "missing wing key", "unknown node key", "bad value"]
BAD_VALUE = {  # node -> (key, value written in the file)
    "simulator": ("speed_m_s", ".inf"),
    "pulse_injector": ("period_s", "-1.0"),
    "flutter_monitor": ("zeta_threshold", ".nan"),
    "recorder": ("chunk_size", "0"),
    "rerun_bridge": ("flush_period_s", "100.0"),
    "launcher": ("speed_m_s", ".inf"),
}
WING_NODES = ("simulator",)  # the nodes that read the wing parameters of '/**'
LAUNCHER_KINDS = ("broken", "unknown wing key", "bad value")  # the launcher reads the wing first


def _config_cases():
    out = []
    for node in (*NODES, "launcher"):
        for kind in CONFIG_KINDS:
            if kind.endswith("wing key") and node not in (*WING_NODES, "launcher"):
                continue
            if node == "launcher" and kind not in LAUNCHER_KINDS:
                continue
            out.append(pytest.param(node, kind, id=f"{node}-{kind}"))
    return out


def _command(node: str, path: Path, tmp: Path) -> list[str]:
    if node == "launcher":
        return [str(BIN / "aeroelastic-ros"), "run", str(path), "--ready-timeout", "0",
                "--nodes", "simulator,recorder",
                "--ros-args", "-p", f"output:={tmp / 'never.mcap'}"]  # fmt: skip
    cmd = [str(BIN / node), "--ros-args", "--params-file", str(path)]
    return cmd + {"recorder": ["-p", f"output:={tmp / 'never.mcap'}"],
                  "rerun_bridge": ["-p", "mode:=save", "-p", f"rrd_path:={tmp / 'n.rrd'}"],
                  }.get(node, [])  # fmt: skip


_RUNS: dict = {}


def run_all(tmp: Path, env: dict, timeout: float = 90.0) -> dict:
    """Run every config case, four at a time; {(node, kind): (rc, out, err, key, line, dir)}.
    A process still running after ``timeout`` s accepted its file: SIGINT (the launcher stops
    its children), then SIGKILL; its rc is 'running'."""
    if _RUNS:
        return _RUNS
    # Every case should exit at once: the timeout only covers slow imports of four Pythons at a
    # time on a loaded 2-core machine.
    todo = [param.values for param in _config_cases()]
    for i in range(0, len(todo), 4):  # four at a time on this 2-core machine
        procs = {}
        for node, kind in todo[i : i + 4]:
            d = tmp / f"{node}-{kind.replace(' ', '_')}"
            d.mkdir(parents=True)
            path, key, line = config_file(kind, node, d)
            p = subprocess.Popen(_command(node, path, d), env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)  # fmt: skip
            procs[(node, kind)] = (p, key, line, d)
        end = time.monotonic() + timeout
        for (node, kind), (p, key, line, d) in procs.items():
            try:
                out, err = p.communicate(timeout=max(0.1, end - time.monotonic()))
                rc = p.returncode
            except subprocess.TimeoutExpired:
                p.send_signal(signal.SIGINT)
                try:
                    out, err = p.communicate(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    out, err = p.communicate()
                rc = "running"
            _RUNS[(node, kind)] = (rc, out, err, key, line, d)
    return _RUNS


@pytest.mark.parametrize("node,kind", _config_cases())
def test_bad_config_file_is_refused_before_anything_runs(node, kind, tmp_path_factory, ros_env):
    runs = run_all(tmp_path_factory.mktemp("configs"), ros_env)
    rc, out, err, key, line, d = runs[(node, kind)]
    assert rc == 2, f"exit {rc}: {str(err)[-1500:]}"
    assert "Traceback" not in err, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.strip() and "] [rcl]: " not in ln]
    assert len(lines) == 1 and (key is None or key in lines[0]), lines  # rcl's [ERROR] aside
    if line is not None:
        assert any(f"{n}" in lines[0] for n in line), f"line {line} not named: {lines[0]}"
    assert not (d / "never.mcap").exists()  # nothing ran
    if node == "launcher":
        assert "started" not in out, out[-2000:]


def test_the_main_job_names_file_line_and_key(tmp_path, ros_env):
    """``aeroelastic-ros flight-test`` reads the wing first: exit 2, FILE:LINE and the key."""
    for kind in ("broken", "unknown wing key"):
        path, key, line = config_file(kind, "launcher", tmp_path)
        r = subprocess.run([str(BIN / "aeroelastic-ros"), "flight-test", str(path), "--bags",
                            str(tmp_path / "bags")], env=ros_env, capture_output=True, text=True,
                           timeout=60)  # fmt: skip
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and any(f"{path.name}:{n}:" in lines[0] for n in line), lines
        assert key is None or key in lines[0]
        assert not (tmp_path / "bags").exists() or not any((tmp_path / "bags").iterdir())
