"""One flight-test point in continuous turbulence, at model level (issue 20, items 3-4).

The wing's linear state space (MODEL.md; x' = A x + B u in τ = U t / b, u = [l_b, w_G], w_G the
gust velocity over U) is driven by a sampled vertical gust w_g(t) (m/s) through its gust input,
held over each sample (zero-order hold), and discretised exactly: with A_t = (U/b) A and
b_t = B[:, 1] / b (physical time), Φ = e^{A_t Δt}, Γ = ∫₀^Δt e^{A_t s} ds b_t. The recurrence runs
in the eigenbasis of Φ, one complex first-order filter per eigenvalue (scipy.signal.lfilter),
as :func:`~aeroelastic_ros.model.batch.simulate` does for the pulse loads.

:func:`structural_modes` gives the truth an identification is judged against: the two
oscillatory structural eigenvalues of A (physical s = λ U / b), with ζ = −Re s/|s|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import Wing
from .statespace import build

__all__ = ["TrueMode", "gust_response", "structural_modes"]


@dataclass(frozen=True)
class TrueMode:
    """An eigenvalue of A(V) in physical time: s = λ U / b."""

    s: complex

    @property
    def zeta(self) -> float:
        return float(-self.s.real / abs(self.s))

    @property
    def omega(self) -> float:
        """Damped frequency Im s, rad/s."""
        return float(abs(self.s.imag))

    @property
    def omega_n(self) -> float:
        return float(abs(self.s))


def structural_modes(wing: Wing) -> tuple[TrueMode, TrueMode]:
    """The two oscillatory structural modes (Im s > 0), lower damped frequency first.

    The lag and gust states give real poles, so the oscillatory ones are the structure's."""
    lam = np.linalg.eigvals(build(wing).A) * (wing.U / wing.b)
    osc = sorted((s for s in lam if s.imag > 1e-9 * abs(s)), key=lambda s: s.imag)
    if len(osc) != 2:
        raise ValueError(f"structural_modes: {len(osc)} oscillatory eigenvalues, expected 2")
    return TrueMode(complex(osc[0])), TrueMode(complex(osc[1]))


def _discrete_gust(wing: Wing, dt: float):
    from scipy.linalg import expm

    m = build(wing)
    per_s = wing.U / wing.b
    A = m.A * per_s
    b = m.B[:, 1] * per_s / wing.U  # w_G = w_g / U; d/dt = (U/b) d/dτ
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, b
    E = expm(M * dt)
    return m, E[:n, :n], E[:n, n]


def gust_response(wing: Wing, w_g, dt: float, outputs=("xi", "alpha")) -> np.ndarray:
    """Outputs (N, len(outputs)) of the wing, at rest at t = 0, driven by the gust samples
    ``w_g`` (m/s, sample k held over [k Δt, (k + 1) Δt)); row k is the output at t = k Δt.

    ``outputs`` are names of :data:`~aeroelastic_ros.model.OUTPUTS` without a direct gust term
    (ξ, α, ξ', α', h, ḣ, α̇); the state-space D is not applied."""
    from scipy.signal import lfilter

    w = np.asarray(w_g, dtype=float).ravel()
    if not np.isfinite(w).all():
        raise ValueError("gust_response: w_g must be finite")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"gust_response: dt = {dt!r} is invalid: allowed (0, inf)")
    m, Phi, Gam = _discrete_gust(wing, dt)
    idx = [m.output_index(o) for o in outputs]
    if np.any(m.D[idx, 1] != 0):
        raise ValueError("gust_response: an output with a direct gust term was asked for")
    C = m.C[idx]
    mu, V = np.linalg.eig(Phi)
    Vinv = np.linalg.inv(V)
    g = Vinv @ Gam
    Y = np.zeros((w.size, len(idx)))
    CV = C @ V
    # z_{k+1} = μ z_k + g w_k, z_0 = 0: filter the forcing delayed by one sample
    f = np.concatenate([[0.0], w[:-1]])
    for j in range(mu.size):
        if mu[j].imag < 0:
            continue  # its conjugate carries it (real outputs): doubled below
        z = lfilter([g[j]], [1.0, -mu[j]], f)
        factor = 1.0 if mu[j].imag == 0 else 2.0
        Y += factor * np.real(np.outer(z, CV[:, j]))
    return Y
