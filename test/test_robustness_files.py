"""Params files that hung or crashed instead of being refused (issue 19, reliability round 3,
item 2): a FIFO, devices, deep nesting, a billion laughs, a 10 MB list, NUL / tab / alias files
and values that broke the numerics. Each file kind goes to two node executables and to the
commands ``flutter``, ``fly``, ``run`` and ``flight-test``, each as its own process: exit 2 and
one line on stderr naming the file (no rcl second line, no traceback), and never a hang (a
process still running after ``HANG_S`` fails the case). The one place that reads params files is
``aeroelastic_ros/model/config.py`` (``read_bytes``, ``check_file``); the nodes call it before
rcl sees the file.
"""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from test_robustness_support import CONFIG

from aeroelastic_ros.model.config import MAX_DEPTH, MAX_FILE_BYTES

BIN = Path(sys.executable).parent
HANG_S = 60.0  # a refusal comes in about a second; this only tells a hang from a slow start
DEFAULT = (CONFIG / "default.yaml").read_text()
GOLAND = (CONFIG / "goland.yaml").read_text()


def _laughs() -> str:
    lines = ["/**:", "  ros__parameters:", "    a0: &a0 {x: 1, y: 1}"]
    for i in range(1, 10):
        lines.append(f"    a{i}: &a{i} {{" + ", ".join(f"k{j}: *a{i - 1}" for j in range(9)) + "}")
    return "\n".join(lines) + "\n"


def _alias() -> str:
    head = "/**:\n  ros__parameters:\n"
    return DEFAULT.replace(head, "/**:\n  ros__parameters: &wing\n", 1) + (
        "wing_copy:\n  ros__parameters: *wing\n"
    )


# label -> (what to make: text, or a special kind; the words the one line must hold)
FILES = {
    "a FIFO (no writer)": ("fifo", ["is a FIFO", "not a regular file"]),
    "a link to /dev/zero": ("link:/dev/zero", ["character device", "not a regular file"]),
    "/dev/urandom itself": ("path:/dev/urandom", ["character device", "not a regular file"]),
    "10,000-deep flow nesting": (
        "/**:\n  ros__parameters:\n    x: " + "[" * 10_000 + "]" * 10_000 + "\n",
        [":3:", "nesting depth"],
    ),
    f"block nesting past {MAX_DEPTH} levels": (
        "/**:\n  ros__parameters:\n"
        + "".join(" " * (4 + i) + "a:\n" for i in range(300))
        + " " * 304
        + "1\n",
        [f"nested deeper than {MAX_DEPTH}"],
    ),
    "a billion laughs (nested aliases)": (_laughs(), [":3:", "YAML alias"]),
    "a 10 MB list": (
        "/**:\n  ros__parameters:\n    x: [" + ", ".join(["1.5"] * 2_000_000) + "]\n",
        ["10000032 bytes", f"larger than the {MAX_FILE_BYTES}"],
    ),
    "a NUL in a value": (
        DEFAULT.replace("reduction: modal", "reduction: mod\0al"),
        ["#x0000", "not allowed"],
    ),
    "a tab as indentation": (
        DEFAULT.replace("    reduction: modal", "\treduction: modal"),
        ["tab character"],
    ),
    "an alias of the wing section": (_alias(), ["YAML alias"]),
    "speed_m_s: 1e-300": (
        GOLAND.replace("speed_m_s: 120.0", "speed_m_s: 1e-300"),
        ["'speed (derived)'", "[0.001, 100]"],
    ),
    "bending_stiffness: 1e-300": (
        GOLAND.replace("bending_stiffness: 9.77e6", "bending_stiffness: 1e-300"),
        ["'frequency_ratio (derived)'", "[0.001, 20]"],
    ),
    "lift_slope: 1e-300": (
        GOLAND.replace('lift_slope: "2pi"', "lift_slope: 1e-300"),
        ["'lift_slope'", "[0.1, 4π]"],
    ),
}
NUMERIC = [k for k in FILES if k.endswith("1e-300")]


def _consumers(path: Path, tmp: Path) -> dict[str, list[str]]:
    return {
        "simulator": [str(BIN / "simulator"), "--ros-args", "--params-file", str(path)],
        "flutter_monitor": [str(BIN / "flutter_monitor"), "--ros-args", "--params-file", str(path)],
        "flutter": [str(BIN / "aeroelastic-ros"), "flutter", str(path)],
        "fly": [str(BIN / "aeroelastic-ros"), "fly", str(path), "--schedule", str(path),
                "--duration", "1", "--bag", str(tmp / "never_fly")],
        "run": [str(BIN / "aeroelastic-ros"), "run", str(path), "--ready-timeout", "0",
                "--nodes", "simulator,recorder"],
        "flight-test": [str(BIN / "aeroelastic-ros"), "flight-test", str(path), "--bags",
                        str(tmp / "never_bags")],
    }  # fmt: skip


