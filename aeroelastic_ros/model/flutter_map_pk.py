"""p-k flutter maps: the point of :func:`flutter.flutter_pk` (Theodorsen's exact C(k)) over a
grid, continued from point to point like the state-space map (issue 12).

The state-space map (:mod:`flutter_map`, Jones's C) is solved first; at each point it predicts
the p-k root, V_pk ≈ V_ss · (V_pk / V_ss at the previous point) and k likewise. The p-k root of
:func:`flutter._pk_mode` (the k = Im p iteration, warm-started from the last converged k) is
bracketed from there and refined by Brent's method at flutter_pk's tolerance, and accepted if it
is of the same kind as the state-space point and its ratio V_pk / V_ss − 1 moved by less than
1 % from the previous point's (across a switch of kind: within 5 % of V_ss). The ratio is a few
tenths of a percent on the Goland wing and 2-3 % on a section wing with close frequencies
(ω̄ = 0.9); it changes slowly along a grid, a jump to another branch changes it by far more.
Otherwise, and at the first point, flutter_pk runs in full. So the state-space map decides
which instability comes first; V_flutter past a divergence boundary is left to it (``inf``).
"""

from __future__ import annotations

import math

from .continuation import V_MAX, XTOL, bracket
from .flutter import _pk_mode, flutter_pk
from .flutter_map import FlutterMap, Point, statespace_map, traversal
from .params import Wing
from .reduction import reduction
from .roots import brent

RATIO_STEP = 0.01  # largest change of V_pk / V_ss − 1 from the previous point
RATIO_SWITCH = 0.05  # largest |V_pk / V_ss − 1| just after a switch of kind
REAL_K = 1e-8  # k below which the p-k critical root is real (divergence), as flutter_pk


def _pk_point(wing: Wing, V: float, k: float, V_D: float, continued: bool) -> Point:
    kind = "divergence" if k < REAL_K else "flutter"
    if not math.isfinite(V):
        return Point(wing, "none", math.inf, math.nan, V_D, math.inf, math.nan, continued)
    k = 0.0 if kind == "divergence" else k
    Vf, kf = (V, k) if kind == "flutter" else (math.inf, math.nan)
    return Point(wing, kind, V, k, V_D, Vf, kf, continued)


def continued_pk(wing: Wing, V_guess: float, k_guess: float, step: float, ss: Point, ratio):
    """The p-k root bracketed from (V_guess, k_guess) (relative half-width ``step``), if it
    passes the check against the state-space point ``ss`` (``ratio``: the previous point's
    V_pk / V_ss − 1, or None across a switch); else None."""
    red = reduction(wing)
    k_warm = [k_guess]

    def re_p(V: float) -> float:
        p = _pk_mode(wing, red, V, k_warm[0])
        k_warm[0] = abs(p.imag)
        return p.real

    br = bracket(re_p, V_guess, step)
    if br is None:
        return None
    V = brent(re_p, *br, xtol=XTOL, rtol=1e-14)
    k = abs(_pk_mode(wing, red, V, k_warm[0]).imag)
    pt = _pk_point(wing, V, k, ss.V_D, True)
    r = V / ss.V_F - 1.0
    near = abs(r) < RATIO_SWITCH if ratio is None else abs(r - ratio) < RATIO_STEP
    return pt if pt.kind == ss.kind and near and V <= V_MAX else None


def pk_map(wing: Wing, axes) -> FlutterMap:
    """The p-k flutter map of a wing over the grid (module docstring)."""
    ss = statespace_map(wing, axes)
    points: list[Point | None] = [None] * len(ss.points)
    prev: tuple[Point, Point] | None = None  # (p-k, state space) at the previous point
    for idx in traversal(ss.shape):
        s = ss.points[idx]
        pt = None
        if prev is not None and s.kind != "none" and prev[0].kind == prev[1].kind != "none":
            p, q = prev
            if q.kind == s.kind:  # the ratio p-k / state space changes slowly along the grid
                k_ratio = p.k_F / q.k_F if s.kind == "flutter" else 1.0
                V_ratio = p.V_F / q.V_F
                pt = continued_pk(s.wing, s.V_F * V_ratio, s.k_F * k_ratio, 0.005, s, V_ratio - 1.0)
            else:  # across a switch: from the state-space point itself
                pt = continued_pk(s.wing, s.V_F, s.k_F, 0.01, s, None)
        if pt is None:
            r = flutter_pk(s.wing)
            pt = _pk_point(s.wing, r.V_F, r.k_F if math.isfinite(r.V_F) else 0.0, s.V_D, False)
        points[idx] = pt
        prev = (pt, s)
    return FlutterMap(
        axes=list(axes), method="pk", points=points,
        extra={"statespace": {"continued": ss.continued, "full": ss.full}},
    )  # fmt: skip


__all__ = ["continued_pk", "pk_map"]
