"""Flutter maps (aeroelastic_ros/model/flutter_map.py) against independent routes.

* every map point is the point a separate :func:`flutter.flutter` solve gives at that parameter
  (rebuilt wing, A(V) through ``at_speed`` and a 200-speed sweep) to 1e-8 relative in V_F, k_F;
* A(V) = A₀ + A₁/V + A₂/V² equals the state matrix assembled at V;
* at its divergence points the map's eigenvalue crossing equals the closed-form
  :func:`flutter.divergence_speed`, and the switch from divergence to flutter on the Goland sweep
  (Λ = −60° … +30°) sits where a bisection in Λ on separate solves puts it;
* the p-k map lies within the known few tenths of a percent of the state-space map (Goland,
  Λ = 0: −0.29 %, README's 136.81 against 137.21 m/s) and equals separate p-k solves.
"""

import math

import numpy as np
import pytest

from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.continuation import SpeedPolynomial
from aeroelastic_ros.model.flutter import divergence_speed, flutter
from aeroelastic_ros.model.flutter_map import Axis, flutter_map, traversal
from aeroelastic_ros.model.roots import brent
from aeroelastic_ros.model.statespace import build

REL = 1e-8  # map point against a separate solve (both refine to 1e-10 in V)
SWEEP = "sweep_deg=-60:30:61"


@pytest.fixture(scope="module")
def wings(config_dir):
    names = {"goland": "goland", "section": "paper_section"}
    return {k: load_wing(f"{config_dir}/{v}.yaml") for k, v in names.items()}


@pytest.fixture(scope="module")
def goland(wings):
    return wings["goland"]


@pytest.fixture(scope="module")
def ss_map(goland):
    return flutter_map(goland, [Axis.parse(SWEEP)])


@pytest.fixture(scope="module")
def pk_map(goland):
    return flutter_map(goland, [Axis.parse(SWEEP)], "pk")


def same_point(p, r):
    """A map point p against a FlutterResult r of the same wing."""
    assert p.kind == r.kind, (p.kind, r.kind)
    if r.kind == "none":
        return
    assert abs(p.V_F / r.V_F - 1) < REL, (p.V_F, r.V_F)
    if r.kind == "flutter":
        assert abs(p.k_F - r.k_F) < REL * r.k_F, (p.k_F, r.k_F)
    else:
        assert p.k_F == 0.0 and r.k_F < 1e-8


@pytest.mark.parametrize("which", ["goland", "section"])
def test_speed_polynomial_is_the_assembled_state_matrix(which, wings):
    wing = wings[which]
    model = build(wing.replace(sweep_deg=20.0))
    P = SpeedPolynomial.of(model)
    for V in (0.3, 1.0, 1.7, 4.0):
        A = model.at_speed(V).A
        assert np.abs(P.at(V) - A).max() <= 1e-13 * np.abs(A).max()
    np.testing.assert_allclose(P.at(np.array([0.5, 2.0]))[1], P.at(2.0), rtol=0, atol=0)


def test_goland_sweep_map_equals_separate_solves(ss_map):
    assert len(ss_map.points) == 61 and ss_map.full <= 2  # continued, nearly everywhere
    for p in ss_map.points:
        same_point(p, flutter(p.wing, branches=False))


def test_divergence_points_are_the_static_divergence_speed(ss_map):
    kinds = [p.kind for p in ss_map.points]
    assert kinds[0] == "divergence" and kinds[-1] == "flutter"
    assert sum(a != b for a, b in zip(kinds, kinds[1:], strict=False)) == 1  # one switch
    for p in ss_map.points:
        assert p.V_D == divergence_speed(p.wing)
        if p.kind == "divergence":  # eigenvalue crossing against det(S/V² − Q(0)) = 0
            assert abs(p.V_F / p.V_D - 1) < REL
        else:
            assert p.V_F < p.V_D and p.V_flutter == p.V_F


def test_switch_sits_where_separate_solves_put_it(ss_map, goland):
    """Bisection in Λ on the kind of separate flutter() solves; there V_F = V_D."""

    def flutter_first(lam):
        return flutter(goland.replace(sweep_deg=lam), branches=False).kind == "flutter"

    lo, hi = -60.0, 30.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if flutter_first(mid) else (mid, hi)
    (sw,) = ss_map.switches()
    assert sw["kinds"] == ("divergence", "flutter")
    assert sw["between"][0] < lo < hi < sw["between"][1]
    assert abs(sw["at"] - 0.5 * (lo + hi)) < 0.02  # linear in V_flutter − V_D over 1.5°
    w = goland.replace(sweep_deg=hi)
    assert abs(flutter(w, branches=False).V_F / divergence_speed(w) - 1) < 1e-4


