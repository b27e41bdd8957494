"""Params files that are not text, directories, empty files and node-section keys (issue 13,
items 2 and 9): every command and every node refuses them with exit 2 in one line naming the file
(and the line where there is one), before anything runs. Nodes run as their installed
executables; the commands through ``cli.main`` in-process (they refuse before any node starts).
"""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from test_robustness_config import _command
from test_robustness_support import CONFIG, NODES

from aeroelastic_ros import cli

DEFAULT = (CONFIG / "default.yaml").read_bytes()
VALUE_LINE = DEFAULT.split(b"\n").index(b"    reduction: modal") + 1
NOT_TEXT = {  # label -> bytes written as the params file (None: a directory)
    "latin-1 byte in a comment": DEFAULT.replace(b"embedded", b"embedd\xe9d", 1),
    "latin-1 byte in a value": DEFAULT.replace(b"reduction: modal", b"reduction: mod\xe9l", 1),
    "random binary": np.random.default_rng(13).bytes(4096),
    "a directory": None,
}
EMPTY = {"empty file": b"", "only comments": b"# wing: later\n# nodes: later\n", "'{}'": b"{}\n"}
COMMANDS = {  # command -> arguments after the file (each must refuse before it runs anything)
    "flutter": [],
    "simulate": ["--pulse", "blast", "--tau-end", "10", "--csv", "-"],
    "cone": ["-o", "never.rrd"],
    "run": ["--ready-timeout", "0"],
    "flight-test": ["--bags", "never_bags"],
}
_TEXT = [k for k, v in NOT_TEXT.items() if v is not None]
_ONE_LINE = "refused: exit 2, one line naming the file"
# The table of docs/robustness.md (test_robustness_table.py): attack, count tried, what issue 13
# saw before, what happens now; the counts are those of the tests below.
ATTACKS = [
    ("params file not UTF-8 (" + ", ".join(_TEXT) + ") to every node", len(_TEXT) * len(NODES),
     "exit 1, a 37-line UnicodeDecodeError traceback from runner.rcl_error_text",
     f"{_ONE_LINE}, the line and column of the first bad byte, before rcl"),
    ("the same files to every command", len(_TEXT) * len(COMMANDS),
     "exit 2, one line without the file name", f"{_ONE_LINE}, line and column"),
    ("a directory as the params file, to every node and command", len(NODES) + len(COMMANDS),
     "'No such file or directory' / 'not found' / rcl's 'Error parsing a event near line 0'",
     f"{_ONE_LINE}: 'is a directory, not a params file'"),
    ("an empty params file (" + ", ".join(EMPTY) + ") to every command",
     len(EMPTY) * len(COMMANDS), "commands: 'expected a mapping'; four nodes started silently",
     f"{_ONE_LINE}: 'empty params file', the wing goes in '/**'; nodes unchanged: rcl takes an "
     "empty file as no parameters"),
    ("an unknown key in a node's own section and, before it, in another node's", len(NODES),
     "every node named the first line with the key (unknown.yaml:25, the simulator's)",
     "refused: exit 2, the line in the node's own section"),
    ("an unknown key in '/**'", 1, "-", "refused: exit 2, the line in '/**'"),
    ("a key a node refuses, in its section, to flutter and simulate", 2 * len(NODES),
     "accepted", "refused: exit 2, the node's own message word for word (FILE:LINE)"),
]  # fmt: skip


def write(tmp: Path, label: str, data: bytes | None) -> Path:
    path = tmp / (label.replace(" ", "_").replace("'", "") + ".yaml")
    if data is None:
        path.mkdir()
    else:
        path.write_bytes(data)
    return path


def first_bad_line(data: bytes | None) -> int | None:
    """Line of the first byte Python's UTF-8 decoder refuses (None: a directory)."""
    if data is None:
        return None
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        return data.count(b"\n", 0, e.start) + 1
    raise AssertionError("the case is valid UTF-8")


def run_all(cmds: dict, env: dict, timeout: float = 90.0) -> dict:
    """{key: (rc or 'running', stdout, stderr)} of the commands, four at a time."""

    def one(cmd):
        try:
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:  # it accepted the file and ran
            return "running", str(e.stdout), str(e.stderr)
        return r.returncode, r.stdout, r.stderr

    with ThreadPoolExecutor(4) as pool:
        return dict(zip(cmds, pool.map(one, cmds.values()), strict=True))


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1, err[-3000:]
    return lines[0]


def command(name: str, path: Path, capsys, tmp: Path) -> tuple[int, str]:
    argv = [name, str(path), *(a if "never" not in a else str(tmp / a) for a in COMMANDS[name])]
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    assert not (tmp / "never.rrd").exists() and not (tmp / "never_bags").exists()
    assert "started" not in out, out
    return rc, one_line(err)


# ---- files that are not text, and directories --------------------------------------------
@pytest.fixture(scope="module")
def node_runs(tmp_path_factory, ros_env_module):
    tmp = tmp_path_factory.mktemp("not_text")
    cmds, cases = {}, {}
    for label, data in NOT_TEXT.items():
        path = write(tmp, label, data)
        for node in NODES:
            cmds[(node, label)] = _command(node, path, tmp)
            cases[(node, label)] = (path, first_bad_line(data))
    return run_all(cmds, ros_env_module), cases, tmp


