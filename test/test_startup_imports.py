"""Start-up: the model's commands import no ROS, rerun or mcap module unless they need one.

Each command runs in a fresh interpreter (``cli.main`` with stdout captured), which then lists
``sys.modules``. Timing is left to ``bench/run --only startup``; this checks the import set: no
``rclpy`` (or any ROS 2 package: rcl*, rosidl*, ament*, *_msgs, *_interfaces), no ``rerun``, no
``mcap``; and for the state-space flutter point and map, not even scipy (the ~0.6 s of start-up
that scipy.optimize and scipy.special cost). Positive controls: a map drawn to an .rrd does
import rerun, a p-k solve scipy.special.
"""

import json
import os
import subprocess
import sys

import pytest

CODE = """
import contextlib, io, json, sys
from aeroelastic_ros import cli
with contextlib.redirect_stdout(io.StringIO()):
    rc = cli.main(sys.argv[1:])
print(json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""


def imported(*argv) -> set[str]:
    p = subprocess.run([sys.executable, "-c", CODE, *argv], capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["rc"] == 0, p.stderr[-2000:]
    return set(out["modules"])


def ros_rerun_mcap(modules: set[str]) -> list[str]:
    roots = {m.split(".")[0] for m in modules}
    return sorted(
        r for r in roots
        if r.startswith(("rclpy", "rcl_", "rosidl", "ament", "rpyutils", "rerun", "mcap"))
        or r.endswith(("_msgs", "_interfaces"))
    )  # fmt: skip


@pytest.fixture(scope="module")
def goland(config_dir):
    return os.path.join(config_dir, "goland.yaml")


def test_flutter_json_imports_neither_ros_nor_scipy(goland):
    mods = imported("flutter", goland, "--json")
    assert ros_rerun_mcap(mods) == []
    assert not [m for m in mods if m.split(".")[0] == "scipy"]
    assert "numpy" in mods and "aeroelastic_ros.model.flutter" in mods  # it did run


def test_flutter_pk_and_simulate_import_no_ros_rerun_mcap(goland, config_dir, tmp_path):
    pk = imported("flutter", goland, "--method", "pk", "--json")
    assert ros_rerun_mcap(pk) == [] and "scipy.special" in pk
    sim = imported("simulate", os.path.join(config_dir, "paper_section.yaml"), "--pulse",
                   "blast", "--tau-end", "20", "--csv", str(tmp_path / "s.csv"))  # fmt: skip
    assert ros_rerun_mcap(sim) == [] and "scipy.signal" in sim


def test_map_imports_rerun_only_when_drawn(goland, tmp_path):
    grid = ["flutter", goland, "--grid", "sweep_deg=-10:10:3"]
    plain = imported(*grid, "--csv", str(tmp_path / "m.csv"))
    assert ros_rerun_mcap(plain) == []
    assert not [m for m in plain if m.split(".")[0] == "scipy"]
    drawn = imported(*grid, "--rrd", str(tmp_path / "m.rrd"))
    assert "rerun" in drawn and (tmp_path / "m.rrd").stat().st_size > 0
    assert [r for r in ros_rerun_mcap(drawn) if not r.startswith("rerun")] == []


def test_cone_imports_rerun_but_no_ros_or_mcap(goland, tmp_path):
    mods = imported("cone", goland, "-o", str(tmp_path / "c.rrd"), "--speeds", "0.5",
                    "--sweep=-10,10", "--tau-end", "20")  # fmt: skip
    assert "rerun" in mods
    assert [r for r in ros_rerun_mcap(mods) if not r.startswith("rerun")] == []
