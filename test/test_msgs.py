"""The interface package aeroelastic_msgs (interfaces/aeroelastic_msgs): the CMake path fix that
lets it build from the PyPI wheels, the build scripts/env.sh made, rclpy over DDS with each type,
a bag of them written by the recorder and decoded by rosbags and mcap_ros2 in a process that does
NOT have the package, and the ROS user's colcon workspace that builds both packages.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import threading
import time
from pathlib import Path

import pytest
from helpers import wait_for

from aeroelastic_ros.bag import definitions

ROOT = Path(__file__).resolve().parent.parent
PKG = "aeroelastic_msgs"
TYPES = ("FlutterEstimate", "FlutterPrediction", "PulseEvent", "EventFeedback", "GustInput")
BIN = Path(sys.executable).parent
COLCON = BIN / "colcon"


def build_script():
    """scripts/build-msgs as a module (its name has a dash and no .py)."""
    path = str(ROOT / "scripts" / "build-msgs")
    loader = importlib.machinery.SourceFileLoader("build_msgs", path)
    spec = importlib.util.spec_from_loader("build_msgs", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def msg_class(name: str):
    return definitions.message_class(f"{PKG}/msg/{name}")


# --- the CMake path fix ------------------------------------------------------------------------

BUILDER_FILE = """\
set_target_properties(std_msgs::std_msgs__rosidl_generator_py PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;\
/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include;${_IMPORT_PREFIX}/include"
)
"""


def test_fix_rewrites_the_builders_two_include_directories_once(tmp_path):
    bm = build_script()
    f = (
        tmp_path
        / "share"
        / "std_msgs"
        / "cmake"
        / "export_std_msgs__rosidl_generator_pyExport.cmake"
    )
    f.parent.mkdir(parents=True)
    f.write_text(BUILDER_FILE)
    untouched = tmp_path / "share" / "x" / "other.cmake"
    untouched.parent.mkdir(parents=True)
    untouched.write_text("set(X /usr/include)\n")
    assert bm.fix_cmake_paths(tmp_path) == [f]
    text = f.read_text()
    import numpy

    want = f'"{sysconfig.get_paths()["include"]};{numpy.get_include()};${{_IMPORT_PREFIX}}/include"'
    assert want in text and "/opt/python" not in text
    assert bm.fix_cmake_paths(tmp_path) == []  # idempotent
    assert untouched.read_text() == "set(X /usr/include)\n"


def test_fix_refuses_a_builder_path_it_does_not_know(tmp_path):
    bm = build_script()
    f = tmp_path / "share" / "p" / "p.cmake"
    f.parent.mkdir(parents=True)
    f.write_text('set(Y "/opt/python/cp311-cp311/lib/libpython3.11.so")\n')
    with pytest.raises(SystemExit, match="unknown wheel-builder path /opt/python/cp311"):
        bm.fix_cmake_paths(tmp_path)
    assert "/opt/python/cp311-cp311/lib/libpython3.11.so" in f.read_text()  # nothing changed


_INCLUDES = re.compile(r'INTERFACE_INCLUDE_DIRECTORIES "([^"]*)"')


def test_the_venvs_cmake_files_name_existing_include_directories():
    """After env.sh: no wheel-builder path is left in share/**/*.cmake, and every absolute
    include directory an imported target names exists (CMake refuses the target otherwise)."""
    bm = build_script()
    files = bm.cmake_files(sys.prefix)
    assert files, f"no CMake files under {sys.prefix}/share: are the build wheels installed?"
    named = set()
    for f in files:
        text = f.read_text(errors="replace")
        assert "/opt/python/" not in text, f
        for group in _INCLUDES.findall(text):
            named |= {p for p in group.split(";") if p.startswith("/")}
    assert sysconfig.get_paths()["include"] in named  # the fix did rewrite something
    missing = sorted(p for p in named if not os.path.isdir(p))
    assert missing == []


def test_env_sh_built_the_package_into_the_venv():
    bm = build_script()
    install = bm.install_dir(sys.prefix)
    for name in TYPES:
        cls = msg_class(name)
        assert cls.__module__.startswith(f"{PKG}.msg"), cls
        assert Path(sys.modules[cls.__module__].__file__).is_relative_to(install)
        share = Path(definitions.share_directory(PKG))
        assert share == install / "share" / PKG
        assert definitions.type_hash(f"{PKG}/msg/{name}").startswith("RIHS01_")
    stamp = bm.build_dir(sys.prefix) / ".stamp"
    assert re.fullmatch(r"[0-9a-f]{64}\n", stamp.read_text())


def test_env_sh_rebuilds_when_a_msg_file_changes_and_is_fast_when_current(tmp_path):
    """The stamp follows every file of the package; sourcing with a current stamp builds
    nothing (the build's log folder is not touched)."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV",)}
    script = f"source '{ROOT}/scripts/env.sh' >/dev/null && echo ok"
    log = build_script().build_dir(sys.prefix) / "log"
    before = sorted(os.listdir(log))
    r = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    assert "building aeroelastic_msgs" not in r.stderr
    assert sorted(os.listdir(log)) == before
    # the digest env.sh compares: change one byte of one .msg file and it differs
    digest = (
        "cd '{root}' && find interfaces/aeroelastic_msgs -type f -print0 | LC_ALL=C sort -z"
        " | xargs -0 sha256sum | cat - requirements.txt | sha256sum | cut -d' ' -f1"
    )
    copy = tmp_path / "repo"
    shutil.copytree(ROOT / "interfaces", copy / "interfaces")
    shutil.copy(ROOT / "requirements.txt", copy)
    env_sh = (ROOT / "scripts" / "env.sh").read_text()
    assert digest.replace("'{root}'", '"$_root"') in env_sh.replace("\\\n  ", "")

    def run(root):
        return subprocess.run(["bash", "-c", digest.format(root=root)], capture_output=True,
                              text=True, check=True).stdout  # fmt: skip

    assert run(copy) == run(ROOT)
    f = copy / "interfaces" / PKG / "msg" / "GustInput.msg"
    f.write_text(f.read_text() + "# one more comment\n")
    assert run(copy) != run(ROOT)


# --- rclpy over DDS ----------------------------------------------------------------------------


def sample(name: str, i: int):
    """A message of each type with distinct, checkable values."""
    m = msg_class(name)()
    m.header.stamp.sec, m.header.stamp.nanosec = 10 + i, 1000 * i
    m.header.frame_id = f"f{i}"
    if name == "FlutterEstimate":
        m.damping_ratio, m.damping_ratio_se, m.frequency = -0.01 * i, 0.002, 40.0 + i
        m.frequency_se, m.amplitude, m.amplitude_se = m.SE_UNKNOWN, 0.1 * i, 1e-4
        m.speed, m.speed_unit, m.verdict = 100.0, m.SPEED_UNIT_M_S, m.VERDICT_UNSTABLE_FOCUS
    elif name == "FlutterPrediction":
        m.flutter_speed, m.lower, m.upper = 130.0 + i, 125.0, 140.0
        m.method, m.speeds, m.reliable = m.METHOD_ZIMMERMAN_WEISSENBURGER, 3 + i, i % 2 == 0
        m.reason = "" if m.reliable else "extrapolation unreliable: test"
    elif name == "PulseEvent":
        m.id, m.kind, m.immediate, m.t_start = f"t-{i}", m.KIND_GUST_TRAVELING, False, 1.5 * i
        m.amplitude, m.tau_w = 0.02, 0.5
    elif name == "EventFeedback":
        m.id, m.accepted, m.reason, m.t_start, m.tau_start = f"t-{i}", True, "ok", 1.5, 30.0
    else:
        m.w_g, m.w_g_over_u, m.station = 0.5 * i, 0.005 * i, 1.0
    return m


def fields(name: str, m) -> dict:
    """The message's fields as plain values, whatever decoded it (rclpy, rosbags, mcap_ros2)."""
    names = [f for f in msg_class(name).get_fields_and_field_types() if f != "header"]
    h = m.header
    return {"stamp": [h.stamp.sec, h.stamp.nanosec], "frame_id": h.frame_id,
            **{f: getattr(m, f) for f in names}}  # fmt: skip


def test_rclpy_publishes_and_subscribes_each_type_over_dds():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from aeroelastic_ros.nodes.spinner import Spinner

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    pub_node = rclpy.create_node("msgs_pub", context=ctx)
    sub_node = rclpy.create_node("msgs_sub", context=ctx)
    got: dict[str, list] = {n: [] for n in TYPES}
    lock = threading.Lock()
    qos = QoSProfile(depth=10)
    pubs = {}
    for n in TYPES:
        topic = f"msgs_test/{n.lower()}"

        def on(m, n=n):
            with lock:
                got[n].append(m)

        sub_node.create_subscription(msg_class(n), topic, on, qos)
        pubs[n] = pub_node.create_publisher(msg_class(n), topic, qos)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(sub_node)
    spinner = Spinner(ex)
    try:
        wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()), 30, "matching")
        for n, p in pubs.items():
            for i in range(3):
                p.publish(sample(n, i))
        wait_for(lambda: all(len(v) == 3 for v in got.values()), 30, lambda: got)
        for n in TYPES:  # the hash DDS discovery reports is the one rosbag2 stores
            (info,) = sub_node.get_publishers_info_by_topic(f"/msgs_test/{n.lower()}")
            assert info.topic_type == f"{PKG}/msg/{n}"
            assert str(info.topic_type_hash) == definitions.type_hash(f"{PKG}/msg/{n}")
    finally:
        spinner.stop()
        pub_node.destroy_node()
        sub_node.destroy_node()
        ctx.try_shutdown()
    for n in TYPES:
        assert [fields(n, m) for m in got[n]] == [fields(n, sample(n, i)) for i in range(3)]


