"""Flutter-speed prediction from subcritical damping: the flight-flutter-test instruments.

* :func:`damping_extrapolation` — fit the flutter mode's damping ratio ζ against the speed
  (polynomial in V, or in dynamic pressure ∝ V²) and take its first zero above the data;
* :func:`zw_margin` / :func:`zw_prediction` — Zimmerman & Weissenburger (1964) flutter margin of
  the two coupled modes with decay rates β_i = ζ_i ω_i and damped frequencies ω_i:

      F = [(ω₂² − ω₁²)/2 + (β₂² − β₁²)/2]² + 4 β₁ β₂ [(ω₂² + ω₁²)/2 + 2 ((β₂ + β₁)/2)²]
          − [((β₂ − β₁)/(β₂ + β₁)) (ω₂² − ω₁²)/2 + 2 ((β₂ + β₁)/2)²]²

  F > 0 is stable, F = 0 at flutter, and for a two-degree-of-freedom system with quasi-steady
  aerodynamics F is a quadratic in dynamic pressure q: fit F(q) and take its root.

Each returns the predicted speed and a 95 % interval from a residual bootstrap of the fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Prediction:
    V_F: float  # predicted flutter speed, in the units of the speeds given
    lower: float
    upper: float
    method: str
    n_points: int

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.V_F))


def zw_margin(beta1, omega1, beta2, omega2):
    """Zimmerman-Weissenburger flutter margin F for two modes (decay rates β > 0 stable)."""
    b1, w1, b2, w2 = (np.asarray(x, dtype=float) for x in (beta1, omega1, beta2, omega2))
    bs, bd = 0.5 * (b2 + b1), 0.5 * (b2 - b1)
    dw = 0.5 * (w2**2 - w1**2)
    sw = 0.5 * (w2**2 + w1**2)
    return (
        (dw + 0.5 * (b2**2 - b1**2)) ** 2
        + 4 * b1 * b2 * (sw + 2 * bs**2)
        - ((bd / bs) * dw + 2 * bs**2) ** 2
    )


def _first_root_above(coef, x_min: float, x_max: float) -> float:
    """Smallest real root of the polynomial (numpy.polyfit order) in (x_min, x_max]."""
    roots = np.roots(coef)
    real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
    real = np.sort(real[(real > x_min) & (real <= x_max)])
    return float(real[0]) if real.size else float("nan")


def _fit_root(x, y, deg, x_min, x_max, n_boot, seed, weights=None):
    coef = np.polyfit(x, y, deg, w=weights)
    root = _first_root_above(coef, x_min, x_max)
    if not np.isfinite(root) or len(x) <= deg + 1 or n_boot <= 0:
        return root, root, root
    rng = np.random.default_rng(seed)
    resid = y - np.polyval(coef, x)
    scale = np.sqrt(len(x) / (len(x) - deg - 1))
    roots = []
    for _ in range(n_boot):
        yb = np.polyval(coef, x) + scale * rng.choice(resid, size=len(x), replace=True)
        r = _first_root_above(np.polyfit(x, yb, deg, w=weights), x_min, x_max)
        if np.isfinite(r):
            roots.append(r)
    if len(roots) < 0.5 * n_boot:  # the fit often finds no crossing: no honest interval
        return root, float("nan"), float("nan")
    lo, hi = np.percentile(roots, [2.5, 97.5])
    return root, float(min(lo, root)), float(max(hi, root))


def damping_extrapolation(V, zeta, deg: int = 2, in_pressure: bool = True, V_max_factor=3.0,
                          n_boot: int = 400, seed: int = 0) -> Prediction:  # fmt: skip
    """Fit ζ(V) (or ζ(q), q ∝ V²) with a polynomial of degree ``deg`` and extrapolate to ζ = 0."""
    V, zeta = np.asarray(V, float), np.asarray(zeta, float)
    ok = np.isfinite(V) & np.isfinite(zeta)
    V, zeta = V[ok], zeta[ok]
    if V.size < deg + 1:
        raise ValueError(f"damping extrapolation needs at least {deg + 1} speeds, got {V.size}")
    x = V**2 if in_pressure else V
    xm, xM = x.max(), (V_max_factor * V.max()) ** (2 if in_pressure else 1)
    r, lo, hi = _fit_root(x, zeta, min(deg, V.size - 1), xm, xM, n_boot, seed)
    f = np.sqrt if in_pressure else (lambda v: v)
    return Prediction(float(f(r)), float(f(lo)), float(f(hi)), "damping", int(V.size))


def zw_prediction(V, beta1, omega1, beta2, omega2, V_max_factor=3.0, n_boot: int = 400,
                  seed: int = 0) -> Prediction:  # fmt: skip
    """Fit the ZW margin F as a quadratic in q ∝ V² and take its first zero above the data."""
    V = np.asarray(V, float)
    F = zw_margin(beta1, omega1, beta2, omega2)
    ok = np.isfinite(V) & np.isfinite(F)
    if ok.sum() < 3:
        raise ValueError(f"the flutter margin needs at least 3 speeds, got {int(ok.sum())}")
    q = V[ok] ** 2
    Fn = F[ok] / np.max(np.abs(F[ok]))
    r, lo, hi = _fit_root(q, Fn, 2, q.max(), (V_max_factor * V[ok].max()) ** 2, n_boot, seed)
    return Prediction(float(np.sqrt(r)), float(np.sqrt(lo)), float(np.sqrt(hi)), "zw", int(q.size))
