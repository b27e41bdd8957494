"""The assembled aerodynamic model reproduces the indicial functions it was built from.

The aerodynamic subsystem of the state-space model (its lag-state rows of A and the station's
effective downwash W = Wq q + Wd q' + Wy y) is driven alone, the wing held rigid, and integrated
exactly (matrix exponential of the augmented system). Circulatory lift / (−C) / steady value is
then Wagner's φ in Jones's form; the gust states under a sharp gust give Küssner's ψ.
"""

import numpy as np
import pytest
from scipy.linalg import expm

from aeroelastic_ros.model import build, make_wing
from aeroelastic_ros.model.indicial import (
    gust_indicial,
    kussner,
    theodorsen,
    theodorsen_jones,
    wagner_jones,
)
from aeroelastic_ros.model.modes import f_alpha, f_h

TAU = np.array([0.0, 0.01, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 300.0])


def phi(t):  # Jones, written out here
    return 1.0 - 0.165 * np.exp(-0.0455 * t) - 0.335 * np.exp(-0.3 * t)


def dphi(t):
    return 0.165 * 0.0455 * np.exp(-0.0455 * t) + 0.335 * 0.3 * np.exp(-0.3 * t)


def psi(t):  # Küssner, two exponentials
    return 1.0 - 0.5 * np.exp(-0.13 * t) - 0.5 * np.exp(-t)


def wing(sweep=0.0, reduction="section", a=-0.2, AR=4.0):
    return make_wing(
        {
            "mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
            "static_unbalance": 0.125, "elastic_axis": a, "speed": 1.0, "sweep_deg": sweep,
            "aspect_ratio": AR, "reduction": reduction,
        }
    )  # fmt: skip


def drive_lag(model, q_of, tau):
    """Lag states y(τ) from y = 0 under q(τ) = q0 + q1 τ (so q' = q1), exactly.
    Returns y (len(tau), ny); uses the rows of A that hold the lag dynamics."""
    ny = model.aero.lag_rates.size
    iy = slice(4, 4 + ny)
    q0, q1 = q_of
    Ayy, Gq, Gd = model.A[iy, iy], model.A[iy, 0:2], model.A[iy, 2:4]
    # augmented state [y, τ, 1]: y' = Ayy y + Gq (q0 + q1 τ) + Gd q1
    M = np.zeros((ny + 2, ny + 2))
    M[:ny, :ny] = Ayy
    M[:ny, ny] = Gq @ q1
    M[:ny, ny + 1] = Gq @ q0 + Gd @ q1
    M[ny, ny + 1] = 1.0
    z0 = np.zeros(ny + 2)
    z0[ny + 1] = 1.0
    return np.array([(expm(M * t) @ z0)[:ny] for t in tau])


def station_W(model, q, qd, y):
    ae = model.aero
    return q @ ae.Wq + qd @ ae.Wd + y @ ae.Wy


@pytest.mark.parametrize("sweep", [0.0, 15.0, -30.0, 45.0])
def test_pitch_step_gives_wagner_section(sweep):
    """α = H(τ) as a step of the whole chord's angle (Wagner's problem: q' = 0 for τ > 0)."""
    wg = wing(sweep)
    m = build(wg)
    q = np.array([0.0, 1.0])
    y = drive_lag(m, (q, np.zeros(2)), TAU)
    W = station_W(m, np.tile(q, (TAU.size, 1)), np.zeros((TAU.size, 2)), y)
    L_c = -wg.C * W
    # steady downwash of α = 1 at the tip: f_α + (½−a) tanΛ ε f_α'  (f_α'(1) = 0)
    w_ss = 1.0 + (0.5 - wg.a) * np.tan(wg.sweep) * wg.eps * float(f_alpha(1.0, 1))
    np.testing.assert_allclose(L_c / (-wg.C) / w_ss, phi(TAU), rtol=0, atol=1e-10)
    np.testing.assert_allclose(wagner_jones(TAU), phi(TAU), rtol=0, atol=1e-15)


