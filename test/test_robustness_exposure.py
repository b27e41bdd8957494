"""Exposure: everything stays on this host by default, and payloads are parsed as data only.

* the package never evaluates or unpickles input (AST scan plus a plain grep);
* the launcher, the main job and ``scripts/env.sh`` default ROS discovery to LOCALHOST;
* a rerun bridge in serve mode listens on 127.0.0.1 only (every TCP socket of it and its
  children, from /proc), and stops its server with it.
"""

from __future__ import annotations

import ast
import os
import re
import socket
import subprocess
import time
import tokenize
from pathlib import Path

import pytest
import yaml
from helpers import wait_for
from test_robustness_support import ROOT, Proc, ros_args

PACKAGE = ROOT / "aeroelastic_ros"
SOURCES = sorted(PACKAGE.rglob("*.py")) + [ROOT / "launch" / "demo.launch.py"]
# Calls and modules that would run or unpickle what arrives on a topic or in a file.
FORBIDDEN_CALLS = {"eval", "exec", "compile", "__import__"}
FORBIDDEN_MODULES = {"pickle", "cPickle", "dill", "marshal", "shelve", "jsonpickle", "cloudpickle"}
GREP = re.compile(
    r"\beval\(|\bexec\(|\bpickle\b|\bmarshal\b|\bshelve\b|yaml\.(?:load|load_all|unsafe_load|"
    r"full_load|Loader|UnsafeLoader|FullLoader)\b|shell\s*=\s*True|os\.system\(|os\.popen\("
)


def _calls(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = (
                f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            )
            base = (
                f.value.id if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) else ""
            )
            yield node, base, name


def _safe_loader(module_globals: dict, node: ast.Call) -> bool:
    """A ``yaml.load`` call whose Loader is SafeLoader or a subclass of it (resolved for real)."""
    loader = next((k.value for k in node.keywords if k.arg == "Loader"), None)
    if loader is None and len(node.args) > 1:
        loader = node.args[1]
    if loader is None:
        return False
    expr = ast.unparse(loader)
    try:
        cls = eval(expr, {"yaml": yaml, **module_globals})  # noqa: S307 - test-side, own source
    except Exception:
        return False
    return isinstance(cls, type) and issubclass(cls, (yaml.SafeLoader, yaml.CSafeLoader))


def _module_globals(path: Path) -> dict:
    import importlib

    rel = path.relative_to(ROOT).with_suffix("")
    if rel.parts[0] != "aeroelastic_ros":
        return {}
    return vars(importlib.import_module(".".join(rel.parts)))


def test_the_package_never_evaluates_or_unpickles_input():
    """AST: no eval/exec/compile/__import__, no pickle-like module, yaml only with SafeLoader,
    no shell=True, no os.system."""
    problems, yaml_loads = [], 0
    for path in SOURCES:
        tree = ast.parse(path.read_text(), str(path))
        where = path.relative_to(ROOT)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                bad = {n.split(".")[0] for n in names} & FORBIDDEN_MODULES
                if bad:
                    problems.append(f"{where}:{node.lineno}: imports {sorted(bad)}")
        for node, base, name in _calls(tree):
            line = f"{where}:{node.lineno}"
            if name in FORBIDDEN_CALLS and base in ("", "builtins"):
                problems.append(f"{line}: calls {name}()")
            if base == "yaml" and name in ("load", "load_all"):
                yaml_loads += 1
                if not _safe_loader(_module_globals(path), node):
                    problems.append(f"{line}: yaml.{name} without a SafeLoader")
            if base == "yaml" and name in ("unsafe_load", "full_load", "unsafe_load_all"):
                problems.append(f"{line}: yaml.{name}")
            if any(k.arg == "shell" and getattr(k.value, "value", False) for k in node.keywords):
                problems.append(f"{line}: shell=True")
            if base == "os" and name in ("system", "popen"):
                problems.append(f"{line}: os.{name}")
    assert not problems, problems
    assert yaml_loads >= 1  # the scan did see the config loader's yaml.load (SafeLoader subclass)


