"""The flutter monitor's stream bookkeeping for the sweep (ROS-free): which samples are a decay.

After each accepted pulse (blast, sonic boom, 1-cosine gust) the free decay starts when the
pulse ends (Eq. 30: r τ_p after its start) and lasts ``decay_s``; its ξ (and α) samples, matched
by stamp, are what :class:`~aeroelastic_ros.model.sweep.SweepPredictor` identifies. Pulses are
learnt from ``wing/events`` (kind, τ_p by id) and their acceptance from ``wing/event_feedback``
(t_start), in either order; a ``wing/config`` change closes the open window.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from ..contracts import WingConfig

__all__ = ["PULSE_LENGTH", "DecayWindow", "SweepConfig", "SweepTracker", "sweep_config"]


class DecayWindow:
    """The samples of one free decay, gathered from a stream: ξ and α matched by stamp (ns).

    Samples before ``t_from`` (the end of the pulse) are ignored; the window is complete once a
    sample at or after ``t_from + duration_s`` arrived. Memory is bounded by ``max_samples``.
    """

    def __init__(self, speed: float, t_from: float, duration_s: float, max_samples: int = 20000):
        if not (math.isfinite(t_from) and math.isfinite(duration_s) and duration_s > 0):
            raise ValueError("DecayWindow: t_from and duration_s must be finite, duration_s > 0")
        self.speed, self.t_from, self.duration_s = float(speed), float(t_from), float(duration_s)
        self.max_samples = int(max_samples)
        self._xi: dict[int, float] = {}
        self._alpha: dict[int, float] = {}
        self.t_last = -math.inf

    @property
    def t_end(self) -> float:
        return self.t_from + self.duration_s

    @property
    def complete(self) -> bool:
        return self.t_last >= self.t_end

    def _put(self, store: dict, t_ns: int, value: float) -> None:
        t = t_ns * 1e-9
        if t < self.t_from or t > self.t_end or not math.isfinite(value):
            self.t_last = max(self.t_last, t)
            return
        if len(store) < self.max_samples:
            store[int(t_ns)] = float(value)
        self.t_last = max(self.t_last, t)

    def add_xi(self, t_ns: int, xi: float) -> None:
        self._put(self._xi, t_ns, xi)

    def add_alpha(self, t_ns: int, alpha: float) -> None:
        self._put(self._alpha, t_ns, alpha)

    def add_batch(self, t_ns: np.ndarray, values: np.ndarray, alpha: bool = False) -> None:
        """Many samples at once (stamps in ns, int64), as :meth:`add_xi` / :meth:`add_alpha`."""
        if t_ns.size == 0:
            return
        t = t_ns * 1e-9
        keep = (t >= self.t_from) & (t <= self.t_end) & np.isfinite(values)
        store = self._alpha if alpha else self._xi
        room = self.max_samples - len(store)
        for k, v in zip(t_ns[keep][:room].tolist(), values[keep][:room].tolist(), strict=True):
            store[k] = v
        self.t_last = max(self.t_last, float(t.max()))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(t s, ξ, α or None): α only when it was received for (nearly) every ξ stamp."""
        keys = sorted(self._xi)
        t = np.array(keys, dtype=float) * 1e-9
        xi = np.array([self._xi[k] for k in keys])
        both = [k for k in keys if k in self._alpha]
        if keys and len(both) >= 0.95 * len(keys):
            t = np.array(both, dtype=float) * 1e-9
            return (
                t,
                np.array([self._xi[k] for k in both]),
                np.array([self._alpha[k] for k in both]),
            )
        return t, xi, None


PULSE_LENGTH = {"blast": 1.0, "sonic_boom": 2.0, "gust_1cos": 1.0}  # in τ_p (Eq. 30: r)
SPEED_KEYS = ("speed", "speed_m_s")


@dataclass(frozen=True)
class SweepConfig:
    """What the sweep needs of one ``/wing/config`` document."""

    speed: float  # U∞ (m/s) for a dimensional wing, V for a section: predictions come back so
    unit: str  # "m/s" or "V"
    tau_per_s: float  # U/b, 1/s: converts pulse lengths τ_p to seconds
    key: str  # every parameter but the speed: when it changes, a new sweep starts


def sweep_config(doc) -> SweepConfig | None:
    """The sweep's view of a config document (a :class:`WingConfig`, or its JSON as a dict),
    or None if it lacks the derived values."""
    if isinstance(doc, dict):
        params, derived = doc.get("params"), doc.get("derived")
        if not isinstance(params, dict) or not isinstance(derived, dict):
            return None
        doc = WingConfig(params, derived, 0.0)
    if not isinstance(doc, WingConfig):
        return None
    U, b = doc.positive("U_m_s"), doc.positive("b_m")
    if doc.speed is None or U is None or b is None:
        return None
    rest = {k: v for k, v in doc.params.items() if k not in SPEED_KEYS}
    return SweepConfig(doc.speed, "m/s" if doc.dimensional else "V", U / b,
                       json.dumps(rest, sort_keys=True))  # fmt: skip


