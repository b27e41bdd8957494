"""The layout the viewer opens with: time series | phase portrait + monitor | V-g, V-ω."""

from __future__ import annotations

import rerun.blueprint as rrb

from .chart import Chart
from .paths import PHASE, SERIES, TIMELINE, VERDICT, VG, VW


def _series_view(key: str, title: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=SERIES[key].path,
        name=title,
        plot_legend=rrb.PlotLegend(visible=False),
    )


def _chart_view(origin: str, title: str) -> rrb.Spatial2DView:
    (x0, x1), (y0, y1) = Chart((0.0, 1.0), (0.0, 1.0)).bounds()
    return rrb.Spatial2DView(
        origin=origin,
        name=title,
        background=(20, 20, 24),
        visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1]),
    )


def make_blueprint(*, follow: bool = True) -> rrb.Blueprint:
    """Blueprint: response and loads on the left, the (ξ, ξ', N) orbit with the monitor in the
    middle, the flutter diagram on the right, time panel below; ``follow`` keeps the time cursor
    on the newest data (live, and a bag opens at its end)."""
    series = rrb.Vertical(
        _series_view("xi", "Plunge ξ = h/b at tip, down + (−)"),
        _series_view("alpha", "Pitch α, nose up + (deg)"),
        _series_view("N", "Load factor N = 1 + ḧ/g (−)"),
        rrb.Tabs(
            _series_view("lift", "Lift per span, up + (N/m)"),
            _series_view("moment", "Moment per span about EA, nose up + (N·m/m)"),
            name="Aerodynamic loads",
        ),
        name="Response",
    )
    phase = rrb.Spatial3DView(
        origin=PHASE,
        name="Phase space (ξ, ξ', N), Figs. 11-12",
        background=(20, 20, 24),
        line_grid=rrb.LineGrid3D(visible=False),
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=(3.2, -3.2, 2.4),
            look_target=(0.0, 0.0, 0.0),
            eye_up=(0.0, 0.0, 1.0),
        ),
        time_ranges=rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
    )
    monitor = rrb.Vertical(
        rrb.TimeSeriesView(
            origin="monitor",
            contents=[f"+ {SERIES['zeta'].path}"],
            name="Monitor: damping ratio ζ per cycle (−)",
            plot_legend=rrb.PlotLegend(visible=False),
        ),
        rrb.StateTimelineView(origin=VERDICT, name="Monitor verdict"),
        row_shares=[3, 2],
    )
    middle = rrb.Vertical(phase, monitor, row_shares=[3, 2])
    flutter = rrb.Vertical(
        _chart_view(VG, "V-g: damping vs speed parameter"),
        _chart_view(VW, "V-ω: frequency vs speed parameter"),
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
