"""Frequency-domain aerodynamic loads: the same strips with W → C(k) w (MODEL.md "Flutter").

For harmonic or exponential motion q e^{sτ}, F_aero = Q(s) q with

    Q(s) = Σ_j [pL_j (Lk + s Ld + s² Lm − C 𝒞 (w0 + s w1)),
                pM_j (Mk + s Md + s² Mm + (1/2 + a) C 𝒞 (w0 + s w1))]

where 𝒞 is Theodorsen's function (exact, or Jones's rational form). This route never forms the
lag states, so comparing it with :meth:`Aero.transfer` checks the state-space bookkeeping.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .indicial import theodorsen, theodorsen_jones
from .params import Wing
from .reduction import reduction
from .strip import strip_coefficients


@lru_cache(maxsize=64)
def _terms(wing: Wing) -> tuple[np.ndarray, ...]:
    """Q(s) = Q_k + s Q_d + s² Q_m + 𝒞 (Q_0 + s Q_1): the strip sums, once per wing."""
    red = reduction(wing)
    sc = strip_coefficients(wing, red.eta)
    cl, cm = -wing.C, (0.5 + wing.a) * wing.C

    def rows(lift, mom):
        return np.stack([red.pL @ lift, red.pM @ mom])

    return (rows(sc.Lk, sc.Mk), rows(sc.Ld, sc.Md), rows(sc.Lm, sc.Mm),
            rows(cl * sc.w0, cm * sc.w0), rows(cl * sc.w1, cm * sc.w1))  # fmt: skip


def aero_matrix(wing: Wing, s: complex, C_k: complex) -> np.ndarray:
    """Q(s) (2×2 complex) for a given value C_k of Theodorsen's function."""
    Qk, Qd, Qm, Q0, Q1 = _terms(wing)
    return Qk + s * (Qd + s * Qm) + C_k * (Q0 + s * Q1)


def aero_matrix_theodorsen(wing: Wing, k: float, exact: bool = True) -> np.ndarray:
    """Q(ik) with Theodorsen's exact C(k) (or Jones's approximation) at reduced frequency k."""
    C_k = theodorsen(k) if exact else theodorsen_jones(1j * k)
    return aero_matrix(wing, 1j * k, complex(C_k))


__all__ = ["aero_matrix", "aero_matrix_theodorsen"]
