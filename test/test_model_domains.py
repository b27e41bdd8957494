"""Time and frequency domains are one model (MODEL.md "Flutter", the paper's point).

At s = ik the state-space aerodynamic transfer (lag states eliminated) equals the independent
frequency-domain route of :mod:`frequency` with Jones's C(ik); and the full transfer from the
inputs u = [l_b, w_G] to every output, C (sI − A)⁻¹ B + D, equals the solution of the
frequency-domain equations of motion with those loads.
"""

import numpy as np
import pytest

from aeroelastic_ros.model import OUTPUTS, build, make_wing
from aeroelastic_ros.model.frequency import aero_matrix
from aeroelastic_ros.model.indicial import theodorsen_jones
from aeroelastic_ros.model.params import G0
from aeroelastic_ros.model.reduction import reduction
from aeroelastic_ros.model.statespace import structural
from aeroelastic_ros.model.strip import strip_coefficients

SWEEPS = [-30.0, 0.0, 15.0, 45.0]
KS = [0.01, 0.1, 0.35, 1.0, 3.0]


def wing(sweep, red, **kw):
    v = {
        "mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
        "static_unbalance": 0.125, "elastic_axis": -0.2, "speed": 1.2, "sweep_deg": sweep,
        "aspect_ratio": 5.0, "reduction": red, "damping_plunge": 0.01, "damping_pitch": 0.02,
        "semichord_m": 0.8, "omega_alpha_rad_s": 40.0,
    }  # fmt: skip
    v.update(kw)
    return make_wing(v)


@pytest.mark.parametrize("red", ["section", "modal"])
@pytest.mark.parametrize("sweep", SWEEPS)
def test_aero_transfer_equals_frequency_domain(sweep, red):
    wg = wing(sweep, red)
    ae = build(wg).aero
    for k in KS:
        s = 1j * k
        ref = aero_matrix(wg, s, complex(theodorsen_jones(s)))
        np.testing.assert_allclose(ae.transfer(s), ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def kussner_sPsi(s):
    """s Ψ(s) for ψ = 1 − 0.5 e^{−0.13τ} − 0.5 e^{−τ}: the gust load per unit w_G."""
    return 1.0 - 0.5 * s / (s + 0.13) - 0.5 * s / (s + 1.0)


def frequency_outputs(wg, s):
    """All outputs per unit input (columns: l_b, w_G) from the frequency-domain EoM."""
    red = reduction(wg)
    Ms, Ds, Ks = structural(wg, red)
    Q = aero_matrix(wg, s, complex(theodorsen_jones(s)))
    Cg = kussner_sPsi(s)
    f_gust = Cg * np.array([-wg.C * red.pL.sum(), (0.5 + wg.a) * wg.C * red.pM.sum()])
    f_blast = np.array([red.blast, 0.0])
    Z = s * s * Ms + s * Ds + Ks - Q
    out = np.zeros((len(OUTPUTS), 2), complex)
    st = strip_coefficients(wg, [wg.station])
    U, b, rho = wg.U, wg.b, wg.rho
    for j, (f, wG) in enumerate(((f_blast, 0.0), (f_gust, 1.0))):
        q = np.linalg.solve(Z, f)
        F = Q @ q + (f_gust if j == 1 else 0.0)
        w = (st.w0[0] + s * st.w1[0]) @ q
        W = complex(theodorsen_jones(s)) * w + Cg * wG
        L_a = (st.Lk[0] + s * st.Ld[0] + s * s * st.Lm[0]) @ q - wg.C * W
        M_a = (st.Mk[0] + s * st.Md[0] + s * s * st.Mm[0]) @ q + (0.5 + wg.a) * wg.C * W
        vals = {
            "xi": q[0], "alpha": q[1], "xi_dot": s * q[0], "alpha_dot": s * q[1],
            "xi_ddot": s * s * q[0], "alpha_ddot": s * s * q[1],
            "N": U**2 / (b * G0) * s * s * q[0], "l_a": F[0], "m_a": F[1],
            "lift": -rho * U**2 * b * L_a, "moment": rho * U**2 * b**2 * M_a,
            "h": b * q[0], "h_dot": U * s * q[0], "alpha_rate": U / b * s * q[1],
        }  # fmt: skip
        out[:, j] = [vals[n] for n in OUTPUTS]
    return out


@pytest.mark.parametrize(
    "sweep,red,station",
    [(0.0, "section", 1.0), (15.0, "section", 1.0), (-30.0, "section", 0.6), (45.0, "modal", 1.0),
     (15.0, "modal", 0.8), (-30.0, "modal", 1.0)],
)  # fmt: skip
def test_full_transfer_equals_frequency_equations_of_motion(sweep, red, station):
    wg = wing(sweep, red, station=station)
    m = build(wg)
    I = np.eye(m.n)
    for k in KS:
        s = 1j * k
        G = m.C @ np.linalg.solve(s * I - m.A, m.B) + m.D
        ref = frequency_outputs(wg, s)
        for i, name in enumerate(OUTPUTS):
            scale = np.abs(ref[i]).max()
            err = np.abs(G[i] - ref[i]).max()
            assert err <= 1e-10 * scale, (name, k, err, scale)
