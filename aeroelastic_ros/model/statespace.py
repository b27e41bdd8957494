"""The aeroelastic system as one linear state-space model x' = A(V) x + B u (MODEL.md).

State ``x = [ξ, α, ξ', α', y..., g₁, g₂]``: y are the Jones aerodynamic states (2 for the section
reduction: z₁, z₂ of Eq. 12; 4 for the modal one: the lagged coordinates Q_i, Q_i' = −ε_i Q_i + q,
from which z_i(η) = (w0 − ε_i w1)·Q_i + w1·q), g the two gust (Küssner) states. Input
``u = [l_b, w_G]``: blast/boom pressure of Eq. 30 and gust velocity over U. Time is τ = U t / b.

Equations of motion (Eqs. 28-29):

    M_s q'' + D_s q' + K_s q = F_aero + [blast · l_b, 0]
    M_s = [[1, χ], [χ/r̄², 1]],  D_s = diag(2ζ_h ω̄/V, 2ζ_α/V),  K_s = diag((ω̄/V)², 1/V²)
    F_aero = K_a q + D_a q' + M_a q'' + F_y y + F_g g + f_g w_G

The noncirculatory q'' terms move into the mass matrix. The aerodynamic part does not depend on
V in this scaling, so :meth:`StateSpace.at_speed` only rebuilds the structural terms.

Optional cubic stiffness (issue 7): K_s q → K_s q + f_c(q), f_c = [(ω̄/V)² β_ξ ξ³, β_α α³/V²];
it enters as the extra input −f_c through ``B_nl`` (and ``D_nl`` in the outputs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .indicial import JONES_EPS, JONES_PSI, gust_indicial
from .params import G0, Wing
from .reduction import Reduction, reduction
from .strip import StripCoefficients, strip_coefficients

OUTPUTS = (
    "xi", "alpha", "xi_dot", "alpha_dot", "xi_ddot", "alpha_ddot", "N", "l_a", "m_a",
    "lift", "moment", "h", "h_dot", "alpha_rate",
)  # fmt: skip
"""Output names: ξ, α, ξ', α', ξ'', α'' (dimensionless, d/dτ); N = 1 + ḧ/g; l_a, m_a the
generalized aerodynamic loads of Eqs. 28-29; lift (N/m, up +) and moment (N·m/m, nose up +)
per span at the reference station; h (m, down +), ḣ (m/s), α̇ (rad/s)."""


@dataclass(frozen=True, eq=False)
class Aero:
    """Generalized aerodynamic operator: F_aero = K q + D q' + M q'' + F_y y + F_g g + f_g w_G."""

    K: np.ndarray
    D: np.ndarray
    M: np.ndarray
    lag_rates: np.ndarray  # E: y' = −E y + G_q q + G_d q'
    Gq: np.ndarray
    Gd: np.ndarray
    Fy: np.ndarray
    gust_rates: np.ndarray  # b_k: g' = −b g + w_G
    Fg: np.ndarray
    fg: np.ndarray
    red: Reduction
    station: StripCoefficients  # strip at the reference station (outputs)
    Wq: np.ndarray  # W(η_s) = Wq·q + Wd·q' + Wy·y   (Eq. 12 at the station)
    Wd: np.ndarray
    Wy: np.ndarray
    gust_direct: float
    gust_Ab: np.ndarray

    def transfer(self, s) -> np.ndarray:
        """F_aero/q at Laplace variable s (2×2), with the lag states eliminated."""
        s = complex(s)
        lag = (self.Gq + s * self.Gd) / (s + self.lag_rates)[:, None]
        return self.K + s * self.D + s * s * self.M + self.Fy @ lag


def _lag_terms(wing: Wing, sc: StripCoefficients):
    """W at the stations of ``sc`` as Wq·q + Wd·q' + Wy·y, and the lag dynamics (E, Gq, Gd)."""
    n = sc.w0.shape[0]
    if wing.reduction == "section":
        Wq, Wd = 0.5 * sc.w0, 0.5 * sc.w1
        Wy = np.tile(JONES_PSI * JONES_EPS, (n, 1))
        E = JONES_EPS.copy()
        Gq, Gd = np.tile(sc.w0[0], (2, 1)), np.tile(sc.w1[0], (2, 1))
        return Wq, Wd, Wy, E, Gq, Gd
    pe = JONES_PSI * JONES_EPS
    Wq = 0.5 * sc.w0 + pe.sum() * sc.w1
    Wd = 0.5 * sc.w1
    Wy = np.concatenate([pe[i] * (sc.w0 - JONES_EPS[i] * sc.w1) for i in range(2)], axis=1)
    E = np.repeat(JONES_EPS, 2)
    Gq, Gd = np.vstack([np.eye(2), np.eye(2)]), np.zeros((4, 2))
    return Wq, Wd, Wy, E, Gq, Gd


