"""Λ = 0, C = 2π: the model's section loads are Theodorsen's typical section (MODEL.md, Eqs. 11-16).

Theodorsen's classical loads are written out here independently, in h (down +) and α (nose up +),
with C(k) replaced by Jones's rational lag, and compared with the frequency-domain Q(s) and with
the assembled state-space matrices A, B. A second test checks the swept strip coefficients against
MODEL.md's formulas transcribed term by term, and a third the assumed modes.
"""

import numpy as np
import pytest

from aeroelastic_ros.model import build, make_wing
from aeroelastic_ros.model.frequency import aero_matrix
from aeroelastic_ros.model.modes import BETA1, f_alpha, f_h, integrals, shapes
from aeroelastic_ros.model.strip import strip_coefficients

PI = np.pi
# Jones: φ(τ) = 1 − 0.165 e^{−0.0455τ} − 0.335 e^{−0.3τ}; Küssner 1 − 0.5 e^{−0.13τ} − 0.5 e^{−τ}
JP, JE = (0.165, 0.335), (0.0455, 0.3)
KP, KE = (0.5, 0.5), (0.13, 1.0)


def jones_C(s):
    """C(s) = s Φ(s) of Jones's φ, written as 1 − Σ ψ s/(s + ε) (not the code's form)."""
    return 1.0 - sum(p * s / (s + e) for p, e in zip(JP, JE, strict=True))


def section(a=-0.2, mu=10.0, r=0.5, x=0.125, wbar=0.5, V=1.3, zh=0.02, za=0.03, station=1.0):
    return make_wing(
        {
            "mass_ratio": mu, "frequency_ratio": wbar, "radius_of_gyration": r,
            "static_unbalance": x, "elastic_axis": a, "speed": V, "sweep_deg": 0.0,
            "aspect_ratio": 6.0, "lift_slope": "2pi", "damping_plunge": zh, "damping_pitch": za,
            "reduction": "section", "station": station,
        }
    )  # fmt: skip


def theodorsen_Q(s, a, mu, r, fh=1.0, fa=1.0):
    """Theodorsen's typical section: L (up +) = πρb²(ḧ + Uα̇ − baα̈) + 2πρUbC(ḣ + Uα + b(½−a)α̇),
    M (nose up) = πρb²(baḧ − Ub(½−a)α̇ − b²(⅛+a²)α̈) + 2πρUb²(½+a)C(ḣ + Uα + b(½−a)α̇).
    Per ρU²b, ρU²b², τ = Ut/b, h = b fh ξ, α_local = fa α; force along +h is −L. Generalized
    section loads l = −L/(πμ fh), m = M/(πμ r² fa)."""
    C = jones_C(s)
    w = np.array([fh * s, fa * (1.0 + (0.5 - a) * s)])  # ḣ/U + α + (½−a) b α̇/U per [ξ, α]
    L = PI * np.array([fh * s * s, fa * (s - a * s * s)]) + 2 * PI * C * w
    M = PI * np.array([a * fh * s * s, fa * (-(0.5 - a) * s - (0.125 + a * a) * s * s)])
    M = M + 2 * PI * (0.5 + a) * C * w
    return np.array([-L / (PI * mu * fh), M / (PI * mu * r * r * fa)])


CASES = [
    dict(a=-0.2),
    dict(a=0.0, mu=20.0, r=0.6, x=0.25, wbar=0.3, V=0.8),
    dict(a=-0.6, mu=4.0, r=0.45, x=-0.1, wbar=1.2, V=2.0, zh=0.0, za=0.0),
    dict(a=0.4, mu=50.0, r=0.8, x=0.5, wbar=0.8, V=0.5, station=0.7),
]
S_POINTS = [0.05j, 0.3j, 1.0j, 4.0j, -0.02 + 0.5j, 0.1 + 0.1j, 0.7]


