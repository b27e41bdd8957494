"""Geometry of a 2-D line chart drawn in a rerun 2-D view: frame, grid, tick labels (numpy only).

rerun's 2-D views have no data axes, so a chart maps data (x, y) into a fixed box
``[0, width] × [0, height]`` of view units (y flipped: view y grows downwards) and draws its own
frame, grid lines and tick labels there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def nice_ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    """About ``n`` round tick values (1, 2, 2.5, 5 × 10^k steps) covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"tick range must be finite, got [{lo}, {hi}]")
    if hi <= lo:
        hi = lo + (abs(lo) if lo else 1.0)
    raw = (hi - lo) / max(n - 1, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * 0.999)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = np.arange(first, hi + step * 1e-6, step)
    return np.round(ticks / step) * step  # no 0.30000000000000004


def padded_range(values, pad: float = 0.05, include=()) -> tuple[float, float]:
    """[min, max] of the finite values (and of ``include``), widened by ``pad`` of the span."""
    v = np.asarray(values, dtype=float).ravel()
    v = np.concatenate([v[np.isfinite(v)], np.asarray(include, dtype=float).ravel()])
    if v.size == 0:
        return 0.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - pad * span, hi + pad * span


def tick_text(value: float, step: float) -> str:
    """A tick label with just enough decimals for the step."""
    decimals = max(0, -math.floor(math.log10(step) + 1e-9)) if step > 0 else 0
    if step > 0 and abs(step * 10**decimals - round(step * 10**decimals)) > 1e-6:
        decimals += 1
    text = f"{value:.{decimals}f}"
    return "0" if text in ("-0", "-0.0", "-0.00", "-0.000") else text


@dataclass(frozen=True)
class Chart:
    """A data window ``x_range × y_range`` drawn into a ``width × height`` box of view units."""

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    width: float = 1.6
    height: float = 1.0

    def __post_init__(self):
        for name, (lo, hi) in (("x_range", self.x_range), ("y_range", self.y_range)):
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise ValueError(f"{name} must be finite with lo < hi, got ({lo}, {hi})")

    def to_view(self, x, y) -> np.ndarray:
        """Data points -> view positions, shape (n, 2); y flipped so that up is up."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        u = (x - x0) / (x1 - x0) * self.width
        v = self.height - (y - y0) / (y1 - y0) * self.height
        return np.column_stack([u.ravel(), v.ravel()])

    def clip_strip(self, x, y) -> list[np.ndarray]:
        """View polylines of the finite points inside the window (split at gaps and exits)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        inside = np.isfinite(x) & np.isfinite(y) & (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        strips, start = [], None
        for i, ok in enumerate(np.append(inside, False)):
            if ok and start is None:
                start = i
            elif not ok and start is not None:
                if i - start >= 2:
                    strips.append(self.to_view(x[start:i], y[start:i]))
                start = None
        return strips

    def x_ticks(self, n: int = 6) -> np.ndarray:
        return nice_ticks(*self.x_range, n)

    def y_ticks(self, n: int = 6) -> np.ndarray:
        return nice_ticks(*self.y_range, n)

    def frame(self) -> list[np.ndarray]:
        """The box around the plot area."""
        w, h = self.width, self.height
        return [np.array([[0, 0], [w, 0], [w, h], [0, h], [0, 0]], dtype=float)]

    def grid(self) -> list[np.ndarray]:
        """Grid lines at the ticks inside the window."""
        lines = []
        for x in self.x_ticks():
            lines.append(self.to_view([x, x], list(self.y_range)))
        for y in self.y_ticks():
            lines.append(self.to_view(list(self.x_range), [y, y]))
        return lines

    def vline(self, x: float) -> np.ndarray | None:
        """A vertical line across the window at data x, or None if outside."""
        if not (math.isfinite(x) and self.x_range[0] <= x <= self.x_range[1]):
            return None
        return self.to_view([x, x], list(self.y_range))

    def hline(self, y: float) -> np.ndarray | None:
        """A horizontal line across the window at data y, or None if outside."""
        if not (math.isfinite(y) and self.y_range[0] <= y <= self.y_range[1]):
            return None
        return self.to_view(list(self.x_range), [y, y])

    def tick_labels(self) -> tuple[np.ndarray, list[str]]:
        """Anchor positions and texts of the x tick labels (below) and y tick labels (left)."""
        pos, text = [], []
        xt, yt = self.x_ticks(), self.y_ticks()
        xs = xt[1] - xt[0] if len(xt) > 1 else 1.0
        ys = yt[1] - yt[0] if len(yt) > 1 else 1.0
        off = 0.02 * self.height  # rerun draws a point's label a little below the point
        for x in xt:
            u = self.to_view([x], [self.y_range[0]])[0]
            pos.append([u[0], u[1] + off])
            text.append(tick_text(x, xs))
        for y in yt:
            u = self.to_view([self.x_range[0]], [y])[0]
            pos.append([u[0] - 0.09 * self.width, u[1] - 0.06 * self.height])
            text.append(tick_text(y, ys))
        return np.asarray(pos, dtype=float), text

    def axis_title_positions(self) -> np.ndarray:
        """Anchors of the x title (below the tick labels) and the y title (above the box)."""
        w, h = self.width, self.height
        return np.array([[w / 2, h * 1.16], [0.2 * w, -0.2 * h]])

    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """View x and y ranges that show the box with its labels."""
        return (-0.16 * self.width, 1.04 * self.width), (-0.26 * self.height, 1.32 * self.height)