def _code_lines(path: Path) -> dict[int, str]:
    """The source lines with comments and string literals (docstrings) blanked out."""
    lines = path.read_text().splitlines()
    out = {i: ln for i, ln in enumerate(lines, 1)}
    with open(path, "rb") as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type in (tokenize.COMMENT, tokenize.STRING):
                (r0, c0), (r1, c1) = tok.start, tok.end
                for r in range(r0, r1 + 1):
                    a = c0 if r == r0 else 0
                    b = c1 if r == r1 else len(out[r])
                    out[r] = out[r][:a] + " " * (b - a) + out[r][b:]
    return out


def test_grep_finds_only_the_safe_yaml_loader():
    """The plain grep the issue asks for (over code, not docs): the only hits are config.py's
    ``yaml.load(..., Loader=_Loader)``, and ``_Loader`` is a SafeLoader."""
    hits = []
    for path in SOURCES:
        for i, code in _code_lines(path).items():
            if GREP.search(code):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {code.strip()}")
    allowed = re.compile(
        r"aeroelastic_ros/model/config\.py:\d+: .*yaml\.load\(\w+, Loader=_Loader\)"
    )
    assert hits and all(allowed.fullmatch(h) for h in hits), hits
    from aeroelastic_ros.model.config import _Loader

    assert issubclass(_Loader, (yaml.SafeLoader, yaml.CSafeLoader))


def test_config_yaml_tags_are_not_constructed(tmp_path):
    """A params file with a python/object tag is refused as broken YAML, nothing is built."""
    from aeroelastic_ros.model.config import ConfigError, load_wing

    f = tmp_path / "evil.yaml"
    f.write_text(
        "/**:\n  ros__parameters:\n    speed: !!python/object/apply:os.system ['touch pwned']\n"
    )
    with pytest.raises(ConfigError, match=r"evil\.yaml:3: broken YAML"):
        load_wing(str(f))
    assert not (Path.cwd() / "pwned").exists()


def _environ(pid: int) -> dict:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(kv.decode().split("=", 1) for kv in raw if b"=" in kv)