@pytest.mark.parametrize("case", CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_frequency_domain_Q_is_theodorsen(case):
    wing = section(**case)
    eta = case.get("station", 1.0)
    fh, fa = float(f_h(eta)), float(f_alpha(eta))
    ae = build(wing).aero
    for s in S_POINTS:
        ref = theodorsen_Q(s, wing.a, wing.mu, wing.r_alpha, fh, fa)
        scale = np.abs(ref).max()
        q_fd = aero_matrix(wing, s, jones_C(s))
        np.testing.assert_allclose(q_fd, ref, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(ae.transfer(s), ref, rtol=0, atol=1e-12 * scale)


def theodorsen_state_space(a, mu, r, x, wbar, V, zh, za, fh=1.0, fa=1.0):
    """x = [ξ, α, ξ', α', z₁, z₂, g₁, g₂], u = [l_b, w_G], written from Theodorsen + Duhamel:
    L_c = −2π(½ w + Σ ψ_i ε_i z_i), z_i' = −ε_i z_i + w, w = fh ξ' + fa α + (½−a) fa α';
    gust L_g = −2π Σ A_k b_k g_k, g_k' = −b_k g_k + w_G, M_g = −(½+a) L_g."""
    # generalized loads: l = L_a/(πμ fh), m = M_a/(πμ r² fa); L_a, M_a per ρU²b, ρU²b²
    pl, pm = 1.0 / (PI * mu * fh), 1.0 / (PI * mu * r * r * fa)
    cw = np.array([0.0, fa, fh, (0.5 - a) * fa])  # w over [ξ, α, ξ', α']
    # L_a = −π(fh ξ'' + fa α' − a fa α'') − 2π(½ w + Σψε z);  M_a = π(a fh ξ'' − (½−a) fa α'
    #       − (⅛+a²) fa α'') + 2π(½+a)(½ w + Σψε z)
    La_x = -PI * np.array([0, 0, 0, fa]) - PI * cw
    Ma_x = PI * np.array([0, 0, 0, -(0.5 - a) * fa]) + 2 * PI * (0.5 + a) * 0.5 * cw
    La_acc = -PI * np.array([fh, -a * fa])
    Ma_acc = PI * np.array([a * fh, -(0.125 + a * a) * fa])
    La_z = -2 * PI * np.array([p * e for p, e in zip(JP, JE, strict=True)])
    Ma_z = -(0.5 + a) * La_z
    La_g = -2 * PI * np.array([p * e for p, e in zip(KP, KE, strict=True)])
    Ma_g = -(0.5 + a) * La_g
    Mass = np.array([[1.0, x], [x / r**2, 1.0]]) - np.array([pl * La_acc, pm * Ma_acc])
    Kst = np.array([[(wbar / V) ** 2, 0, 2 * zh * wbar / V, 0], [0, 1 / V**2, 0, 2 * za / V]])
    rhs_x = np.array([pl * La_x, pm * Ma_x]) - Kst  # (2, 4)
    rhs_z = np.array([pl * La_z, pm * Ma_z])
    rhs_g = np.array([pl * La_g, pm * Ma_g])
    Mi = np.linalg.inv(Mass)
    A = np.zeros((8, 8))
    A[0, 2] = A[1, 3] = 1.0
    A[2:4, 0:4], A[2:4, 4:6], A[2:4, 6:8] = Mi @ rhs_x, Mi @ rhs_z, Mi @ rhs_g
    A[4:6, 0:4] = cw
    A[4, 4], A[5, 5] = -JE[0], -JE[1]
    A[6, 6], A[7, 7] = -KE[0], -KE[1]
    B = np.zeros((8, 2))
    B[2:4, 0] = Mi @ np.array([1.0 / fh, 0.0])  # uniform blast pressure, section at η_s
    B[6:8, 1] = 1.0  # Küssner ψ(0) = 0: no direct gust term
    return A, B


@pytest.mark.parametrize("case", CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_state_space_matrices_are_theodorsen(case):
    wing = section(**case)
    eta = case.get("station", 1.0)
    full = dict(a=-0.2, mu=10.0, r=0.5, x=0.125, wbar=0.5, V=1.3, zh=0.02, za=0.03)
    full.update({k: v for k, v in case.items() if k != "station"})
    A_ref, B_ref = theodorsen_state_space(**full, fh=float(f_h(eta)), fa=float(f_alpha(eta)))
    m = build(wing)
    assert m.state_names == ("xi", "alpha", "xi_dot", "alpha_dot", "y0", "y1", "g1", "g2")
    np.testing.assert_allclose(m.A, A_ref, rtol=0, atol=1e-12 * np.abs(A_ref).max())
    np.testing.assert_allclose(m.B, B_ref, rtol=0, atol=1e-12 * np.abs(B_ref).max())


def model_md_loads(wing, eta, q, qd, qdd, W):
    """MODEL.md "Section loads", transcribed term by term (per ρU²b and ρU²b²)."""
    f = shapes(eta)
    C, a, d, e, t = wing.C, wing.a, wing.delta_r, wing.eps, np.tan(wing.sweep)
    xi, al = q
    xid, ald = qd
    xidd, aldd = qdd
    fh, fh1, fh2, fa, fa1, fa2 = (f[k] for k in ("fh", "fh1", "fh2", "fa", "fa1", "fa2"))
    w = fh * xid + fa * al + t * e * fh1 * xi + (0.5 - a) * (fa * ald + t * e * fa1 * al)
    L_c = -C * W
    L_nc1 = -C / 2 * (fh * xidd - a * fa * aldd)
    L_nc2 = -C / 2 * fa * ald
    L_nc3 = -C / 2 * t * ((d + 1) * e * fh1 * xid + d * e * fa1 * al + d * t * e**2 * fh2 * xi)
    L_nc3 += a * C / 2 * t * ((d + 1) * e * fa1 * ald + d * t * e**2 * fa2 * al)
    M_nc3 = (
        -C / 4 * t * e * fa1 * al
        - a * L_nc3
        - C / 16 * t * ((d + 1) * e * fa1 * ald + d * t * e**2 * fa2 * al)
    )
    M_nc = -C / 16 * fa * aldd
    L_a = L_c + L_nc1 + L_nc2 + L_nc3
    M_a = -(0.5 + a) * L_c - a * L_nc1 + (0.5 - a) * L_nc2 + M_nc3 + M_nc
    return w, L_a, M_a


@pytest.mark.parametrize("sweep", [-30.0, 15.0, 45.0])
@pytest.mark.parametrize("delta_r", [0, 1])
def test_strip_coefficients_are_model_md(sweep, delta_r):
    wing = make_wing(
        {
            "mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
            "static_unbalance": 0.125, "elastic_axis": -0.3, "speed": 1.0, "sweep_deg": sweep,
            "aspect_ratio": 3.0, "camber_tracer": delta_r, "reduction": "section",
        }
    )  # fmt: skip
    rng = np.random.default_rng(7)
    etas = np.array([0.13, 0.5, 0.81, 1.0])
    sc = strip_coefficients(wing, etas)
    for j, eta in enumerate(etas):
        q, qd, qdd = rng.normal(size=(3, 2))
        W = rng.normal()
        w, L_a, M_a = model_md_loads(wing, eta, q, qd, qdd, W)
        assert sc.w0[j] @ q + sc.w1[j] @ qd == pytest.approx(w, abs=1e-13)
        L = -wing.C * W + sc.Lk[j] @ q + sc.Ld[j] @ qd + sc.Lm[j] @ qdd
        M = (0.5 + wing.a) * wing.C * W + sc.Mk[j] @ q + sc.Md[j] @ qd + sc.Mm[j] @ qdd
        assert L == pytest.approx(L_a, abs=1e-12)
        assert M == pytest.approx(M_a, abs=1e-12)


def test_modes_are_the_cantilever_modes():
    eta = np.linspace(0.0, 1.0, 11)
    assert f_h(1.0) == pytest.approx(1.0, abs=1e-14) and f_alpha(1.0) == pytest.approx(1.0)
    assert abs(f_h(0.0)) < 1e-14 and abs(f_h(0.0, 1)) < 1e-13  # clamped root
    assert abs(f_h(1.0, 2)) < 1e-12 and abs(f_alpha(0.0)) < 1e-15  # free tip: no moment
    assert abs(f_alpha(1.0, 1)) < 1e-15  # free tip: no torque
    assert BETA1 == pytest.approx(0.5969 * PI, rel=1e-4)  # MODEL.md's rounded value
    # f_h'' by finite differences of f_h' (checks the derivative bookkeeping)
    dh = 1e-6
    fd = (f_h(eta[1:-1] + dh, 1) - f_h(eta[1:-1] - dh, 1)) / (2 * dh)
    np.testing.assert_allclose(fd, f_h(eta[1:-1], 2), atol=1e-7)
    # integrals against an independent quadrature
    x = np.linspace(0, 1, 200001)
    trap = {
        "hh": np.trapezoid(f_h(x) ** 2, x),
        "aa": np.trapezoid(f_alpha(x) ** 2, x),
        "ha": np.trapezoid(f_h(x) * f_alpha(x), x),
        "h": np.trapezoid(f_h(x), x),
    }
    for k, v in trap.items():
        assert integrals()[k] == pytest.approx(v, rel=1e-9), k
    assert integrals()["aa"] == pytest.approx(0.5, rel=1e-14)