def aero_operator(wing: Wing, tau_w: float = 1.0) -> Aero:
    """Assemble the generalized aerodynamic operator of the wing's reduction."""
    red = reduction(wing)
    sc = strip_coefficients(wing, red.eta)
    C, a = wing.C, wing.a
    c = np.stack([-C * red.pL, (0.5 + a) * C * red.pM], axis=0)  # (2, nη): F_c = Σ_j c_j W_j
    pw = np.stack([red.pL, red.pM], axis=0)
    K = np.stack([pw[0] @ sc.Lk, pw[1] @ sc.Mk])
    D = np.stack([pw[0] @ sc.Ld, pw[1] @ sc.Md])
    M = np.stack([pw[0] @ sc.Lm, pw[1] @ sc.Mm])
    Wq, Wd, Wy, E, Gq, Gd = _lag_terms(wing, sc)
    gi = gust_indicial(tau_w)
    csum = c.sum(axis=1)
    st = strip_coefficients(wing, [wing.station])
    sWq, sWd, sWy, *_ = _lag_terms(wing, st)
    return Aero(
        K=K + c @ Wq, D=D + c @ Wd, M=M, lag_rates=E, Gq=Gq, Gd=Gd, Fy=c @ Wy,
        gust_rates=gi.b.copy(), Fg=np.outer(csum, gi.A * gi.b), fg=csum * gi.direct, red=red,
        station=st, Wq=sWq[0], Wd=sWd[0], Wy=sWy[0], gust_direct=gi.direct, gust_Ab=gi.A * gi.b,
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class StateSpace:
    """x' = A x + B u, outputs y = C x + D u + y0 (names in :data:`OUTPUTS`)."""

    wing: Wing
    aero: Aero
    tau_w: float
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)
    y0: np.ndarray = field(repr=False)
    B_nl: np.ndarray = field(repr=False)  # (n, 2): x' += B_nl (−f_c)
    D_nl: np.ndarray = field(repr=False)  # (n_out, 2)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def state_names(self) -> tuple[str, ...]:
        ny = self.aero.lag_rates.size
        return ("xi", "alpha", "xi_dot", "alpha_dot", *[f"y{i}" for i in range(ny)], "g1", "g2")

    def output_index(self, name: str) -> int:
        return OUTPUTS.index(name)

    def outputs(self, x, u) -> np.ndarray:
        """All outputs for state(s) x (n,) or (N, n) and input(s) u (2,) or (N, 2)."""
        y = x @ self.C.T  # in place from here: no fresh (N, n_out) temporaries to page in
        y += u @ self.D.T
        y += self.y0
        if self.wing.nonlinear:
            y = y + self.cubic_force(x) @ self.D_nl.T
        return y

    def cubic_force(self, x) -> np.ndarray:
        """−f_c(q): the cubic stiffness as a force on the right-hand side, shape like x[..., :2]."""
        w = self.wing
        q = np.asarray(x)[..., 0:2]
        k = np.array([w.beta_xi * (w.omega_bar / w.V) ** 2, w.beta_alpha / w.V**2])
        return -k * q**3

    def structural(self, V: float | None = None):
        """M_s, D_s, K_s of Eqs. 28-29 at speed V (default the wing's)."""
        return structural(self.wing, self.aero.red, V)

    def at_speed(self, V: float) -> StateSpace:
        """The same wing at speed parameter V (aerodynamics reused)."""
        return _assemble(self.wing.at_speed(V), self.aero, self.tau_w)

    def with_gust(self, tau_w: float) -> StateSpace:
        """The same wing with the traveling-gust indicial function of parameter τ_w."""
        return build(self.wing, tau_w)


def structural(wing: Wing, red: Reduction, V: float | None = None):
    """M_s, D_s, K_s of Eqs. 28-29 at speed V (default the wing's)."""
    V = wing.V if V is None else V
    Ms = np.array([[1.0, red.chi], [red.chi_r2, 1.0]])
    Ds = np.diag([2 * wing.zeta_h * wing.omega_bar / V, 2 * wing.zeta_alpha / V])
    Ks = np.diag([(wing.omega_bar / V) ** 2, 1.0 / V**2])
    return Ms, Ds, Ks


