"""A campaign's plots: PNG files (matplotlib, Agg) and one rerun recording ``plots.rrd``.

* ``worst_load_vs_H.png``: for a search over the tuned gust's ``pulse.H_m``, the peak |ΔN| and
  the peak |lift| per span against H, one curve per combination of the other parameters (e.g.
  per speed), the worst H marked;
* ``flutter_boundary.png``: for compute flutter, U_F (or V_F) over the grid: a curve per value of
  a second parameter, or over one;
* ``error_histograms.png``: for flights with the monitor, the histograms of ζ and ω identified
  minus exact (Monte Carlo studies).

The recording holds the same charts in the house style of :mod:`aeroelastic_ros.viz.chart`.
"""

from __future__ import annotations

import math
import os
from collections import defaultdict

import numpy as np

__all__ = ["draw"]


def _rows(cases, journal):
    return [(c, journal.done[c.hash]["outputs"]) for c in cases
            if c.hash in journal.done and not journal.done[c.hash]["error"]]  # fmt: skip


def _label(params: dict, skip) -> str:
    return ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in params.items() if k not in skip)  # fmt: skip


def _curves_over(rows, x_name: str, y_of) -> dict:
    """{label of the other parameters: (x sorted, y)}."""
    groups = defaultdict(list)
    for c, o in rows:
        if x_name in c.params:
            groups[_label(c.params, (x_name, "seed"))].append((c.params[x_name], y_of(o)))
    return {k: tuple(np.array(v, float) for v in zip(*sorted(g), strict=True))
            for k, g in groups.items()}  # fmt: skip


def _series(c, rows) -> list[tuple[str, str, str, dict]]:
    """(file stem, x title, y title, {label: (x, y)}) of every chart this campaign has."""
    out = []
    if c.compute in ("loads", "flight") and any("pulse.H_m" in k.params for k, _ in rows):
        out.append(("worst_load_vs_H", "gradient H (m)", "peak |ΔN| (-)",
                    _curves_over(rows, "pulse.H_m", lambda o: o["dN_abs_max"])))  # fmt: skip
        out.append(("worst_lift_vs_H", "gradient H (m)", "peak |lift| (N/m)",
                    _curves_over(rows, "pulse.H_m",
                                 lambda o: max(o["lift_max"], -o["lift_min"]))))  # fmt: skip
    if c.compute == "flutter" and c.product:
        names = list(c.product)
        dim = any(math.isfinite(o["U_F_m_s"]) for _, o in rows)
        key, title = ("U_F_m_s", "flutter boundary U_F (m/s)") if dim else ("V_F", "V_F (-)")
        out.append(("flutter_boundary", names[0], title,
                    _curves_over(rows, names[0], lambda o: o[key])))  # fmt: skip
    return out


def _histograms(c, rows):
    if c.compute != "flight":
        return []
    out = []
    for key, title in (("zeta_error", "ζ identified − exact (-)"),
                       ("omega_error_rad_s", "ω identified − exact (rad/s)")):  # fmt: skip
        v = np.array([o[key] for _, o in rows], float)
        v = v[np.isfinite(v)]
        if v.size:
            out.append((key, title, v))
    return out


