"""A flutter map as a rerun recording (``aeroelastic-ros flutter CONFIG --grid ... --rrd F``).

Three 2-D charts in the house style (:mod:`viz.chart`), against the first grid parameter:

* ``map/speed``: the stability boundary (U∞ in m/s for a dimensional wing, V for a section), a
  dot per grid point coloured by its kind (flutter blue, divergence orange); for a 1-D map also
  the divergence speed U_D and the flutter branch past divergence, and a line where the boundary
  switches from one kind to the other;
* ``map/omega``: the flutter frequency ω_F (rad/s, or ω_F/ω_α), ``map/k``: k_F = ω_F b/U.

A second grid parameter gives one curve per value, coloured from blue to yellow (orange stays
the colour of divergence) and named in the legend.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .blueprint import chart_view
from .chart import Chart, padded_range
from .colors import ramp
from .logging import _log_chart, labels_2d, log_static

SPEED, OMEGA, K = "map/speed", "map/omega", "map/k"
KIND_COLORS = {"flutter": (70, 120, 240), "divergence": (245, 110, 40), "none": (140, 140, 140)}
BOUNDARY_COLOR, FLUTTER_BRANCH_COLOR, SWITCH_COLOR = (
    (235, 235, 235),
    (120, 160, 250),
    (230, 200, 60),
)


def _table(fm) -> dict:
    """Columns of the map as (n_curves, n0) arrays, in the units the charts show."""
    rows = fm.rows()
    dim = "U_F_m_s" in rows[0]
    n0 = fm.shape[0]

    def col(key):
        return np.array([r[key] for r in rows], dtype=float).reshape(-1, n0)

    sp = "U_{}_m_s" if dim else "V_{}"
    return {
        "dimensional": dim,
        "boundary": col(sp.format("F")),
        "divergence": col(sp.format("D")),
        "flutter": col(sp.format("flutter")),
        "omega": col("omega_F_rad_s" if dim else "omega_ratio_F"),
        "k": col("k_F"),
        "kind": np.array([r["kind"] for r in rows]).reshape(-1, n0),
    }


def _label(axis) -> str:
    from ..model.params import SPECS

    s = SPECS[axis.name]
    return f"{axis.name} ({s.unit})"


def _log_curves(rec, origin: str, chart: Chart, x, ys, colors, radius=-1.5, order=3.0) -> int:
    strips, cols = [], []
    for y, c in zip(ys, colors, strict=True):
        parts = chart.clip_strip(x, y)
        strips += parts
        cols += [c] * len(parts)
    if strips:
        log_static(
            rec, origin, rr.LineStrips2D(strips, colors=cols, radii=radius, draw_order=order)
        )
    return len(strips)


def _log_texts(rec, origin: str, pos, texts, colors) -> None:
    if texts:
        log_static(rec, origin, labels_2d(np.asarray(pos, dtype=float), texts, colors))


def legend_anchors(chart: Chart, occupied: np.ndarray, n: int) -> np.ndarray:
    """Anchors of n legend lines in the corner of the plot box with the fewest drawn points."""
    w, h = chart.width, chart.height
    step, width = 0.075 * h, 0.34 * w
    best = None
    for x0 in (0.03 * w, 0.5 * w - width / 2, 0.97 * w - width):
        for y0 in (0.05 * h, 0.95 * h - n * step):
            box = (occupied[:, 0] > x0) & (occupied[:, 0] < x0 + width)
            box &= (occupied[:, 1] > y0 - step) & (occupied[:, 1] < y0 + n * step)
            if best is None or box.sum() < best[0]:
                best = (int(box.sum()), x0, y0)
    _, x0, y0 = best
    return np.array([[x0 + width / 2, y0 + i * step] for i in range(n)])


def log_chart(rec, origin: str, fm, y, y_title: str, kinds, extra=(), legend=True, zero=True):
    """One chart: a curve per row of y (and of each ``extra`` (rows, colour, name)), a dot per
    grid point (1-D: coloured by kind; 2-D: by curve, divergence in orange), the switches of a
    1-D map, and a legend in the emptiest corner. Returns the number of curves and dots."""
    x = fm.axes[0].values
    lo, hi = padded_range(y, 0.08, include=[0.0] if zero else [])
    others = padded_range([e[0] for e in extra], 0.08)[1] if extra else hi
    chart = Chart(padded_range(x, 0.02), (lo, min(max(hi, others), hi + 0.8 * (hi - lo))))
    _log_chart(rec, origin, chart, _label(fm.axes[0]), y_title)
    many = y.shape[0] > 1
    colors = ramp(np.linspace(0, 0.75, y.shape[0])) if many else np.array([BOUNDARY_COLOR])
    n = _log_curves(rec, f"{origin}/boundary", chart, x, y, colors, -1.2, 4.0)
    entries = [] if many else [("boundary (first instability)", BOUNDARY_COLOR)]
    for i, (rows, color, name) in enumerate(extra):
        n += _log_curves(rec, f"{origin}/extra{i}", chart, x, rows, [color] * len(rows), -1.2)
        entries.append((name, color))
    ok = np.isfinite(y) & (y >= chart.y_range[0]) & (y <= chart.y_range[1])
    dots = chart.to_view(np.broadcast_to(x, y.shape)[ok], y[ok])
    shown = kinds[ok]
    if many:
        dcol = np.repeat(colors[:, None, :], y.shape[1], axis=1)[ok]
        dcol[shown == "divergence"] = KIND_COLORS["divergence"]
    else:
        dcol = np.array([KIND_COLORS[k] for k in shown]).reshape(-1, 3)
    if dots.size:
        log_static(
            rec, f"{origin}/points", rr.Points2D(dots, colors=dcol, radii=-3.0, draw_order=5.0)
        )
    if many:
        a1 = fm.axes[1]
        for j in np.unique(np.linspace(0, y.shape[0] - 1, min(8, y.shape[0])).astype(int)):
            entries.append((f"{a1.name} = {a1.values[j]:.4g}", tuple(colors[j])))
        kinds_named = ("divergence",)
    else:
        kinds_named = ("flutter", "divergence")
    entries += [(f"● {k}", KIND_COLORS[k]) for k in kinds_named if (shown == k).any()]
    switches = [] if many else [(s, chart.vline(s["at"])) for s in fm.switches()]
    switches = [(s, ln) for s, ln in switches if ln is not None]
    entries += [(f"| {s['kinds'][0]} / {s['kinds'][1]} at {s['at']:.4g}", SWITCH_COLOR)
                for s, _ in switches]  # fmt: skip
    if switches:
        log_static(
            rec,
            f"{origin}/switch",
            rr.LineStrips2D([ln for _, ln in switches], colors=SWITCH_COLOR, radii=-1.0),
        )
    if legend and entries:
        drawn = np.vstack(
            [dots.reshape(-1, 2)] + [chart.to_view(x, r) for e in extra for r in e[0]]
        )
        anchors = legend_anchors(chart, drawn[np.isfinite(drawn).all(axis=1)], len(entries))
        _log_texts(rec, f"{origin}/legend", anchors, [t for t, _ in entries],
                   [c for _, c in entries])  # fmt: skip
    return n + int(dots.shape[0])


def log_map(rec, fm) -> dict[str, int]:
    """The three charts of a map; returns how many curves and points each drew."""
    t = _table(fm)
    extra = ()
    if t["boundary"].shape[0] == 1:
        extra = (
            (t["divergence"], KIND_COLORS["divergence"], "divergence speed"),
            (t["flutter"], FLUTTER_BRANCH_COLOR, "flutter branch"),
        )
    unit = "U∞ (m/s)" if t["dimensional"] else "V = U/(b ωα) (−)"
    om = "ω_F (rad/s)" if t["dimensional"] else "ω_F/ωα (−)"
    flutter_only = np.where(t["kind"] == "flutter", 1.0, np.nan)
    small = {"legend": False, "zero": False}
    return {
        "speed": log_chart(rec, SPEED, fm, t["boundary"], f"boundary {unit}", t["kind"], extra),
        "omega": log_chart(rec, OMEGA, fm, t["omega"] * flutter_only, om, t["kind"], **small),
        "k": log_chart(rec, K, fm, t["k"] * flutter_only, "k_F = ω_F b/U (−)", t["kind"], **small),
    }


def blueprint(title: str) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            chart_view(SPEED, f"Stability boundary: {title}"),
            rrb.Vertical(
                chart_view(OMEGA, "Flutter frequency"), chart_view(K, "Reduced frequency k_F")
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="collapsed"),
        rrb.BlueprintPanel(state="hidden"),
        rrb.SelectionPanel(state="hidden"),
        collapse_panels=False,
    )


def write_rrd(fm, path: str, title: str) -> dict[str, int]:
    """Write the map's recording to ``path`` (via ``path.part``, renamed when complete)."""
    import os

    tmp = path + ".part"
    rec = rr.RecordingStream("aeroelastic_ros_flutter_map")
    rec.save(tmp, default_blueprint=blueprint(title))
    try:
        n = log_map(rec, fm)
    finally:
        rec.flush()
        rec.disconnect()
    os.replace(tmp, path)
    return n
