"""Continuation of a flutter root in a wing parameter: A(V) as a polynomial in 1/V, the first
up-crossing of its growth rate found from a guess and checked against the full solve's grid.

* M_s, the aerodynamic operator and the lag dynamics do not depend on V in the τ scaling
  (Eqs. 28-29, MODEL.md "Flutter"); only D_s ∝ 1/V and K_s ∝ 1/V² do, so
  A(V) = A₀ + A₁/V + A₂/V² (:class:`SpeedPolynomial`) and a speed costs one ``eigvals``.
* :func:`flutter.flutter_statespace` takes the first grid interval of its 200 speeds where the
  growth max Re λ turns from < 0 to ≥ 0 and refines it (Brent). :meth:`Crossing.full` does the
  same on A(V) (one batched ``eigvals``); :meth:`Crossing.continued` brackets the root from a
  guess instead (:func:`bracket`), refines it with the same tolerance, and accepts it only if it
  is the root the full solve would pick: growth < 0 at every grid speed below it, ≥ 0 at the first
  one above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .roots import brent
from .statespace import StateSpace

V_MAX, N_GRID, XTOL, RTOL = 20.0, 200, 1e-10, 1e-14  # flutter_statespace's grid and tolerance
GRID = np.linspace(V_MAX / N_GRID, V_MAX, N_GRID)
REAL = 1e-8  # |Im λ| below which the critical root is real: divergence (as flutter_statespace)


@dataclass(frozen=True)
class SpeedPolynomial:
    """A(V) = A₀ + A₁/V + A₂/V² of one wing (exact: the V-dependent blocks are D_s and K_s)."""

    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray

    @classmethod
    def of(cls, model: StateSpace) -> SpeedPolynomial:
        V = model.wing.V
        _, Ds, Ks = model.structural()
        Minv = model.B_nl[2:4]  # (M_s − M_a)⁻¹, the matrix every force goes through
        A1, A2 = np.zeros_like(model.A), np.zeros_like(model.A)
        A1[2:4, 2:4] = -Minv @ (Ds * V)
        A2[2:4, 0:2] = -Minv @ (Ks * V * V)
        return cls(model.A - A1 / V - A2 / (V * V), A1, A2)

    def at(self, V):
        """A at speed V, or a stack of them for an array of speeds."""
        r = 1.0 / np.asarray(V, dtype=float)[..., None, None]
        return self.A0 + r * (self.A1 + r * self.A2)


def growth_of(lam: np.ndarray, oscillatory: bool):
    """Per row of eigenvalues: the largest Re λ (of the complex roots only if ``oscillatory``)
    and its root."""
    re = np.where(np.abs(lam.imag) > REAL, lam.real, -np.inf) if oscillatory else lam.real
    i = np.argmax(re, axis=-1)[..., None]
    return np.take_along_axis(re, i, -1)[..., 0], np.take_along_axis(lam, i, -1)[..., 0]


@dataclass
class Root:
    """A first crossing: V, its root λ (per τ) and how it was found."""

    V: float
    lam: complex
    continued: bool

    @property
    def kind(self) -> str:
        return "divergence" if abs(self.lam.imag) < REAL else "flutter"


def bracket(f, guess: float, step: float, tries: int = 12) -> tuple[float, float] | None:
    """[lo, hi] around ``guess`` (relative half-width ``step``, doubled up to ``tries`` times
    and moved towards the sign change) with f(lo) < 0 ≤ f(hi), inside the full solve's grid."""
    d = min(max(step, 1e-4), 0.5)
    lo, hi = guess * (1 - d), guess * (1 + d)
    f_lo, f_hi = f(lo), f(hi)
    for _ in range(tries):
        if f_lo < 0 <= f_hi or hi > V_MAX or lo < GRID[0]:
            break
        d *= 2
        if f_lo >= 0:  # unstable already: the crossing is below
            hi, f_hi, lo = lo, f_lo, lo / (1 + d)
            f_lo = f(lo)
        else:
            lo, f_lo, hi = hi, f_hi, hi * (1 + d)
            f_hi = f(hi)
    ok = f_lo < 0 <= f_hi and hi <= V_MAX and lo >= GRID[0]
    return (lo, hi) if ok else None


class Crossing:
    """First up-crossings of the growth of one wing's A(V): all roots or the oscillatory ones."""

    def __init__(self, P: SpeedPolynomial, oscillatory: bool = False):
        self.P, self.osc = P, oscillatory

    def growth(self, V: float) -> float:
        """max Re λ of A(V) (of its complex roots only, if oscillatory)."""
        r = 1.0 / V
        lam = np.linalg.eigvals(self.P.A0 + r * (self.P.A1 + r * self.P.A2))
        if self.osc:
            return float(np.max(lam.real, where=np.abs(lam.imag) > REAL, initial=-np.inf))
        return float(lam.real.max())

    def _refine(self, lo: float, hi: float, continued: bool) -> Root | None:
        V = brent(self.growth, lo, hi, xtol=XTOL, rtol=RTOL)
        g, lam = growth_of(np.linalg.eigvals(self.P.at(V)), self.osc)
        if not abs(g) < 1e-7:  # a jump (a pair turning real), not a crossing
            return None
        return Root(float(V), complex(lam), continued)

    def full(self) -> Root | None:
        """The first up-crossing on the grid of :func:`flutter.flutter_statespace`, refined."""
        g = growth_of(np.linalg.eigvals(self.P.at(GRID)), self.osc)[0]
        for j in np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]:
            root = self._refine(GRID[j], GRID[j + 1], False)
            if root is not None:
                return root
        return None

    def continued(self, guess: float, step: float) -> Root | None:
        """The crossing bracketed from ``guess`` (:func:`bracket`) if it is the full solve's."""
        br = bracket(self.growth, guess, step)
        root = None if br is None else self._refine(*br, True)
        if root is None:
            return None
        n = int(np.searchsorted(GRID, root.V))  # GRID[n - 1] < V <= GRID[n]
        if n == 0 or n >= GRID.size:
            return None
        g = growth_of(np.linalg.eigvals(self.P.at(GRID[: n + 1])), self.osc)[0]
        return root if np.all(g[:n] < 0) and g[n] >= 0 else None

    def solve(self, guess: float | None, step: float) -> Root | None:
        if guess is not None and math.isfinite(guess):
            root = self.continued(guess, step)
            if root is not None:
                return root
        return self.full()


__all__ = ["V_MAX", "XTOL", "RTOL", "SpeedPolynomial", "growth_of", "Root", "bracket", "Crossing"]
