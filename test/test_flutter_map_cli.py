"""``aeroelastic-ros flutter CONFIG --grid ...``: the map as CSV, JSON and a rerun recording.

The CSV and JSON hold the numbers of :func:`flutter_map.flutter_map` (checked against separate
solves in test_flutter_map.py); the .rrd is read back with rerun's own reader and
``rerun rrd verify``, and its dots are mapped back through the chart to the boundary speeds.
Bad input: one line on stderr, exit 2, nothing written.
"""

import csv
import json
import os

import numpy as np
import pytest
import rerun as rr
from test_viz import rrd_contents, verify

from aeroelastic_ros import cli
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.flutter_map import Axis, flutter_map
from aeroelastic_ros.viz import flutter_map as view


def run(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def goland(config_dir):
    return os.path.join(config_dir, "goland.yaml")


def test_csv_and_summary(goland, tmp_path, capsys):
    path = tmp_path / "map.csv"
    argv = ["flutter", goland, "--grid", "sweep_deg=-60:0:21", "--csv", str(path)]
    rc, out, err = run(argv, capsys)
    assert rc == 0 and err == ""
    assert out.startswith("flutter map by statespace: 21 points") and "divergence -> flutter" in out
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [
        "sweep_deg", "kind", "V_F", "k_F", "omega_ratio_F", "U_F_m_s", "omega_F_rad_s", "V_D",
        "U_D_m_s", "V_flutter", "k_flutter", "U_flutter_m_s", "route",
    ]  # fmt: skip
    assert rows[0]["kind"] == "divergence" and rows[-1]["kind"] == "flutter"
    assert {r["route"] for r in rows} <= {"continued", "full"}
    last = flutter(load_wing(goland, {"sweep_deg": 0.0}), branches=False)
    assert float(rows[-1]["U_F_m_s"]) == pytest.approx(last.U_F_m_s, rel=1e-9)
    assert float(rows[-1]["omega_F_rad_s"]) == pytest.approx(last.omega_F_rad_s, rel=1e-8)


def test_json_2d_pk_on_a_section_wing(config_dir, capsys):
    argv = ["flutter", os.path.join(config_dir, "paper_section.yaml"), "--method", "pk",
            "--grid", "mass_ratio=10:20:3", "--grid", "sweep_deg=0:30:2", "--json"]  # fmt: skip
    rc, out, err = run(argv, capsys)
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert d["method"] == "pk" and d["axes"] == ["mass_ratio", "sweep_deg"]
    assert len(d["points"]) == 6 and d["continued"] + d["full"] == 6
    p = d["points"][4]  # i = 1, j = 1
    assert (p["mass_ratio"], p["sweep_deg"]) == (15.0, 30.0) and "U_F_m_s" not in p
    wing = load_wing(argv[1], {"mass_ratio": 15.0, "sweep_deg": 30.0})
    assert p["V_F"] == pytest.approx(flutter(wing, "pk").V_F, rel=1e-8)


def test_csv_to_stdout_by_default(goland, capsys):
    rc, out, err = run(["flutter", goland, "--grid", "torsional_stiffness=0.9e6:1.1e6:3"], capsys)
    rows = list(csv.reader(out.splitlines()))
    assert rc == 0 and err == "" and len(rows) == 4 and rows[0][0] == "torsional_stiffness"


def test_rrd_is_readable_and_its_dots_are_the_map(goland, tmp_path, capsys):
    path = tmp_path / "map.rrd"
    rc, _, err = run(["flutter", goland, "--grid", "sweep_deg=-60:30:31", "--rrd", str(path)],
                     capsys)  # fmt: skip
    assert rc == 0 and err == "" and not os.path.exists(str(path) + ".part")
    verify(path)
    c = rrd_contents(str(path))
    for origin in (view.SPEED, view.OMEGA, view.K):
        for part in ("frame", "grid", "labels", "boundary", "points"):
            assert c[f"/{origin}/{part}"]["static"] == 1, (origin, part)
    for part in ("extra0", "extra1", "switch", "legend"):
        assert c[f"/{view.SPEED}/{part}"]["static"] == 1, part
    chunks = {ch.entity_path: ch for ch in rr.chunk.RrdReader(str(path)).stream()}
    batch = chunks[f"/{view.SPEED}/points"].to_record_batch()
    dots = np.array(batch.column("Points2D:positions").to_pylist()[0])
    colors = batch.column("Points2D:colors").to_pylist()[0]
    fm = flutter_map(load_wing(goland), [Axis.parse("sweep_deg=-60:30:31")])
    U = np.array([r["U_F_m_s"] for r in fm.rows()])
    assert dots.shape == (31, 2)
    # invert the chart's mapping: the dots' heights are the boundary speeds, in order
    span = (U.max() - U.min()) / (dots[:, 1].max() - dots[:, 1].min())
    np.testing.assert_allclose(U.max() - (dots[:, 1] - dots[:, 1].min()) * span, U, rtol=1e-5)
    kinds = [p.kind for p in fm.points]
    rgba = {k: int.from_bytes(bytes([*view.KIND_COLORS[k], 255]), "big") for k in set(kinds)}
    assert colors == [rgba[k] for k in kinds]


BAD = [
    (["--grid", "sweep_deg=0:10"], "NAME=LO:HI:N"),
    (["--grid", "mass_ratio=5:10:3"], "not a parameter of a dimensional wing"),
    (["--grid", "speed_m_s=100:200:3"], "cannot be mapped"),
    (["--grid", "sweep_deg=0:95:3"], "sweep_deg"),
    (
        [
            "--grid",
            "torsional_stiffness=1e6:2e6:2",
            "--grid",
            "bending_stiffness=1e7:2e7:2",
            "--grid",
            "cg_chord=0.4:0.5:2",
        ],
        "one or two",
    ),  # fmt: skip
    (["--grid", "torsional_stiffness=1e6:2e6:2", "--method", "k"], "not k"),
    (["--grid", "torsional_stiffness=1e6:2e6:2", "--rrd", "{d}/map.png"], ".rrd"),
    (["--rrd", "{d}/map.rrd"], "give --grid"),
    (
        ["--grid", "torsional_stiffness=1e6:2e6:2", "--set", "bending_stiffness=-1"],
        "bending_stiffness",
    ),
]


@pytest.mark.parametrize("extra, match", BAD)
def test_bad_input_exits_2_in_one_line_and_writes_nothing(goland, tmp_path, capsys, extra, match):
    extra = [a.format(d=tmp_path) for a in extra]
    argv = ["flutter", goland, *extra, "--csv", str(tmp_path / "map.csv")]
    rc, out, err = run(argv, capsys)
    assert rc == 2 and out == "" and match in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert os.listdir(tmp_path) == []
