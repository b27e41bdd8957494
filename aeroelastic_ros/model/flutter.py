"""Flutter and divergence: the Laplace-domain eigenvalues of A(V) and the frequency-domain p-k and
k (U-g) methods with Theodorsen's exact C(k) (MODEL.md "Flutter").

Eigenvalues λ of A are per τ; ``p = λ V`` is per ω_α (p = λ U/(b ω_α)), so ω/ω_α = Im p and the
reduced frequency k = Im λ. Damping is reported as the ratio ζ = −Re λ/|λ|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .frequency import aero_matrix, aero_matrix_theodorsen
from .params import Wing
from .roots import brent
from .statespace import StateSpace, build, structural


@dataclass
class Branches:
    """Tracked roots over V: V (nV,), p (nb, nV) complex per ω_α; damping ζ and ω/ω_α."""

    V: np.ndarray
    p: np.ndarray

    @property
    def damping(self) -> np.ndarray:
        return -self.p.real / np.maximum(np.abs(self.p), 1e-300)

    @property
    def omega_ratio(self) -> np.ndarray:
        return np.abs(self.p.imag)


@dataclass
class FlutterResult:
    """The flutter point (V_F normal, k_F, ω_F/ω_α) and, for a dimensional wing, U_F, ω_F in SI."""

    method: str
    V_F: float
    k_F: float
    omega_ratio_F: float
    wing: Wing
    branches: Branches | None = field(default=None, repr=False)
    kind: str = "flutter"  # or "divergence" (k_F = 0) or "none"
    extra: dict = field(default_factory=dict, repr=False)  # k method: its k, V, g arrays

    @property
    def U_F_m_s(self) -> float:
        """Freestream flutter speed (m/s)."""
        return self.wing.speed_for(self.V_F) if math.isfinite(self.V_F) else math.inf

    @property
    def omega_F_rad_s(self) -> float:
        return self.omega_ratio_F * self.wing.omega_alpha

    def as_dict(self) -> dict:
        d = {
            "method": self.method,
            "kind": self.kind,
            "V_F": self.V_F,
            "k_F": self.k_F,
            "omega_ratio_F": self.omega_ratio_F,
        }
        if self.wing.form == "dimensional":
            d["U_F_m_s"] = self.U_F_m_s
            d["omega_F_rad_s"] = self.omega_F_rad_s
        return d


def _eig(model: StateSpace):
    lam, vec = np.linalg.eig(model.A)
    vec = vec / np.linalg.norm(vec, axis=0)
    return lam, vec


def statespace_branches(wing: Wing, V_grid) -> Branches:
    """Track every eigenvalue of A(V) over the grid: assignment on predicted position and mode
    shape (MAC), so no mode swapping where frequencies cross. Returns the branches that start as
    oscillatory roots with Im > 0 (the structural modes)."""
    from scipy.optimize import linear_sum_assignment  # here: ~0.5 s to import

    V_grid = np.asarray(V_grid, dtype=float)
    base = build(wing)
    lam, vec = _eig(base.at_speed(V_grid[0]))
    P = np.empty((lam.size, V_grid.size), complex)
    P[:, 0] = lam * V_grid[0]
    for j in range(1, V_grid.size):
        l2, v2 = _eig(base.at_speed(V_grid[j]))
        p2 = l2 * V_grid[j]
        pred = P[:, j - 1] if j < 2 else 2 * P[:, j - 1] - P[:, j - 2]
        scale = np.abs(P[:, j - 1])[:, None] + 1e-3
        mac = np.abs(vec.conj().T @ v2) ** 2
        cost = np.abs(pred[:, None] - p2[None, :]) / scale + (1.0 - mac)
        _, col = linear_sum_assignment(cost)
        P[:, j], vec = p2[col], v2[:, col]
    keep = P[:, 0].imag > 1e-9
    return Branches(V=V_grid, p=P[keep])


def _max_real(base: StateSpace, V: float) -> tuple[float, complex]:
    lam = np.linalg.eigvals(base.at_speed(V).A)
    i = int(np.argmax(lam.real))
    return float(lam[i].real), complex(lam[i])


def flutter_statespace(
    wing: Wing, V_max: float = 20.0, n: int = 200, tol: float = 1e-10, branches: bool = True
):
    """V_F where the largest real part of eig A(V) first crosses zero on the grid of n speeds up
    to V_max, refined by Brent's method; ``branches=False`` skips the tracked V-g branches."""
    V = np.linspace(V_max / n, V_max, n)
    base = build(wing)
    g = np.array([_max_real(base, v)[0] for v in V])
    br = statespace_branches(wing, V) if branches else None
    up = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]
    if not up.size:
        return FlutterResult("statespace", math.inf, math.nan, math.nan, wing, br, "none")
    j = up[0]
    VF = brent(lambda v: _max_real(base, v)[0], V[j], V[j + 1], xtol=tol, rtol=1e-14)
    lam = _max_real(base, VF)[1]
    kind = "divergence" if abs(lam.imag) < 1e-8 else "flutter"
    return FlutterResult("statespace", VF, abs(lam.imag), abs(lam.imag) * VF, wing, br, kind)


