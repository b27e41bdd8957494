"""Pacing a sample loop against the wall clock, measuring how late each sample goes out.

Sample k is due at ``anchor_wall + (k − anchor_k)·dt/rate_factor`` (monotonic clock). A loop
that wakes late does the missed samples at once (each keeps its own stamp), unless it is more
than ``max_behind_s`` behind: then it re-anchors (sim time lags wall time from then on; no
sample is skipped). :class:`Lateness` keeps the histogram of (publish − due) times over the run.

:func:`set_realtime` asks for SCHED_FIFO, as ros2_control does for its loop, for the whole
process (see there why), with the loop thread one priority above the rest.
"""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np

__all__ = ["Lateness", "Pacer", "set_realtime"]


def set_realtime(priority: int) -> str | None:
    """SCHED_FIFO for every thread of this process: ``priority`` (1-99) for the calling (paced)
    thread, one less for the others; SCHED_OTHER for all with 0. Returns None on success, else
    why not (e.g. no CAP_SYS_NICE): the caller logs it.

    Process-wide, not only the paced thread as in C++: the paced thread needs the GIL, which any
    other thread of the process may hold, and its publish takes DDS locks that DDS's own threads
    hold; a neighbour's load that preempts one of them would stall the paced thread (priority
    inversion). They do little work, so running them at FIFO costs the machine nothing."""
    me = threading.get_native_id()
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [me]
    try:
        for tid in sorted(tids, key=lambda t: t != me):  # the caller first: it must succeed
            if priority > 0:
                p = int(priority) if tid == me else max(int(priority) - 1, 1)
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(p))
            else:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
    except ProcessLookupError:  # a thread ended meanwhile
        pass
    except (AttributeError, OSError) as e:
        return f"SCHED_FIFO priority {priority} not granted ({e}); pacing at normal priority"
    return None


class Lateness:
    """Histogram of sample lateness: 10 µs bins up to 100 ms, then one overflow bin."""

    BIN_S = 1e-5
    BINS = 10_000

    def __init__(self):
        self.counts = np.zeros(self.BINS + 1, dtype=np.int64)
        self.max_s = 0.0
        self.n = 0

    def add(self, late_s: float) -> None:
        late_s = max(late_s, 0.0)
        i = int(late_s / self.BIN_S)
        self.counts[i if i < self.BINS else self.BINS] += 1
        self.n += 1
        if late_s > self.max_s:
            self.max_s = late_s

    def quantile(self, q: float) -> float:
        """The q-quantile in s (upper edge of its bin), nan before any sample."""
        if self.n == 0:
            return math.nan
        i = int(np.searchsorted(np.cumsum(self.counts), q * self.n, side="left"))
        return self.max_s if i >= self.BINS else min((i + 1) * self.BIN_S, self.max_s)


class Pacer:
    """When the next samples are due. ``rate_factor`` 0 free-runs (always due)."""

    def __init__(self, dt_s: float, rate_factor: float = 1.0, max_behind_s: float = 0.25):
        self.dt_s, self.rate_factor, self.max_behind_s = dt_s, rate_factor, max_behind_s
        self.anchor_wall = time.monotonic()
        self.anchor_k = 0
        self.resyncs = 0  # re-anchorings after falling more than max_behind_s behind
        self.caught_up = 0  # samples done late, in a burst after a late wake-up
        self.lateness = Lateness()

    def anchor(self, k: int, now: float | None = None) -> None:
        """Sample k is due now."""
        self.anchor_wall, self.anchor_k = time.monotonic() if now is None else now, k

    def due_time(self, k: int) -> float:
        return self.anchor_wall + (k - self.anchor_k) * self.dt_s / self.rate_factor

    def due(self, k: int, now: float) -> int:
        """How many samples after sample k are due at ``now`` (0: sleep until due_time(k + 1))."""
        if self.rate_factor == 0.0:
            return 1
        period = self.dt_s / self.rate_factor
        n = self.anchor_k + int((now - self.anchor_wall) / period) - k
        if n * period > self.max_behind_s:  # hopelessly behind (suspend, overload)
            self.resyncs += 1
            self.anchor(k + 1, now)
            return 1
        if n > 1:
            self.caught_up += n - 1
        return max(n, 0)

    def diagnostic_values(self) -> dict:
        """Pacing counters and lateness quantiles (ms, 'n/a' before any paced sample)."""
        late = self.lateness

        def ms(s: float) -> str:
            return "n/a" if s != s else f"{1e3 * s:.3f}"

        return {
            "late_ticks_caught_up": self.caught_up,
            "resyncs": self.resyncs,
            "lateness_p50_ms": ms(late.quantile(0.5)),
            "lateness_p99_ms": ms(late.quantile(0.99)),
            "lateness_max_ms": ms(late.max_s if late.n else math.nan),
        }

    def sent(self, k: int, now: float) -> None:
        """Sample k went out at ``now``: record its lateness (paced runs only)."""
        if self.rate_factor > 0.0:
            self.lateness.add(now - self.due_time(k))
