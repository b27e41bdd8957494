"""colcon build of the package in a temporary workspace; the installed simulator over DDS; the
ROS 2 launch file (compiled always, executed only where launch_ros exists).
"""

import ast
import importlib.util
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from aeroelastic_ros import bringup, launcher
from aeroelastic_ros.nodes.spinner import Spinner

ROOT = Path(__file__).resolve().parent.parent
COLCON = Path(sys.executable).parent / "colcon"
PKG = "aeroelastic_ros"
IGNORE = shutil.ignore_patterns(
    ".venv",
    "build",
    "install",
    "log",
    "bags",
    ".git",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
    ".hypothesis",
    "*.egg-info",
    "*.rrd",
)
LAUNCH_FILE = ROOT / "launch" / "demo.launch.py"


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """Build a copy of the repository with colcon; returns the temporary root."""
    if not COLCON.exists():
        pytest.skip(f"{COLCON} not installed")
    tmp = tmp_path_factory.mktemp("colcon")
    shutil.copytree(ROOT, tmp / "ws" / "src" / PKG, ignore=IGNORE)
    cmd = [
        str(COLCON),
        "--log-base",
        str(tmp / "log"),
        "build",
        "--base-paths",
        str(tmp / "ws" / "src"),
        "--build-base",
        str(tmp / "build"),
        "--install-base",
        str(tmp / "install"),
    ]
    r = subprocess.run(cmd, cwd=tmp / "ws", capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Finished <<< aeroelastic_ros" in r.stdout, r.stdout
    return tmp


def setup_env(ws) -> dict:
    """The environment after ``source install/setup.bash`` (the README's step)."""
    r = subprocess.run(
        ["bash", "-c", f"source '{ws / 'install' / 'setup.bash'}' && env -0"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ws,
    )
    assert r.returncode == 0, r.stderr
    return dict(kv.split("=", 1) for kv in r.stdout.split("\0") if "=" in kv)


def test_package_xml_parses_with_catkin_pkg():
    from catkin_pkg.package import parse_package

    warnings = []
    pkg = parse_package(str(ROOT / "package.xml"), warnings=warnings)
    assert warnings == []
    assert pkg.name == PKG and pkg.package_format == 3
    assert [(e.tagname, e.content) for e in pkg.exports] == [("build_type", "ament_python")]


def test_colcon_sees_an_ament_python_package(ws):
    r = subprocess.run(
        [str(COLCON), "--log-base", os.devnull, "list", "--base-paths", str(ws / "ws" / "src")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    name, path, kind = r.stdout.strip().split("\t")
    assert (name, kind) == (PKG, "(ros.ament_python)"), r.stdout


def test_install_layout(ws):
    prefix = ws / "install" / PKG
    for exe in launcher.NODES:
        p = prefix / "lib" / PKG / exe
        assert p.is_file() and os.access(p, os.X_OK), p
    share = prefix / "share"
    for f in (
        share / PKG / "package.xml",
        share / PKG / "config" / "default.yaml",
        share / PKG / "launch" / "demo.launch.py",
        share / "ament_index" / "resource_index" / "packages" / PKG,
    ):
        assert f.is_file(), f
    # the Fast DDS loopback profile beside the installed launcher (package data)
    assert list(prefix.glob(f"lib/python3*/site-packages/{PKG}/fastdds_localhost.xml")), prefix


def test_setup_bash_puts_the_install_tree_first(ws):
    env = setup_env(ws)
    prefix = str(ws / "install" / PKG)
    assert env["AMENT_PREFIX_PATH"].split(":")[0] == prefix
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import aeroelastic_ros, ament_index_python.packages as a;"
            "print(aeroelastic_ros.__file__); print(a.get_package_prefix('aeroelastic_ros'))",
        ],
        env=env,
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    module, found = r.stdout.split()
    assert module.startswith(prefix) and found == prefix


def test_installed_nodes_start_with_no_arguments(ws, ros_env):
    """``ros2 run aeroelastic_ros <node>`` for each node, bare, after ``source
    install/setup.bash``: ros2 run executes install/aeroelastic_ros/lib/aeroelastic_ros/<node>.
    All five come up on the graph, the simulator publishes, each stops cleanly on SIGINT."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    env = setup_env(ws)
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR",
              "RMW_IMPLEMENTATION"):  # fmt: skip
        if k in ros_env:
            env[k] = ros_env[k]
    for k in ("DISPLAY", "WAYLAND_DISPLAY"):  # the bridge saves instead, in ./bags
        env.pop(k, None)
    run = ws / "bare"
    run.mkdir(exist_ok=True)
    logs = {n: open(run / f"{n}.log", "w") for n in launcher.NODES}
    procs = {n: subprocess.Popen([str(ws / "install" / PKG / "lib" / PKG / n)], env=env, cwd=run,
                                 stdout=logs[n], stderr=subprocess.STDOUT)
             for n in launcher.NODES}  # fmt: skip
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("probe_colcon", context=ctx)
    got, lock = [], threading.Lock()

    def on_js(msg):
        with lock:
            got.append(msg)

    node.create_subscription(JointState, "/wing/joint_states", on_js, qos_profile_sensor_data)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spinner = Spinner(ex)
    try:
        end = time.monotonic() + 240.0  # five Pythons importing numpy, scipy, rerun on 2 cores
        seen: set = set()
        while time.monotonic() < end and not (len(got) >= 20 and seen >= set(launcher.NODES)):
            if any(p.poll() is not None for p in procs.values()):
                break
            seen = set(node.get_node_names())
            time.sleep(0.1)
    finally:
        spinner.stop()
        node.destroy_node()
        ctx.try_shutdown()
        codes = {}
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for n, p in procs.items():
            try:
                codes[n] = p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                codes[n] = p.wait()
            logs[n].close()
    out = {n: (run / f"{n}.log").read_text()[-1500:] for n in launcher.NODES}
    assert seen >= set(launcher.NODES) and len(got) >= 20, (seen, len(got), out)
    assert codes == dict.fromkeys(launcher.NODES, 0), (codes, out)
    for m in got:
        assert list(m.name) == ["plunge", "pitch"]
        assert len(m.position) == 2 and all(math.isfinite(x) for x in m.position)
    assert (ws / "install" / PKG / "lib" / PKG / "simulator").read_text().startswith("#!")


# --- the ROS 2 launch file -----------------------------------------------------------------


def test_launch_file_compiles_and_is_built_from_the_one_description():
    """demo.launch.py declares bringup.ARGUMENTS and starts bringup.plan()'s nodes, the same
    description ``aeroelastic-ros run`` starts (test_run_arguments.py)."""
    src = LAUNCH_FILE.read_text()
    tree = ast.parse(compile(src, str(LAUNCH_FILE), "exec", flags=ast.PyCF_ONLY_AST))
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs
    used = {f"{n.value.id}.{n.attr}" for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)}  # fmt: skip
    assert {"bringup.ARGUMENTS", "bringup.plan", "bringup.options"} <= used, used
    assert launcher.NODES == bringup.NODES


def test_launch_file_builds_its_description(ws, monkeypatch):
    if importlib.util.find_spec("launch_ros") is None:
        pytest.skip("launch_ros is not installed here (no ROS 2 launch among the PyPI wheels)")
    from launch_ros.actions import Node

    monkeypatch.setenv("AMENT_PREFIX_PATH", str(ws / "install" / PKG))
    spec = importlib.util.spec_from_file_location("demo_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from launch import LaunchContext

    desc = mod.generate_launch_description()
    declared = [e.name for e in desc.entities if isinstance(e, DeclareLaunchArgument)]
    assert declared == list(bringup.ARGUMENTS)
    context = LaunchContext()
    for e in desc.entities:
        if isinstance(e, DeclareLaunchArgument):
            e.execute(context)
    context.launch_configurations.update(namespace="left", viewer="none")
    (fn,) = [e for e in desc.entities if isinstance(e, OpaqueFunction)]
    nodes = [e for e in fn.execute(context) if isinstance(e, Node)]
    assert len(nodes) == len(launcher.NODES) - 1  # viewer none: no bridge