def test_pk_map_against_state_space_and_separate_pk_solves(pk_map, ss_map):
    assert pk_map.full <= 2 and pk_map.switches()[0]["between"] == ss_map.switches()[0]["between"]
    x = pk_map.axes[0].values
    ratio = np.array([p.V_F / q.V_F - 1 for p, q in zip(pk_map.points, ss_map.points, strict=True)])
    kinds = np.array([p.kind for p in pk_map.points])
    assert list(kinds) == [q.kind for q in ss_map.points]
    assert np.all(np.abs(ratio[kinds == "divergence"]) < 1e-8)  # C(0) = 1 in both
    assert np.all(np.abs(ratio[kinds == "flutter"]) < 0.005)
    at0 = ratio[np.argmin(np.abs(x))]
    assert -0.0035 < at0 < -0.0025  # 136.81 / 137.21 − 1 = −0.29 %
    for i in (0, 10, 11, 40, 60):  # the ends, either side of the switch, Λ = 0
        same_point(pk_map.points[i], flutter(pk_map.points[i].wing, "pk"))


def test_two_parameter_section_map(wings):
    """μ × ω̄ on the section wing: every point a separate solve; the grid order is kept."""
    section = wings["section"]
    axes = [Axis.parse("mass_ratio=8:40:5"), Axis.parse("frequency_ratio=0.3:0.8:3")]
    fm = flutter_map(section, axes)
    assert fm.shape == (5, 3) and len(fm.points) == 15 and fm.full <= 3
    for idx, (p, row) in enumerate(zip(fm.points, fm.rows(), strict=True)):
        i, j = idx % 5, idx // 5
        assert p.wing.mu == row["mass_ratio"] == axes[0].values[i]
        assert p.wing.omega_bar == row["frequency_ratio"] == axes[1].values[j]
        same_point(p, flutter(p.wing, branches=False))
    assert "U_F_m_s" not in fm.rows()[0]  # a section wing: dimensionless only
    assert fm.column("V_F").shape == (3, 5)
    assert sorted(traversal((5, 3))) == list(range(15))


def test_continuation_falls_back_when_the_guess_is_wrong(goland):
    """A far-off guess still yields the full solve's point (the check refuses or the bracket
    walks to it), and no guess means the full solve."""
    from aeroelastic_ros.model.continuation import Crossing

    c = Crossing(SpeedPolynomial.of(build(goland)))
    full = c.full()
    assert not full.continued and abs(full.V / flutter(goland, branches=False).V_F - 1) < REL
    for guess in (0.3, 1.0, 5.0, 15.0):
        r = c.solve(guess, 1e-3)
        assert r is not None and abs(r.V / full.V - 1) < REL
    assert c.continued(25.0, 1e-3) is None  # above the full solve's grid: refused
    assert math.isfinite(brent(c.growth, 0.5 * full.V, 1.5 * full.V))


@pytest.mark.parametrize(
    "text, match",
    [
        ("sweep_deg", "NAME=LO:HI:N"),
        ("sweep_deg=0:10", "NAME=LO:HI:N"),
        ("sweep_deg=a:10:3", "numbers"),
        ("bogus=0:1:3", "unknown parameter"),
        ("speed_m_s=100:200:3", "cannot be mapped"),
        ("reduction=0:1:2", "cannot be mapped"),
        ("sweep_deg=10:0:3", "LO < HI"),
        ("sweep_deg=0:10:0", "N <="),
        ("sweep_deg=0:inf:3", "finite"),
    ],
)
def test_bad_axes_are_refused(text, match):
    with pytest.raises(ValueError, match=match):
        Axis.parse(text)


def test_bad_grids_are_refused_before_solving(goland):
    with pytest.raises(ValueError, match="not a parameter of a dimensional wing"):
        flutter_map(goland, [Axis.parse("mass_ratio=5:10:3")])
    with pytest.raises(ValueError, match="sweep_deg"):
        flutter_map(goland, [Axis.parse("sweep_deg=0:95:3")])
    with pytest.raises(ValueError, match="one or two different"):
        flutter_map(goland, [Axis.parse("torsional_stiffness=1e6:2e6:2")] * 2)
    with pytest.raises(ValueError, match="allowed pk, statespace"):
        flutter_map(goland, [Axis.parse("torsional_stiffness=1e6:2e6:2")], "k")