# --- a bag of them, read without the package -----------------------------------------------------

DECODE = textwrap.dedent(
    """
    import importlib.util, json, sys
    from pathlib import Path
    assert importlib.util.find_spec("aeroelastic_msgs") is None, "package on the path"
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = Path(sys.argv[1])

    def plain(m, names):
        h = m.header
        return {"stamp": [h.stamp.sec, h.stamp.nanosec], "frame_id": h.frame_id,
                **{f: getattr(m, f) for f in names}}

    names = json.loads(sys.argv[2])
    out = {"rosbags": {}, "mcap": {}, "schemas": {}}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for c, t, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            out["rosbags"].setdefault(c.msgtype, []).append(plain(m, names[c.msgtype]))
    for f in sorted(bag.glob("*.mcap")):
        for m in read_ros2_messages(str(f)):
            out["schemas"][m.channel.topic] = [m.schema.name, m.schema.encoding]
            t = m.schema.name
            out["mcap"].setdefault(t, []).append(plain(m.ros_msg, names[t]))
    print(json.dumps(out))
    """
)


def clean_env(env: dict) -> dict:
    """``env`` without anything that finds aeroelastic_msgs (no PYTHONPATH, AMENT_PREFIX_PATH =
    the venv only, no LD_LIBRARY_PATH)."""
    env = {k: v for k, v in env.items() if k not in ("PYTHONPATH", "LD_LIBRARY_PATH")}
    env["AMENT_PREFIX_PATH"] = sys.prefix
    return env


