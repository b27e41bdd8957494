"""Exact stepping of x' = A x + B u for the loads of :mod:`loads`.

Over a step of length h, with u(τ_a + s) = c0 + c1 s + Σ (cc cos Ωs + cs sin Ωs):

    x(τ_a + h) = Φ x + G0 c0 + G1 c1 + Σ (Hc(Ω) cc + Hs(Ω) cs)
    Φ = e^{Ah},  G0 = ∫₀ʰ e^{A(h−σ)} B dσ,  G1 = ∫₀ʰ e^{A(h−σ)} B σ dσ

all read off one block matrix exponential (Van Loan). The polynomial part is the first-order
hold (FOH), exact for the piecewise-linear blast loads; the harmonic part makes the 1-cosine gust
exact as well. Steps are split at load breakpoints, so events need not sit on the grid.

With cubic stiffness the nonlinear force f = −f_c(q) is a further input held first-order over
the step (an implicit trapezoidal FOH): the linear part stays exact, the nonlinear part converges
as h². The step is x₁ = x_lin + G0n f₀ + (G1n/h)(f₁ − f₀) with f₁ = f(q₁), q₁ = x₁[ξ, α]: two
equations in the two unknowns q₁, solved by Newton's method with the analytic Jacobian
I − (G1n/h)[q] diag(−3 k q₁²) on Python floats (:func:`_cubic_step`), to |Δq| ≤ 1e-14 (1 + |q|).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .loads import Load, LoadSet, Piece
from .statespace import StateSpace


class Discrete:
    """The exact discretisation of (A, B) over one step h."""

    def __init__(self, A: np.ndarray, B: np.ndarray, h: float, B_nl: np.ndarray | None = None):
        from scipy.linalg import expm  # here, not at import: the flutter commands never step

        n, m0 = B.shape
        Bf = B if B_nl is None else np.hstack([B, B_nl])
        m = Bf.shape[1]
        M = np.zeros((n + 2 * m, n + 2 * m))
        M[:n, :n], M[:n, n : n + m], M[n : n + m, n + m :] = A, Bf, np.eye(m)
        E = expm(M * h)
        self.A, self.B, self.h = A, B, h
        self.Phi = np.ascontiguousarray(E[:n, :n])
        self.G0 = np.ascontiguousarray(E[:n, n : n + m0])
        self.G1 = np.ascontiguousarray(E[:n, n + m : n + m + m0])
        if B_nl is not None:  # the cubic-stiffness input
            self.G0n = np.ascontiguousarray(E[:n, n + m0 : n + m])
            self.G1n = np.ascontiguousarray(E[:n, n + m + m0 :])
            P = self.G1n / h  # x₁ = x_lin + G0n f₀ + P (f₁ − f₀)
            self.Gn = np.ascontiguousarray(np.hstack([self.G0n - P, P]))  # · [f₀, f₁]
            self.nl = (*self.G0n[0:2].ravel().tolist(), *P[0:2].ravel().tolist())
            self.p_abs = float(np.abs(P[0:2]).sum())  # for the Newton error bound
            self._f = np.zeros(4)  # [f₀, f₁] of the step being taken (scratch)
        self._harm: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def harmonic(self, om: float) -> tuple[np.ndarray, np.ndarray]:
        """Hc, Hs for a harmonic input of frequency Ω (per τ)."""
        if om not in self._harm:
            from scipy.linalg import expm

            n, m = self.B.shape
            M = np.zeros((n + 2 * m, n + 2 * m))
            M[:n, :n], M[:n, n : n + m] = self.A, self.B
            M[n : n + m, n + m :], M[n + m :, n : n + m] = -om * np.eye(m), om * np.eye(m)
            E = expm(M * self.h)
            self._harm[om] = (E[:n, n : n + m].copy(), -E[:n, n + m :].copy())
        return self._harm[om]

    def apply(self, x: np.ndarray, pc: Piece | None) -> np.ndarray:
        """x after one step under the input piece (None: no input)."""
        y = self.Phi @ x
        if pc is None:
            return y
        y += self.G0 @ pc.c0 + self.G1 @ pc.c1
        for om, cc, cs in pc.harmonics:
            Hc, Hs = self.harmonic(om)
            y += Hc @ cc + Hs @ cs
        return y


class Stepper:
    """Per-step integration of one model: the state, its τ, and the loads it is under.

    ``advance()`` moves one nominal step (splitting at breakpoints); ``step_foh(u0, u1)`` is the
    plain first-order hold between input samples; ``set_model()`` changes V or Λ mid-run with
    displacements and physical rates continuous (ξ', α' rescaled by U_old/U_new; the aerodynamic
    and gust states are kept).
    """

    def __init__(self, model: StateSpace, h: float, x0=None, tau0: float = 0.0):
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"parameter 'h' = {h!r} is invalid: allowed (0, inf)")
        self.model, self.h = model, float(h)
        self.disc = _discrete(model, self.h)
        self.x = np.zeros(model.n) if x0 is None else np.array(x0, dtype=float)
        self.tau = float(tau0)
        self.loads = LoadSet()
        self._block = None
        self._k = _cubic_k(model)

    def _disc(self, length: float) -> Discrete:
        if abs(length - self.h) <= 1e-12 * self.h:
            return self.disc
        return _cached_disc(self.model, round(length, 15))

    def _step(self, length: float, pc: Piece | None, forcing=None) -> None:
        d = self._disc(length)
        x_lin = d.apply(self.x, pc) if forcing is None else d.Phi @ self.x + forcing
        if not self.model.wing.nonlinear:
            self.x = x_lin
            return
        self.x = _cubic_step(d, self._k, x_lin, self.x)

    def add_load(self, load: Load) -> None:
        """Add a load; a gust whose τ_w differs from the model's switches the gust function,
        which is refused while another gust with a different τ_w is still acting."""
        if load.tau_w is not None and load.tau_w != self.model.tau_w:
            busy = [ld for ld in self.loads.loads if ld.tau_w is not None and ld.end > self.tau]
            if busy:
                raise ValueError(
                    f"parameter 'tau_w' = {load.tau_w!r} is invalid while a gust with "
                    f"tau_w = {busy[0].tau_w!r} is acting: allowed {busy[0].tau_w!r} until it ends"
                )
            self.set_model(self.model.with_gust(load.tau_w))
        self.loads.add(load)
        self._block = None

    BLOCK = 256  # nominal steps whose load forcing is formed at once (vectorised)

    def _new_block(self) -> None:
        """Drop the finished loads and form the forcing of the next BLOCK steps from now."""
        self.loads.drop_finished(self.tau)
        tau = self.tau + np.arange(self.BLOCK + 1) * self.h
        F, U = np.zeros((self.BLOCK, self.model.n)), np.zeros((self.BLOCK + 1, 2))
        for ld in self.loads.loads:
            _add_forcing(F, U, ld, self.disc, self.model, tau, self.h)
        self._block = [F, U, 0, tau]

    def _next_forcing(self) -> np.ndarray:
        """The zero-state load response over the next nominal step, from a block formed by the
        same vectorised code as the batch API (so per-step and batch agree exactly)."""
        if self._block is None or self._block[2] >= self.BLOCK:
            self._new_block()
        F, _, i, tau = self._block
        self._block[2] = i + 1
        self._tau_next = tau[i + 1]
        return F[i]

    def advance(self, h: float | None = None, extra: np.ndarray | None = None) -> np.ndarray:
        """Advance by h (default the nominal step) under the current loads; returns x.

        ``extra``: a further zero-state forcing over this nominal step (e.g. a continuous
        turbulence input held first-order, :meth:`gust_forcing`), added to the loads'."""
        if extra is not None and h is not None:
            raise ValueError("Stepper.advance: an extra forcing is for the nominal step only")
        if h is None and self.loads:
            f = self._next_forcing()
            self._step(self.h, None, f if extra is None else f + extra)
            self.tau = self._tau_next
            return self.x
        self._block = None
        h = self.h if h is None else h
        ta, tb = self.tau, self.tau + h
        if not self.loads:
            self._step(h, None, extra)
        else:
            cuts = self.loads.breakpoints_in(ta, tb)
            for t0, t1 in zip([ta, *cuts], [*cuts, tb], strict=True):
                pc = self.loads.piece(t0, probe=0.5 * (t0 + t1))
                self._step(t1 - t0, None if pc.zero else pc)
            self.loads.drop_finished(tb)
        self.tau = tb
        return self.x

    def gust_forcing(self, u0, u1) -> np.ndarray:
        """The zero-state response over one nominal step to a gust input w_G going linearly
        from u0 to u1 (scalars, or (N,) for N steps: rows): G0 u0 + G1 (u1 − u0)/h on the gust
        column, element by element (so one step and N at once round alike)."""
        g0, g1 = self.disc.G0[:, 1], self.disc.G1[:, 1]
        return np.multiply.outer(u0, g0) + np.multiply.outer((u1 - u0) / self.h, g1)

    def run(self, n: int, extra=None, u_extra=None) -> tuple[np.ndarray, np.ndarray]:
        """``n`` nominal steps at once: the states after each (n, n_x) and the outputs there
        (n, n_out), bit for bit those of ``n`` calls of :meth:`advance` and :meth:`outputs`
        (with ``extra`` (n, n_x): ``advance(extra=extra[k])``, and ``u_extra`` (n, 2) added to
        the input of the outputs after step k).

        The same floating-point operations in the same order: one matrix-vector product
        ``Φ x`` per step (plus the block's forcing row while loads act), then the outputs row
        by row as one product each (a stacked ``matmul``: the BLAS routine a single state
        gets, not the matrix product of the whole history, whose rounding differs). What is
        saved is Python's per-call overhead; a cubic-stiffness model adds the same Newton solve
        (:func:`_cubic_step`) after each step's linear part, as :meth:`advance` does.
        """
        m = self.model
        U = np.zeros((n, 2))
        cubic = m.wing.nonlinear
        disc, kc = self.disc, self._k
        Phi, h, k = self.disc.Phi, self.h, 0
        B = np.empty((n + 1, m.n))  # B[0] = x now, B[k + 1] = x after step k
        B[0] = self.x
        dot = Phi.dot  # Φ.dot(x): the gemv of Φ @ x, with less overhead per call
        while k < n and self.loads:  # advance()'s forcing-block branch: x = Φ x + F[i]
            if self._block is None or self._block[2] >= self.BLOCK:
                self._new_block()
            F, Ub, i, taus = self._block
            j = min(self.BLOCK - i, n - k) if self.loads else 1  # none left: one step, as advance()
            rows = list(B[k : k + j + 1])
            if extra is None:
                for x, f, out in zip(rows[:-1], F[i : i + j], rows[1:], strict=True):
                    dot(x, out)
                    out += f
                    if cubic:
                        _cubic_step(disc, kc, out, x)
            else:  # advance(extra=e): x = Φ x + (F[i] + e), then the cubic part
                for x, f, e, out in zip(rows[:-1], F[i : i + j], extra[k : k + j], rows[1:],
                                        strict=True):  # fmt: skip
                    dot(x, out)
                    out += f + e
                    if cubic:
                        _cubic_step(disc, kc, out, x)
            U[k : k + j] = Ub[i + 1 : i + j + 1]  # input() after each step
            self._block[2] = i + j
            self.tau = self._tau_next = taus[i + j]
            self.x = B[k + j].copy()
            k += j
        if k < n:  # no load: advance()'s plain branch, x = Φ x, τ = τ + h, u = 0
            self._block = None
            rows, tau = list(B[k:]), self.tau
            if extra is None:
                for x, out in zip(rows[:-1], rows[1:], strict=True):
                    dot(x, out)
                    if cubic:
                        _cubic_step(disc, kc, out, x)
            else:  # advance(extra=e): x = Φ x + e, then the cubic part
                for x, e, out in zip(rows[:-1], extra[k:], rows[1:], strict=True):
                    dot(x, out)
                    out += e
                    if cubic:
                        _cubic_step(disc, kc, out, x)
            for _ in range(n - k):
                tau = tau + h
            self.x, self.tau = B[n].copy(), tau
        X = B[1:]
        if u_extra is not None:
            U += u_extra
        Y = np.matmul(X[:, None, :], m.C.T)[:, 0] + np.matmul(U[:, None, :], m.D.T)[:, 0] + m.y0
        if cubic:  # outputs()'s last term, row by row
            Y = Y + np.matmul(m.cubic_force(X)[:, None, :], m.D_nl.T)[:, 0]
        return X, Y

    def save(self) -> tuple:
        """The integration state (x, τ, loads, forcing block), for :meth:`restore`."""
        block = None if self._block is None else list(self._block)
        tau_next = self.__dict__.get("_tau_next")
        return self.x.copy(), self.tau, list(self.loads.loads), block, tau_next

    def restore(self, saved: tuple) -> None:
        """Back to a :meth:`save`d state (same model)."""
        x, self.tau, loads, block, tau_next = saved
        self.x, self.loads = x.copy(), LoadSet(loads)
        self._block = None if block is None else list(block)
        if tau_next is not None:
            self._tau_next = tau_next

    def step_foh(self, u0, u1) -> np.ndarray:
        """One nominal step with u linear from u0 to u1 (first-order hold, linear model only)."""
        u0 = np.asarray(u0, dtype=float)
        self.x = self.disc.Phi @ self.x + self.disc.G0 @ u0 + self.disc.G1 @ ((u1 - u0) / self.h)
        self.tau += self.h
        return self.x

    def input(self) -> np.ndarray:
        """u(τ⁺) now (right limit)."""
        if self._block is not None and self._block[2] <= self.BLOCK:
            return self._block[1][self._block[2]]
        return self.loads.piece(self.tau).at(0.0) if self.loads else np.zeros(2)

    def outputs(self) -> np.ndarray:
        """All outputs (:data:`OUTPUTS`) at the current τ."""
        return self.model.outputs(self.x, self.input())

    @staticmethod
    def prepare(model: StateSpace, h: float) -> Discrete:
        """The discretisation :meth:`set_model` needs, formed ahead (e.g. off a real-time loop)."""
        return _discrete(model, float(h))

    def set_model(self, model: StateSpace, h: float | None = None, disc=None) -> None:
        """Switch to another model (new V, Λ or τ_w), keeping h, ḣ, α̇ and the lag states;
        ``disc`` from :meth:`prepare` avoids the matrix exponential here."""
        ratio = self.model.wing.U / model.wing.U
        self.x[2:4] *= ratio
        self._block = None
        self.model = model
        self._k = _cubic_k(model)
        self.h = self.h if h is None else float(h)
        if disc is not None and (disc.A is not model.A or abs(disc.h - self.h) > 1e-15 * self.h):
            raise ValueError("set_model: the prepared discretisation is for another model or h")
        self.disc = disc if disc is not None else _discrete(model, self.h)

    def reset(self) -> None:
        self.x[:] = 0.0
        self.loads = LoadSet()
        self._block = None


