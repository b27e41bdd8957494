"""One function per view, from plain arrays to rerun: shared by the live bridge and ``view``.

Every function takes a ``rerun.RecordingStream`` and numpy-like arrays, logs in bulk with
``rr.send_columns`` on the ``sim_time`` timeline (seconds), drops non-finite samples and returns
how many rows it logged.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from .chart import Chart, nice_ticks, padded_range, tick_text
from .paths import (
    LEVELS,
    MONITOR_LOG,
    PHASE_AXES,
    PHASE_SPACE,
    PHASE_TRAJECTORY,
    SERIES,
    STATE_COLORS,
    TIMELINE,
    VERDICT,
    VG,
    VW,
)

LINE_RADIUS_UI = -2.0  # negative radius = screen points, independent of the phase-space scale
BRANCH_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75)]
GRID_COLOR = (90, 90, 90)
FRAME_COLOR = (200, 200, 200)
TEXT_COLOR = (230, 230, 230)
V_F_COLOR = (215, 40, 40)
V_NOW_COLOR = (240, 240, 240)


def _num(x) -> float:
    return float("nan") if x is None else float(x)


def _times(t) -> rr.TimeColumn:
    """Sim times in s -> the timeline, rounded to whole ns (rerun would truncate floats)."""
    ns = np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))


def log_styles(rec: rr.RecordingStream) -> None:
    """Static names and colours of the series and of the verdict lane."""
    for s in SERIES.values():
        log_static(rec, s.path, rr.SeriesLines(names=s.name, colors=[s.color], widths=1.5))
    log_static(
        rec,
        VERDICT,
        rr.StateConfiguration(values=list(STATE_COLORS), colors=list(STATE_COLORS.values())),
    )


def log_series(rec: rr.RecordingStream, key: str, t, values) -> int:
    """Scalar samples of one series (a key of ``paths.SERIES``) at sim times t (s)."""
    t = np.asarray(t, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    if t.shape != v.shape:
        raise ValueError(f"series {key!r}: {t.size} times but {v.size} values")
    ok = np.isfinite(t) & np.isfinite(v)
    n = int(ok.sum())
    if n:
        rr.send_columns(
            SERIES[key].path,
            indexes=[_times(t[ok])],
            columns=rr.Scalars.columns(scalars=v[ok]),
            recording=rec,
        )
    return n


def segments(n: int, length: int) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of consecutive segments sharing their end points."""
    if n < 2:
        return []
    length = max(int(length), 2)
    return [(s, min(s + length, n)) for s in range(0, n - 1, length - 1)]


def log_phase_trajectory(rec: rr.RecordingStream, t, points, colors, seg_len: int = 64) -> int:
    """The (ξ, ξ', N) orbit as line segments, each at the time of its last point (one row each).

    Shown with a visible range (-∞, cursor] the segments add up to a line growing with time.
    ``points`` is (n, 3), ``colors`` (n, 3) uint8; a segment takes the colour of its last point.
    """
    t = np.asarray(t, dtype=float).ravel()
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    c = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    if not (t.size == len(p) == len(c)):
        raise ValueError(f"phase trajectory: {t.size} times, {len(p)} points, {len(c)} colours")
    ok = np.isfinite(t) & np.isfinite(p).all(axis=1)
    t, p, c = t[ok], p[ok], c[ok]
    spans = segments(len(p), seg_len)
    if not spans:
        return 0
    ends = np.array([b - 1 for _, b in spans])
    rr.send_columns(
        PHASE_TRAJECTORY,
        indexes=[_times(t[ends])],
        columns=rr.LineStrips3D.columns(
            strips=[p[a:b] for a, b in spans],
            colors=c[ends],
            radii=np.full(len(spans), LINE_RADIUS_UI, dtype=np.float32),
        ),
        recording=rec,
    )
    return len(spans)


