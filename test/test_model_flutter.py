"""Flutter and divergence against the references (MODEL.md "Reference figures").

Goland wing (modal Galerkin, plain strip theory): exact 137.2 m/s (494.1 km/h), 70.7 rad/s
(Goland & Luke); the paper's own method 490 km/h, 69.12 rad/s. The paper's section baseline at
Λ = 15° is said to flutter near V ≈ 2.12 (AR not stated; ours assumes AR = 6): a disagreement
kept as a strict xfail (docs/model.md, "Disagreements with the paper").
"""

import math

import numpy as np
import pytest

from aeroelastic_ros.model import build
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter import divergence_speed, flutter
from aeroelastic_ros.model.frequency import aero_matrix
from aeroelastic_ros.model.indicial import theodorsen_jones
from aeroelastic_ros.model.statespace import structural

U_GOLAND, OMEGA_GOLAND = 137.2, 70.7  # m/s, rad/s (Goland & Luke, exact)


@pytest.fixture(scope="module")
def goland(config_dir):
    return load_wing(f"{config_dir}/goland.yaml")


@pytest.fixture(scope="module")
def section(config_dir):
    return load_wing(f"{config_dir}/paper_section.yaml")


@pytest.fixture(scope="module")
def goland_results(goland):
    return {m: flutter(goland, m) for m in ("statespace", "pk", "k")}


@pytest.fixture(scope="module")
def section_results(section):
    return {m: flutter(section, m) for m in ("statespace", "pk", "k")}


@pytest.mark.parametrize("method", ["statespace", "pk", "k"])
def test_goland_against_exact(goland_results, method):
    r = goland_results[method]
    assert r.kind == "flutter"
    assert abs(r.U_F_m_s / U_GOLAND - 1) < 0.01, r.U_F_m_s
    assert abs(r.omega_F_rad_s / OMEGA_GOLAND - 1) < 0.03, r.omega_F_rad_s
    # the paper's 490 km/h is within 1 % as well
    assert abs(3.6 * r.U_F_m_s / 490.0 - 1) < 0.01


def test_goland_routes_agree(goland_results):
    ss, pk, k = (goland_results[m] for m in ("statespace", "pk", "k"))
    assert abs(ss.U_F_m_s / pk.U_F_m_s - 1) < 0.01
    assert abs(ss.omega_F_rad_s / pk.omega_F_rad_s - 1) < 0.02
    # at the flutter point g = 0, so the k method is the p-k point exactly
    assert k.V_F == pytest.approx(pk.V_F, rel=1e-8)
    assert k.k_F == pytest.approx(pk.k_F, rel=1e-8)


def test_flutter_point_is_a_neutral_root(goland, goland_results):
    """At V_F the state-space A has a root on the imaginary axis with Im λ = k_F."""
    r = goland_results["statespace"]
    lam = np.linalg.eigvals(build(goland).at_speed(r.V_F).A)
    i = np.argmax(lam.real)
    assert abs(lam[i].real) < 1e-9
    assert abs(lam[i].imag) == pytest.approx(r.k_F, rel=1e-9)
    assert r.omega_ratio_F == pytest.approx(r.k_F * r.V_F, rel=1e-12)
    below = np.linalg.eigvals(build(goland).at_speed(0.99 * r.V_F).A).real.max()
    above = np.linalg.eigvals(build(goland).at_speed(1.01 * r.V_F).A).real.max()
    assert below < 0 < above


def test_section_routes_agree(section_results):
    ss, pk = section_results["statespace"], section_results["pk"]
    assert abs(ss.V_F / pk.V_F - 1) < 0.01
    assert section_results["k"].V_F == pytest.approx(pk.V_F, rel=1e-8)


@pytest.mark.regression
def test_pin_section_flutter_speed(section_results):
    """Pin, not a reference: 1.680 is the model's own V_F for config/paper_section.yaml (AR 6
    assumed, Eq. 31), printed by ``aeroelastic-ros flutter config/paper_section.yaml`` and
    tabulated by scripts/validation; the paper's figure is 2.12 (the strict xfail below)."""
    assert section_results["statespace"].V_F == pytest.approx(1.680, abs=0.002)


@pytest.mark.xfail(
    strict=True,
    reason="paper: flutter impending near V ≈ 2.12 at Λ = 15°; with AR = 6 (assumed, the paper "
    "gives none) and Eq. 31 the model flutters at V_F = 1.680; V_F = 2.12 needs C_Lα,n ≈ 2.6 "
    "(AR ≈ 1.7 by Eq. 31), or Appendix B's μ read literally (μ = 20, loads with Eq. 31) and "
    "AR ≈ 11.8; see docs/model.md",
)
def test_section_flutter_speed_matches_paper(section_results):
    assert section_results["statespace"].V_F == pytest.approx(2.12, rel=0.02)


@pytest.mark.parametrize("which", ["goland", "section"])
def test_divergence_is_a_zero_root(which, goland, section):
    """divergence_speed (frequency route, C(0) = 1) is where A(V) has a zero eigenvalue:
    det A changes sign there (statespace route)."""
    wg = goland if which == "goland" else section
    VD = divergence_speed(wg)
    assert math.isfinite(VD) and VD > flutter(wg).V_F
    m = build(wg)
    d = [np.linalg.det(m.at_speed(VD * f).A) for f in (1 - 1e-6, 1 + 1e-6)]
    assert d[0] * d[1] < 0
    lam = np.linalg.eigvals(m.at_speed(VD).A)
    assert np.abs(lam).min() < 1e-8


@pytest.mark.parametrize("which", ["goland", "section"])
def test_statespace_flutter_is_frequency_domain_flutter_with_jones(which, goland, section):
    """One model: at the state-space flutter point (V_F, k_F), the frequency-domain flutter
    determinant with Jones's C(ik), det(S/V_F² − k_F² M_s − Q_J(ik_F)) = 0, holds (ζ = 0)."""
    wg = goland if which == "goland" else section
    r = flutter(wg)
    m = build(wg)
    Ms, _, _ = structural(wg, m.aero.red, 1.0)
    S = np.diag([wg.omega_bar**2, 1.0])
    s = 1j * r.k_F
    Q = aero_matrix(wg, s, complex(theodorsen_jones(s)))
    Z = np.linalg.eigvals(np.linalg.solve(S, r.k_F**2 * Ms + Q))  # Z = (1 + i g)/V²
    z = Z[np.argmin(np.abs(Z - 1 / r.V_F**2))]
    assert abs(z.imag / z.real) < 1e-8  # g = 0
    assert 1 / np.sqrt(z.real) == pytest.approx(r.V_F, rel=1e-8)


def test_typical_section_divergence_is_analytic(section):
    """Λ = 0, plain strip: V_D = √(π μ r_α² / (C (½ + a))) (torsional divergence of the typical
    section, K_α = q C (½ + a) b per unit span in this scaling)."""
    wg = section.replace(sweep_deg=0.0, lift_slope="2pi")
    VD = math.sqrt(math.pi * wg.mu * wg.r_alpha**2 / (wg.C * (0.5 + wg.a)))
    assert divergence_speed(wg) == pytest.approx(VD, rel=1e-9)