def _pk_roots(wing: Wing, red, V: float, k: float) -> np.ndarray:
    """Roots p (per τ) of M_s p² + (D_s − Q_I/k) p + (K_s − Q_R) = 0 with Q = Q(ik) exact."""
    Ms, Ds, Ks = structural(wing, red, V)
    Q = aero_matrix_theodorsen(wing, max(k, 1e-9))
    Minv = np.linalg.inv(Ms)
    Ke, De = Ks - Q.real, Ds - Q.imag / max(k, 1e-9)
    Acomp = np.zeros((4, 4))
    Acomp[0, 2] = Acomp[1, 3] = 1.0
    Acomp[2:4, 0:2], Acomp[2:4, 2:4] = -Minv @ Ke, -Minv @ De
    return np.linalg.eigvals(Acomp)


def _pk_mode(wing: Wing, red, V: float, k0: float, iters: int = 200) -> complex:
    """Converge one p-k root from the guess k0: k = Im p."""
    k = k0
    p = complex(0.0, k0)
    for _ in range(iters):
        roots = _pk_roots(wing, red, V, k)
        roots = roots[roots.imag >= -1e-12]
        p = roots[np.argmin(np.abs(roots.imag - k) + 0.1 * np.abs(roots.real))]
        if abs(p.imag - k) < 1e-12:
            break
        k = 0.5 * (k + abs(p.imag)) if _ > 50 else abs(p.imag)
    return p


def pk_branches(wing: Wing, V_grid) -> Branches:
    """p-k roots of the two structural modes over V (each continued from the previous speed)."""
    red = build(wing).aero.red
    V_grid = np.asarray(V_grid, dtype=float)
    Ms, _, Ks = structural(wing, red, V_grid[0])
    k = np.sort(np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(Ms, Ks)))))
    P = np.empty((2, V_grid.size), complex)
    V_prev = V_grid[0]
    for j, V in enumerate(V_grid):
        k *= V_prev / V  # k = ω b/U: the same frequency is a smaller k at a higher speed
        for i in range(2):
            p = _pk_mode(wing, red, V, k[i])
            k[i] = abs(p.imag)
            P[i, j] = p * V
        V_prev = V
    return Branches(V=V_grid, p=P)


def flutter_pk(wing: Wing, V_max: float = 20.0, n: int = 200, tol: float = 1e-10):
    """p-k flutter point: a tracked mode's Re p crosses zero, refined by Brent's method; a
    crossing at k = 0 (the mode has turned into a real root) is divergence."""
    V = np.linspace(V_max / n, V_max, n)
    br = pk_branches(wing, V)
    red = build(wing).aero.red
    best = None
    for i in range(2):
        re = br.p[i].real
        up = np.nonzero((re[:-1] < 0) & (re[1:] >= 0))[0]
        if up.size:
            j = up[0]
            k_guess = abs(br.p[i, j].imag) / V[j]

            def f(v, kg=k_guess):
                return _pk_mode(wing, red, v, kg).real

            VF = brent(f, V[j], V[j + 1], xtol=tol, rtol=1e-14)
            if best is None or VF < best[0]:
                best = (VF, abs(_pk_mode(wing, red, VF, k_guess).imag))
    if best is None:
        return FlutterResult("pk", math.inf, math.nan, math.nan, wing, br, "none")
    VF, kF = best
    return FlutterResult("pk", VF, kF, kF * VF, wing, br, "divergence" if kF < 1e-8 else "flutter")


