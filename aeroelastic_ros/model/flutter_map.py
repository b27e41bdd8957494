"""Flutter maps: the flutter (or divergence) point over a 1-D or 2-D grid of wing parameters, each
point continued from its neighbour (issue 12; the paper varies Λ, V and μ in Figs. 6-9 and 13).

Every point is the point :func:`flutter.flutter` gives for that wing, found faster by
:mod:`continuation`: the grid is walked back and forth along its first axis, and each point's
root is bracketed from its neighbour's (extrapolated linearly along a grid line; from the new
wing's exact :func:`flutter.divergence_speed` where the neighbour diverged), refined, and checked
against the full solve's grid; a point without a usable neighbour, or whose check fails, takes
the full solve (``FlutterMap.full`` counts them).

Where divergence comes first, the oscillatory roots' own first crossing (``V_flutter``, the
flutter branch past the divergence boundary) is continued too, so that the switch from flutter
to divergence is located between grid points where V_flutter − V_D changes sign
(:meth:`FlutterMap.switches`). p-k maps: :mod:`flutter_map_pk`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .continuation import Crossing, Root, SpeedPolynomial
from .flutter import divergence_speed
from .params import RENAMED, SPECS, Wing, renamed
from .statespace import build

MAX_POINTS = 100_000
SOLVED_FOR = ("speed", "speed_m_s")  # the speed is what a flutter point solves for


@dataclass(frozen=True)
class Axis:
    """One grid axis: a wing parameter (a name of :data:`params.SPECS`) and its values."""

    name: str
    values: np.ndarray

    @classmethod
    def parse(cls, text: str) -> Axis:
        """``NAME=LO:HI:N``: N values from LO to HI (N = 1: LO = HI)."""
        name, eq, rng = text.partition("=")
        name, parts = name.strip(), rng.split(":")
        if not eq or len(parts) != 3:
            raise ValueError(f"--grid {text!r}: expected NAME=LO:HI:N")
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ValueError(f"--grid {text!r}: LO and HI must be numbers, N an integer") from None
        if name in RENAMED:
            raise ValueError(f"--grid {text!r}: {renamed(name)}")
        if name not in SPECS:
            raise ValueError(f"--grid {text!r}: unknown parameter '{name}'")
        if name in SOLVED_FOR or SPECS[name].kind == "choice":
            raise ValueError(f"--grid {text!r}: '{name}' cannot be mapped (flutter solves for V)")
        if not (math.isfinite(lo) and math.isfinite(hi)) or not 1 <= n <= MAX_POINTS:
            raise ValueError(f"--grid {text!r}: need finite LO, HI and 1 <= N <= {MAX_POINTS}")
        if (n == 1) != (lo == hi) or hi < lo:
            raise ValueError(f"--grid {text!r}: need LO < HI (or LO = HI with N = 1)")
        return cls(name, np.linspace(lo, hi, n))


@dataclass
class Point:
    """One map point: the boundary (kind, V_F, k_F as :class:`flutter.FlutterResult`), the
    divergence speed V_D and the flutter branch's own crossing V_flutter, k_flutter."""

    wing: Wing
    kind: str
    V_F: float
    k_F: float
    V_D: float
    V_flutter: float
    k_flutter: float
    continued: bool


def _point(wing: Wing, boundary: Root | None, flutter_root: Root | None, V_D: float) -> Point:
    if boundary is None:
        return Point(wing, "none", math.inf, math.nan, V_D, math.inf, math.nan, False)
    b, f = boundary, flutter_root
    Vf, kf = (f.V, abs(f.lam.imag)) if f is not None else (math.inf, math.nan)
    k = abs(b.lam.imag) if b.kind == "flutter" else 0.0
    return Point(wing, b.kind, b.V, k, V_D, Vf, kf, b.continued)


