"""The flutter monitor without ROS: phase-space verdicts, the sweep's decays, loss accounting.

Fed the serialized ``wing/phase`` samples in bulk (x = ξ, y = ξ', z = N, stamp = sim time), the
``wing/config`` documents, and the events and their feedback, :class:`MonitorCore`

* runs a :class:`~aeroelastic_ros.model.phase_space.PhaseSpaceMonitor` (reset at every new
  configuration, with 2π/ω_F as its first period guess; samples stamped before the configuration
  belong to the old one and are dropped);
* gathers the free decay after each accepted pulse (:mod:`.sweep_tracker`) for identification,
  windows cut by sim-time stamps only (every sample goes to the tracker, whenever it arrives) and
  refused as insufficient data (:meth:`MonitorCore.refusal`) when they lost samples;
* counts every stream against its stamps (:class:`~.telemetry.StampCounter`): what was lost
  between publisher and monitor is on ``/diagnostics``.

A ring of the latest samples lets a configuration or a pulse acceptance that is handled after
the samples it concerns (they come on different topics) still see them.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np

from ..contracts import EventError, WingConfig, parse_config, parse_event, parse_feedback
from ..model.params import Spec
from ..model.phase_space import MonitorParams, PhaseSpaceMonitor
from .sweep_tracker import DecayWindow, SweepTracker
from .telemetry import StampCounter, read_joint_states, read_points

__all__ = ["MONITOR_SPECS", "NODE_SPECS", "MonitorCore", "monitor_params"]

_TABLE = {  # MonitorParams field -> (description, low, high); defaults are MonitorParams' own
    "zeta_threshold": ("|zeta| needed beyond significance for a stable/unstable call", 0.0, 0.5),
    "significance": ("standard errors by which zeta must clear zero for that call", 0.0, 100.0),
    "centre_band": ("centre: |zeta| + k*SE must stay inside this band", 1e-6, 0.5),
    "centre_min_cycles": ("centre: the windows must cover this many cycles", 1.0, 100.0),
    "window_half_cycles": ("envelope points (two per cycle) in the slope fit", 3, 1000),
    "min_half_cycles": ("fewer envelope points than this: undetermined", 3, 1000),
    "fast_half_cycles": ("growth is also tested on just the latest this many points", 3, 1000),
    "period_tolerance": ("relative spread of periods above which modes are mixed", 1e-3, 10.0),
    "quiet_amplitude": ("absolute floor on the amplitude of xi (-)", 1e-300, 1e6),
    "quiet_snr": ("amplitude below quiet_snr x its noise standard error: quiet", 0.0, 1e6),
    "max_point_se": ("envelope points less certain than this (relative) are unused", 1e-6, 1e6),
    "hysteresis_rel": ("an extreme needs a reversal of this fraction of the last swing", 0.0, 0.99),
    "hysteresis_sigma": ("... and of this many noise standard deviations", 0.0, 100.0),
    "smoothing_ratio": ("trigger low-pass cut-off over the cycle frequency", 1.0, 1e6),
    "initial_period_s": ("period assumed before one is measured (s)", 1e-4, 1e4),
    "min_period_s": ("shorter cycles are noise and ignored (s)", 1e-6, 1e4),
    "max_period_s": ("longer cycles restart the history (s)", 1e-3, 1e6),
    "max_gap_s": ("a gap between samples longer than this restarts the monitor (s)", 1e-6, 1e6),
    "stale_periods": ("no extreme for this many periods: quiet", 1.0, 1e6),
    "noise_memory_samples": ("time constant of the noise estimate (samples)", 1.0, 1e9),
    "max_fit_samples": ("longer windows are fitted on every k-th sample", 16, 10**7),
    "pencil_order": ("exponentials in the matrix-pencil check of a growth call", 2, 16),
    "mix_ratio": ("a second mode this strong forbids a growth call on few points", 1e-6, 10.0),
    "pencil_samples_per_period": ("decimation of the matrix-pencil check", 6.0, 200.0),
}
_DEFAULTS = MonitorParams()
MONITOR_SPECS: dict[str, Spec] = {
    name: Spec(name, "int" if isinstance(lo, int) and isinstance(hi, int) else "float", desc,
               "-", lo, hi, default=getattr(_DEFAULTS, name))
    for name, (desc, lo, hi) in _TABLE.items()
}  # fmt: skip
"""The phase-space monitor's parameters (all may change at run time)."""

