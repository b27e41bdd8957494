"""The launch arguments (config, namespace, viewer, use_sim_time, rate_factor) as one description
(aeroelastic_ros/bringup.py) for demo.launch.py and ``aeroelastic-ros run``: what each does to
the nodes, the one-line refusals, and the real simulator taking ``--rate-factor`` over its
config section. (demo.launch.py itself needs launch_ros, not on PyPI: test_colcon builds its
description where launch_ros exists.)
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from aeroelastic_ros import bringup, launcher

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = str(ROOT / "config" / "default.yaml")


def _by_name(opts, **kw):
    return {n.name: n for n in bringup.plan(opts, **kw)}


def test_defaults_follow_the_simulator_clock_with_a_viewer():
    opts = bringup.options()
    assert opts.config == DEFAULT and opts.namespace == "" and opts.viewer == "spawn"
    nodes = bringup.plan(opts)
    assert [n.name for n in nodes] == [*bringup.NODES[1:], "simulator"]  # the clock last
    sim = nodes[-1]
    assert sim.params == {"wait_for_nodes": list(bringup.NODES[1:]), "wait_for_clock_nodes": 4,
                          "wait_for_clock_timeout_s": 20.0}  # fmt: skip
    for n in nodes[:-1]:
        assert n.params["use_sim_time"] is True and n.remaps == [] and n.namespace == ""
    assert nodes[-2].params["mode"] == "spawn" and sim.fqn == "/simulator"


@pytest.mark.parametrize("viewer", ["spawn", "serve", "save"])
def test_viewer_sets_the_bridge_mode(viewer):
    assert _by_name(bringup.options(viewer=viewer))["rerun_bridge"].params["mode"] == viewer


def test_viewer_none_starts_no_bridge():
    nodes = _by_name(bringup.options(viewer="none"))
    assert "rerun_bridge" not in nodes
    assert nodes["simulator"].params["wait_for_nodes"] == ["pulse_injector", "flutter_monitor",
                                                           "recorder"]  # fmt: skip


def test_namespace_moves_every_node_and_gives_it_its_own_clock():
    nodes = bringup.plan(bringup.options(namespace="left"))
    assert {n.fqn for n in nodes} == {f"/left/{n}" for n in bringup.NODES}
    assert all(n.remaps == [("/clock", "clock")] for n in nodes)
    args = bringup.ros_args(nodes[-1], DEFAULT)
    assert args[-4:] == ["-r", "__ns:=/left", "-r", "/clock:=clock"]


def test_wall_time_and_rate_factor():
    nodes = _by_name(bringup.options(use_sim_time="false", rate_factor="2.5"))
    assert all(n.params["use_sim_time"] is False for k, n in nodes.items() if k != "simulator")
    sim = nodes["simulator"].params
    assert sim["rate_factor"] == 2.5 and sim["wait_for_clock_nodes"] == 0  # matched, not clocked
    assert "rate_factor" not in _by_name(bringup.options())["simulator"].params  # the config's


def test_config_none_is_no_file():
    assert bringup.options(config="none").config == ""
    assert bringup.ros_args(bringup.plan(bringup.options(config="none"))[0])[1] != "--params-file"


@pytest.mark.parametrize(
    "kw, msg",
    [
        ({"viewer": "bogus"}, "viewer 'bogus' is invalid: allowed spawn, serve, save, none"),
        ({"namespace": "1left"}, "namespace '1left' is invalid"),
        ({"namespace": "le ft"}, "namespace 'le ft' is invalid"),
        ({"use_sim_time": "yes"}, "use_sim_time 'yes' is invalid: allowed true, false"),
        ({"rate_factor": "-1"}, "rate_factor '-1' is invalid: allowed [0, 1000]"),
        ({"rate_factor": "fast"}, "rate_factor 'fast' is invalid"),
        ({"config": "/nonexistent.yaml"}, "config file /nonexistent.yaml not found"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(kw, msg):
    with pytest.raises(ValueError) as e:
        bringup.options(**kw)
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_a_section_naming_the_node_exactly_is_refused_under_a_namespace(tmp_path):
    cfg = tmp_path / "old.yaml"
    cfg.write_text("/**:\n  ros__parameters: {}\nsimulator:\n  ros__parameters:\n    dt: 0.002\n")
    bringup.options(config=str(cfg))  # fine without a namespace
    with pytest.raises(ValueError) as e:
        bringup.options(config=str(cfg), namespace="left")
    assert "does not reach /left/simulator" in str(e.value) and "'/**/simulator:'" in str(e.value)
    assert launcher.main([str(cfg), "--namespace", "left"]) == 2


def test_run_refuses_a_bad_viewer_in_one_line(capsys):
    assert launcher.main(["--viewer", "bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["aeroelastic-ros run: error: viewer 'bogus' is invalid: allowed spawn, serve, "
                   "save, none"]  # fmt: skip


def test_rate_factor_beats_the_configs_own_section(ros_env, tmp_path):
    """``aeroelastic-ros run --rate-factor 2.5``: default.yaml's '/**/simulator:' says 1.0; the
    launch's own params file names the node exactly and comes after, so 2.5 reaches it."""
    cmd = [sys.executable, "-m", "aeroelastic_ros.cli", "run", DEFAULT, "--nodes", "simulator",
           "--rate-factor", "2.5", "--domain", ros_env["ROS_DOMAIN_ID"]]  # fmt: skip
    p = subprocess.Popen(cmd, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, cwd=tmp_path, start_new_session=True)  # fmt: skip
    lines = []
    try:
        for line in p.stdout:
            lines.append(line.rstrip())
            if "rate_factor = " in line:
                break
    finally:
        os.killpg(p.pid, signal.SIGINT)
        rest, _ = p.communicate(timeout=60)
    lines += rest.splitlines()
    start = next(x for x in lines if "rate_factor = " in x)
    assert start.startswith("[simulator]") and start.endswith("rate_factor = 2.5"), lines
    assert "[launcher] all stopped cleanly" in lines, lines