def test_launcher_children_default_to_localhost_discovery(tmp_path, ros_env):
    """start_nodes with an environment without the variable: the child runs with LOCALHOST."""
    from aeroelastic_ros.launcher import child_env, start_nodes

    assert child_env({})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    env = {k: v for k, v in ros_env.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    with open(tmp_path / "launch.log", "w") as out:
        launch = start_nodes(
            ROOT / "config" / "default.yaml", ["pulse_injector"], env=env, output=out
        )
        try:
            pid = launch.procs["pulse_injector"].pid
            assert _environ(pid)["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        finally:
            assert launch.stop() == 0


def test_env_script_and_main_job_default_to_localhost():
    """scripts/env.sh exports LOCALHOST unless set; the main job sets it as a default too."""
    script = f"source {ROOT}/scripts/env.sh >/dev/null; echo $ROS_AUTOMATIC_DISCOVERY_RANGE"
    clean = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/root")}
    out = subprocess.run(["bash", "-c", script], env=clean, capture_output=True, text=True)
    assert out.stdout.strip() == "LOCALHOST", out.stderr[-2000:]
    out = subprocess.run(
        ["bash", "-c", script], env={**clean, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
        capture_output=True, text=True,
    )  # fmt: skip
    assert out.stdout.strip() == "SUBNET"  # the user's choice is kept
    tree = ast.parse((PACKAGE / "flight_test.py").read_text())
    defaults = [
        node
        for node, _, name in _calls(tree)
        if name == "setdefault"
        and [getattr(a, "value", None) for a in node.args]
        == ["ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"]
    ]
    assert defaults, "flight_test.py does not default the discovery range to LOCALHOST"


def test_demo_launch_file_defaults_to_localhost():
    tree = ast.parse((ROOT / "launch" / "demo.launch.py").read_text())
    found = [
        node
        for node, _, name in _calls(tree)
        if name == "SetEnvironmentVariable"
        and any(getattr(a, "value", None) == "ROS_AUTOMATIC_DISCOVERY_RANGE" for a in node.args)
    ]
    assert found


# ---- listening sockets ------------------------------------------------------------------
def _socket_inodes(pid: int) -> set[str]:
    out = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(target[8:-1])
    return out


def _descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        for task in Path(f"/proc/{p}/task").iterdir():
            try:
                todo += [int(c) for c in (task / "children").read_text().split()]
            except OSError:
                pass
    return found


def _addr(hexaddr: str) -> str:
    raw = bytes.fromhex(hexaddr)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
    return socket.inet_ntop(socket.AF_INET6, words)


def sockets_of(pid: int) -> list[tuple[str, str, int]]:
    """(proto, local address, port) of every TCP listener and UDP socket of pid and children."""
    inodes = set()
    for p in _descendants(pid):
        inodes |= _socket_inodes(p)
    out = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        with open(f"/proc/net/{proto}") as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                local, state, inode = cols[1], cols[3], cols[9]
                if inode not in inodes or (proto.startswith("tcp") and state != "0A"):
                    continue
                addr, port = local.rsplit(":", 1)
                out.append((proto, _addr(addr), int(port, 16)))
    return sorted(out)


def test_bridge_in_serve_mode_listens_on_loopback_only(tmp_path, ros_env):
    """Every TCP listener of the bridge and the rerun server it starts is on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    bridge = Proc("rerun_bridge", ros_args(None, "mode:=serve", f"port:={port}"), ros_env, tmp_path)
    try:

        def listening():
            if bridge.poll() is not None:
                raise AssertionError(bridge.err[-2000:])
            tcp = [s for s in sockets_of(bridge.pid) if s[0].startswith("tcp")]
            return tcp if any(p == port for _, _, p in tcp) else None

        tcp = wait_for(listening, 40, f"rerun listening on {port}")
        # anything else the server opens after its first port: every listener seen during 1 s
        # (the window is the check, not a wait for something)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            assert all(addr in ("127.0.0.1", "::1") for _, addr, _ in tcp), tcp
            time.sleep(0.05)
            tcp = [s for s in sockets_of(bridge.pid) if s[0].startswith("tcp")]
        assert tcp and all(addr in ("127.0.0.1", "::1") for _, addr, _ in tcp), tcp
        ss = subprocess.run(["ss", "-ltnp"], capture_output=True, text=True)
        if ss.returncode == 0:  # the same seen by ss
            mine = [ln for ln in ss.stdout.splitlines() if f":{port} " in ln]
            assert mine and all("127.0.0.1:" in ln for ln in mine), mine
    finally:
        rc = bridge.stop()
    assert rc == 0 and "Traceback" not in bridge.err, bridge.err[-2000:]
    with socket.socket() as s:  # the server went with the bridge
        assert s.connect_ex(("127.0.0.1", port)) != 0


def _dds_ports(domain: int) -> range:
    """The RTPS well-known ports of a domain: PB + DG·domain + [0, 250) (PB 7400, DG 250)."""
    return range(7400 + 250 * domain, 7400 + 250 * domain + 250)


def test_launched_nodes_bind_their_dds_ports_on_loopback_only(tmp_path, ros_env):
    """With LOCALHOST, the launcher gives its children the Fast DDS profile that whitelists
    127.0.0.1: every socket on the domain's RTPS ports is bound there (Fast DDS's defaults
    bind 0.0.0.0 and each interface)."""
    from aeroelastic_ros import launcher

    env = {k: v for k, v in ros_env.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}
    out = tmp_path / "launch.log"
    f = open(out, "w")
    launch = launcher.start_nodes(ROOT / "config" / "default.yaml", ["simulator"], env=env,
                                  output=f, ready_timeout=0)  # fmt: skip
    try:
        (proc,) = launch.procs.values()
        environ = Path(f"/proc/{proc.pid}/environ").read_bytes().split(b"\0")
        assert f"FASTRTPS_DEFAULT_PROFILES_FILE={launcher.FASTDDS_LOCALHOST}".encode() in environ
        ports = _dds_ports(int(env["ROS_DOMAIN_ID"]))

        def bound():
            if proc.poll() is not None:
                raise AssertionError(out.read_text()[-2000:])
            s = [x for x in sockets_of(proc.pid) if x[0].startswith("udp") and x[2] in ports]
            return s if len(s) >= 2 else None  # participant's metatraffic and user unicast

        # the node's first log line comes after its participant, publishers and subscriptions
        wait_for(lambda: "[simulator] [INFO]" in out.read_text() or proc.poll() is not None, 40,
                 "the simulator's first log line")  # fmt: skip
        udp = wait_for(bound, 40, "the simulator's DDS sockets")
        assert all(addr == "127.0.0.1" for _, addr, _ in udp), udp
    finally:
        launch.stop()
        f.close()
