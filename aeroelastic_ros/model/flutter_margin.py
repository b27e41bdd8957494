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


def first_roots_above(coefs, x_min: float, x_max: float) -> np.ndarray:
    """:func:`_first_root_above` of each column of ``coefs`` (shape (deg + 1, k), numpy.polyfit
    order), in closed form for degrees 1 and 2 (the bootstrap's thousands of fits), else one by
    one; nan where a column has no real root in (x_min, x_max]."""
    C = np.asarray(coefs, dtype=float)
    if C.ndim == 1:
        C = C[:, None]
    if C.shape[0] > 3 or not (C[0] != 0).all():  # higher degree, or a degenerate leading term
        return np.array([_first_root_above(C[:, j], x_min, x_max) for j in range(C.shape[1])])
    if C.shape[0] == 2:
        r = (-C[1] / C[0])[None, :].astype(complex)
    else:
        a, b, c = C
        sq = np.sqrt(b.astype(complex) ** 2 - 4 * a * c)
        q = -0.5 * (b + np.where(b >= 0, 1.0, -1.0) * sq)  # no cancellation (Numerical Recipes)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.vstack([q / a, np.where(q != 0, c / q, 0.0)])
    real = np.abs(r.imag) <= 1e-9 * np.maximum(1.0, np.abs(r))
    x = np.where(real & (r.real > x_min) & (r.real <= x_max), r.real, np.inf)
    out = x.min(axis=0)
    return np.where(np.isfinite(out), out, np.nan)


def _fit_root(x, y, deg, x_min, x_max, n_boot, seed, weights=None):
    coef = np.polyfit(x, y, deg, w=weights)
    root = _first_root_above(coef, x_min, x_max)
    if not np.isfinite(root) or len(x) <= deg + 1 or n_boot <= 0:
        return root, root, root
    rng = np.random.default_rng(seed)
    fit = np.polyval(coef, x)
    resid = y - fit
    scale = np.sqrt(len(x) / (len(x) - deg - 1))
    # every replicate at once: the same draws, in the same order, as one choice() per replicate
    Yb = fit[:, None] + scale * rng.choice(resid, size=(n_boot, len(x)), replace=True).T
    roots = first_roots_above(np.polyfit(x, Yb, deg, w=weights), x_min, x_max)
    roots = roots[np.isfinite(roots)]
    if roots.size < 0.5 * n_boot:  # the fit often finds no crossing: no honest interval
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


__all__ = ["Prediction", "zw_margin", "first_roots_above", "damping_extrapolation", "zw_prediction"]
