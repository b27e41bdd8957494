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

from aeroelastic_ros import launcher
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
    """The environment after sourcing install/setup.sh."""
    r = subprocess.run(
        ["sh", "-c", f". '{ws / 'install' / 'setup.sh'}' && env -0"],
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


def test_setup_sh_puts_the_install_tree_first(ws):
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


def test_installed_simulator_publishes_joint_states(ws, ros_env):
    if not (ROOT / PKG / "nodes" / "simulator.py").is_file():
        pytest.skip("aeroelastic_ros/nodes/simulator.py is not written yet")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    env = setup_env(ws)
    for k in (
        "ROS_DOMAIN_ID",
        "ROS_AUTOMATIC_DISCOVERY_RANGE",
        "ROS_LOG_DIR",
        "RMW_IMPLEMENTATION",
    ):
        if k in ros_env:
            env[k] = ros_env[k]
    share = ws / "install" / PKG / "share" / PKG
    exe = ws / "install" / PKG / "lib" / PKG / "simulator"
    cmd = [str(exe), "--ros-args", "--params-file", str(share / "config" / "default.yaml")]
    log = open(ws / "simulator.log", "w")
    proc = subprocess.Popen(cmd, env=env, cwd=ws, stdout=log, stderr=subprocess.STDOUT)

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("probe_colcon", context=ctx)
    got = []
    lock = threading.Lock()

    def on_js(msg):
        with lock:
            got.append(msg)

    node.create_subscription(JointState, "/wing/joint_states", on_js, qos_profile_sensor_data)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spinner = Spinner(ex)
    try:
        end = time.monotonic() + 30.0
        while time.monotonic() < end and len(got) < 20 and proc.poll() is None:
            time.sleep(0.05)
    finally:
        spinner.stop()
        node.destroy_node()
        ctx.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()
    out = (ws / "simulator.log").read_text()
    assert len(got) >= 20, out[-3000:]
    for m in got:
        assert list(m.name) == ["plunge", "pitch"]
        assert len(m.position) == 2 and all(math.isfinite(x) for x in m.position)


# --- the ROS 2 launch file -----------------------------------------------------------------


def test_launch_file_compiles_and_names_the_five_nodes():
    src = LAUNCH_FILE.read_text()
    tree = ast.parse(compile(src, str(LAUNCH_FILE), "exec", flags=ast.PyCF_ONLY_AST))
    nodes = next(
        n.value
        for n in tree.body
        if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "NODES" for t in n.targets)
    )
    assert tuple(ast.literal_eval(nodes)) == launcher.NODES
    compile(src, str(LAUNCH_FILE), "exec")
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs


def test_launch_file_builds_its_description(ws, monkeypatch):
    if importlib.util.find_spec("launch_ros") is None:
        pytest.skip("launch_ros is not installed here (no ROS 2 launch among the PyPI wheels)")
    from launch_ros.actions import Node

    monkeypatch.setenv("AMENT_PREFIX_PATH", str(ws / "install" / PKG))
    spec = importlib.util.spec_from_file_location("demo_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    desc = mod.generate_launch_description()
    nodes = [e for e in desc.entities if isinstance(e, Node)]
    assert len(nodes) == len(launcher.NODES)
