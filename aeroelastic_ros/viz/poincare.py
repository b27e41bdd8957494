"""Per speed step: the Poincaré section of the orbit (ξ vs N where ξ' crosses 0 downward) and the
(ξ, ξ', N) portrait, as static rerun views (Figs. 11-12 of the paper, one colour per step).

On the section a decaying orbit is a row of points running in to the rest point (0, 1), a limit
cycle a single fixed point, growth points running out. ``section`` finds the points; the
``log_*`` functions take a list of :class:`StepOrbit` and log static entities (re-log them when
a step completes), returning how many points they drew.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from .chart import Chart, nice_ticks, padded_range, tick_text
from .colors import ramp
from .logging import (
    FRAME_COLOR,
    GRID_COLOR,
    LINE_RADIUS_UI,
    TEXT_COLOR,
    _log_chart,
    labels_2d,
    log_static,
)

POINCARE = "poincare/section"
PORTRAITS = "poincare/portraits"


@dataclass(frozen=True)
class StepOrbit:
    """The orbit of one speed step: a label (its speed) and the samples (t s, ξ, ξ', N)."""

    label: str
    t: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray
    n: np.ndarray

    @staticmethod
    def of(label: str, t, xi, xi_dot, n) -> StepOrbit:
        cols = [np.asarray(c, dtype=float).ravel() for c in (t, xi, xi_dot, n)]
        if len({c.size for c in cols}) != 1:
            raise ValueError(f"step {label!r}: t, ξ, ξ', N differ in length")
        ok = np.logical_and.reduce([np.isfinite(c) for c in cols])
        return StepOrbit(label, *(c[ok] for c in cols))


def section(t, xi, xi_dot, n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, ξ and N where ξ' crosses zero downward (the maxima of ξ), linearly interpolated."""
    t, xi, d, n = (np.asarray(c, dtype=float).ravel() for c in (t, xi, xi_dot, n))
    i = np.nonzero((d[:-1] > 0) & (d[1:] <= 0))[0]
    f = d[i] / (d[i] - d[i + 1])

    def at(x):
        return x[i] + f * (x[i + 1] - x[i])

    return at(t), at(xi), at(n)


def step_colors(n: int) -> np.ndarray:
    """One bright colour per step, from the ramp's cool end (first) to its warm end (last)."""
    return ramp(np.linspace(0.0, 1.0, n) if n > 1 else [1.0])


def log_poincare(rec: rr.RecordingStream, steps: list[StepOrbit], origin: str = POINCARE) -> int:
    """The section points of every step in one ξ-N chart, joined in time order, labelled."""
    secs = [section(s.t, s.xi, s.xi_dot, s.n) for s in steps]
    allx = np.concatenate([x for _, x, _ in secs] + [[0.0]])
    alln = np.concatenate([y for _, _, y in secs] + [[1.0]])
    chart = Chart(padded_range(allx, 0.08), padded_range(alln, 0.08))
    _log_chart(rec, origin, chart, "ξ at ξ' = 0↓ (−)", "N (−)")
    colors = step_colors(len(steps))
    pts, cols, strips, scol, lab_pos, labels, lab_col = [], [], [], [], [], [], []
    for s, (_, x, y), c in zip(steps, secs, colors, strict=True):
        if x.size == 0:
            continue
        v = chart.to_view(x, y)
        pts.append(v)
        cols.append(np.repeat(c[None, :], len(v), axis=0))
        if len(v) > 1:
            strips.append(v)
            scol.append(c)
        lab_pos.append(v[0] + np.array([0.0, -0.04 * chart.height]))
        labels.append(f"{s.label} ({x.size})")
        lab_col.append(c)
    rest = chart.to_view([0.0], [1.0])
    log_static(
        rec, f"{origin}/rest", rr.Points2D(rest, colors=FRAME_COLOR, radii=-3.0, draw_order=3.0)
    )
    if not pts:
        return 0
    log_static(
        rec, f"{origin}/path", rr.LineStrips2D(strips, colors=scol, radii=-0.6, draw_order=3.5)
    )
    log_static(
        rec,
        f"{origin}/points",
        rr.Points2D(np.vstack(pts), colors=np.vstack(cols), radii=-2.5, draw_order=4.0),
    )
    log_static(rec, f"{origin}/step_labels", labels_2d(lab_pos, labels, lab_col))
    return int(sum(len(p) for p in pts))


def log_box(rec, origin: str, lo, hi, names, pad: float = 0.05) -> None:
    """A static Transform3D scaling the box [lo, hi] into the unit cube at ``origin``, its 12
    edges and axis titles with end values (``names``: three strings)."""
    pairs = [padded_range([a, b], pad=pad) for a, b in zip(lo, hi, strict=True)]
    lo, hi = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    log_static(rec, origin, rr.Transform3D(translation=-centre / half, scale=1.0 / half))
    edges = []
    for k in range(3):
        i, j = [m for m in range(3) if m != k]
        for a in (lo[i], hi[i]):
            for b in (lo[j], hi[j]):
                p0 = np.empty(3)
                p0[i], p0[j], p0[k] = a, b, lo[k]
                p1 = p0.copy()
                p1[k] = hi[k]
                edges.append(np.array([p0, p1]))
    log_static(
        rec, f"{origin}/box", rr.LineStrips3D(edges, colors=GRID_COLOR, radii=LINE_RADIUS_UI * 0.4)
    )
    pos, text = [], []
    span = hi - lo
    for k in range(3):
        ticks = nice_ticks(lo[k], hi[k], 4)
        step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0
        for v in (ticks[0], ticks[-1]):
            q = lo.copy() - 0.06 * span
            q[k] = v
            pos.append(q)
            text.append(tick_text(v, step))
        q = lo.copy() - 0.12 * span
        q[k] = hi[k] + 0.08 * span[k]
        pos.append(q)
        text.append(names[k])
    log_static(
        rec,
        f"{origin}/labels",
        rr.Points3D(pos, labels=text, colors=TEXT_COLOR, radii=-0.01, show_labels=True),
    )


def log_portraits(
    rec: rr.RecordingStream, steps: list[StepOrbit], origin: str = PORTRAITS, max_points: int = 4000
) -> int:
    """The (ξ, ξ', N) orbit of every step as a 3-D line in its colour, in one scaled box."""
    steps = [s for s in steps if s.t.size >= 2]
    if not steps:
        return 0
    P = [np.column_stack([s.xi, s.xi_dot, s.n]) for s in steps]
    allp = np.vstack(P)
    space = f"{origin}/space"
    log_box(rec, space, allp.min(axis=0), allp.max(axis=0), ["ξ", "ξ'", "N"])
    colors = step_colors(len(steps))
    strips = [p[:: max(1, -(-len(p) // max_points))] for p in P]
    log_static(
        rec,
        f"{space}/orbits",
        rr.LineStrips3D(
            strips,
            colors=colors,
            radii=LINE_RADIUS_UI * 0.7,
            labels=[s.label for s in steps],
            show_labels=False,
        ),
    )
    log_static(
        rec,
        f"{space}/step_labels",
        rr.Points3D(
            [p[np.argmax(np.abs(p[:, 0]))] for p in P],
            labels=[s.label for s in steps],
            colors=colors,
            radii=-2.0,
            show_labels=True,
        ),
    )
    return int(sum(len(s) for s in strips))


__all__ = [
    "POINCARE",
    "PORTRAITS",
    "StepOrbit",
    "log_box",
    "log_poincare",
    "log_portraits",
    "section",
    "step_colors",
]
