"""Indicial functions and their frequency responses.

* Wagner's φ(τ) in Jones's approximation (Eq. 12): 1 − 0.165 e^{−0.0455τ} − 0.335 e^{−0.3τ};
* Küssner's ψ(τ) (gusts): 1 − 0.5 e^{−0.13τ} − 0.5 e^{−τ};
* Theodorsen's exact C(k) = H₁⁽²⁾(k) / (H₁⁽²⁾(k) + i H₀⁽²⁾(k)) and Jones's
  C(k) = 0.5 + Σ ψ_i ε_i/(ik + ε_i) (MODEL.md "Flutter");
* the traveling-gust indicial function (MODEL.md "External loads"): the exponential coefficients
  and rates are blended linearly in τ_w between Küssner (τ_w = 1) and Wagner (τ_w → 0),
  ψ_w(τ) = 1 − Σ_k A_k(τ_w) e^{−b_k(τ_w) τ}, A_k = τ_w A_k^K + (1−τ_w) A_k^W, same for b_k.
  This is our documented engineering blend with exactly the two required limits, not a result
  from the literature; ψ_w(0) = (1 − τ_w)/2 is the share of the chord struck at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JONES_PSI = np.array([0.165, 0.335])
JONES_EPS = np.array([0.0455, 0.3])
KUSSNER_PSI = np.array([0.5, 0.5])
KUSSNER_EPS = np.array([0.13, 1.0])


def wagner_jones(tau):
    """Wagner's function in Jones's approximation, φ(τ)."""
    t = np.asarray(tau, dtype=float)
    return 1.0 - JONES_PSI[0] * np.exp(-JONES_EPS[0] * t) - JONES_PSI[1] * np.exp(-JONES_EPS[1] * t)


def kussner(tau):
    """Küssner's function in its two-exponential form, ψ(τ)."""
    return gust_indicial(1.0).value(tau)


def theodorsen(k):
    """Theodorsen's exact C(k) for reduced frequency k > 0 (ω b / U)."""
    from scipy.special import hankel2  # here: scipy.special costs ~0.4 s to import

    k = np.asarray(k, dtype=float)
    h1, h0 = hankel2(1, k), hankel2(0, k)
    return h1 / (h1 + 1j * h0)


def theodorsen_jones(s):
    """Jones's rational C at Laplace variable s (s = ik on the imaginary axis)."""
    s = np.asarray(s, dtype=complex)
    return 0.5 + sum(p * e / (s + e) for p, e in zip(JONES_PSI, JONES_EPS, strict=True))


@dataclass(frozen=True)
class GustIndicial:
    """ψ_w(τ) = 1 − Σ_k A_k e^{−b_k τ}: A (2,), b (2,); ψ_w(0) = 1 − ΣA."""

    A: np.ndarray
    b: np.ndarray

    @property
    def direct(self) -> float:
        return float(1.0 - self.A.sum())

    def value(self, tau):
        t = np.asarray(tau, dtype=float)[..., None]
        return 1.0 - (self.A * np.exp(-self.b * t)).sum(axis=-1)


def gust_indicial(tau_w: float = 1.0) -> GustIndicial:
    """The traveling-gust indicial function; τ_w = 1 Küssner, τ_w → 0 Wagner (Jones)."""
    if not (0.0 < tau_w <= 1.0) or not np.isfinite(tau_w):
        raise ValueError(f"parameter 'tau_w' = {tau_w!r} is invalid: allowed (0, 1]")
    A = tau_w * KUSSNER_PSI + (1.0 - tau_w) * JONES_PSI
    b = tau_w * KUSSNER_EPS + (1.0 - tau_w) * JONES_EPS
    return GustIndicial(A=A, b=b)


__all__ = [
    "JONES_PSI",
    "JONES_EPS",
    "KUSSNER_PSI",
    "KUSSNER_EPS",
    "wagner_jones",
    "kussner",
    "theodorsen",
    "theodorsen_jones",
    "GustIndicial",
    "gust_indicial",
]
