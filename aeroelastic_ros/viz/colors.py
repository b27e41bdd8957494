"""Colours of the phase-space line: by time (a perceptual ramp) or by the monitor's verdict."""

from __future__ import annotations

import numpy as np

from .paths import NO_VERDICT_COLOR, STATE_COLORS

# Blue -> cyan -> green -> yellow -> orange: every stop bright enough on a dark background.
_RAMP = np.array(
    [
        [70, 120, 240],
        [40, 200, 210],
        [110, 215, 90],
        [245, 205, 50],
        [245, 110, 40],
    ],
    dtype=float,
)


def ramp(fraction) -> np.ndarray:
    """RGB uint8 colours, shape (n, 3), for fractions in [0, 1] (clipped)."""
    f = np.clip(np.asarray(fraction, dtype=float).ravel(), 0.0, 1.0)
    f = np.where(np.isfinite(f), f, 0.0)
    x = f * (len(_RAMP) - 1)
    i = np.minimum(x.astype(int), len(_RAMP) - 2)
    w = (x - i)[:, None]
    return np.round(_RAMP[i] * (1 - w) + _RAMP[i + 1] * w).astype(np.uint8)


def time_colors(t, t0: float, span: float) -> np.ndarray:
    """Colours for times t: ``t0`` at the dark end, ``t0 + span`` and later at the bright end."""
    span = span if span > 0 else 1.0
    return ramp((np.asarray(t, dtype=float) - t0) / span)


def verdict_colors(t, verdict_t, verdict_states) -> np.ndarray:
    """Colours for times t by the latest verdict at or before each (grey before any)."""
    t = np.asarray(t, dtype=float).ravel()
    vt = np.asarray(verdict_t, dtype=float).ravel()
    table = np.array(
        [STATE_COLORS.get(s, NO_VERDICT_COLOR) for s in verdict_states] + [NO_VERDICT_COLOR],
        dtype=np.uint8,
    )
    if vt.size == 0:
        return np.repeat(table[-1:], t.size, axis=0)
    idx = np.searchsorted(vt, t, side="right") - 1
    return table[np.where(idx >= 0, idx, len(table) - 1)]
