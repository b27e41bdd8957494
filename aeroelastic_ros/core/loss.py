"""Loss is loud: what every consumer of the telemetry (monitor, recorder, bridge) says about the
samples it did not get, counted against their stamps by :class:`~.telemetry.StampCounter`.

The status goes WARN at the first lost sample and stays WARN (a run that lost data is never
"ok" again), and ERROR while more than :data:`ERROR_SHARE` of the samples are lost, over the
whole run or over the last status period. A console line, at most one every
:data:`LINE_PERIOD_S`, names each topic that lost samples since the last line and how many.
"""

from __future__ import annotations

from collections.abc import Mapping

from .telemetry import StampCounter

__all__ = ["ERROR_SHARE", "LINE_PERIOD_S", "LossWatch"]

ERROR_SHARE = 0.01  # ERROR past 1 % of the samples lost
LINE_PERIOD_S = 1.0  # at most one console line a second


class LossWatch:
    """The loss verdict of a set of counters (topic name -> StampCounter)."""

    def __init__(self, counters: Mapping[str, StampCounter]):
        self.counters = counters
        self._seen = {t: (0, 0) for t in counters}  # (received, missing) at the last check
        self._logged = {t: 0 for t in counters}  # missing at the last console line
        self._last_line_s: float | None = None

    def check(self, now_s: float) -> tuple[str, str, str | None]:
        """(level, message, console line or None) now; ``now_s`` a monotonic time in s."""
        lost = received = recent_lost = recent_received = 0
        for topic, c in self.counters.items():
            r0, m0 = self._seen.get(topic, (0, 0))
            recent_lost += c.missing - m0
            recent_received += c.received - r0
            lost += c.missing
            received += c.received
            self._seen[topic] = (c.received, c.missing)
        line = None
        if lost and (self._last_line_s is None or now_s - self._last_line_s >= LINE_PERIOD_S):
            new = {t: c.missing - self._logged.get(t, 0) for t, c in self.counters.items()}
            parts = [f"{t} {n}" for t, n in new.items() if n > 0]
            if parts:
                line = (
                    "lost samples since the last report: "
                    + ", ".join(parts)
                    + (f" (in all {lost} of {lost + received}, {share(lost, received):.2%})")
                )
                self._logged = {t: c.missing for t, c in self.counters.items()}
                self._last_line_s = now_s
        if not lost:
            return "ok", "", line
        whole, recent = share(lost, received), share(recent_lost, recent_received)
        level = "error" if max(whole, recent) > ERROR_SHARE else "warn"
        return level, f"{lost} samples lost ({whole:.2%})", line


def share(lost: int, received: int) -> float:
    """The lost share of the samples sent, lost / (received + lost); 0 when nothing was sent."""
    total = lost + received
    return lost / total if total else 0.0


def worse(a: str, b: str) -> str:
    """The worse of two levels ("ok" < "warn" < "error"; "stale" counts as "warn")."""
    rank = {"ok": 0, "warn": 1, "stale": 1, "error": 2}
    return a if rank[a] >= rank[b] else b
