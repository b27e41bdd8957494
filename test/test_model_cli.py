"""The command line: ``aeroelastic-ros flutter`` and ``simulate`` (aeroelastic_ros/cli.py).

Bad input prints one line on stderr, nothing on stdout, and exits 2 without a traceback. Most
cases run ``cli.main`` in-process (an escaping exception would fail the test just the same); a
few run the installed console script.
"""

import csv
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from aeroelastic_ros import cli
from aeroelastic_ros.model import Blast, build, simulate
from aeroelastic_ros.model.config import load_wing

EXE = os.path.join(os.path.dirname(sys.executable), "aeroelastic-ros")


def run_main(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse refusals
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def cfg(config_dir):
    return {n: os.path.join(config_dir, f"{n}.yaml") for n in ("goland", "paper_section")}


@pytest.mark.parametrize("method", ["statespace", "pk"])
def test_flutter_json_goland(cfg, capsys, method):
    rc, out, err = run_main(["flutter", cfg["goland"], "--method", method, "--json"], capsys)
    assert rc == 0 and err == ""
    d = json.loads(out)
    for key in ("V_F", "k_F", "omega_ratio_F", "U_F_m_s", "omega_F_rad_s"):
        assert isinstance(d[key], float), key
    assert abs(d["U_F_m_s"] / 137.2 - 1) < 0.01
    assert abs(d["omega_F_rad_s"] / 70.7 - 1) < 0.03
    assert d["omega_ratio_F"] == pytest.approx(d["k_F"] * d["V_F"], rel=1e-12)


def test_simulate_csv_columns_and_values(cfg, capsys, tmp_path):
    path = tmp_path / "blast.csv"
    argv = ["simulate", cfg["paper_section"], "--pulse", "sonic_boom", "--tau-end", "40",
            "--h", "0.1", "--csv", str(path)]  # fmt: skip
    rc, out, err = run_main(argv, capsys)
    assert rc == 0 and err == ""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["tau", "xi", "alpha", "xi_dot", "alpha_dot", "N", "l_a", "m_a"]
    data = np.array(rows[1:], dtype=float)
    ref = simulate(build(load_wing(cfg["paper_section"])), Blast(1.0, 15.0, 2.0), 40.0, 0.1)
    assert data.shape == (ref.tau.size, 8)
    np.testing.assert_allclose(data[:, 0], ref.tau, atol=1e-12)
    for j, name in enumerate(rows[0][1:], start=1):
        scale = np.abs(ref[name]).max()
        np.testing.assert_allclose(data[:, j], ref[name], rtol=0, atol=1e-10 * scale)


def test_simulate_csv_to_stdout(cfg, capsys):
    argv = ["simulate", cfg["paper_section"], "--pulse", "gust_1cos", "--tau-end", "1",
            "--h", "0.5", "--csv", "-"]  # fmt: skip
    rc, out, err = run_main(argv, capsys)
    rows = list(csv.reader(io.StringIO(out)))
    assert rc == 0 and len(rows) == 4 and rows[0][0] == "tau"


BAD = [
    ["flutter", "{d}/absent.yaml"],
    ["flutter", "{goland}", "--method", "vg"],
    ["flutter", "{goland}", "--set", "mass_per_length=-1"],
    ["flutter", "{goland}", "--set", "speed_m_s=nan"],
    ["flutter", "{goland}", "--set", "colour=red"],
    ["flutter", "{goland}", "--set", "lift_slope=helmholtz"],
    ["flutter", "{goland}", "--set", "mass_ratio=10"],  # mixes the two forms
    ["flutter", "{goland}", "--set", "speed"],
    ["flutter", "{broken}"],
    ["flutter"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10", "--csv", "-", "--tau-p", "0"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10", "--csv", "-", "--r", "-1"],
    ["simulate", "{section}", "--pulse", "gust_1cos", "--tau-end", "10", "--csv", "-", "--r", "2"],
    ["simulate", "{section}", "--pulse", "gust_traveling", "--tau-w", "0", "--tau-end", "10",
     "--csv", "-"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "0", "--csv", "-"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10", "--h", "nan", "--csv", "-"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10", "--h", "abc", "--csv", "-"],
    ["simulate", "{section}", "--pulse", "tornado", "--tau-end", "10", "--csv", "-"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10", "--csv", "{d}/no/dir.csv"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10"],
    ["simulate", "{section}", "--pulse", "blast", "--tau-end", "10", "--csv", "-",
     "--set", "static_unbalance=0.6"],
]  # fmt: skip


@pytest.fixture
def fill(cfg, tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("/**:\n  ros__parameters:\n    speed: [1.0\n")
    names = {"goland": cfg["goland"], "section": cfg["paper_section"], "broken": str(broken),
             "d": str(tmp_path)}  # fmt: skip
    return lambda argv: [a.format(**names) for a in argv]


@pytest.mark.parametrize("argv", BAD, ids=lambda a: " ".join(a)[:70])
def test_bad_input_one_line_exit_2(argv, fill, capsys):
    rc, out, err = run_main(fill(argv), capsys)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], err
    assert "Traceback" not in err


@pytest.mark.parametrize("i", [2, 10])
def test_console_script_bad_input(i, fill, tmp_path):
    p = subprocess.run([EXE, *fill(BAD[i])], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stdout == ""
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