CONSUMERS = list(_consumers(Path("x"), Path("y")))
NODES = ("simulator", "flutter_monitor")
# The monitor takes the wing from the simulator's wing/config, not from the file's values: it
# runs on a file whose numbers the simulator refuses (as it should); it gets the file kinds.
SKIP = {("flutter_monitor", label) for label in NUMERIC}
ATTACKS = [  # docs/robustness.md (test_robustness_table.py): attack, count tried, before, now
    ("params file: a FIFO, a link to /dev/zero, /dev/urandom", 3 * len(CONSUMERS),
     "FIFO: hang (9 of 10); devices read without limit past 3 GB (10 of 13)",
     "refused at once in one line: 'is a FIFO / character device, not a regular file' (opened "
     "without blocking, never read), exit 2", "test_robustness_files"),
    (f"10,000-deep flow nesting; block nesting past {MAX_DEPTH} levels", 2 * len(CONSUMERS),
     "RecursionError traceback, then a hang (16 of 16)",
     f"one line: libyaml's 'exceeded maximum nesting depth' or 'nested deeper than {MAX_DEPTH}', "
     "exit 2", "test_robustness_files"),
    ("a billion laughs; an alias of the wing section", 2 * len(CONSUMERS),
     "past 3 GB (9 of 10); rcl's second line 'Failed to parse global arguments'",
     "one line: 'a YAML alias ... not allowed in a params file' (refused on the parsed tree, "
     "never expanded), exit 2", "test_robustness_files"),
    ("a 10 MB list", len(CONSUMERS), "over 30 s",
     f"one line: larger than the {MAX_FILE_BYTES} bytes a params file may have (not read), "
     "exit 2", "test_robustness_files"),
    ("a NUL in a value; a tab as indentation", 2 * len(CONSUMERS),
     "rcl's own second line 'Failed to parse global arguments' (11)",
     "one line, FILE:LINE and why, before rcl sees the file, exit 2", "test_robustness_files"),
    ("speed_m_s, EI, lift_slope of 1e-300", len(NUMERIC) * (len(CONSUMERS) - 1),
     "OverflowError at model/statespace.py:171, exit 1; EI/lift_slope accepted with nonsense "
     "(ω_F = 0, V_D = 8e150)",
     "one line: the range (V ≥ 1e-3, ω̄ ≥ 1e-3 derived; C_Lα in [0.1, 4π]), exit 2",
     "test_robustness_files"),
]  # fmt: skip


def _make(tmp: Path, label: str) -> Path:
    what, _ = FILES[label]
    name = "".join(c if c.isalnum() else "_" for c in label) + ".yaml"
    path = tmp / name
    if what == "fifo":
        os.mkfifo(path)
    elif what.startswith("link:"):
        path.symlink_to(what[5:])
    elif what.startswith("path:"):
        return Path(what[5:])
    else:
        path.write_text(what, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("files")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"))
    cmds = {}
    for label in FILES:
        path = _make(tmp, label)
        for consumer, cmd in _consumers(path, tmp).items():
            if (consumer, label) not in SKIP:
                cmds[(consumer, label)] = (cmd, path)

    def one(item):
        cmd, _ = item
        try:
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=HANG_S,
                               stdin=subprocess.DEVNULL)  # fmt: skip
        except subprocess.TimeoutExpired as e:
            return "hung", str(e.stderr)
        return r.returncode, r.stderr

    with ThreadPoolExecutor(4) as pool:
        out = dict(zip(cmds, pool.map(one, cmds.values()), strict=True))
    return out, {k: p for k, (_, p) in cmds.items()}, tmp


@pytest.mark.parametrize(
    ("consumer", "label"), [(c, f) for c in CONSUMERS for f in FILES if (c, f) not in SKIP]
)
def test_a_bad_file_is_refused_in_one_line_without_hanging(consumer, label, runs):
    """Each file kind to each consumer: exit 2, one stderr line naming the file and why."""
    out, paths, tmp = runs
    rc, err = out[(consumer, label)]
    assert rc == 2, f"{consumer} {label}: exit {rc}: {err[-2000:]}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1, err[-3000:]
    if not (label in NUMERIC and consumer in NODES):  # (a node names the parameter only)
        assert str(paths[(consumer, label)]) in lines[0], lines[0]
    for word in FILES[label][1]:
        assert word in lines[0], (word, lines[0])
    assert "not found" not in lines[0]
    assert not (tmp / "never_fly").exists() and not (tmp / "never_bags").exists()


def test_the_reader_refuses_without_reading(tmp_path):
    """In-process: /dev/zero and a FIFO come back at once (no read, no blocking open)."""
    from aeroelastic_ros.model.config import ConfigError, read_bytes

    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    for p in (fifo, "/dev/zero", "/dev/urandom"):
        with pytest.raises(ConfigError, match="not a regular file"):
            read_bytes(str(p))
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    with pytest.raises(ConfigError, match="larger than"):
        read_bytes(str(big))
    ok = tmp_path / "ok.yaml"
    ok.write_bytes(b"#" * MAX_FILE_BYTES)
    assert len(read_bytes(str(ok))) == MAX_FILE_BYTES


def test_the_shipped_configs_pass_the_checks():
    from aeroelastic_ros.model.config import check_file

    for p in sorted(CONFIG.glob("*.yaml")):
        assert check_file(str(p)), p


def test_every_edited_case_differs_from_the_file_it_edits():
    """A ``replace`` whose pattern is no longer in the shipped file (a renamed key) would leave
    the good file as the 'bad' case: the refusal tests would then fail for the wrong reason."""
    for label, (text, _) in FILES.items():
        if isinstance(text, str):
            assert text not in (DEFAULT, GOLAND), label