@dataclass
class FlutterMap:
    """Points on the grid ``axes[0] × axes[1]``, stored with index (i, j) at ``i + n0 j``."""

    axes: list[Axis]
    method: str
    points: list[Point] = field(repr=False)
    extra: dict = field(default_factory=dict)  # e.g. the p-k map's own counts

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.values.size for a in self.axes)

    @property
    def continued(self) -> int:
        return sum(p.continued for p in self.points)

    @property
    def full(self) -> int:
        return len(self.points) - self.continued

    def column(self, name: str) -> np.ndarray:
        """A point attribute over the grid, shape ``(n1, n0)`` (``(n0,)`` for one axis)."""
        v = np.array([getattr(p, name) for p in self.points])
        return v.reshape(self.shape[::-1]) if len(self.axes) > 1 else v

    def rows(self) -> list[dict]:
        """One record per point (index i + n0 j): the grid values, the boundary as in
        ``FlutterResult.as_dict`` (with U_F, ω_F in SI for a dimensional wing), V_D, V_flutter
        and whether the point was continued."""
        n0 = self.shape[0]
        out = []
        for idx, p in enumerate(self.points):
            r = {a.name: float(a.values[(idx // n0) if k else (idx % n0)])
                 for k, a in enumerate(self.axes)}  # fmt: skip
            w = p.wing
            r.update(kind=p.kind, V_F=p.V_F, k_F=p.k_F, omega_ratio_F=p.k_F * p.V_F)
            if w.form == "dimensional":
                r.update(
                    U_F_m_s=w.speed_for(p.V_F), omega_F_rad_s=r["omega_ratio_F"] * w.omega_alpha
                )
            r["V_D"] = p.V_D
            if w.form == "dimensional":
                r["U_D_m_s"] = w.speed_for(p.V_D)
            r.update(V_flutter=p.V_flutter, k_flutter=p.k_flutter)
            if w.form == "dimensional":
                r["U_flutter_m_s"] = w.speed_for(p.V_flutter)
            r["route"] = "continued" if p.continued else "full"
            out.append(r)
        return out

    def switches(self) -> list[dict]:
        """Where the kind changes between neighbours along axes[0]: the two points and the
        parameter where V_flutter − V_D crosses zero (linear), if both sides have both."""
        out = []
        n0 = self.shape[0]
        x = self.axes[0].values
        for j in range(len(self.points) // n0):
            row = self.points[j * n0 : (j + 1) * n0]
            for i in range(n0 - 1):
                a, b = row[i], row[i + 1]
                if a.kind == b.kind:
                    continue
                da, db = a.V_flutter - a.V_D, b.V_flutter - b.V_D
                at = math.nan
                if math.isfinite(da) and math.isfinite(db) and da * db <= 0 and da != db:
                    at = float(x[i] + (x[i + 1] - x[i]) * da / (da - db))
                out.append({"row": j, "between": (float(x[i]), float(x[i + 1])),
                            "kinds": (a.kind, b.kind), "at": at})  # fmt: skip
        return out


def grid_wings(wing: Wing, axes: list[Axis]) -> list[Wing]:
    """Every grid wing, validated before anything is solved (index i + n0 j)."""
    if not 1 <= len(axes) <= 2 or len({a.name for a in axes}) != len(axes):
        raise ValueError("--grid: give one or two different parameters")
    for a in axes:
        if wing.form not in SPECS[a.name].forms:
            raise ValueError(f"--grid: '{a.name}' is not a parameter of a {wing.form} wing")
    if math.prod(a.values.size for a in axes) > MAX_POINTS:
        raise ValueError(f"--grid: more than {MAX_POINTS} points")
    inner = axes[0]
    outer = axes[1].values if len(axes) > 1 else [None]
    out = []
    for v1 in outer:
        extra = {} if v1 is None else {axes[1].name: float(v1)}
        out += [wing.replace(**extra, **{inner.name: float(v0)}) for v0 in inner.values]
    return out


def traversal(shape: tuple[int, ...]) -> list[int]:
    """Serpentine order over the grid (along axes[0], back and forth), so that each point
    follows a neighbour."""
    n0 = shape[0]
    n1 = shape[1] if len(shape) > 1 else 1
    order = []
    for j in range(n1):
        row = range(n0) if j % 2 == 0 else range(n0 - 1, -1, -1)
        order += [i + n0 * j for i in row]
    return order


def _predict(history: list[tuple[int, float]], n0: int) -> tuple[float | None, float]:
    """Guess and relative bracket width from the last two solved points (index, V)."""
    if not history or not math.isfinite(history[-1][1]):
        return None, 0.0
    i1, V1 = history[-1]
    if len(history) > 1:
        i2, V2 = history[-2]
        if math.isfinite(V2) and i1 // n0 == i2 // n0:  # the same grid line: extrapolate
            return 2 * V1 - V2, 2 * abs(V1 - V2) / V1
    return V1, 0.02


def statespace_map(wing: Wing, axes: list[Axis]) -> FlutterMap:
    """The state-space flutter map of a wing over the grid (module docstring)."""
    wings = grid_wings(wing, axes)
    n0 = axes[0].values.size
    points: list[Point | None] = [None] * len(wings)
    hist_b: list[tuple[int, float]] = []  # (index, boundary V) along the traversal
    hist_f: list[tuple[int, float]] = []  # (index, V_flutter)
    for idx in traversal(tuple(a.values.size for a in axes)):
        w = wings[idx]
        P, V_D = SpeedPolynomial.of(build(w)), divergence_speed(w)
        guess, step = _predict(hist_b, n0)
        if hist_b and points[hist_b[-1][0]].kind == "divergence":
            guess, step = V_D, 1e-4  # continue a divergence boundary from the exact V_D
        b = Crossing(P).solve(guess, step)
        f = b if b is not None and b.kind == "flutter" else None
        if f is None and b is not None:
            Vg, sf = _predict(hist_f, n0)
            f = Crossing(P, oscillatory=True).solve(Vg, sf)
        points[idx] = _point(w, b, f, V_D)
        hist_b.append((idx, points[idx].V_F))
        hist_f.append((idx, points[idx].V_flutter))
    return FlutterMap(axes=list(axes), method="statespace", points=points)


def flutter_map(wing: Wing, axes: list[Axis], method: str = "statespace") -> FlutterMap:
    """The flutter map by ``method`` 'statespace' or 'pk'."""
    if method == "statespace":
        return statespace_map(wing, axes)
    if method == "pk":
        from .flutter_map_pk import pk_map

        return pk_map(wing, axes)
    raise ValueError(
        f"parameter 'method' = {method!r} is invalid for a map: allowed pk, statespace"
    )


__all__ = [
    "Axis",
    "Point",
    "FlutterMap",
    "grid_wings",
    "traversal",
    "statespace_map",
    "flutter_map",
]