NODE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("diagnostic_period_s", "float", "period of the regular /diagnostics (steady clock)",
             "s", 0.05, 60.0, default=1.0),
        Spec("drain_period_s", "float", "period at which the queued samples are taken", "s",
             0.005, 0.5, default=0.1),
        Spec("phase_depth", "int", "queue depth of the reliable telemetry subscriptions", "-",
             10, 1_000_000, default=1000),
        Spec("decay_window_s", "float", "free decay identified after each pulse (sim time)",
             "s", 0.2, 60.0, default=1.5),
        Spec("min_decay_s", "float", "a decay cut short by a new config is used if this long",
             "s", 0.1, 60.0, default=0.5),
        Spec("sweep_bootstrap", "int", "bootstrap replicates of each identification (0: none)",
             "-", 0, 2000, default=200),
        Spec("sweep_pitch", "int", "1: also identify from alpha (wing/joint_states), for noisy "
             "data; costs a second 1 kHz stream", "-", 0, 1, default=0),
        Spec("sweep_timeout_s", "float", "CPU time an identification may use (or 10x it of wall "
             "time) before it is abandoned, its worker restarted and the step refused (repeat "
             "the test point)", "s", 0.5, 3600.0, default=30.0),
        Spec("max_lost_samples", "int", "samples a decay window may lose before its step is "
             "refused as insufficient data (0: refuse at the first lost sample)", "-", 0,
             1_000_000, default=0),
    ]
}  # fmt: skip
"""The monitor node's own parameters (beside :data:`MONITOR_SPECS`)."""

RING = 4096  # samples kept for late configurations and acceptances (4 s at 1 kHz)
CHUNK = 50  # samples judged at once: a change of verdict is reported within 50 ms of sim time


def monitor_params(values: dict) -> MonitorParams:
    """MonitorParams from {name: value}; ValueError with a one-line reason if inconsistent."""
    names = {f.name for f in fields(MonitorParams)}
    return MonitorParams(**{k: v for k, v in values.items() if k in names})


