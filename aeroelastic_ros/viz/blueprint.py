"""The layout the viewer opens with: time series | phase portrait + monitor | V-g, V-ω."""

from __future__ import annotations

import rerun.blueprint as rrb

from .chart import Chart
from .paths import PHASE, SERIES, TIMELINE, VERDICT, VG, VW


def _start(window_s: float | None) -> rrb.TimeRangeBoundary:
    if window_s:
        return rrb.TimeRangeBoundary.cursor_relative(seconds=-float(window_s))
    return rrb.TimeRangeBoundary.infinite()


def _time_axis(window_s: float | None) -> rrb.TimeAxis:
    """The shared time range of every series (zooming one zooms all): the whole run up to the
    cursor, or the last ``window_s`` seconds."""
    return rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=_start(window_s), end=rrb.TimeRangeBoundary.cursor_relative()
        ),
    )


def _series_view(key: str, title: str, axis: rrb.TimeAxis) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=SERIES[key].path,
        name=title,
        plot_legend=rrb.PlotLegend(visible=False),
        axis_x=axis,
    )


def chart_view(origin: str, title: str) -> rrb.Spatial2DView:
    """A 2-D view of one chart (:class:`~.chart.Chart`'s unit box, dark background)."""
    (x0, x1), (y0, y1) = Chart((0.0, 1.0), (0.0, 1.0)).bounds()
    return rrb.Spatial2DView(
        origin=origin,
        name=title,
        background=(20, 20, 24),
        visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1]),
    )


def space_view(origin: str, name: str, eye, **extra) -> rrb.Spatial3DView:
    """A 3-D view of a unit box, orbiting about its centre from ``eye``, z up, no grid."""
    return rrb.Spatial3DView(
        origin=origin,
        name=name,
        background=(20, 20, 24),
        line_grid=rrb.LineGrid3D(visible=False),
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=eye,
            look_target=(0.0, 0.0, 0.0),
            eye_up=(0.0, 0.0, 1.0),
        ),
        **extra,
    )


def make_blueprint(
    *, follow: bool = True, window_s: float | None = None, phase_window_s: float | None = None
) -> rrb.Blueprint:
    """Blueprint: response and loads on the left, the (ξ, ξ', N) orbit with the monitor in the
    middle, the flutter diagram on the right, time panel below. ``follow`` keeps the time cursor
    on the newest data (live, and a bag opens at its end); ``window_s`` / ``phase_window_s``
    show only that many seconds before the cursor in the series / the phase portrait (None or
    0: the whole run)."""
    axis = _time_axis(window_s)
    series = rrb.Vertical(
        _series_view("xi", "Plunge ξ = h/b at tip, down + (−)", axis),
        _series_view("alpha", "Pitch α, nose up + (deg)", axis),
        _series_view("N", "Load factor N = 1 + ḧ/g (−)", axis),
        rrb.Tabs(
            _series_view("lift", "Lift per span, up + (N/m)", axis),
            _series_view("moment", "Moment per span about EA, nose up + (N·m/m)", axis),
            name="Aerodynamic loads",
        ),
        name="Response",
    )
    phase = space_view(
        PHASE,
        "Phase space (ξ, ξ', N), Figs. 11-12",
        (3.2, -3.2, 2.4),
        time_ranges=rrb.VisibleTimeRange(
            TIMELINE, start=_start(phase_window_s), end=rrb.TimeRangeBoundary.cursor_relative()
        ),
    )
    monitor = rrb.Vertical(
        rrb.TimeSeriesView(
            origin="monitor",
            contents=[f"+ {SERIES['zeta'].path}"],
            name="Monitor: damping ratio ζ per cycle (−)",
            plot_legend=rrb.PlotLegend(visible=False),
            axis_x=axis,
        ),
        rrb.StateTimelineView(origin=VERDICT, name="Monitor verdict"),
        row_shares=[3, 2],
    )
    middle = rrb.Vertical(phase, monitor, row_shares=[3, 2])
    flutter = rrb.Vertical(
        chart_view(VG, "V-g: damping vs speed parameter"),
        chart_view(VW, "V-ω: frequency vs speed parameter"),
        row_shares=[1, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(series, middle, flutter, column_shares=[4, 4, 3]),
        rrb.TimePanel(
            timeline=TIMELINE,
            state="collapsed",
            play_state="following" if follow else "paused",
        ),
        rrb.BlueprintPanel(state="hidden"),
        rrb.SelectionPanel(state="hidden"),
        collapse_panels=False,
    )