def phase_box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """The data extents widened by 5 % per axis, every side non-empty."""
    pairs = [padded_range([a, b], pad=0.05) for a, b in zip(lo, hi, strict=True)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def log_phase_axes(rec: rr.RecordingStream, lo, hi) -> None:
    """Static scale of the phase space into a unit cube, its box and labelled axes (ξ, ξ', N)."""
    lo, hi = phase_box(lo, hi)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    log_static(rec, PHASE_SPACE, rr.Transform3D(translation=-centre / half, scale=1.0 / half))
    names = ["ξ = h/b", "ξ' = dξ/dτ", "N"]
    # ξ along the front bottom edge, ξ' along the right bottom edge, N up the front left edge
    # (the eye looks from +ξ, -ξ', +N); labels sit just outside the box
    span = hi - lo
    bases = [lo.copy(), np.array([hi[0], lo[1], lo[2]]), lo.copy()]
    outward = [np.array([0, -1, -1]), np.array([1, 0, -1]), np.array([-1, -1, 0])]
    axis_strips, label_pos, labels = [], [], []
    for k in range(3):
        base, out = bases[k], 0.07 * outward[k] * span
        end = base.copy()
        end[k] = hi[k]
        axis_strips.append(np.array([base, end]))
        ticks = nice_ticks(lo[k], hi[k], 5)
        step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0
        for v in ticks:
            if min(v - lo[k], hi[k] - v) < 0.12 * span[k]:
                continue  # corners free of tick labels: axes meet there, titles sit there
            q = base + out
            q[k] = v
            label_pos.append(q)
            labels.append(tick_text(v, step))
        title = base + 1.5 * out
        title[k] = hi[k] + 0.1 * span[k]
        label_pos.append(title)
        labels.append(names[k])
    corner = np.array([lo, hi]).T
    edges = []  # all 12 edges of the box, faint (the axes are drawn over three of them)
    for k in range(3):
        i, j = [m for m in range(3) if m != k]
        for a in (0, 1):
            for b in (0, 1):
                p0 = np.empty(3)
                p0[i], p0[j], p0[k] = corner[i][a], corner[j][b], lo[k]
                p1 = p0.copy()
                p1[k] = hi[k]
                edges.append(np.array([p0, p1]))
    log_static(
        rec,
        f"{PHASE_AXES}/box",
        rr.LineStrips3D(edges, colors=GRID_COLOR, radii=LINE_RADIUS_UI * 0.4),
    )
    log_static(
        rec,
        f"{PHASE_AXES}/lines",
        rr.LineStrips3D(axis_strips, colors=FRAME_COLOR, radii=LINE_RADIUS_UI * 0.7),
    )
    log_static(
        rec,
        f"{PHASE_AXES}/labels",
        rr.Points3D(
            np.array(label_pos), labels=labels, colors=TEXT_COLOR, radii=-0.01, show_labels=True
        ),
    )


def log_verdicts(rec: rr.RecordingStream, t, states, levels, messages) -> int:
    """The monitor's verdicts at sim times t: state names (lane), DiagnosticStatus levels 0-3
    and messages (text log)."""
    t = np.asarray(t, dtype=float).ravel()
    states = [str(s) for s in states]
    lv = np.asarray(levels, dtype=int).ravel()
    msgs = [str(m) for m in messages]
    if not (t.size == len(states) == lv.size == len(msgs)):
        raise ValueError(
            f"verdicts: {t.size} times, {len(states)} states, {lv.size} levels, {len(msgs)} texts"
        )
    keep = np.nonzero(np.isfinite(t))[0]
    if keep.size == 0:
        return 0
    t = t[keep]
    states = [states[i] for i in keep]
    names = [LEVELS.get(int(lv[i]), "STALE") for i in keep]
    texts = [f"{states[j]}: {msgs[i]}" for j, i in enumerate(keep)]
    rr.send_columns(
        VERDICT,
        indexes=[_times(t)],
        columns=rr.StateChange.columns(state=states),
        recording=rec,
    )
    text_level = {"OK": "INFO", "WARN": "WARN", "ERROR": "ERROR", "STALE": "DEBUG"}
    rr.send_columns(
        MONITOR_LOG,
        indexes=[_times(t)],
        columns=rr.TextLog.columns(text=texts, level=[text_level[n] for n in names]),
        recording=rec,
    )
    return int(t.size)


def log_static(rec: rr.RecordingStream, path: str, archetype) -> None:
    """``archetype`` at ``path`` of ``rec``, static (on no timeline)."""
    rr.log(path, archetype, static=True, recording=rec)


def labels_2d(pos, labels, colors) -> rr.Points2D:
    """Text labels at ``pos`` in a chart, drawn over everything (their points invisible)."""
    return rr.Points2D(
        pos, labels=labels, colors=colors, radii=-0.01, show_labels=True, draw_order=6.0
    )


def _log_chart(rec, origin: str, chart: Chart, x_title: str, y_title: str) -> None:
    log_static(
        rec,
        f"{origin}/grid",
        rr.LineStrips2D(chart.grid(), colors=GRID_COLOR, radii=-0.5, draw_order=1.0),
    )
    log_static(
        rec,
        f"{origin}/frame",
        rr.LineStrips2D(chart.frame(), colors=FRAME_COLOR, radii=-0.8, draw_order=2.0),
    )
    pos, text = chart.tick_labels()
    titles = chart.axis_title_positions()
    log_static(
        rec,
        f"{origin}/labels",
        rr.Points2D(
            np.vstack([pos, titles]),
            labels=text + [x_title, y_title],
            colors=TEXT_COLOR,
            radii=-0.01,
            show_labels=True,
            draw_order=5.0,
        ),
    )


def label_index(V, y, i: int, avoid=()) -> int:
    """Where to label branch i: the finite point, in the middle 70 % of V and not within 8 % of
    the V range of ``avoid`` (the marker lines), farthest (relative to the y span) from every
    other branch."""
    y = np.asarray(y, dtype=float)
    span = np.nanmax(y) - np.nanmin(y) if np.isfinite(y).any() else 1.0
    span = span if span > 0 else 1.0
    others = np.delete(y, i, axis=0)
    dist = np.abs(others - y[i])
    # a column with no finite distance (a branch ends there): as far as can be
    dist = np.where(np.isfinite(dist), dist, np.inf)
    gap = dist.min(axis=0) / span if len(others) else np.ones(y.shape[1])
    gap = np.where(np.isfinite(gap), gap, 1.0)
    n = y.shape[1]
    ok = np.isfinite(y[i]) & (np.arange(n) >= 0.15 * n) & (np.arange(n) <= 0.85 * n)
    V = np.asarray(V, dtype=float)
    for x in avoid:
        if x is not None and math.isfinite(x):
            ok &= np.abs(V - x) > 0.08 * (V[-1] - V[0])
    if not ok.any():
        ok = np.isfinite(y[i])
    return int(np.argmax(np.where(ok, gap, -1.0)))


def _log_markers(rec, origin: str, chart: Chart, V_F: float, current_V: float) -> None:
    strips, colors, pos, labels = [], [], [], []
    marks = ((V_F, V_F_COLOR, "V_F", 0.0), (current_V, V_NOW_COLOR, "V now", 0.82))
    for x, color, name, at in marks:
        line = chart.vline(x)
        if line is None:
            continue
        strips.append(line)
        colors.append(color)
        pos.append([line[0][0], at * chart.height])
        labels.append(f"{name} = {x:.3g}")
    if strips:
        log_static(
            rec,
            f"{origin}/markers",
            rr.LineStrips2D(strips, colors=colors, radii=-1.0, draw_order=4.0),
        )
        log_static(rec, f"{origin}/marker_labels", labels_2d(pos, labels, colors))
    else:
        log_static(rec, f"{origin}/markers", rr.Clear(recursive=False))
        log_static(rec, f"{origin}/marker_labels", rr.Clear(recursive=False))


def log_flutter_diagram(
    rec: rr.RecordingStream,
    V,
    damping,
    omega,
    V_F: float,
    current_V: float,
    *,
    damping_label: str = "g (−)",
    omega_label: str = "ω/ωα (−)",
    branch_names=None,
    damping_range: tuple[float, float] | None = None,
) -> None:
    """The V-g and V-ω diagram of the current wing, static: one curve per branch (rows of
    ``damping`` and ``omega``, shape (n_branches, n_V)), with the flutter speed V_F and the
    current speed parameter V marked. Non-finite entries (lost roots) break the curves."""
    V = np.asarray(V, dtype=float).ravel()
    g = np.atleast_2d(np.asarray(damping, dtype=float))
    w = np.atleast_2d(np.asarray(omega, dtype=float))
    if g.shape != w.shape or g.shape[1] != V.size:
        raise ValueError(
            f"flutter diagram: V has {V.size} points, damping {g.shape}, "
            f"omega {w.shape}; need (n_branches, {V.size}) for both"
        )
    if V.size < 2 or not np.isfinite(V).all() or np.any(np.diff(V) <= 0):
        raise ValueError("flutter diagram: V must be finite, increasing, at least 2 points")
    names = (
        list(branch_names)
        if branch_names is not None
        else [f"branch {i + 1}" for i in range(g.shape[0])]
    )
    x_range = (float(V[0]), float(V[-1]))
    if damping_range is None:
        lo, hi = padded_range(g, include=[0.0])
        damping_range = (lo, hi)
    charts = {
        VG: (Chart(x_range, damping_range), g, damping_label),
        VW: (Chart(x_range, padded_range(w, include=[0.0])), w, omega_label),
    }
    for origin, (chart, y, y_title) in charts.items():
        _log_chart(rec, origin, chart, "V = U/(b ωα) (−)", y_title)
        strips, colors, tags, tag_pos, tag_colors = [], [], [], [], []
        for i, row in enumerate(y):
            color = BRANCH_COLORS[i % len(BRANCH_COLORS)]
            parts = chart.clip_strip(V, row)
            strips += parts
            colors += [color] * len(parts)
            if parts:
                tags.append(names[i] if i < len(names) else f"branch {i + 1}")
                k = label_index(V, y, i, avoid=(V_F, current_V))
                anchor = chart.to_view([V[k]], [row[k]])[0]
                # below the curve in the upper half of the box, above it in the lower half
                below = anchor[1] < 0.5 * chart.height
                shift = 0.03 if below else -0.13
                tag_pos.append(anchor + np.array([0.0, shift * chart.height]))
                tag_colors.append(color)
        if origin == VG:
            zero = chart.hline(0.0)
            if zero is not None:
                log_static(
                    rec,
                    f"{origin}/zero",
                    rr.LineStrips2D([zero], colors=FRAME_COLOR, radii=-0.8, draw_order=2.0),
                )
        if strips:
            log_static(
                rec,
                f"{origin}/branches",
                rr.LineStrips2D(strips, colors=colors, radii=-1.5, draw_order=3.0),
            )
            log_static(
                rec, f"{origin}/branch_labels", labels_2d(np.array(tag_pos), tags, tag_colors)
            )
        _log_markers(rec, origin, chart, _num(V_F), _num(current_V))
