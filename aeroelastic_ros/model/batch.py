"""The batch route: a whole response history on a τ grid, exact (MODEL.md "External loads").

:func:`simulate` runs a linear model in the real modal basis of A, x = T w with
T = [v_r, Re v_c, Im v_c] (one v_c per conjugate pair): each real mode, and each pair through
z = (c − i d)/2, is a first-order recurrence w_{k+1} = e^{λh} w_k + f_k, solved by
``scipy.signal.lfilter`` while the loads act and by the powers e^{λh k} after the last one ends;
the step forcing f_k of each load is the exact one of :mod:`stepping` (first-order and harmonic
hold, breakpoints honoured), projected onto the modes. A cubic-stiffness model, or an
ill-conditioned eigenbasis, goes step by step through :class:`stepping.Stepper`; both routes
give the same history (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .statespace import OUTPUTS, StateSpace
from .stepping import Stepper, _add_forcing, _discrete


@dataclass
class History:
    """A response history on the τ grid: states x (N, n), inputs u (N, 2), outputs (N, n_out)."""

    tau: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    model: StateSpace

    def __getitem__(self, name: str) -> np.ndarray:
        return self.y[:, OUTPUTS.index(name)]

    @property
    def t(self) -> np.ndarray:
        """Physical time t = τ b / U (s)."""
        return self.tau * self.model.wing.b / self.model.wing.U


def simulate(model: StateSpace, loads, tau_end: float, h: float, x0=None) -> History:
    """The response from τ = 0 to τ_end on a grid of step h (exact, breakpoints honoured).

    A linear model runs in the real modal basis of A: the step forcing of each load is formed
    once (over the steps it acts in) and the recurrence x_{k+1} = Φ x_k + F_k is solved per
    real eigenvalue, or conjugate pair, by a first-order filter (scipy.signal.lfilter, in C)
    while loads act, and by the powers of the multipliers e^{λh} after the last one ends. A
    cubic-stiffness model, or an ill-conditioned eigenbasis, steps with :class:`Stepper`; both
    routes give the same history (tested).

    Parameters
    ----------
    model : StateSpace
        The model at its wing's speed, from :func:`~aeroelastic_ros.model.build`.
    loads : Load or list of Load
        The external loads (:class:`~aeroelastic_ros.model.Blast`, the gusts); all traveling
        gusts of one run share one ``tau_w``.
    tau_end : float
        The last time, in τ = U t / b (> 0).
    h : float
        The step, in τ (> 0); ``floor(tau_end / h) + 1`` samples from τ = 0.
    x0 : array_like, optional
        The initial state (default: at rest).

    Returns
    -------
    History
        ``tau`` (N,), states ``x`` (N, n), inputs ``u`` (N, 2), outputs ``y`` (N, n_out) by name
        (``hist["xi"]``, ``hist["alpha"]``, see :data:`~aeroelastic_ros.model.OUTPUTS`) and
        the physical time ``t`` in s.

    Raises
    ------
    ValueError
        If ``tau_end`` or ``h`` is not finite and positive, or the loads' ``tau_w`` differ.

    Examples
    --------
    A blast (Eq. 30, r = 1) on the paper's section below its flutter speed; the modal route and
    the step-by-step one agree to round-off:

    >>> from aeroelastic_ros.model import Blast, build, make_wing
    >>> wing = make_wing({"mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
    ...                   "static_unbalance": 0.125, "elastic_axis": -0.2, "speed": 1.0,
    ...                   "sweep_deg": 15.0, "aspect_ratio": 6.0})
    >>> model, blast = build(wing), Blast(amplitude=0.02, tau_p=5.0)
    >>> hist = simulate(model, blast, tau_end=100.0, h=0.05)
    >>> hist.x.shape, round(float(abs(hist["xi"]).max()), 4)
    ((2001, 8), 0.0687)
    >>> steps = simulate_stepwise(model, [blast], hist.tau.size, 0.05)
    >>> bool(np.allclose(hist.x, steps.x, rtol=1e-9, atol=1e-12))
    True
    """
    if not (np.isfinite(tau_end) and tau_end > 0):
        raise ValueError(f"parameter 'tau_end' = {tau_end!r} is invalid: allowed (0, inf)")
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"parameter 'h' = {h!r} is invalid: allowed (0, inf)")
    loads = list(loads) if isinstance(loads, list | tuple) else [loads]
    tau_ws = {ld.tau_w for ld in loads if ld.tau_w is not None}
    if len(tau_ws) > 1:
        raise ValueError("loads with different traveling-gust parameters tau_w in one run")
    if tau_ws and model.tau_w not in tau_ws:
        model = model.with_gust(tau_ws.pop())
    n = int(np.floor(tau_end / h + 1e-9)) + 1
    if not model.wing.nonlinear:
        lam, Vec = np.linalg.eig(model.A)
        if np.linalg.cond(Vec) < 1e8:
            return _simulate_modal(model, loads, n, h, x0, lam, Vec)
    return simulate_stepwise(model, loads, n, h, x0)


def simulate_stepwise(model: StateSpace, loads, n: int, h: float, x0=None) -> History:
    """The batch history by the per-step :class:`Stepper` (n grid points)."""
    st = Stepper(model, h, x0)
    for ld in loads:
        st.add_load(ld)
    X = np.empty((n, model.n))
    Uu = np.empty((n, 2))
    X[0], Uu[0] = st.x, st.input()
    for k in range(1, n):
        X[k] = st.advance()
        Uu[k] = st.input()
    tau = np.arange(n) * h
    return History(tau=tau, x=X, u=Uu, y=model.outputs(X, Uu), model=model)


def _simulate_modal(model, loads, n, h, x0, lam, Vec) -> History:
    """The linear history in the real modal basis of A. Fresh pages and passes over memory
    cost more than the arithmetic here, so nothing of size (n, ·) is allocated but the results,
    in one block: x and u side by side with a column of ones (the outputs are then one product
    [x u 1] [C D y0]ᵀ), and the outputs, whose space holds the modal coordinates until the
    outputs overwrite them. One block also lets glibc keep it for the next call (its dynamic
    trim threshold is twice the largest block freed)."""
    from scipy.signal import lfilter

    d = _discrete(model, h)
    tau = np.arange(n) * h
    T, lam_r, lam_c = _real_modal_basis(lam, Vec)
    Tinv_t = np.linalg.inv(T).T
    ends = [ld.end for ld in loads]  # after the last load the response is free: rows >= K
    K = n if not all(map(math.isfinite, ends)) else int(np.searchsorted(tau, max(ends, default=0)))
    K = min(n, K + 3)
    ns, no = model.n, model.C.shape[0]
    buf = np.empty(n * (ns + 3 + no))  # one block: see the docstring
    xu1, Y = buf[: n * (ns + 3)].reshape(n, ns + 3), buf[n * (ns + 3) :].reshape(n, no)
    X, Uu = xu1[:, :ns], xu1[:, ns : ns + 2]
    w = Y[:, :ns]  # real modal coordinates of x0 and of each step's forcing
    Uu[:], w[:K], xu1[:, -1] = 0.0, 0.0, 1.0  # the rest is written before it is read
    if x0 is not None:
        w[0] = np.asarray(x0, float) @ Tinv_t
    for ld in loads:
        _add_forcing(w[1:K], Uu, ld, d, model, tau[:K], h, Tinv_t)
    nr, nc = lam_r.size, lam_c.size
    for j, mu in enumerate(np.exp(lam_r * h)):  # a real mode: a real first-order filter
        w[:K, j] = lfilter([1.0], [1.0, -mu], w[:K, j])
    for j, mu in enumerate(np.exp(lam_c * h)):  # a pair: z = (c − i d)/2, c = 2 Re z, d = −2 Im z
        c, dd = nr + j, nr + nc + j
        z = lfilter([1.0], [1.0, -mu], w[:K, c] - 1j * w[:K, dd])
        w[:K, c], w[:K, dd] = z.real, -z.imag
    if K < n:  # free: w_{K-1+j} = μ^j w_{K-1}
        last, m = w[K - 1].copy(), n - K
        w[K:, :nr] = _powers(lam_r * h, m, last[:nr])
        z = _powers(lam_c * h, m, last[nr : nr + nc] - 1j * last[nr + nc :])
        w[K:, nr : nr + nc] = z.real
        np.negative(z.imag, out=w[K:, nr + nc :])
    np.matmul(w, T.T, out=X)
    CDy = np.column_stack([model.C, model.D, model.y0])
    np.matmul(xu1, CDy.T, out=Y)  # y = C x + D u + y0; w is spent, Y may overwrite it
    return History(tau=tau, x=X, u=Uu, y=Y, model=model)


def _powers(lh: np.ndarray, m: int, scale) -> np.ndarray:
    """scale · e^{λh k} for k = 1 … m and each λh, shape (m, len(λh)): blocks of 256 running
    products (the filter's recursion, rounding ~√256 ε) times e^{λh·256 j} from ``exp`` (no
    accumulation across blocks), so the error stays near 1e-14 over any length. Formed per λh
    along k (a long inner loop) and returned transposed."""
    B = 256
    nb = -(-m // B)
    P0 = np.cumprod(np.broadcast_to(np.exp(lh)[:, None], (lh.size, B)), axis=1)
    Q = np.exp((B * lh)[:, None] * np.arange(nb)) * np.asarray(scale)[:, None]
    return (Q[:, :, None] * P0[:, None, :]).reshape(lh.size, nb * B)[:, :m].T


def _real_modal_basis(lam, Vec):
    """The real modal basis T = [v_r..., Re v_c..., Im v_c...] (one v_c per conjugate pair, the
    one with Im λ > 0) and the eigenvalues λ_r, λ_c: with x = Σ z_j v_j, x = T w for
    w = [z_r, 2 Re z_c, −2 Im z_c], so the recurrence runs in real arithmetic but for one
    complex filter per pair (half the work of filtering every complex mode)."""
    real, pairs = lam.imag == 0, lam.imag > 0  # LAPACK returns real eigenvalues exactly real
    T = np.hstack([Vec[:, real].real, Vec[:, pairs].real, Vec[:, pairs].imag])
    return np.ascontiguousarray(T), lam[real].real, lam[pairs]


__all__ = ["History", "simulate", "simulate_stepwise"]
