"""A bracketed scalar root: Brent's method (inverse quadratic interpolation, secant, bisection).

Brent, *Algorithms for Minimization without Derivatives* (1973), ch. 4: keep a bracket [b, c]
with f(b) f(c) < 0 and |f(b)| ≤ |f(c)|; try an interpolation step from the last three points and
take it only if it lands well inside the bracket and shrinks faster than bisection would.
Stops when half the bracket is below (xtol + rtol |b|)/2, as ``scipy.optimize.brentq`` does, so
the two agree to that tolerance (tested). Here so that a flutter solve needs no scipy.optimize,
whose import costs about half a second of start-up.
"""

from __future__ import annotations

import math

RTOL = 4 * 2.220446049250313e-16  # scipy.optimize.brentq's default, 4 ε


def brent(f, a: float, b: float, xtol: float = 2e-12, rtol: float = RTOL, maxiter: int = 200):
    """The root of f in [a, b] (f(a) and f(b) of opposite signs, or one of them zero), a float."""
    a, b = float(a), float(b)
    fa, fb = float(f(a)), float(f(b))
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if math.copysign(1.0, fa) == math.copysign(1.0, fb):
        raise ValueError(f"brent: f({a:g}) = {fa:g} and f({b:g}) = {fb:g} have the same sign")
    c, fc = a, fa  # the other end of the bracket
    d = e = b - a  # the last step and the one before
    for _ in range(maxiter):
        if math.copysign(1.0, fb) == math.copysign(1.0, fc):
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):  # b is the best guess
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 0.5 * (xtol + rtol * abs(b))
        m = 0.5 * (c - b)
        if fb == 0.0 or abs(m) < tol:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:  # secant
                p, q = 2.0 * m * s, 1.0 - s
            else:  # inverse quadratic through a, b, c
                qa, r = fa / fc, fb / fc
                p = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0))
                q = (qa - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            p = abs(p)
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q  # accept the interpolation
            else:
                e = d = m  # bisect
        else:
            e = d = m
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = float(f(b))
    raise ValueError(f"brent: no convergence in {maxiter} iterations on [{a:g}, {b:g}]")


__all__ = ["RTOL", "brent"]