def build(wing: Wing, tau_w: float = 1.0) -> StateSpace:
    """The state-space model of a wing (either reduction); τ_w selects the gust function."""
    return _assemble(wing, aero_operator(wing, tau_w), tau_w)


def _assemble(wing: Wing, ae: Aero, tau_w: float) -> StateSpace:
    ny, ng = ae.lag_rates.size, 2
    n = 4 + ny + ng
    iy, ig = slice(4, 4 + ny), slice(4 + ny, n)
    Ms, Ds, Ks = structural(wing, ae.red)
    Minv = np.linalg.inv(Ms - ae.M)
    A = np.zeros((n, n))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = -Minv @ (Ks - ae.K)
    A[2:4, 2:4] = -Minv @ (Ds - ae.D)
    A[2:4, iy] = Minv @ ae.Fy
    A[2:4, ig] = Minv @ ae.Fg
    A[iy, 0:2], A[iy, 2:4], A[iy, iy] = ae.Gq, ae.Gd, -np.diag(ae.lag_rates)
    A[ig, ig] = -np.diag(ae.gust_rates)
    B = np.zeros((n, 2))
    B[2:4] = Minv @ np.array([[ae.red.blast, ae.fg[0]], [0.0, ae.fg[1]]])
    B[ig, 1] = 1.0

    # outputs
    Cacc, Dacc = A[2:4], B[2:4]
    Cq = np.zeros((2, n))
    Cq[:, 0:2], Cq[:, 2:4], Cq[:, iy], Cq[:, ig] = ae.K, ae.D, ae.Fy, ae.Fg
    Cf, Df = Cq + ae.M @ Cacc, np.column_stack([np.zeros(2), ae.fg]) + ae.M @ Dacc
    st, Cw = ae.station, wing.C
    rowW = np.zeros(n)
    rowW[0:2], rowW[2:4], rowW[iy] = ae.Wq, ae.Wd, ae.Wy
    rowG = np.zeros(n)
    rowG[ig] = ae.gust_Ab
    local = []
    for k_, d_, m_, sign in ((st.Lk, st.Ld, st.Lm, -1.0), (st.Mk, st.Md, st.Mm, 0.5 + wing.a)):
        row = np.zeros(n)
        row[0:2], row[2:4] = k_[0], d_[0]
        row += m_[0] @ Cacc + sign * Cw * (rowW + rowG)
        drow = m_[0] @ Dacc + sign * Cw * np.array([0.0, ae.gust_direct])
        local.append((row, drow))
    U, b = wing.U, wing.b
    q_dyn = wing.rho * U**2
    nout = len(OUTPUTS)
    C = np.zeros((nout, n))
    D = np.zeros((nout, 2))
    y0 = np.zeros(nout)
    C[0:4, 0:4] = np.eye(4)
    C[4:6], D[4:6] = Cacc, Dacc
    C[6], D[6], y0[6] = U**2 / (b * G0) * Cacc[0], U**2 / (b * G0) * Dacc[0], 1.0
    C[7:9], D[7:9] = Cf, Df
    C[9], D[9] = -q_dyn * b * local[0][0], -q_dyn * b * local[0][1]
    C[10], D[10] = q_dyn * b**2 * local[1][0], q_dyn * b**2 * local[1][1]
    C[11, 0], C[12, 2], C[13, 3] = b, U, U / b
    # cubic stiffness: a force on both equations, through the same mass matrix
    B_nl = np.zeros((n, 2))
    B_nl[2:4] = Minv
    D_nl = np.zeros((nout, 2))
    D_nl[4:6] = Minv
    D_nl[6] = U**2 / (b * G0) * Minv[0]
    D_nl[7:9] = ae.M @ Minv
    D_nl[9] = -q_dyn * b * (st.Lm[0] @ Minv)
    D_nl[10] = q_dyn * b**2 * (st.Mm[0] @ Minv)
    return StateSpace(
        wing=wing, aero=ae, tau_w=tau_w, A=A, B=B, C=C, D=D, y0=y0, B_nl=B_nl, D_nl=D_nl
    )


__all__ = ["OUTPUTS", "Aero", "aero_operator", "StateSpace", "structural", "build"]
