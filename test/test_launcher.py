"""launcher: command lines, environment, prefixed output, clean stop and escalation, exit codes.

Child processes are small scripts in a temporary bin directory (``bin_dir`` / ``--bin-dir``, a real
option of the launcher), and the real pulse_injector for the end-to-end run.
"""

import io
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from helpers import wait_for

from aeroelastic_ros import launcher
from aeroelastic_ros.nodes.spinner import Spinner

ROOT = Path(__file__).resolve().parent.parent
FAKE = """#!{python}
import os, signal, sys, time
mode = {mode!r}
print("argv", " ".join(sys.argv[1:]), flush=True)
print("env", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"), os.environ.get("ROS_DOMAIN_ID"),
      flush=True)
if mode == "fail":
    sys.exit(3)
if mode in ("stubborn", "deaf"):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
if mode == "deaf":
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
try:
    print("ready", flush=True)
    while True:
        time.sleep(0.05)
except KeyboardInterrupt:
    print("bye", flush=True)
    sys.exit(0)
"""


def fake_bin(tmp_path, **modes) -> Path:
    """A bin directory with one fake node per keyword: name=mode (good, fail, stubborn, deaf)."""
    d = tmp_path / "bin"
    d.mkdir(exist_ok=True)
    for name, mode in modes.items():
        p = d / name
        p.write_text(FAKE.format(python=sys.executable, mode=mode))
        p.chmod(0o755)
    return d


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("/**:\n  ros__parameters: {}\n")
    return p


def test_command_lines(cfg):
    sim = launcher.command("simulator", cfg)
    assert sim[1:] == ["--ros-args", "--params-file", str(cfg.resolve())]
    assert sim[0] == str(Path(sys.executable).parent / "simulator")
    for name in launcher.NODES[1:]:
        cmd = launcher.command(name, cfg, ["--ros-args", "-p", "x:=1"])
        assert cmd[4:] == ["-p", "use_sim_time:=true", "--ros-args", "-p", "x:=1"]


def test_every_node_is_installed():
    """Every node's console script and module are in the venv: a broken install fails here (the
    launcher itself would start the rest and report the missing one as skipped)."""
    assert {n: launcher.missing(n) for n in launcher.NODES} == dict.fromkeys(launcher.NODES)


def test_prefixed_output_environment_skip_and_clean_stop(tmp_path, cfg):
    bin_dir = fake_bin(tmp_path, simulator="good", pulse_injector="good")
    out = io.StringIO()
    env = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    launch = launcher.start_nodes(
        cfg,
        ["simulator", "pulse_injector", "recorder"],
        ["--ros-args", "-p", "a:=1"],
        env=env,
        bin_dir=bin_dir,
        output=out,
        domain=42,
        ready_timeout=0,
    )
    try:
        assert launch.names == ["pulse_injector", "simulator"]  # the clock source last
        assert "not found" in launch.skipped["recorder"]
        wait_for(lambda: out.getvalue().count("ready") == 2, 15.0, out.getvalue)
        assert launch.alive()
        own_files = {str(f): yaml.safe_load(f.read_text()) for f in Path(launch.tmp).glob("*")}
    finally:
        rc = launch.stop()
    text = out.getvalue()
    assert rc == 0, text
    assert not Path(launch.tmp).exists()  # stop() removes the nodes' own parameter files
    assert not launch.alive() and launch.returncodes() == {"simulator": 0, "pulse_injector": 0}
    lines = text.splitlines()
    assert f"[launcher] recorder: skipped: executable {bin_dir / 'recorder'} not found" in lines
    # each node: the config, then its own parameters in a file naming it exactly, then the extras
    for name, own in (("simulator", {}), ("pulse_injector", {"use_sim_time": True})):
        argv = next(ln for ln in lines if ln.startswith(f"[{name}] argv ")).split()[2:]
        assert argv[:3] == ["--ros-args", "--params-file", str(cfg.resolve())], argv
        assert argv[3] == "--params-file" and argv[5:] == ["--ros-args", "-p", "a:=1"], argv
        assert own_files[argv[4]] == {f"/{name}": {"ros__parameters": own}}
    assert "[simulator] env LOCALHOST 42" in lines and "[pulse_injector] env LOCALHOST 42" in lines
    assert "[simulator] bye" in lines and "[pulse_injector] bye" in lines


def test_a_discovery_range_set_by_the_user_is_kept(tmp_path, cfg):
    bin_dir = fake_bin(tmp_path, simulator="good")
    out = io.StringIO()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    with launcher.start_nodes(cfg, ["simulator"], env=env, bin_dir=bin_dir, output=out) as launch:
        wait_for(lambda: "ready" in out.getvalue(), 15.0, out.getvalue)
        assert launch.alive()
    assert "[simulator] env SUBNET" in out.getvalue()


def test_children_ignoring_sigint_are_escalated_and_counted_as_failed(tmp_path, cfg):
    bin_dir = fake_bin(tmp_path, simulator="good", flutter_monitor="stubborn", recorder="deaf")
    out = io.StringIO()
    launch = launcher.start_nodes(
        cfg,
        ["simulator", "flutter_monitor", "recorder"],
        bin_dir=bin_dir,
        output=out,
        ready_timeout=1.0,
    )
    wait_for(lambda: out.getvalue().count("ready") == 3, 15.0, out.getvalue)
    # The fakes never join the ROS graph: the simulator starts after the wait gives up.
    lines = out.getvalue().splitlines()
    waited = lines.index("[launcher] not on the ROS graph yet: flutter_monitor, recorder")
    assert waited < min(i for i, x in enumerate(lines) if x.startswith("[simulator]"))
    rc = launch.stop(sigint_timeout=1.0, sigterm_timeout=1.0)
    assert rc == 1
    assert launch.escalated == {"flutter_monitor": "SIGTERM", "recorder": "SIGKILL"}
    assert launch.returncodes() == {
        "simulator": 0,
        "flutter_monitor": -signal.SIGTERM,
        "recorder": -signal.SIGKILL,
    }
    assert "failed: flutter_monitor (needed SIGTERM), recorder (needed SIGKILL)" in out.getvalue()