class _Ring:
    """The latest samples of one stream: stamps (ns) and columns."""

    def __init__(self, width: int):
        self.t = np.zeros(0, dtype=np.int64)
        self.v = np.zeros((0, width))

    def push(self, t: np.ndarray, v: np.ndarray) -> None:
        self.t = np.concatenate([self.t, t])[-RING:]
        self.v = np.concatenate([self.v, v])[-RING:]

    def since(self, t_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """The latest run of samples stamped at or after ``t_ns`` (after the last one before)."""
        before = np.flatnonzero(self.t < t_ns)
        i = int(before[-1]) + 1 if before.size else 0
        return self.t[i:], self.v[i:]


class MonitorCore:
    """See the module docstring. ``params`` are MonitorParams values by name."""

    def __init__(self, params: dict, decay_s: float = 1.5, min_decay_s: float = 0.5,
                 max_lost: int = 0):  # fmt: skip
        self.params = monitor_params(params)
        self.max_lost = int(max_lost)
        self.mon = PhaseSpaceMonitor(self.params)
        self.tracker = SweepTracker(decay_s, min(min_decay_s, decay_s))
        self.config: WingConfig | None = None
        self.t_config_ns = -(1 << 62)
        self.phase = StampCounter()
        self.alpha = StampCounter()
        self.counts = {"dropped_old_samples": 0, "bad_config": 0, "resets": 0, "bad_events": 0,
                       "refused_steps": 0}  # fmt: skip
        self._ring, self._ring_alpha = _Ring(3), _Ring(1)
        self.errors: list[str] = []
        self._reset_due: str | None = None  # a reset waiting for the next batch

    # ---- configuration ------------------------------------------------------------------
    def set_params(self, params: dict) -> None:
        """New parameters, checked now (ValueError: nothing changed); the monitor is reset with
        them at the next :meth:`on_phase`. The reset feeds it the configuration's samples again
        (up to 4 s of them: 0.1-2 s of CPU), which inside the SetParameters call kept its answer
        waiting 0.3 s at the median and up to 6.6 s (bench/param_latency.py)."""
        self.params = monitor_params(params)
        self._reset_due = "parameters changed"

    def reset(self, why: str) -> str:
        """A fresh phase-space monitor (its counters kept), fed the samples of the current
        configuration again; returns the log line."""
        self._reset_due = None
        params = self.params
        guess = self.config.period_guess if self.config else None
        if guess is not None:
            params = replace(params, initial_period_s=min(max(guess, params.min_period_s),
                                                          params.max_period_s))  # fmt: skip
        counts = (self.mon.rejected, self.mon.restarts)
        self.mon = PhaseSpaceMonitor(params)
        self.mon.rejected, self.mon.restarts = counts
        self.counts["resets"] += 1
        t, v = self._ring.since(self.t_config_ns + 1)  # the config's own sample is the old one's
        if t.size:
            self.mon.update(t * 1e-9, v[:, 0], v[:, 1], v[:, 2])
        return f"monitor reset: {why}"

    def on_config(self, text) -> tuple[str | None, list[DecayWindow], bool]:
        """(log line or None if nothing changed, the windows this finished, whether a new sweep
        starts). A bad document is counted and logged, and changes nothing."""
        try:
            cfg = parse_config(text)
        except ValueError as e:
            self.counts["bad_config"] += 1
            return f"wing/config ignored: {str(e).splitlines()[0]}", [], False
        if self.config is not None and cfg.key == self.config.key:
            return None, [], False
        done, new_sweep = self.tracker.on_config(cfg)
        self.config = cfg
        self.t_config_ns = round(cfg.stamp * 1e9)
        self.phase.dt_ns = self.alpha.dt_ns = cfg.dt_ns
        return self.reset(f"configuration of t = {cfg.stamp:.6g} s"), done, new_sweep

    # ---- pulses -------------------------------------------------------------------------
    def _backfill(self, window: DecayWindow | None) -> list[DecayWindow]:
        """Give a newly opened window the samples already seen (a late acceptance)."""
        w = self.tracker.window
        if w is None or w is window:
            return []
        t, v = self._ring.since(round(w.t_from * 1e9))
        ta, va = self._ring_alpha.since(round(w.t_from * 1e9))
        if ta.size:
            w.add_batch(ta, va[:, 0], alpha=True)
        if not t.size:
            return []
        ok = np.isfinite(v[:, 0])
        w.add_batch(t[ok], v[ok, 0])
        return self.tracker.on_batch(t[:0], v[:0, 0])  # (what that finished)

    def refusal(self, window: DecayWindow) -> str | None:
        """Why a finished window is not identified (None: it is): it lost samples. Counted."""
        if window.lost <= self.max_lost:
            return None
        self.counts["refused_steps"] += 1
        return (f"insufficient data: {window.lost} of {window.expected()} samples lost in the "
                "decay window; repeat the test point")  # fmt: skip

    def on_event(self, text) -> list[DecayWindow]:
        try:
            ev = parse_event(text)
        except EventError:
            self.counts["bad_events"] += 1  # the simulator tells the sender why
            return []
        before = self.tracker.window
        done = self.tracker.on_event(ev.kind, ev.id, ev.tau_p)
        return done + self._backfill(before)

    def on_feedback(self, text) -> list[DecayWindow]:
        try:
            fb = parse_feedback(text)
        except ValueError:
            return []
        before = self.tracker.window
        done = self.tracker.on_feedback(fb.id, fb.accepted, fb.t_start)
        return done + self._backfill(before)

    # ---- samples ------------------------------------------------------------------------
    def on_phase(self, batch: list[bytes]) -> tuple[list, list, list[DecayWindow]]:
        """Serialized PointStamped samples, oldest first: (cycle estimates completed, the
        monitor's state at each change of verdict, the decay windows finished)."""
        if self._reset_due:
            self.reset(self._reset_due)
        if not batch:
            return [], [], []
        t, v = read_points(batch)
        self.phase.add_many(t)
        self._ring.push(t, v)
        ok = np.isfinite(v[:, 0])  # every sample to the tracker: windows are cut by stamps
        done = self.tracker.on_batch(t[ok], v[ok, 0])
        new = t >= self.t_config_ns  # the phase-space monitor: the current configuration only
        self.counts["dropped_old_samples"] += int(t.size - new.sum())
        t, v = t[new], v[new]
        if t.size == 0:
            return [], [], done
        est, changes = [], []
        for i in range(0, t.size, CHUNK):  # a verdict is reported at the chunk it changed in
            c = slice(i, i + CHUNK)
            before = self.mon.verdict
            try:
                est += self.mon.update(t[c] * 1e-9, v[c, 0], v[c, 1], v[c, 2])
            except Exception as e:  # a monitor bug must not take the safety node down
                self.errors.append(self.reset(f"internal error: {e}"))
            if self.mon.verdict != before:
                changes.append(self.mon.state())
        est = [e for e in est if e.section == "max" and math.isfinite(e.zeta)
               and math.isfinite(e.omega_rad_s)]  # fmt: skip
        return est, changes, done

    def on_joint_states(self, batch: list[bytes]) -> None:
        """Serialized JointState samples: α (the joint named "pitch", else the second)."""
        if not batch:
            return
        t, a, _ = read_joint_states(batch)
        self.alpha.add_many(t)
        ok = np.isfinite(a)
        t, a = t[ok], a[ok]
        self._ring_alpha.push(t, a[:, None])
        if t.size:
            self.tracker.on_alpha_batch(t, a)

    # ---- state ----------------------------------------------------------------------------
    def stream_values(self) -> dict:
        """Loss accounting of the input streams, for /diagnostics."""
        out = self.phase.as_dict("phase_")
        if self.alpha.received:
            out.update(self.alpha.as_dict("joint_states_"))
        return out
