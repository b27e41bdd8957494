"""The flutter monitor's stream bookkeeping for the sweep (ROS-free): which samples are a decay.

After each accepted pulse (blast, sonic boom, 1-cosine gust) the free decay starts when the
pulse ends (Eq. 30: r τ_p after its start) and lasts ``decay_s``; its ξ (and α) samples, matched
by stamp, are what :class:`~aeroelastic_ros.model.sweep.SweepPredictor` identifies. Pulses are
learnt from ``wing/events`` (kind, τ_p by id) and their acceptance from ``wing/event_feedback``
(t_start), in either order; windows are cut by sim-time stamps only (a ``wing/config``, which
a speed change and a reset to rest both publish, ends the open window at its stamp).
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

    Samples stamped before ``t_from`` (the end of the pulse) or after ``t_end`` are ignored; the
    window is complete once a sample stamped at or after ``t_end`` arrived, so what it holds
    depends on the stamps alone, never on when messages arrive. :meth:`cut` moves its end
    earlier (a new configuration, a reset or the next pulse: a decay never spans one). With the
    sample interval ``dt_ns`` known, :attr:`lost` counts the stamps of the window's grid that
    never came. Memory is bounded by ``max_samples``.
    """

    def __init__(self, speed: float, t_from: float, duration_s: float, max_samples: int = 20000,
                 dt_ns: int | None = None):  # fmt: skip
        if not (math.isfinite(t_from) and math.isfinite(duration_s) and duration_s > 0):
            raise ValueError("DecayWindow: t_from and duration_s must be finite, duration_s > 0")
        self.speed, self.t_from, self.duration_s = float(speed), float(t_from), float(duration_s)
        self.max_samples = int(max_samples)
        self.dt_ns = int(dt_ns) if dt_ns else None
        self.cut_by: str | None = None  # what ended the window early
        self._end_ns = round(self.t_end * 1e9)
        self._from_ns = round(self.t_from * 1e9)
        self._xi: dict[int, float] = {}
        self._alpha: dict[int, float] = {}
        self._last_ns: int | None = None  # the latest stamp seen (in the window or not)

    @property
    def t_last(self) -> float:
        return -math.inf if self._last_ns is None else self._last_ns * 1e-9

    @property
    def t_end(self) -> float:
        return self.t_from + self.duration_s

    @property
    def complete(self) -> bool:
        return self._last_ns is not None and self._last_ns >= self._end_ns

    def cut(self, t_s: float, why: str) -> None:
        """End the window at sim time ``t_s`` (samples stamped after it are dropped)."""
        end_ns = round(t_s * 1e9)
        if end_ns >= self._end_ns:
            return
        self._end_ns = end_ns
        self.duration_s = max(end_ns * 1e-9 - self.t_from, 0.0)
        self.cut_by = why
        for store in (self._xi, self._alpha):
            for k in [k for k in store if k > end_ns]:
                del store[k]

    def _keep(self, t_ns: int) -> bool:
        return self._from_ns <= t_ns <= self._end_ns

    def _put(self, store: dict, t_ns: int, value: float) -> None:
        t_ns = int(t_ns)
        if self._keep(t_ns) and math.isfinite(value) and len(store) < self.max_samples:
            store[t_ns] = float(value)
        self._last_ns = t_ns if self._last_ns is None else max(self._last_ns, t_ns)

    def add_xi(self, t_ns: int, xi: float) -> None:
        self._put(self._xi, t_ns, xi)

    def add_alpha(self, t_ns: int, alpha: float) -> None:
        self._put(self._alpha, t_ns, alpha)

    def add_batch(self, t_ns: np.ndarray, values: np.ndarray, alpha: bool = False) -> None:
        """Many samples at once (stamps in ns, int64), as :meth:`add_xi` / :meth:`add_alpha`."""
        if t_ns.size == 0:
            return
        t_ns = np.asarray(t_ns, dtype=np.int64)
        keep = (t_ns >= self._from_ns) & (t_ns <= self._end_ns) & np.isfinite(values)
        store = self._alpha if alpha else self._xi
        room = max(self.max_samples - len(store), 0)
        for k, v in zip(t_ns[keep][:room].tolist(), values[keep][:room].tolist(), strict=True):
            store[k] = v
        top = int(t_ns.max())
        self._last_ns = top if self._last_ns is None else max(self._last_ns, top)

    def expected(self) -> int | None:
        """Samples the stream's grid (k·dt_ns) has in the window (None: dt_ns unknown)."""
        if not self.dt_ns:
            return None
        first = -(-self._from_ns // self.dt_ns)
        last = self._end_ns // self.dt_ns
        return max(last - first + 1, 0)

    @property
    def lost(self) -> int:
        """ξ samples of the window's grid that never came (0 when dt_ns is unknown)."""
        n = self.expected()
        return max(n - len(self._xi), 0) if n is not None else 0

    @property
    def lost_alpha(self) -> int:
        n = self.expected()
        return max(n - len(self._alpha), 0) if n is not None and self._alpha else 0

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
    arrive in either order (two topics); the free decay starts when the pulse ends and lasts
    ``decay_s``. Windows are cut by sim-time stamps only: a configuration (a new speed, a reset
    to rest) cuts the open windows at its stamp, the next pulse at its start; a window is
    finished once a sample at or past its end arrived (kept if it holds ``min_decay_s``), so the
    same stream gives the same windows whatever the order in which the topics' messages are
    handled. Methods return the finished :class:`DecayWindow` s, oldest first.
    """

    def __init__(self, decay_s: float = 1.5, min_decay_s: float = 0.5, max_events: int = 256):
        if not (0 < min_decay_s <= decay_s < math.inf):
            raise ValueError("SweepTracker: need 0 < min_decay_s <= decay_s < inf")
        self.decay_s, self.min_decay_s, self.max_events = decay_s, min_decay_s, max_events
        self.config: SweepConfig | None = None
        self.dt_ns: int | None = None  # sample interval of the stream (from the config)
        self.windows: list[DecayWindow] = []  # open, oldest first
        self.pulses: dict[str, tuple[str, float]] = {}  # id -> (kind, τ_p)
        self.accepted: dict[str, float] = {}  # id -> t_start, acceptances ahead of their event
        self.counts = {"windows": 0, "short_windows": 0, "pulses_unknown": 0, "new_sweeps": 0,
                       "windows_dropped": 0}  # fmt: skip

    @property
    def window(self) -> DecayWindow | None:
        """The newest open window."""
        return self.windows[-1] if self.windows else None

    def _finished(self) -> list[DecayWindow]:
        """The complete windows, taken off the open list (the short ones counted, not returned;
        a window that lost samples is returned, to be refused as insufficient data)."""
        out = []
        while self.windows and self.windows[0].complete:
            w = self.windows.pop(0)
            t, _, _ = w.arrays()
            if w.lost or (t.size >= 64 and t[-1] - t[0] >= self.min_decay_s):
                self.counts["windows"] += 1
                out.append(w)
            else:
                self.counts["short_windows"] += 1
        return out

    def _cut(self, t_s: float, why: str) -> None:
        for w in self.windows:
            w.cut(t_s, why)

    def on_config(self, doc) -> tuple[list[DecayWindow], bool]:
        """(the windows this change finished, whether a new sweep starts: forget the old points).

        The open windows end at the configuration's stamp (its own sample is the old one's); a
        new sweep (another wing) drops them."""
        cfg = sweep_config(doc)
        new = cfg is None or self.config is None or cfg.key != self.config.key
        stamp = getattr(doc, "stamp", None) if not isinstance(doc, dict) else doc.get("stamp")
        if new:
            self.counts["new_sweeps"] += 1
            self.counts["windows_dropped"] += len(self.windows)
            self.windows = []
        elif isinstance(stamp, int | float) and math.isfinite(stamp):
            self._cut(float(stamp), f"configuration of t = {stamp:.9g} s")
        dt = getattr(doc, "dt_ns", None) if not isinstance(doc, dict) else None
        if dt:
            self.dt_ns = int(dt)
        self.config = cfg
        return self._finished(), new

    def on_event(self, kind: str, event_id: str, tau_p: float | None) -> list[DecayWindow]:
        """A pulse seen on /wing/events (its acceptance may have come first: then it opens its
        window now)."""
        if kind not in PULSE_LENGTH or tau_p is None:
            return []
        _remember(self.pulses, event_id, (kind, float(tau_p)), self.max_events)
        early = self.accepted.pop(event_id, None)
        return self._open(event_id, early) if early is not None else []

    def on_feedback(self, event_id, accepted, t_start) -> list[DecayWindow]:
        """An accepted pulse opens a window at its end (cutting the open ones at its start)."""
        if not accepted or not isinstance(event_id, str) or not isinstance(t_start, int | float):
            return []
        if event_id not in self.pulses:  # not (yet) seen: the event may still be on its way
            self.counts["pulses_unknown"] += 1
            _remember(self.accepted, event_id, float(t_start), self.max_events)
            return []
        return self._open(event_id, float(t_start))

    def _open(self, event_id: str, t_start: float) -> list[DecayWindow]:
        if self.config is None:
            return []
        kind, tau_p = self.pulses[event_id]
        self._cut(t_start, f"pulse {event_id} at t = {t_start:.9g} s")
        end = t_start + PULSE_LENGTH[kind] * tau_p / self.config.tau_per_s
        self.windows.append(DecayWindow(self.config.speed, end, self.decay_s, dt_ns=self.dt_ns))
        return self._finished()

    @property
    def collecting(self) -> bool:
        return bool(self.windows)

    def on_xi(self, t_ns: int, xi: float) -> list[DecayWindow]:
        for w in self.windows:
            w.add_xi(t_ns, xi)
        return self._finished()

    def on_alpha(self, t_ns: int, alpha: float) -> None:
        for w in self.windows:
            w.add_alpha(t_ns, alpha)

    def on_alpha_batch(self, t_ns: np.ndarray, alpha: np.ndarray) -> None:
        for w in self.windows:
            w.add_batch(t_ns, alpha, alpha=True)

    def on_batch(self, t_ns: np.ndarray, xi: np.ndarray, alpha=None) -> list[DecayWindow]:
        """Samples in bulk (stamps in ns): ξ, and α at the same stamps if given."""
        for w in self.windows:
            if alpha is not None:
                w.add_batch(t_ns, alpha, alpha=True)
            w.add_batch(t_ns, xi)
        return self._finished()