def _png(path: str, title: str, xt: str, yt: str, curves: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=110)
    for label, (x, y) in curves.items():
        (ln,) = ax.plot(x, y, "o-", ms=3, label=label or "all")
        if y.size and np.isfinite(y).any():
            j = int(np.nanargmax(y)) if "boundary" not in path else int(np.nanargmin(y))
            ax.plot(x[j], y[j], "*", ms=12, color=ln.get_color())
    ax.set_xlabel(xt)
    ax.set_ylabel(yt)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if len(curves) <= 12:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _hist_png(path: str, title: str, hists) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(hists), figsize=(4.2 * len(hists), 3.6), dpi=110)
    for ax, (_, xt, v) in zip(np.atleast_1d(axes), hists, strict=True):
        ax.hist(v, bins=min(40, max(5, v.size // 5)))
        ax.set_xlabel(xt)
        ax.set_ylabel("cases")
        ax.set_title(f"{v.size} cases: mean {v.mean():.3g}, sd {v.std():.3g}", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _rrd(path: str, name: str, charts, hists) -> None:
    import rerun as rr
    import rerun.blueprint as rrb

    from ..viz.blueprint import chart_view
    from ..viz.chart import Chart, padded_range
    from ..viz.colors import ramp
    from ..viz.logging import _log_chart, labels_2d, log_static

    views = [chart_view(f"campaign/{s}", yt) for s, _, yt, _ in charts]
    views += [chart_view(f"campaign/{k}", t) for k, t, _ in hists]
    tmp = path + ".part"
    rec = rr.RecordingStream("aeroelastic_ros_campaign")
    rec.save(tmp, default_blueprint=rrb.Blueprint(rrb.Grid(*views, name=name)))
    try:
        for stem, xt, yt, curves in charts:
            o = f"campaign/{stem}"
            xs = np.concatenate([x for x, _ in curves.values()] or [np.zeros(1)])
            ys = np.concatenate([y for _, y in curves.values()] or [np.zeros(1)])
            ch = Chart(padded_range(xs[np.isfinite(xs)], 0.03),
                       padded_range(ys[np.isfinite(ys)], 0.08))  # fmt: skip
            _log_chart(rec, o, ch, xt, yt)
            colors = ramp(np.linspace(0, 0.75, max(1, len(curves))))
            for i, (label, (x, y)) in enumerate(curves.items()):
                ok = np.isfinite(y)
                pts = ch.to_view(x[ok], y[ok])
                if len(pts) > 1:
                    log_static(rec, f"{o}/c{i}", rr.LineStrips2D([pts], colors=colors[i],
                               radii=-1.2, draw_order=4.0))  # fmt: skip
                if len(pts):
                    log_static(rec, f"{o}/p{i}", rr.Points2D(pts, colors=colors[i], radii=-3.0,
                               draw_order=5.0))  # fmt: skip
                    log_static(rec, f"{o}/l{i}", labels_2d(pts[-1:], [label or "all"],
                               [colors[i]]))  # fmt: skip
        for key, title, v in hists:
            counts, edges = np.histogram(v, bins=min(40, max(5, v.size // 5)))
            ch = Chart((float(edges[0]), float(edges[-1])), (0.0, float(counts.max()) * 1.1))
            o = f"campaign/{key}"
            _log_chart(rec, o, ch, title, "cases")
            bars = [ch.to_view(np.array([a, a, b, b]), np.array([0, n, n, 0]))
                    for a, b, n in zip(edges[:-1], edges[1:], counts, strict=True)]  # fmt: skip
            log_static(rec, f"{o}/bars", rr.LineStrips2D(bars, colors=(70, 120, 240),
                       radii=-1.0, draw_order=4.0))  # fmt: skip
    finally:
        rec.flush()
        rec.disconnect()
    os.replace(tmp, path)


def draw(c, cases, journal, folder: str) -> list[str]:
    """Write the campaign's PNGs and ``plots.rrd`` into ``folder``; the files written."""
    rows = _rows(cases, journal)
    charts = [s for s in _series(c, rows) if s[3]]
    hists = _histograms(c, rows)
    made = []
    for stem, xt, yt, curves in charts:
        p = os.path.join(folder, f"{stem}.png")
        _png(p, f"{c.name}: {yt} against {xt}", xt, yt, curves)
        made.append(p)
    if hists:
        p = os.path.join(folder, "error_histograms.png")
        _hist_png(p, f"{c.name}: identification error", hists)
        made.append(p)
    if charts or hists:
        p = os.path.join(folder, "plots.rrd")
        _rrd(p, c.name, charts, hists)
        made.append(p)
    return made
