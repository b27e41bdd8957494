"""The two reductions of the section loads to generalized loads l_a, m_a (MODEL.md, Eqs. 28-29).

Both are written as weighted sums over stations η_j: l_a = Σ pL_j L_a(η_j), m_a = Σ pM_j M_a(η_j).

* section: one station η_s, pL = 1/(π μ f_h(η_s)), pM = 1/(π μ r_α² f_α(η_s)), χ = x_α, r̄ = r_α;
* modal (Galerkin): Gauss-Legendre stations, pL_j = w_j f_h(η_j)/(π μ ∫f_h²),
  pM_j = w_j f_α(η_j)/(π μ r_α² ∫f_α²), χ = x_α ∫f_h f_α/∫f_h², χ/r̄² = x_α ∫f_h f_α/(r_α² ∫f_α²).

The blast pressure is uniform: it enters the plunge equation with 1/f_h(η_s) (section) or
∫f_h/∫f_h² (modal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import f_alpha, f_h, integrals, span_quadrature
from .params import Wing


@dataclass(frozen=True)
class Reduction:
    eta: np.ndarray  # stations η_j
    pL: np.ndarray  # lift weights
    pM: np.ndarray  # moment weights
    chi: float  # χ, plunge-equation inertial coupling
    chi_r2: float  # χ/r̄², pitch-equation inertial coupling
    blast: float  # factor on l_b in the plunge equation


def reduction(wing: Wing) -> Reduction:
    pm = np.pi * wing.mu
    r2 = wing.r_alpha**2
    if wing.reduction == "section":
        eta = np.array([wing.station])
        fh, fa = float(f_h(wing.station)), float(f_alpha(wing.station))
        return Reduction(
            eta=eta,
            pL=np.array([1.0 / (pm * fh)]),
            pM=np.array([1.0 / (pm * r2 * fa)]),
            chi=wing.x_alpha,
            chi_r2=wing.x_alpha / r2,
            blast=1.0 / fh,
        )
    eta, w = span_quadrature()
    I = integrals()
    return Reduction(
        eta=eta,
        pL=w * f_h(eta) / (pm * I["hh"]),
        pM=w * f_alpha(eta) / (pm * r2 * I["aa"]),
        chi=wing.x_alpha * I["ha"] / I["hh"],
        chi_r2=wing.x_alpha * I["ha"] / (r2 * I["aa"]),
        blast=I["h"] / I["hh"],
    )


__all__ = ["Reduction", "reduction"]
