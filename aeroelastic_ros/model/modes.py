"""Assumed modes of the cantilever (Eqs. 18-19) and their span integrals.

Bending: the first clamped-free beam mode, β₁ the first root of 1 + cos β cosh β = 0
(MODEL.md rounds it to 0.5969π; the exact root 1.8751041 is used). Torsion: sin(πη/2).
Both are scaled to 1 at the tip, so ξ(τ), α(τ) are tip values; η = y/l, root at 0.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .roots import brent

BETA1 = brent(lambda b: 1.0 + np.cos(b) * np.cosh(b), 1.5, 2.5, xtol=1e-15)
_SIGMA = (np.cosh(BETA1) + np.cos(BETA1)) / (np.sinh(BETA1) + np.sin(BETA1))


def _bend_raw(eta, d=0):
    x = BETA1 * np.asarray(eta, dtype=float)
    ch, c, sh, s = np.cosh(x), np.cos(x), np.sinh(x), np.sin(x)
    terms = [
        (ch - c) - _SIGMA * (sh - s),
        (sh + s) - _SIGMA * (ch - c),
        (ch + c) - _SIGMA * (sh + s),
    ]
    return BETA1**d * terms[d]


_TIP = float(_bend_raw(1.0))


def f_h(eta, d: int = 0):
    """Bending mode f_h(η) and its derivatives d = 1, 2 (d/dη), f_h(1) = 1."""
    return _bend_raw(eta, d) / _TIP


def f_alpha(eta, d: int = 0):
    """Torsion mode f_α(η) = sin(πη/2) and its derivatives d = 1, 2, f_α(1) = 1."""
    x = 0.5 * np.pi * np.asarray(eta, dtype=float)
    k = 0.5 * np.pi
    return [np.sin(x), k * np.cos(x), -(k**2) * np.sin(x)][d]


def shapes(eta) -> dict:
    """Mode values, slopes and curvatures at η: keys fh, fh1, fh2, fa, fa1, fa2."""
    return {
        "fh": f_h(eta),
        "fh1": f_h(eta, 1),
        "fh2": f_h(eta, 2),
        "fa": f_alpha(eta),
        "fa1": f_alpha(eta, 1),
        "fa2": f_alpha(eta, 2),
    }


@lru_cache(maxsize=4)
def span_quadrature(n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on η ∈ [0, 1] (exact to ~1e-15 for these modes)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


@lru_cache(maxsize=1)
def integrals() -> dict:
    """Span integrals ∫f_h², ∫f_α², ∫f_h f_α, ∫f_h, ∫f_α over η ∈ [0, 1]."""
    eta, w = span_quadrature()
    fh, fa = f_h(eta), f_alpha(eta)
    return {
        "hh": float(w @ (fh * fh)),
        "aa": float(w @ (fa * fa)),
        "ha": float(w @ (fh * fa)),
        "h": float(w @ fh),
        "a": float(w @ fa),
    }


__all__ = ["BETA1", "f_h", "f_alpha", "shapes", "span_quadrature", "integrals"]