@pytest.mark.parametrize("reduction", ["section", "modal"])
def test_plunge_rate_step_gives_wagner(reduction):
    """ξ' = H(τ) (ξ = τ) at Λ = 0: w = f_h ξ' is a clean step at every station."""
    wg = wing(0.0, reduction)
    m = build(wg)
    y = drive_lag(m, (np.zeros(2), np.array([1.0, 0.0])), TAU)
    q = np.outer(TAU, [1.0, 0.0])
    qd = np.tile([1.0, 0.0], (TAU.size, 1))
    W = station_W(m, q, qd, y)
    L_c = -wg.C * W  # no impulse for a rate step: W = ½ w + Σ ψε z is all circulatory
    np.testing.assert_allclose(L_c / (-wg.C) / float(f_h(1.0)), phi(TAU), rtol=0, atol=1e-10)


def test_pitch_step_modal_is_duhamel():
    """Modal lag states carry q itself, so α = H(τ) includes its α' = δ(τ) impulse:
    W(τ) = w0_α φ(τ) + w1_α φ'(τ) at the station (Duhamel with w = w0 α + w1 α')."""
    wg = wing(15.0, "modal")
    m = build(wg)
    q = np.array([0.0, 1.0])
    y = drive_lag(m, (q, np.zeros(2)), TAU)
    W = station_W(m, np.tile(q, (TAU.size, 1)), np.zeros((TAU.size, 2)), y)
    st = m.aero.station
    w0a, w1a = st.w0[0, 1], st.w1[0, 1]
    np.testing.assert_allclose(W, w0a * phi(TAU) + w1a * dphi(TAU), rtol=0, atol=1e-10)


@pytest.mark.parametrize("reduction", ["section", "modal"])
def test_sharp_gust_gives_kussner(reduction):
    """w_G = H(τ): gust lift at the station / (−C) is ψ(τ); generalized loads follow it."""
    wg = wing(15.0, reduction)
    m = build(wg)
    ae = m.aero
    ig = slice(m.n - 2, m.n)
    Ag, bg = m.A[ig, ig], m.B[ig, 1]
    g = np.array([np.linalg.solve(Ag, (expm(Ag * t) - np.eye(2)) @ bg) for t in TAU])
    L_g = -wg.C * (g @ ae.gust_Ab + ae.gust_direct * 1.0)
    np.testing.assert_allclose(L_g / (-wg.C), psi(TAU), rtol=0, atol=1e-10)
    np.testing.assert_allclose(kussner(TAU), psi(TAU), rtol=0, atol=1e-15)
    F = g @ ae.Fg.T + ae.fg  # generalized gust load [l, m]
    red = ae.red
    lift = -wg.C * red.pL.sum() * psi(TAU)
    mom = (0.5 + wg.a) * wg.C * red.pM.sum() * psi(TAU)
    np.testing.assert_allclose(F[:, 0], lift, rtol=0, atol=1e-10 * abs(lift).max())
    np.testing.assert_allclose(F[:, 1], mom, rtol=0, atol=1e-10 * abs(mom).max())


def test_traveling_gust_limits():
    """τ_w = 1 is Küssner; τ_w → 0 is Wagner (Jones); in between ψ_w(0) = (1 − τ_w)/2."""
    np.testing.assert_allclose(gust_indicial(1.0).value(TAU), psi(TAU), atol=1e-15)
    np.testing.assert_allclose(gust_indicial(1e-12).value(TAU), phi(TAU), atol=1e-10)
    for tw in (0.25, 0.5, 0.75):
        gi = gust_indicial(tw)
        assert gi.direct == pytest.approx((1.0 - tw) / 2, abs=1e-15)
        v = gi.value(TAU)
        assert np.all(np.diff(v) >= 0) and v[-1] == pytest.approx(1.0, abs=1e-6)
    # the model built with τ_w uses that function
    wg = wing(0.0)
    m = build(wg, tau_w=0.5)
    gi = gust_indicial(0.5)
    np.testing.assert_allclose(m.aero.gust_rates, gi.b)
    assert m.aero.gust_direct == pytest.approx(gi.direct)


def test_jones_close_to_exact_theodorsen():
    """Jones's C(ik) is within 0.02 of Theodorsen's exact C(k) (the paper's Fig. 4 claim)."""
    k = np.geomspace(0.005, 10.0, 400)
    err = np.abs(theodorsen_jones(1j * k) - theodorsen(k))
    assert err.max() < 0.02
    # known values of the exact function (Bisplinghoff et al., Table 5-1): C(0.5) = 0.5979 − 0.1507i
    c = theodorsen(0.5)
    assert c.real == pytest.approx(0.5979, abs=2e-4) and c.imag == pytest.approx(-0.1507, abs=2e-4)