def _run_launcher(args, env=None):
    cmd = [sys.executable, "-m", "aeroelastic_ros.launcher", *map(str, args)]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    watchdog = threading.Timer(60.0, p.kill)  # a hung launcher fails the test, not the run
    watchdog.daemon = True
    watchdog.start()
    return p


def test_main_stops_everything_when_a_child_fails(tmp_path, cfg):
    bin_dir = fake_bin(tmp_path, simulator="good", recorder="fail")
    p = _run_launcher(
        [cfg, "--nodes", "simulator,recorder", "--bin-dir", bin_dir, "--ready-timeout", "0"]
    )
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 1, out
    assert "[launcher] recorder exited with code 3" in out
    assert "[launcher] failed: recorder (code 3)" in out


def test_keep_going_leaves_the_others_running(tmp_path, cfg):
    bin_dir = fake_bin(tmp_path, simulator="good", recorder="fail")
    p = _run_launcher(
        [
            cfg,
            "--nodes",
            "simulator,recorder",
            "--bin-dir",
            bin_dir,
            "--ready-timeout",
            "0",
            "--keep-going",
        ]
    )
    lines = []
    for line in p.stdout:
        lines.append(line.rstrip())
        if "[launcher] recorder exited with code 3" in lines and "[simulator] ready" in lines:
            break
    time.sleep(0.5)
    assert p.poll() is None, lines  # still running the simulator
    p.send_signal(signal.SIGINT)
    rest, _ = p.communicate(timeout=30)
    lines += rest.splitlines()
    assert p.returncode == 1 and "[simulator] bye" in lines, lines
    assert "[launcher] failed: recorder (code 3)" in lines


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_main_stops_all_children_cleanly_on_a_signal(tmp_path, cfg, sig):
    bin_dir = fake_bin(tmp_path, simulator="good", pulse_injector="good", rerun_bridge="good")
    p = _run_launcher([cfg, "--bin-dir", bin_dir, "--ready-timeout", "0"])
    lines = []
    for line in p.stdout:
        lines.append(line.rstrip())
        if sum("ready" in x for x in lines) == 3:
            break
    p.send_signal(sig)
    rest, _ = p.communicate(timeout=30)
    lines += rest.splitlines()
    assert p.returncode == 128 + sig, lines  # the shell's code for a stop by that signal
    assert "[launcher] all stopped cleanly" in lines, lines
    for name in ("simulator", "pulse_injector", "rerun_bridge"):
        assert f"[{name}] bye" in lines
    assert sum("skipped" in x for x in lines) == 2  # flutter_monitor, recorder: not in bin


@pytest.mark.parametrize(
    "args, msg",
    [
        (["missing.yaml"], "not found"),
        (["{cfg}", "--nodes", "simulator,warp_drive"], "unknown node 'warp_drive'"),
        (["{cfg}", "--domain", "999"], "out of range"),
        (["{cfg}", "--bin-dir", "/nonexistent"], "not a directory"),
    ],
)
def test_main_refuses_bad_arguments_with_one_line(cfg, capsys, args, msg):
    rc = launcher.main([a.format(cfg=cfg) for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and msg in err[0], err


def test_main_with_the_real_pulse_injector(cfg, ros_env):
    """End to end: the installed node starts on sim time, takes --ros-args, stops on SIGINT."""
    config = ROOT / "config" / "default.yaml"
    domain = ros_env["ROS_DOMAIN_ID"]
    p = _run_launcher(
        [
            config,
            "--nodes",
            "pulse_injector",
            "--domain",
            domain,
            "--ros-args",
            "-p",
            "pulse_injector:period_s:=2.0",
        ],
        env=ros_env,
    )
    lines = []
    for line in p.stdout:
        lines.append(line.rstrip())
        if "waiting for /clock" in line:
            break
    p.send_signal(signal.SIGINT)
    rest, _ = p.communicate(timeout=30)
    lines += rest.splitlines()
    assert p.returncode == 130 and "[launcher] all stopped cleanly" in lines, lines
    start = next(x for x in lines if "waiting for /clock" in x)
    assert start.startswith("[pulse_injector] [INFO]") and "period_s=2," in start, start
    assert not any("Traceback" in x for x in lines), lines


def test_start_nodes_runs_simulator_and_injector_together(ros_env):
    """The API the main job uses: the real simulator accepts the injector's scheduled event."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("probe_launcher", context=ctx)
    seen = {}
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: seen.update({s.name: {v.key: v.value for v in s.values} for s in m.status}),
        10,
    )
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spinner = Spinner(ex)
    out = io.StringIO()
    launch = launcher.start_nodes(
        ROOT / "config" / "default.yaml", ["simulator", "pulse_injector"], env=ros_env, output=out
    )
    try:
        key = "pulse_injector: events"
        wait_for(lambda: seen.get(key, {}).get("accepted") == "1", 30.0,
                 lambda: f"an accepted event: {seen} {out.getvalue()[-3000:]}")  # fmt: skip
        assert launch.alive(), out.getvalue()[-3000:]
        assert seen[key]["sent"] == "1" and seen[key]["refused"] == "0"
    finally:
        launch.stop()
        spinner.stop()
        node.destroy_node()
        ctx.try_shutdown()
    assert not launch.alive()