def _remember(store: dict, key, value, limit: int) -> None:
    """store[key] = value, forgetting the oldest entry beyond ``limit``."""
    store.pop(key, None)
    if len(store) >= limit:
        store.pop(next(iter(store)))
    store[key] = value


class SweepTracker:
    """Stream bookkeeping of the sweep (ROS-free; the monitor node feeds it).

    Pulses are learnt from the events (kind, τ_p by id) and their acceptance (t_start), which may
    arrive in either order (two topics); the free
    decay starts when the pulse ends and lasts ``decay_s``; a configuration change closes the open
    window (kept if it already holds ``min_decay_s``). Methods return a finished
    :class:`DecayWindow` when there is one to identify.
    """

    def __init__(self, decay_s: float = 1.5, min_decay_s: float = 0.5, max_events: int = 256):
        if not (0 < min_decay_s <= decay_s < math.inf):
            raise ValueError("SweepTracker: need 0 < min_decay_s <= decay_s < inf")
        self.decay_s, self.min_decay_s, self.max_events = decay_s, min_decay_s, max_events
        self.config: SweepConfig | None = None
        self.window: DecayWindow | None = None
        self.pulses: dict[str, tuple[str, float]] = {}  # id -> (kind, τ_p)
        self.accepted: dict[str, float] = {}  # id -> t_start, acceptances ahead of their event
        self.counts = {"windows": 0, "short_windows": 0, "pulses_unknown": 0, "new_sweeps": 0}

    def _close(self) -> DecayWindow | None:
        w, self.window = self.window, None
        if w is None:
            return None
        t, _, _ = w.arrays()
        if t.size >= 64 and t[-1] - t[0] >= self.min_decay_s:
            self.counts["windows"] += 1
            return w
        self.counts["short_windows"] += 1
        return None

    def on_config(self, doc) -> tuple[DecayWindow | None, bool]:
        """(the window this change closed, whether a new sweep starts: forget the old points)."""
        done = self._close()
        cfg = sweep_config(doc)
        new = cfg is None or self.config is None or cfg.key != self.config.key
        if new:
            self.counts["new_sweeps"] += 1
        self.config = cfg
        return done, new

    def on_event(self, kind: str, event_id: str, tau_p: float | None) -> DecayWindow | None:
        """A pulse seen on /wing/events (its acceptance may have come first: then it opens its
        window now)."""
        if kind not in PULSE_LENGTH or tau_p is None:
            return None
        _remember(self.pulses, event_id, (kind, float(tau_p)), self.max_events)
        early = self.accepted.pop(event_id, None)
        return self._open(event_id, early) if early is not None else None

    def on_feedback(self, event_id, accepted, t_start) -> DecayWindow | None:
        """An accepted pulse opens a window at its end (closing the one open before)."""
        if not accepted or not isinstance(event_id, str) or not isinstance(t_start, int | float):
            return None
        if event_id not in self.pulses:  # not (yet) seen: the event may still be on its way
            self.counts["pulses_unknown"] += 1
            _remember(self.accepted, event_id, float(t_start), self.max_events)
            return None
        return self._open(event_id, float(t_start))

    def _open(self, event_id: str, t_start: float) -> DecayWindow | None:
        if self.config is None:
            return None
        kind, tau_p = self.pulses[event_id]
        done = self._close()
        end = t_start + PULSE_LENGTH[kind] * tau_p / self.config.tau_per_s
        self.window = DecayWindow(self.config.speed, end, self.decay_s)
        return done

    @property
    def collecting(self) -> bool:
        return self.window is not None

    def on_xi(self, t_ns: int, xi: float) -> DecayWindow | None:
        if self.window is None:
            return None
        self.window.add_xi(t_ns, xi)
        return self._close() if self.window.complete else None

    def on_alpha(self, t_ns: int, alpha: float) -> None:
        if self.window is not None:
            self.window.add_alpha(t_ns, alpha)

    def on_batch(self, t_ns: np.ndarray, xi: np.ndarray, alpha=None) -> DecayWindow | None:
        """Samples in bulk (stamps in ns): ξ, and α at the same stamps if given."""
        if self.window is None:
            return None
        if alpha is not None:
            self.window.add_batch(t_ns, alpha, alpha=True)
        self.window.add_batch(t_ns, xi)
        return self._close() if self.window.complete else None