@pytest.fixture(scope="module")
def ros_env_module(tmp_path_factory):
    env = dict(os.environ)
    env["ROS_LOG_DIR"] = str(tmp_path_factory.mktemp("ros_log"))
    return env


@pytest.mark.parametrize("label", list(NOT_TEXT))
@pytest.mark.parametrize("node", NODES)
def test_a_node_refuses_a_file_that_is_not_text(node, label, node_runs):
    runs, cases, tmp = node_runs
    rc, _, err = runs[(node, label)]
    path, line = cases[(node, label)]
    assert rc == 2, f"exit {rc}: {err[-2000:]}"
    text = one_line(err)  # ours, before rcl: no "[ERROR] [rcl]" line either
    assert text.startswith(f"{node}: error: {path}"), text
    assert (f"{path}:{line}: not UTF-8" if line else "is a directory") in text, text
    assert not (tmp / "never.mcap").exists()


@pytest.mark.parametrize("label", list(NOT_TEXT))
@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_command_refuses_a_file_that_is_not_text(name, label, tmp_path, capsys):
    data = NOT_TEXT[label]
    path, line = write(tmp_path, label, data), first_bad_line(data)
    rc, text = command(name, path, capsys, tmp_path)
    assert rc == 2 and f"error: {path}" in text, text
    assert (f"{path}:{line}: not UTF-8" if line else f"{path}: is a directory") in text, text


@pytest.mark.parametrize("label", list(EMPTY))
@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_command_refuses_an_empty_file_in_one_clear_line(name, label, tmp_path, capsys):
    """rcl takes an empty file as no parameters; the commands need a wing and say so."""
    path = write(tmp_path, label, EMPTY[label])
    rc, text = command(name, path, capsys, tmp_path)
    assert rc == 2 and f"{path}: empty params file" in text and "/**" in text, text


# ---- keys a node refuses in its own section ------------------------------------------------
def with_key(node: str, where: str = "own") -> tuple[bytes, int]:
    """default.yaml with ``colour: 5`` in ``node``'s section (and first in a decoy section of
    another node) or in ``/**``; the line the refusal must name."""
    lines = DEFAULT.decode().splitlines()
    section = "/**" if where == "/**" else f"/**/{node}"
    i = lines.index(f"{section}:")
    if lines[i + 1].endswith("{}"):
        lines[i + 1] = "  ros__parameters:"
    lines.insert(i + 2, "    colour: 5")
    line = i + 3
    if where != "/**":
        j = lines.index("/**:")  # a node that does not run, before every other section
        lines[j:j] = ["wing_viewer:", "  ros__parameters:", "    colour: 5"]
        line += 3
    return ("\n".join(lines) + "\n").encode(), line


@pytest.fixture(scope="module")
def key_runs(tmp_path_factory, ros_env_module):
    tmp = tmp_path_factory.mktemp("keys")
    cmds, cases = {}, {}
    for node, where in [*((n, "own") for n in NODES), ("pulse_injector", "/**")]:
        data, line = with_key(node, where)
        path = write(tmp, f"{node}_{where.strip('/*') or 'all'}", data)
        cmds[(node, where)] = _command(node, path, tmp)
        cases[(node, where)] = (path, line)
    return run_all(cmds, ros_env_module), cases


def _message(line: str) -> str:
    """The refusal after 'PROG: ' and an 'error: ' (the recorder prints none)."""
    rest = line.split(": ", 1)[1]
    return rest[len("error: ") :] if rest.startswith("error: ") else rest


@pytest.mark.parametrize("node", NODES)
def test_the_unknown_key_names_the_line_in_the_nodes_own_section(node, key_runs):
    runs, cases = key_runs
    rc, _, err = runs[(node, "own")]
    path, line = cases[(node, "own")]
    assert rc == 2, f"exit {rc}: {err[-2000:]}"
    assert f"'colour' ({path}:{line}) for {node}" in one_line(err)


def test_a_key_of_the_wildcard_section_names_its_line(key_runs):
    runs, cases = key_runs
    rc, _, err = runs[("pulse_injector", "/**")]
    path, line = cases[("pulse_injector", "/**")]
    assert rc == 2 and f"'colour' ({path}:{line}) for pulse_injector" in one_line(err), err


@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("name", ["flutter", "simulate"])
def test_the_commands_refuse_a_node_key_with_the_nodes_own_message(name, node, key_runs, capsys):
    """Word for word what the node prints, so a parameter added to a node and not to
    nodes/keys.py fails here."""
    runs, cases = key_runs
    path, _ = cases[(node, "own")]
    rc, text = command(name, path, capsys, path.parent)
    assert rc == 2 and text.startswith(f"aeroelastic-ros {name}: error: "), text
    assert _message(text) == _message(one_line(runs[(node, "own")][2]))
