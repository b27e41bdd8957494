"""p-k flutter maps: the point of :func:`flutter.flutter_pk` (Theodorsen's exact C(k)) over a
grid, continued from point to point like the state-space map (issue 12).

The state-space map (:mod:`flutter_map`, Jones's C) is solved first; at each point it predicts
the p-k root, V_pk ≈ V_ss · (V_pk / V_ss at the previous point) and k likewise. The p-k root of
:func:`flutter._pk_mode` (the k = Im p iteration, warm-started from the last converged k) is
bracketed from there and refined by Brent's method at flutter_pk's tolerance, and accepted if it
is of the same kind as the state-space point and within 2 % of it (on the Goland wing the two
differ by ~0.3 %, a different branch by far more). Otherwise, and at the first point,
flutter_pk runs in full. So the state-space map decides which instability comes first;
V_flutter past a divergence boundary is left to it (``inf`` here).
"""

from __future__ import annotations

import math

from .continuation import V_MAX, XTOL, bracket
from .flutter import _pk_mode, flutter_pk
from .flutter_map import FlutterMap, Point, statespace_map, traversal
from .params import Wing
from .reduction import reduction
from .roots import brent

PK_VS_SS = 0.02  # a continued p-k root further than this from the state-space one is refused
REAL_K = 1e-8  # k below which the p-k critical root is real (divergence), as flutter_pk


def _pk_point(wing: Wing, V: float, k: float, V_D: float, continued: bool) -> Point:
    kind = "divergence" if k < REAL_K else "flutter"
    if not math.isfinite(V):
        return Point(wing, "none", math.inf, math.nan, V_D, math.inf, math.nan, continued)
    k = 0.0 if kind == "divergence" else k
    Vf, kf = (V, k) if kind == "flutter" else (math.inf, math.nan)
    return Point(wing, kind, V, k, V_D, Vf, kf, continued)


def continued_pk(wing: Wing, V_guess: float, k_guess: float, step: float, ss: Point):
    """The p-k root bracketed from (V_guess, k_guess) (relative half-width ``step``), if it
    passes the state-space check; else None."""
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
    ok = pt.kind == ss.kind and abs(V / ss.V_F - 1.0) < PK_VS_SS and V <= V_MAX
    return pt if ok else None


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
                pt = continued_pk(s.wing, s.V_F * p.V_F / q.V_F, s.k_F * k_ratio, 0.005, s)
            else:  # across a switch: from the state-space point itself
                pt = continued_pk(s.wing, s.V_F, s.k_F, 0.01, s)
        if pt is None:
            r = flutter_pk(s.wing)
            pt = _pk_point(s.wing, r.V_F, r.k_F if math.isfinite(r.V_F) else 0.0, s.V_D, False)
        points[idx] = pt
        prev = (pt, s)
    return FlutterMap(
        axes=list(axes), method="pk", points=points,
        extra={"statespace": {"continued": ss.continued, "full": ss.full}},
    )  # fmt: skip
