"""The cone of stability (Fig. 13) and the per-step Poincaré / portrait views: ``cone`` writes an
.rrd that rerun's own reader and ``rerun rrd verify`` accept, with the entities and numbers the
model gives."""

from __future__ import annotations

import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import rerun as rr  # noqa: E402
from test_viz import rrd_contents, verify  # noqa: E402

from aeroelastic_ros.model.config import load_wing  # noqa: E402
from aeroelastic_ros.model.flutter import flutter  # noqa: E402
from aeroelastic_ros.viz import cone, poincare  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER = os.path.join(ROOT, "config", "paper_section.yaml")


def test_section_points_are_the_maxima_of_xi():
    t = np.linspace(0.0, 10.0, 20001)
    w, s = 2 * math.pi, 0.1
    xi = np.exp(-s * t) * np.cos(w * t)
    xd = np.gradient(xi, t)
    n = 1.0 - 3.0 * xi
    tc, xc, nc = poincare.section(t, xi, xd, n)
    assert tc.size == 10  # one maximum per period after t = 0 (t = 0 itself is not a crossing)
    expect_t = np.arange(1, 11) - math.atan(s / w) / w  # maxima of e^{-st} cos ωt
    assert np.allclose(tc, expect_t, atol=1e-3)
    assert np.allclose(xc, np.exp(-s * tc) * np.cos(w * tc), rtol=1e-6)
    assert np.all(np.diff(xc) < 0) and np.allclose(nc, 1 - 3 * xc)
    with pytest.raises(ValueError, match="differ in length"):
        poincare.StepOrbit.of("x", t, xi[:-1], xd, n)
    step = poincare.StepOrbit.of("x", t, np.where(t > 9.99, np.nan, xi), xd, n)
    assert step.t.size == np.count_nonzero(t <= 9.99)  # non-finite samples dropped


def test_cone_writes_every_view_and_the_numbers_follow_the_model(tmp_path, capsys):
    out = tmp_path / "cone.rrd"
    argv = [PAPER, "-o", str(out), "--speeds", "0.6,0.95", "--sweep=-45:45:15", "--tau-end", "150"]
    assert cone.main(argv) == 0
    assert "cone:" in capsys.readouterr().out
    assert not os.path.exists(str(out) + ".part")
    verify(out)
    c = rrd_contents(str(out))
    for origin in (cone.PEAK_XI, cone.PEAK_ALPHA, poincare.POINCARE):
        for part in ("frame", "grid", "labels"):
            assert c[f"/{origin}/{part}"]["static"] == 1, (origin, part)
    for part in ("curves", "points", "speed_labels"):
        assert c[f"/{cone.PEAK_XI}/{part}"]["static"] == 1
    for origin in (cone.CONE_XI, cone.CONE_ALPHA):
        for part in ("space", "space/box", "space/labels", "space/histories", "space/envelope"):
            assert c[f"/{origin}/{part}"]["static"] == 1, (origin, part)
    for part in ("points", "path", "step_labels", "rest"):
        assert c[f"/{poincare.POINCARE}/{part}"]["static"] == 1
    assert c[f"/{poincare.PORTRAITS}/space/orbits"]["static"] == 1
    reader = rr.chunk.RrdReader(str(out))
    assert reader.blueprints()
    chunks = {ch.entity_path: ch for ch in reader.stream()}
    dots = chunks[f"/{cone.PEAK_XI}/points"].to_record_batch().column("Points2D:positions")
    assert len(dots.to_pylist()[0]) == 2 * 7  # two speeds x seven angles

    # the numbers behind the views, from the same function
    wing = load_wing(PAPER)
    data = cone.compute(
        wing, [0.6, 0.95], np.arange(-45.0, 46.0, 15.0), tau_end=150.0, amplitude=0.01
    )
    assert data.peak_xi.shape == data.peak_alpha_deg.shape == (2, 7)
    assert np.all(data.peak_xi[1] > data.peak_xi[0])  # larger V, larger response (paper)
    assert data.peak_xi[1, 0] > data.peak_xi[1, -1]  # more aft sweep, lower plunge peak
    r = cone.ConeData.upper_bound(data.xi[-1])
    assert np.all(np.diff(r, axis=-1) <= 0) and np.allclose(r[:, 0], data.peak_xi[-1])
    # at 0.95 V_F(15°) the Λ = 45° wing sits on its own flutter boundary: its cone stays open
    closing = r[:, -1] / r[:, 0]
    assert closing[-1] == max(closing) and closing[-1] > 0.2 and closing[-1] > 50 * closing[0]
    V_F = flutter(wing).V_F  # the labels are the fractions of the wing's own flutter speed
    assert len(data.orbits) == 2 and data.labels == [f"V = {f * V_F:.4g}" for f in (0.6, 0.95)]


@pytest.mark.regression
def test_pin_speed_labels():
    """Pin, not a reference: the labels are 0.6 and 0.95 x the model's own V_F = 1.680 of
    config/paper_section.yaml (scripts/validation), as ``cone`` printed them when written."""
    data = cone.compute(load_wing(PAPER), [0.6, 0.95], np.array([15.0]), tau_end=1.0)
    assert data.labels == ["V = 1.008", "V = 1.596"]


@pytest.mark.parametrize(
    "args, match",
    [
        (["--speeds", "0.5,abc"], "comma-separated"),
        (["--speeds", "2.5"], "fraction"),
        (["--sweep=-90:45:5"], "(-90, 90)"),
        (["--sweep", "1"], "at least 2 angles"),
        (["--bogus"], "unrecognized arguments"),
        (["--sweep", "10:0:5"], "HI >= LO"),
        (["--tau-end", "-1"], "tau-end"),
        (["--set", "mass_ratio=-1"], "mass_ratio"),
        (["-o", "cone.png"], ".rrd"),
    ],
)
def test_bad_arguments_exit_2_in_one_line_and_write_nothing(tmp_path, capsys, args, match):
    out = tmp_path / "c.rrd"
    argv = [PAPER, "-o", str(out), *args] if "-o" not in args else [PAPER, *args]
    assert cone.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err and err.startswith("cone: error:")
    assert not out.exists() and not (tmp_path / "c.rrd.part").exists()