def k_method(wing: Wing, k_grid=None):
    """k (U-g) method: for each k, S⁻¹(k² M_s + Q(ik)) q = Z q, Z = (1 + i g)/V². Flutter where
    the artificial damping g of a branch crosses zero upward as V grows (viscous ζ ignored)."""
    red = build(wing).aero.red
    Ms, _, _ = structural(wing, red, 1.0)
    S = np.diag([wing.omega_bar**2, 1.0])
    if k_grid is None:
        k_grid = np.geomspace(5.0, 0.01, 400)

    def Z(k):
        return np.linalg.eigvals(np.linalg.solve(S, k * k * Ms + aero_matrix_theodorsen(wing, k)))

    Zs = np.array([np.sort_complex(Z(k)) for k in k_grid])  # k-method roots are well separated
    Vb = 1.0 / np.sqrt(np.maximum(Zs.real, 1e-300))
    gb = Zs.imag / Zs.real
    best = None
    for i in range(2):
        ok = Zs[:, i].real > 0
        s = np.nonzero(ok[:-1] & ok[1:] & (gb[:-1, i] < 0) & (gb[1:, i] >= 0))[0]
        if s.size:
            j = s[0]

            def f(k, i=i):
                z = np.sort_complex(Z(k))[i]
                return z.imag / z.real

            kF = brent(f, k_grid[j + 1], k_grid[j], xtol=1e-13)
            z = np.sort_complex(Z(kF))[i]
            VF = 1.0 / math.sqrt(z.real)
            if best is None or VF < best[0]:
                best = (VF, kF)
    extra = {"k": np.asarray(k_grid), "V": Vb, "g": gb}
    if best is None:
        return FlutterResult("k", math.inf, math.nan, math.nan, wing, None, "none", extra)
    VF, kF = best
    return FlutterResult("k", VF, kF, kF * VF, wing, None, "flutter", extra)


def divergence_speed(wing: Wing) -> float:
    """Static divergence: det(S/V² − Q(0)) = 0, V_D = 1/√μ for the real positive eigenvalues μ of
    S⁻¹ Q(0) (C(0) = 1); inf when there is none."""
    S = np.diag([wing.omega_bar**2, 1.0])
    Q0 = aero_matrix(wing, 0.0, 1.0).real
    mu = np.linalg.eigvals(np.linalg.solve(S, Q0))
    pos = [m.real for m in mu if abs(m.imag) < 1e-12 and m.real > 0]
    return 1.0 / math.sqrt(max(pos)) if pos else math.inf


METHODS = {"statespace": flutter_statespace, "pk": flutter_pk, "k": lambda w, **kw: k_method(w)}


def flutter(wing: Wing, method: str = "statespace", **kw) -> FlutterResult:
    """The flutter point of a wing by one of :data:`METHODS`.

    Parameters
    ----------
    wing : Wing
        The wing (section or dimensional form), from :func:`~aeroelastic_ros.model.make_wing`.
    method : {"statespace", "pk", "k"}
        ``"statespace"``: where the largest real part of eig A(V) (the Laplace-domain model with
        Jones's indicial functions) first crosses zero; ``"pk"``: the p-k method with
        Theodorsen's exact C(k); ``"k"``: the U-g method.
    **kw
        Passed to the method: ``V_max`` (20), ``n`` (200 grid speeds), ``tol`` (1e-10) and, for
        ``"statespace"``, ``branches=False`` to skip tracking the V-g branches.

    Returns
    -------
    FlutterResult
        ``V_F`` (normal speed, per b ω_α), ``k_F``, ``omega_ratio_F`` = ω_F/ω_α and ``kind``
        (``"flutter"``, ``"divergence"`` or ``"none"`` below ``V_max``); ``U_F_m_s`` and
        ``omega_F_rad_s`` in SI for a dimensional wing.

    Raises
    ------
    ValueError
        If ``method`` is not one of :data:`METHODS`.

    Examples
    --------
    The paper's section (μ = 10, ω̄ = 0.5, r_α = 0.5, x_α = 0.125, a = −0.2, Λ = 15°, AR 6):

    >>> from aeroelastic_ros.model import make_wing
    >>> wing = make_wing({"mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
    ...                   "static_unbalance": 0.125, "elastic_axis": -0.2, "speed": 1.0,
    ...                   "sweep_deg": 15.0, "aspect_ratio": 6.0})
    >>> r = flutter(wing, branches=False)
    >>> r.kind, round(r.V_F, 3), round(r.k_F, 3)
    ('flutter', 1.68, 0.437)

    The embedded Goland wing, in m/s:

    >>> round(flutter(make_wing({}), branches=False).U_F_m_s, 1)
    137.2
    """
    if method not in METHODS:
        raise ValueError(f"parameter 'method' = {method!r} is invalid: allowed {sorted(METHODS)}")
    return METHODS[method](wing, **kw)


__all__ = [
    "Branches",
    "FlutterResult",
    "statespace_branches",
    "flutter_statespace",
    "pk_branches",
    "flutter_pk",
    "k_method",
    "divergence_speed",
    "METHODS",
    "flutter",
]