def _cubic_k(model: StateSpace) -> tuple[float, float]:
    """k of f = −k q³ (the cubic force per unit q³): (β_ξ (ω̄/V)², β_α / V²)."""
    if not model.wing.nonlinear:
        return 0.0, 0.0
    ka, kb = (-model.cubic_force(np.ones(2))).tolist()
    return ka, kb


def _cubic_step(d: Discrete, k: tuple[float, float], y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The cubic force's part of one step, in place on y = x_lin (the exact linear step from x).

    Solves q₁ = b + P (f(q₁) − f₀) for q₁ = (ξ, α) after the step, b = x_lin[q] + G0n[q] f₀,
    P = G1n[q] / h, f(q) = −k q³, by Newton with the analytic Jacobian J = I + 3 P diag(k q₁²)
    (2×2, Cramer's rule), from q₁ = b; then y += [G0n − G1n/h, G1n/h] · [f₀, f₁]. Pure Python
    floats: a few µs, against some 20 µs for the numpy fixed point it replaces."""
    ka, kb = k
    if ka == 0.0:  # cubic pitch only: f_ξ ≡ 0, one scalar equation in α₁
        return _cubic_one(d, kb, y, x, 1)
    if kb == 0.0:  # cubic plunge only
        return _cubic_one(d, ka, y, x, 0)
    a00, a01, a10, a11, p00, p01, p10, p11 = d.nl
    xa, xb = x.item(0), x.item(1)
    f0a, f0b = -ka * xa * xa * xa, -kb * xb * xb * xb
    ba = y.item(0) + a00 * f0a + a01 * f0b
    bb = y.item(1) + a10 * f0a + a11 * f0b
    qa, qb = ba, bb
    c = 6.0 * d.p_abs * (abs(ka) + abs(kb))  # |r''| ≤ c max|q|: the Newton error bound's constant
    for _ in range(50):
        fa, fb = -ka * qa * qa * qa - f0a, -kb * qb * qb * qb - f0b  # f(q) − f₀
        ra = qa - ba - p00 * fa - p01 * fb
        rb = qb - bb - p10 * fa - p11 * fb
        da, db = 3.0 * ka * qa * qa, 3.0 * kb * qb * qb  # −∂f/∂q
        j00, j01, j10, j11 = 1.0 + p00 * da, p01 * db, p10 * da, 1.0 + p11 * db
        det = j00 * j11 - j01 * j10
        sa, sb = (ra * j11 - j01 * rb) / det, (j00 * rb - j10 * ra) / det
        qa, qb = qa - sa, qb - sb
        s, q = abs(sa) + abs(sb), abs(qa) + abs(qb)
        # error left after this step ≲ ‖J⁻¹‖ ½|r''| s² (Kantorovich; ‖J⁻¹‖ ≤ 2 here): stop below
        # the tolerance, or when the step itself is (rounding level)
        if c * (q + s) * s * s <= 1e-14 * (1.0 + q) or s <= 1e-14 * (1.0 + q):
            break
    v = d._f
    v[0], v[1], v[2], v[3] = f0a, f0b, -ka * qa * qa * qa, -kb * qb * qb * qb
    y += d.Gn.dot(v)
    return y


def _cubic_one(d: Discrete, k: float, y: np.ndarray, x: np.ndarray, i: int) -> np.ndarray:
    """:func:`_cubic_step` with one cubic coordinate q_i (the other's force is 0): Newton on
    r(q) = q − b_i − P_ii (f(q) − f₀), r' = 1 + 3 P_ii k q², from q = b_i; the same stop."""
    a, p = d.nl[3 * i], d.nl[4 + 3 * i]  # G0n[i, i], P[i, i]: the columns of the force on q_i
    xi = x.item(i)
    f0 = -k * xi * xi * xi
    b = y.item(i) + a * f0
    q = b
    c = 6.0 * d.p_abs * abs(k)
    for _ in range(50):
        qq = q * q
        step = (q - b - p * (-k * qq * q - f0)) / (1.0 + 3.0 * p * k * qq)
        q -= step
        s, m = abs(step), abs(q)
        if c * (m + s) * s * s <= 1e-14 * (1.0 + m) or s <= 1e-14 * (1.0 + m):
            break
    v = d._f
    if i == 1:
        v[0], v[1], v[2], v[3] = 0.0, f0, 0.0, -k * q * q * q
    else:
        v[0], v[1], v[2], v[3] = f0, 0.0, -k * q * q * q, 0.0
    y += d.Gn.dot(v)
    return y


def _discrete(model: StateSpace, h: float) -> Discrete:
    return Discrete(model.A, model.B, h, model.B_nl if model.wing.nonlinear else None)


@lru_cache(maxsize=256)
def _cached_disc(model: StateSpace, h: float) -> Discrete:
    return _discrete(model, h)


def _add_forcing(F, Uu, ld: Load, d: Discrete, model, tau, h, P=None) -> None:
    """Add one load's zero-state response over each step to F (times P, if given: modal
    coordinates) and its u(τ_k⁺) to Uu; only the steps around [start, end] are visited."""
    k0 = max(int(np.searchsorted(tau, ld.start, "right")) - 2, 0)
    k1 = min(int(np.searchsorted(tau, ld.end, "left")) + 2, tau.size)  # samples k0 … k1 − 1
    if k1 - k0 >= 2:
        _add_span(F[k0 : k1 - 1], Uu[k0:k1], ld, d, model, tau[k0:k1], h, P)


def _add_span(F, Uu, ld: Load, d: Discrete, model, tau, h, P) -> None:
    n = tau.size
    Uu += ld.value(tau + 1e-12 * np.maximum(1.0, np.abs(tau)))
    ta, tb = tau[:-1], tau[1:]
    tol = 1e-12 * np.maximum(1.0, np.abs(tb))
    cut = np.zeros(n - 1, bool)
    for p in ld.breakpoints():
        cut |= (p - ta > tol) & (tb - p > tol)
    mid = 0.5 * (ta + tb)
    whole = ~cut & (mid >= ld.start) & (mid < ld.end)
    if whole.any():
        c0, c1, harm = ld.coefficients(ta[whole])
        f = c0 @ d.G0.T + c1 @ d.G1.T
        for om, cc, cs in harm:
            Hc, Hs = d.harmonic(om)
            f += cc @ Hc.T + cs @ Hs.T
        F[whole] += f if P is None else f @ P
    one = LoadSet([ld])
    for k in np.nonzero(cut)[0]:  # steps a breakpoint falls inside: split them
        x = np.zeros(model.n)
        cuts = one.breakpoints_in(ta[k], tb[k])
        for t0, t1 in zip([ta[k], *cuts], [*cuts, tb[k]], strict=True):
            pc = one.piece(t0, probe=0.5 * (t0 + t1))
            sub = d if abs(t1 - t0 - h) <= 1e-12 * h else _cached_disc(model, round(t1 - t0, 15))
            x = sub.apply(x, None if pc.zero else pc)
        F[k] += x if P is None else x @ P


def __getattr__(name: str):
    """The batch API (:func:`simulate`, :class:`History`) lives in :mod:`batch`; old imports
    from here keep working."""
    if name in ("History", "simulate", "simulate_stepwise"):
        from . import batch

        return getattr(batch, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Discrete", "Stepper"]
