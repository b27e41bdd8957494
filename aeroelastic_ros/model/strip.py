"""Section loads of the swept strip at span station η (Eqs. 11-16), as coefficient vectors.

Per ρU²b (lift, positive down, +h) and ρU²b² (moment, nose up) and with q = [ξ, α]:

    w   = w0·q + w1·q'                                   (Eq. 11, 3/4-chord downwash over U)
    L_a = −C W + Lk·q + Ld·q' + Lm·q''                   (Eqs. 6, 12, 13a-c)
    M_a = (1/2 + a) C W + Mk·q + Md·q' + Mm·q''          (Eqs. 14-16)

where W is the effective (lagged) downwash of Eq. 12; the reductions decide how W is formed.
All arrays are vectorised over η (last axis of length 2 holds the [ξ, α] coefficients).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import shapes
from .params import Wing


@dataclass(frozen=True)
class StripCoefficients:
    w0: np.ndarray
    w1: np.ndarray
    Lk: np.ndarray
    Ld: np.ndarray
    Lm: np.ndarray
    Mk: np.ndarray
    Md: np.ndarray
    Mm: np.ndarray


def strip_coefficients(wing: Wing, eta) -> StripCoefficients:
    """Eqs. 11-16 at stations η for the wing's C, a, Λ, ε, δ_r (MODEL.md "Section loads")."""
    f = shapes(np.atleast_1d(np.asarray(eta, dtype=float)))
    C, a, d, e = wing.C, wing.a, float(wing.delta_r), wing.eps
    t = np.tan(wing.sweep)
    z = np.zeros_like(f["fh"])

    def pair(x, y):
        return np.stack([x + z, y + z], axis=-1)

    w0 = pair(t * e * f["fh1"], f["fa"] + (0.5 - a) * t * e * f["fa1"])
    w1 = pair(f["fh"], (0.5 - a) * f["fa"])
    # L_nc1 = −C/2 (f_h ξ'' − a f_α α''), L_nc2 = −C/2 f_α α'
    Lm1 = pair(-0.5 * C * f["fh"], 0.5 * C * a * f["fa"])
    Ld2 = pair(z, -0.5 * C * f["fa"])
    # L_nc3 (Eq. 13c)
    Ld3 = pair(-0.5 * C * t * (d + 1) * e * f["fh1"], 0.5 * a * C * t * (d + 1) * e * f["fa1"])
    Lk3 = pair(
        -0.5 * C * t * d * t * e**2 * f["fh2"],
        -0.5 * C * t * d * e * f["fa1"] + 0.5 * a * C * t * d * t * e**2 * f["fa2"],
    )
    # M_nc3 = −C/4 t ε f_α' α − a L_nc3 − C/16 t [(δ+1) ε f_α' α' + δ t ε² f_α'' α]   (Eq. 15)
    Mk3 = pair(z, -0.25 * C * t * e * f["fa1"] - C / 16 * t * d * t * e**2 * f["fa2"]) - a * Lk3
    Md3 = pair(z, -C / 16 * t * (d + 1) * e * f["fa1"]) - a * Ld3
    Mm_nc = pair(z, -C / 16 * f["fa"])  # M_nc = −C/16 f_α α''
    # M_a = −(1/2 + a) L_c − a L_nc1 + (1/2 − a) L_nc2 + M_nc3 + M_nc   (Eq. 14)
    return StripCoefficients(
        w0=w0,
        w1=w1,
        Lk=Lk3,
        Ld=Ld2 + Ld3,
        Lm=Lm1,
        Mk=Mk3,
        Md=(0.5 - a) * Ld2 + Md3,
        Mm=-a * Lm1 + Mm_nc,
    )


__all__ = ["StripCoefficients", "strip_coefficients"]