TOPICS = {n: f"/msgs_bag/{n.lower()}" for n in TYPES}


@pytest.fixture(scope="module")
def typed_bag(tmp_path_factory):
    """A bag folder the recorder wrote of three messages of each type (published here)."""
    import rclpy
    from rclpy.qos import QoSProfile

    tmp_path = tmp_path_factory.mktemp("typed")
    ros_env = {**os.environ, "ROS_LOG_DIR": str(tmp_path / "ros_log"), "PYTHONUNBUFFERED": "1"}
    topics = TOPICS
    bag = tmp_path / "typed"
    params = ["topic_regex:=''", "topics:=[" + ",".join(f"'{t}'" for t in topics.values()) + "]"]
    cmd = [str(BIN / "recorder"), "--ros-args", "-p", f"output:={bag}"]
    for p in params:
        cmd += ["-p", p]
    log = open(tmp_path / "recorder.log", "w")
    rec = subprocess.Popen(cmd, env=ros_env, stdout=log, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("msgs_bag_pub", context=ctx)
    try:
        pubs = {n: node.create_publisher(msg_class(n), t, QoSProfile(depth=10))
                for n, t in topics.items()}  # fmt: skip

        def matched():
            assert rec.poll() is None, (tmp_path / "recorder.log").read_text()
            return all(p.get_subscription_count() for p in pubs.values())

        wait_for(matched, 90, "the recorder's subscriptions")
        time.sleep(0.5)
        for n, p in pubs.items():
            for i in range(3):
                p.publish(sample(n, i))
        for p in pubs.values():
            assert p.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
    finally:
        node.destroy_node()
        ctx.try_shutdown()
        if rec.poll() is None:
            rec.send_signal(2)
        try:
            assert rec.wait(30) == 0, (tmp_path / "recorder.log").read_text()
        finally:
            if rec.poll() is None:
                rec.kill()
            log.close()
    return bag


def test_recorded_bag_carries_the_definitions_and_decodes_without_the_package(typed_bag):
    from mcap.reader import make_reader

    from aeroelastic_ros.bag.layout import storage_file

    bag, topics, tmp_path = typed_bag, TOPICS, typed_bag.parent
    ros_env = dict(os.environ)
    with open(storage_file(str(bag)), "rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    for n in TYPES:
        s = schemas[f"{PKG}/msg/{n}"]  # named as rosbag2 names them
        assert s.encoding == "ros2msg"
        assert s.data == definitions.full_text(f"{PKG}/msg/{n}")
        assert s.data.startswith(definitions.msg_text(f"{PKG}/msg/{n}"))
        assert (
            b"\nMSG: std_msgs/Header\n" in s.data and b"\nMSG: builtin_interfaces/Time\n" in s.data
        )
    names = {f"{PKG}/msg/{n}": [f for f in msg_class(n).get_fields_and_field_types()
                                if f != "header"] for n in TYPES}  # fmt: skip
    r = subprocess.run([sys.executable, "-c", DECODE, str(bag), json.dumps(names)],
                       env=clean_env(ros_env), cwd=tmp_path, capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout)
    for n in TYPES:
        t = f"{PKG}/msg/{n}"
        want = [json.loads(json.dumps(fields(n, sample(n, i)))) for i in range(3)]
        assert out["rosbags"][t] == want, n
        assert out["mcap"][t] == want, n
        assert out["schemas"][topics[n]] == [t, "ros2msg"]


def test_foxglove_readers_decode_the_typed_bag(typed_bag):
    """Foxglove's own JS readers (test/js, pinned; ``npm ci`` there on first use, as
    test_recorder does) parse each schema's definition text and decode every message to the
    values sent."""
    from aeroelastic_ros.bag.layout import storage_file

    js = os.path.join(os.path.dirname(__file__), "js")
    if not os.path.isdir(os.path.join(js, "node_modules")):
        subprocess.run(["npm", "ci", "--no-audit", "--no-fund"], cwd=js, check=True,
                       capture_output=True, timeout=600)  # fmt: skip
    cmd = ["node", os.path.join(js, "read_fields.mjs"), storage_file(str(typed_bag))]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    got = json.loads(done.stdout)
    for n in TYPES:
        want = [json.loads(json.dumps(fields(n, sample(n, i)))) for i in range(3)]
        seen = []
        for m in got[TOPICS[n]]:
            h = m.pop("header")
            seen.append({"stamp": [h["stamp"]["sec"], h["stamp"]["nanosec"]],
                         "frame_id": h["frame_id"], **m})  # fmt: skip
        assert seen == want, n


# --- the ROS user's workspace -------------------------------------------------------------------

IGNORE = shutil.ignore_patterns(".venv", "build", "install", "log", "bags", ".git", "__pycache__",
                                ".pytest_cache", ".ruff_cache", ".hypothesis", "*.egg-info",
                                "*.rrd", "node_modules")  # fmt: skip


def test_a_ros_workspace_builds_both_packages_with_colcon(tmp_path):
    """The README's workspace: the repository as src/aeroelastic_ros, colcon told of the
    interface package's folder with a second base path (colcon does not look inside a package);
    aeroelastic_msgs is built first (aeroelastic_ros depends on it), and after ``source
    install/setup.bash`` Python imports it from the workspace."""
    if not COLCON.exists():
        pytest.skip(f"{COLCON} not installed")
    shutil.copytree(ROOT, tmp_path / "ws" / "src" / "aeroelastic_ros", ignore=IGNORE)
    env = clean_env(dict(os.environ))  # the venv's own build of the package out of the way
    ws = tmp_path / "ws"
    base = ["--base-paths", "src", "src/aeroelastic_ros/interfaces"]
    r = subprocess.run([str(COLCON), "--log-base", os.devnull, "list", *base], cwd=ws, env=env,
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stderr
    found = sorted(tuple(ln.split("\t")[::2]) for ln in r.stdout.strip().splitlines())
    assert found == [
        ("aeroelastic_msgs", "(ros.ament_cmake)"),
        ("aeroelastic_ros", "(ros.ament_python)"),
    ]
    r = subprocess.run([str(COLCON), "build", *base, "--cmake-args",
                        f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
                       cwd=ws, env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    order = [ln.split()[2] for ln in r.stdout.splitlines() if ln.startswith("Finished <<<")]
    assert order[:1] == ["aeroelastic_msgs"] and set(order) == {
        "aeroelastic_msgs",
        "aeroelastic_ros",
    }
    probe = (
        "import aeroelastic_msgs.msg as m, ament_index_python.packages as a;"
        "print(m.__file__); print(a.get_package_share_directory('aeroelastic_msgs'));"
        "print(m.FlutterEstimate.VERDICT_UNSTABLE_FOCUS)"
    )
    sh = f"source install/setup.bash && '{sys.executable}' -c \"{probe}\""
    r = subprocess.run(["bash", "-c", sh], cwd=ws, env=env, capture_output=True, text=True,
                       timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stderr
    module, share, verdict = r.stdout.split()
    inst = str(ws / "install" / "aeroelastic_msgs")
    assert module.startswith(inst) and share == inst + "/share/aeroelastic_msgs" and verdict == "5"


def test_docs_messages_md_is_what_interface_show_prints():
    """docs/messages.md lists every type as ``ros2 interface show`` prints it (the root .msg
    verbatim, nested types indented by a tab, without their comments)."""
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "interface-show"), "--check"],
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    page = (ROOT / "docs" / "messages.md").read_text()
    for n in TYPES:
        assert f"## `{PKG}/msg/{n}`" in page
        assert definitions.type_hash(f"{PKG}/msg/{n}") in page
    shown = subprocess.run([sys.executable, str(ROOT / "scripts" / "interface-show"),
                            f"{PKG}/msg/EventFeedback"], capture_output=True, text=True,
                           timeout=60).stdout.splitlines()  # fmt: skip
    i = shown.index("std_msgs/Header header            # stamp: sim time the verdict was given at")
    assert shown[i + 1 : i + 5] == ["\tbuiltin_interfaces/Time stamp", "\t\tint32 sec",
                                    "\t\tuint32 nanosec", "\tstring frame_id"]  # fmt: skip
