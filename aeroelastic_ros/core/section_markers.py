"""The wing section drawn for Foxglove and RViz, without ROS: the chord line at plunge h and
pitch α, the elastic axis and the centre of gravity, in the frame ``wing`` (REP 103 FLU at the
elastic axis at rest: x forward, y left, z up).

Signs as MODEL.md: h positive down, α nose up. The elastic axis lies ``a·b`` aft of mid-chord
(Theodorsen's a, in semichords b), so the leading edge is ``(1 + a) b`` ahead of it and the
trailing edge ``(1 − a) b`` aft; the centre of gravity ``x_α b`` aft. A point ``x`` ahead of
the elastic axis sits at ``(x cos α, −h + x sin α)``.
"""

from __future__ import annotations

import math

__all__ = ["FRAME", "section_points"]

FRAME = "wing"


def section_points(b: float, a: float, x_alpha: float, h: float, alpha: float) -> dict:
    """{"leading_edge", "trailing_edge", "elastic_axis", "cg"}: (x, z) in m, frame :data:`FRAME`.

    >>> p = section_points(1.0, -0.5, 0.25, 0.1, 0.0)
    >>> p["leading_edge"], p["trailing_edge"], p["elastic_axis"], p["cg"]
    ((0.5, -0.1), (-1.5, -0.1), (0.0, -0.1), (-0.25, -0.1))
    >>> [round(v, 12) for v in section_points(1.0, 0.0, 0.0, 0.0, math.pi / 2)["leading_edge"]]
    [0.0, 1.0]
    """
    c, s = math.cos(alpha), math.sin(alpha)

    def at(x: float) -> tuple[float, float]:
        return (x * c, -h + x * s)

    return {
        "leading_edge": at((1.0 + a) * b),
        "trailing_edge": at(-(1.0 - a) * b),
        "elastic_axis": at(0.0),
        "cg": at(-x_alpha * b),
    }
