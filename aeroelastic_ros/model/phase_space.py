"""Streaming classifier of the phase-space orbit (ξ, ξ', N): stable focus, centre, unstable focus.

Cycles are cut at the extremes of ξ (the Poincaré sections ξ' = 0 on either side of the centre),
found on a lightly low-passed copy of ξ with a hysteresis that scales with the measured noise and
with the last peak-to-peak swing, so noise cannot fake an extreme. At every extreme the raw samples
of the last full period (extreme to extreme of the same sign) are fitted by least squares with
``c + d (t - t_c) + e^{σ (t - t_c)} (a cos ω(t - t_c) + b sin ω(t - t_c))`` (σ: the current
envelope rate; ω: from the period, refined by two Gauss-Newton steps). ``A = hypot(a, b)`` at the
window centre t_c is one point of the envelope, with a standard error from the fit, inflated for
correlated residuals (another mode, coloured noise). There are two points per cycle (windows
overlap by half a period). The weighted least-squares slope of ln A over the last
``window_half_cycles`` points (neighbour correlation 1/2 accounted for, widened by the reduced
χ² when the envelope is ragged) gives the log decrement δ per cycle, ζ = δ / sqrt(4π² + δ²) and
a standard error. Growth is also tested on the latest ``fast_half_cycles`` points alone (onset
within about 2.5 cycles); every growth call must be confirmed by a matrix pencil on the same
samples (:mod:`identification`): its dominant mode near ω must grow too, and on the short window
no second oscillatory mode may exceed ``mix_ratio`` (beats of two modes swell an envelope).

Verdicts (thresholds in :class:`MonitorParams`, k = ``significance``):

- ``quiet``: the latest amplitude is below the noise floor (or no extreme for a few periods);
- ``undetermined``: too few points, or periods inconsistent (several modes, beats);
- ``stable focus``: ζ > zeta_threshold and ζ - k·SE > 0;
- ``unstable focus``: ζ < -zeta_threshold and ζ + k·SE < 0, confirmed as above;
- ``limit cycle / centre``: |ζ| + k·SE <= centre_band over a window covering >= centre_min_cycles.

Samples may be fed one at a time (pure Python, a few µs) or as numpy batches (vectorised); both
paths follow the same recursion and give the same estimates.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from aeroelastic_ros.model.identification import hankel_svd, pencil_poles, residues
from aeroelastic_ros.model.verdicts import (  # the strings, defined once
    LIMIT_CYCLE,
    QUIET,
    STABLE,
    UNDETERMINED,
    UNSTABLE,
    VERDICTS,
)

_TWO_PI = 2.0 * math.pi
_CHUNK = 8192  # samples appended to the buffer at a time by the batch path
_KEEP = 1 << 17  # at most this many past samples are kept for the windows
_SCALARS = (float, int, np.floating, np.integer)


@dataclass(frozen=True)
class MonitorParams:
    """Thresholds of the monitor; every field has a documented default."""

    zeta_threshold: float = 0.003  # |ζ| needed (beyond significance) for a stable/unstable call
    significance: float = 4.0  # standard errors by which ζ must clear zero for that call
    centre_band: float = 0.015  # centre: |ζ| + k·SE must stay inside this band
    centre_min_cycles: float = 3.0  # centre: the fitted windows must cover this many cycles
    window_half_cycles: int = 6  # envelope points (two per cycle) in the sliding slope fit
    min_half_cycles: int = 4  # fewer points than this: undetermined
    fast_half_cycles: int = 3  # growth is also tested on just the latest this many points
    period_tolerance: float = 0.25  # (max - min) / mean of the window's periods above this: mixed
    quiet_amplitude: float = 1e-6  # absolute floor on the ξ amplitude
    quiet_snr: float = 10.0  # amplitude below quiet_snr x its white-noise standard error: quiet
    max_point_se: float = 0.2  # envelope points less certain than this (relative) are not used
    hysteresis_rel: float = 0.1  # an extreme needs a reversal of this fraction of the last swing
    hysteresis_sigma: float = 5.0  # ... and of this many standard deviations of the smoothed noise
    smoothing_ratio: float = 4.0  # trigger low-pass cut-off, in multiples of the cycle frequency
    initial_period_s: float = 0.05  # period assumed for the trigger low-pass before one is measured
    min_period_s: float = 0.005  # shorter "cycles" are noise and ignored
    max_period_s: float = 20.0  # longer cycles restart the history
    max_gap_s: float = 0.25  # a gap between samples longer than this restarts the monitor
    stale_periods: float = 3.0  # no extreme for this many periods: quiet
    noise_memory_samples: float = 1000.0  # time constant (samples) of the noise-level estimate
    max_fit_samples: int = 2000  # longer windows are fitted on every k-th sample
    pencil_order: int = 6  # exponentials in the matrix-pencil check of a growth call
    chi2_cap: float = 4.0  # the fast test widens by at most this (variance) for a ragged envelope
    mix_ratio: float = 0.1  # a second mode this strong forbids a growth call on < min points
    pencil_samples_per_period: float = 16.0  # its decimation

    def __post_init__(self):
        checks = {
            "zeta_threshold": 0.0 <= self.zeta_threshold < 1.0,
            "significance": 0.0 <= self.significance <= 100.0,
            "centre_band": 0.0 < self.centre_band < 1.0,
            "centre_min_cycles": 1.0 <= self.centre_min_cycles <= 100.0,
            "window_half_cycles": 3 <= self.window_half_cycles <= 1000,
            "min_half_cycles": 3 <= self.min_half_cycles <= self.window_half_cycles,
            "fast_half_cycles": 3 <= self.fast_half_cycles <= self.window_half_cycles,
            "period_tolerance": 0.0 < self.period_tolerance <= 10.0,
            "quiet_amplitude": 0.0 < self.quiet_amplitude < math.inf,
            "quiet_snr": 0.0 <= self.quiet_snr <= 1e6,
            "max_point_se": 0.0 < self.max_point_se < math.inf,
            "hysteresis_rel": 0.0 <= self.hysteresis_rel < 1.0,
            "hysteresis_sigma": 0.0 <= self.hysteresis_sigma <= 100.0,
            "smoothing_ratio": 1.0 <= self.smoothing_ratio <= 1e6,
            "initial_period_s": 0.0 < self.initial_period_s < math.inf,
            "min_period_s": 0.0 < self.min_period_s < self.max_period_s,
            "max_period_s": self.max_period_s < math.inf,
            "max_gap_s": 0.0 < self.max_gap_s < math.inf,
            "stale_periods": 1.0 <= self.stale_periods < math.inf,
            "noise_memory_samples": 1.0 <= self.noise_memory_samples <= 1e9,
            "max_fit_samples": 16 <= self.max_fit_samples <= 10**7,
            "pencil_order": 2 <= self.pencil_order <= 16,
            "mix_ratio": 0.0 < self.mix_ratio <= 10.0,
            "pencil_samples_per_period": 6.0 <= self.pencil_samples_per_period <= 200.0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"MonitorParams: out of range: {', '.join(bad)}")


@dataclass
class CycleEstimate:
    """One envelope point: a one-period window ending at an extreme of ξ, plus the current fit."""

    t: float  # s, time of the sample at which the estimate was made
    t_centre: float  # s, centre of the fitted window (the amplitude refers to this time)
    section: str  # "max" (ξ' = 0 above the centre) or "min"
    period_s: float  # s, damped period of this window
    omega_rad_s: float  # rad/s, 2π / period_s
    amplitude: float  # amplitude of ξ at t_centre
    amplitude_se: float  # its standard error
    offset: float  # centre of the oscillation of ξ
    xi_dot_amplitude: float  # half the peak-to-peak of ξ' over the window (nan if not given)
    n_amplitude: float  # half the peak-to-peak of N over the window (nan if not given)
    zeta: float  # damping ratio over the sliding window (nan while undetermined)
    zeta_se: float  # its standard error (nan while undetermined)
    omega_mean_rad_s: float  # mean damped frequency over the sliding window
    points: int  # envelope points in the sliding window
    cycles: int  # "max" sections counted since the last restart
    verdict: str  # verdict after this estimate


@dataclass
class _Point:
    t: float
    ln_a: float
    s: float
    period: float
    t_start: float  # s, first sample of the window


@dataclass
class _Fit:
    slope: float = math.nan  # 1/s, of ln A
    chi2: float = 1.0  # reduced chi-square of the envelope about the fitted exponential
    zeta: float = math.nan
    zeta_se: float = math.nan
    omega: float = math.nan
    points: int = 0
    span_cycles: float = 0.0
    mixed: bool = False


@dataclass
class _Extreme:
    index: int
    value: float
    weak: bool = False  # reached by a swing too small to tell from noise
    swing: float = math.inf  # peak-to-peak from the previous opposite extreme
    time: float = math.nan  # s, sub-sample time of the extreme, low-pass delay removed


@dataclass
class _Trigger:
    """State of the extreme detector, restarted after a gap or a reset."""

    started: bool = False
    y1: float = 0.0
    y2: float = 0.0
    x1: float = math.nan
    x2: float = math.nan
    x3: float = math.nan
    nprev: int = 0  # previous raw samples held (up to 3, for the third difference)
    ema: float = 0.0
    k: int = 0
    dt: float = math.nan
    alpha: float = 1.0
    mode: int = 0  # +1 seeking a maximum, -1 seeking a minimum, 0 not yet moving
    hi: _Extreme = field(default_factory=lambda: _Extreme(-1, -math.inf))
    lo: _Extreme = field(default_factory=lambda: _Extreme(-1, math.inf))
    peaks: dict = field(default_factory=dict)  # +1/-1 -> _Extreme
    pp_last: float = 0.0
    period: float = math.nan
    t_event: float = math.nan
    stale_limit: float = math.inf
    gain: float = 1.0  # noise standard-deviation gain of the trigger low-pass


class PhaseSpaceMonitor:
    """Feed samples with :meth:`update`; read :attr:`verdict` or :meth:`state`."""

    def __init__(self, params: MonitorParams | None = None):
        self.params = params if params is not None else MonitorParams()
        self._beta = 1.0 / self.params.noise_memory_samples
        self.reset()

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Forget everything (new run, new configuration)."""
        cap = 4096
        self._buf = np.empty((5, cap))  # t, ξ, ξ', N, trigger signal
        self._len = 0
        self._base = 0  # absolute sample index of self._buf[:, 0]
        self._count = 0  # absolute samples accepted
        self._t_prev = math.nan
        self.rejected = 0
        self.restarts = 0
        self.verdict = QUIET
        self.verdict_time = math.nan
        self.last_estimate: CycleEstimate | None = None
        self._restart()

    def update(self, t, xi, xi_dot=None, n=None) -> list[CycleEstimate]:
        """Add samples (scalars or equal-length arrays); return the estimates they completed.

        Non-finite samples and repeated stamps are dropped and counted in :attr:`rejected`;
        a stamp earlier than the previous one resets the monitor (a new run).

        Parameters
        ----------
        t : float or array_like
            Sample time(s), s, increasing.
        xi : float or array_like
            The plunge ξ = h/b at those times.
        xi_dot : float or array_like, optional
            Its rate dξ/dt (1/s); without it the monitor differentiates ξ itself.
        n : float or array_like, optional
            The load factor N, kept beside the samples for the estimates.

        Returns
        -------
        list of CycleEstimate
            One estimate per half cycle these samples completed (possibly none): its
            amplitude, frequency and the damping ratio ζ fitted over the recent cycles; the
            running verdict is :attr:`verdict` (``"stable focus"``, ``"limit cycle / centre"``,
            ``"unstable focus"``, ``"quiet"`` or ``"undetermined"``), the numbers
            :meth:`state`.

        Raises
        ------
        ValueError
            If array arguments are not 1-D of one length.

        Examples
        --------
        A decay of 1 Hz with ζ = 0.05 at 1 kHz, fed in one call:

        >>> import numpy as np
        >>> t = np.arange(0.0, 20.0, 0.001)
        >>> xi = np.exp(-0.05 * 2 * np.pi * t) * np.sin(2 * np.pi * t)
        >>> monitor = PhaseSpaceMonitor()
        >>> estimates = monitor.update(t, xi)
        >>> monitor.verdict, round(monitor.state()["damping_ratio"], 3)
        ('stable focus', 0.05)
        """
        out: list[CycleEstimate] = []
        if isinstance(t, _SCALARS) and isinstance(xi, _SCALARS):
            t, xi = float(t), float(xi)
            xd = math.nan if xi_dot is None else float(xi_dot)
            nn = math.nan if n is None else float(n)
            ok = math.isfinite(t) and math.isfinite(xi)
            ok = ok and (xi_dot is None or math.isfinite(xd)) and (n is None or math.isfinite(nn))
            if ok:
                self._scalar(t, xi, xd, nn, out)
            else:
                self.rejected += 1
            return out
        cols = [np.atleast_1d(np.asarray(v, dtype=float)) for v in (t, xi)]
        size = cols[0].shape[0]
        for v in (xi_dot, n):
            if v is None:
                cols.append(np.full(size, math.nan))
            else:
                cols.append(np.broadcast_to(np.atleast_1d(np.asarray(v, dtype=float)), (size,)))
        if any(c.ndim != 1 or c.shape[0] != size for c in cols):
            raise ValueError("update: t, xi, xi_dot, n must be scalars or equal-length 1-D arrays")
        tt, xx, xd, nn = cols
        ok = np.isfinite(tt) & np.isfinite(xx)
        ok &= np.isfinite(xd) | (xi_dot is None)
        ok &= np.isfinite(nn) | (n is None)
        if not ok.all():
            self.rejected += int(size - ok.sum())
            tt, xx, xd, nn = tt[ok], xx[ok], xd[ok], nn[ok]
        if tt.size < 32:
            for row in zip(tt.tolist(), xx.tolist(), xd.tolist(), nn.tolist(), strict=True):
                self._scalar(*row, out)
            return out
        while tt.size:
            prev = np.concatenate(([self._t_prev if self._count else -math.inf], tt[:-1]))
            back = np.flatnonzero(tt < prev)
            dup = tt == prev
            stop = int(back[0]) if back.size else tt.size
            keep = ~dup[:stop]
            self.rejected += int(stop - keep.sum())
            seg = [c[:stop][keep] for c in (tt, xx, xd, nn)]
            for c0 in range(0, seg[0].size, _CHUNK):
                self._batch(*(c[c0 : c0 + _CHUNK] for c in seg), out)
            if stop == tt.size:
                break
            self._new_run()
            tt, xx, xd, nn = tt[stop:], xx[stop:], xd[stop:], nn[stop:]
        return out

    def state(self) -> dict:
        """Current verdict and estimates as plain numbers (nan where unknown)."""
        f = self._fit
        last = self.last_estimate
        return {
            "verdict": self.verdict,
            "verdict_time": self.verdict_time,
            "damping_ratio": f.zeta,
            "damping_ratio_se": f.zeta_se,
            "frequency_rad_s": f.omega if f.points else (last.omega_rad_s if last else math.nan),
            "amplitude": last.amplitude if last else 0.0,
            "cycles": self._cycles,
            "points": f.points,
            "samples": self._count,
            "rejected": self.rejected,
            "restarts": self.restarts,
            "t_last": self._t_prev,
        }

    # ---------------------------------------------------------------- internal
    def _new_run(self) -> None:
        rejected, restarts = self.rejected, self.restarts
        self.reset()
        self.rejected, self.restarts = rejected, restarts + 1

    def _restart(self) -> None:
        self._tr = _Trigger()
        self._history: deque[_Point] = deque(maxlen=self.params.window_half_cycles)
        self._fit = _Fit()
        self._cycles = 0
        self._sigma_env = 0.0  # 1/s, envelope growth rate assumed inside a window
        self.pencil_zeta = math.nan  # ζ from the last matrix-pencil check of a growth call

    def _set_verdict(self, verdict: str, t: float) -> None:
        if verdict != self.verdict:
            self.verdict = verdict
            self.verdict_time = t

    def _set_alpha(self) -> None:
        tr, p = self._tr, self.params
        period = tr.period if tr.period == tr.period else p.initial_period_s
        tau = period / (_TWO_PI * p.smoothing_ratio)
        tr.alpha = -math.expm1(-tr.dt / tau)
        r2 = (1.0 - tr.alpha) ** 2
        tr.gain = math.sqrt(tr.alpha**4 * (1.0 + r2) / (1.0 - r2) ** 3) if r2 < 1.0 else 1.0

    def _append(self, t, x, xd, n, m: int = 1) -> None:
        """Append m samples to the raw buffer, dropping what no window can need any more."""
        if self._len + m > self._buf.shape[1]:
            tr = self._tr
            need = [self._count]
            need += [e.index for e in tr.peaks.values()]
            need += [e.index for e in (tr.hi, tr.lo) if e.index >= 0]
            keep_from = max(min(need), self._count - _KEEP)
            drop = min(max(keep_from - self._base, 0), self._len)
            if drop:
                self._buf[:, : self._len - drop] = self._buf[:, drop : self._len]
                self._len -= drop
                self._base += drop
            if self._len + m > self._buf.shape[1]:
                grown = np.empty((5, max(2 * self._buf.shape[1], self._len + m)))
                grown[:, : self._len] = self._buf[:, : self._len]
                self._buf = grown
        self._buf[0, self._len : self._len + m] = t
        self._buf[1, self._len : self._len + m] = x
        self._buf[2, self._len : self._len + m] = xd
        self._buf[3, self._len : self._len + m] = n
        self._len += m
        self._count += m

    def _delta(self, ema_hat: float) -> float:
        p, tr = self.params, self._tr
        sigma = math.sqrt(max(ema_hat, 0.0) / 20.0) * tr.gain
        return max(p.quiet_amplitude, p.hysteresis_sigma * sigma, p.hysteresis_rel * tr.pp_last)

    def _noise_sigma(self) -> float:
        tr = self._tr
        if tr.k == 0:
            return 0.0
        return math.sqrt(max(tr.ema / (1.0 - (1.0 - self._beta) ** tr.k), 0.0) / 20.0)

    # scalar path ---------------------------------------------------------------
    def _scalar(self, t, x, xd, n, out) -> None:
        if self._count:
            if t == self._t_prev:
                self.rejected += 1
                return
            if t < self._t_prev:
                self._new_run()
        self._push(t, x, xd, n, out)

    def _push(self, t, x, xd, n, out) -> None:
        """One sample through the detector: the reference recursion the batch path mirrors."""
        p = self.params
        if self._count and t - self._t_prev > p.max_gap_s:
            self._restart()
            self.restarts += 1
        self._append(t, x, xd, n)
        i = self._count - 1
        tr = self._tr
        if not tr.started:
            tr.started = True
            tr.y1 = tr.y2 = x
            self._buf[4, self._len - 1] = x
            tr.x1, tr.nprev = x, 1
            tr.hi = _Extreme(i, x)
            tr.lo = _Extreme(i, x)
            self._t_prev = t
            return
        if tr.dt != tr.dt:
            tr.dt = t - self._t_prev
            self._set_alpha()
        if tr.nprev >= 3:  # third difference: white noise, hardly any of the oscillation
            d3 = ((x - 3.0 * tr.x1) + 3.0 * tr.x2) - tr.x3
            tr.ema = self._beta * (d3 * d3) + (1.0 - self._beta) * tr.ema
            tr.k += 1
        tr.x3, tr.x2, tr.x1 = tr.x2, tr.x1, x
        tr.nprev = min(tr.nprev + 1, 3)
        a, ca = tr.alpha, 1.0 - tr.alpha
        tr.y1 = a * x + ca * tr.y1
        tr.y2 = y = a * tr.y1 + ca * tr.y2
        self._buf[4, self._len - 1] = y
        self._t_prev = t
        if tr.mode >= 0 and y > tr.hi.value:
            tr.hi = _Extreme(i, y)
        if tr.mode <= 0 and y < tr.lo.value:
            tr.lo = _Extreme(i, y)
        ema_hat = tr.ema / (1.0 - (1.0 - self._beta) ** tr.k) if tr.k else 0.0
        delta = self._delta(ema_hat)
        if self._check_event(i, t, y, delta, out):
            return
        if tr.t_event == tr.t_event and (t - tr.t_event) > tr.stale_limit:
            self._on_stale(t)

    def _check_event(self, i, t, y, delta, out) -> bool:
        tr = self._tr
        if tr.mode == 1 and y < tr.hi.value - delta:
            self._on_extreme(1, i, t, out)
            return True
        if tr.mode == -1 and y > tr.lo.value + delta:
            self._on_extreme(-1, i, t, out)
            return True
        if tr.mode == 0:
            if y > tr.lo.value + delta:
                tr.mode, tr.hi = 1, _Extreme(i, y)
            elif y < tr.hi.value - delta:
                tr.mode, tr.lo = -1, _Extreme(i, y)
            else:
                return False
            self._mark_event(t)
            return True
        return False

    # batch path ----------------------------------------------------------------
    def _batch(self, t, x, xd, n, out) -> None:
        """Vectorised :meth:`_push` over arrays of accepted samples (finite, increasing)."""
        p = self.params
        size = t.size
        pos = 0
        while pos < size and self._tr.nprev < 3:
            self._push(t[pos], x[pos], xd[pos], n[pos], out)
            pos += 1
        if pos >= size:
            return
        gaps = np.flatnonzero(np.diff(t[pos - 1 :]) > p.max_gap_s)
        if gaps.size:  # the sample after a gap restarts the trigger: split there
            g = pos + int(gaps[0])
            if g > pos:
                self._batch(t[pos:g], x[pos:g], xd[pos:g], n[pos:g], out)
            self._push(t[g], x[g], xd[g], n[g], out)
            self._batch(t[g + 1 :], x[g + 1 :], xd[g + 1 :], n[g + 1 :], out)
            return
        self._append(t[pos:], x[pos:], xd[pos:], n[pos:], size - pos)
        beta, cb = self._beta, 1.0 - self._beta
        while pos < size:
            tr = self._tr
            span = tr.period / tr.dt / 2.0 if tr.period == tr.period else 256.0
            end = min(size, pos + int(min(max(span, 64.0), 4096.0)))
            xs = x[pos:end]
            p3 = np.concatenate(([tr.x3, tr.x2, tr.x1], xs))
            d3 = ((p3[3:] - 3.0 * p3[2:-1]) + 3.0 * p3[1:-2]) - p3[:-3]
            ema = _first_order(beta, d3 * d3, tr.ema)
            ks = (tr.k + np.arange(1, xs.size + 1)).astype(float)
            ema_hat = ema / (1.0 - cb**ks)
            a = tr.alpha
            y1 = _first_order(a, xs, tr.y1)
            y2 = _first_order(a, y1, tr.y2)
            sigma = np.sqrt(np.maximum(ema_hat, 0.0) / 20.0) * tr.gain
            floor = max(p.quiet_amplitude, p.hysteresis_rel * tr.pp_last)
            delta = np.maximum(floor, p.hysteresis_sigma * sigma)
            rmax = np.maximum.accumulate(np.concatenate(([tr.hi.value], y2)))[1:]
            rmin = np.minimum.accumulate(np.concatenate(([tr.lo.value], y2)))[1:]
            if tr.mode == 1:
                cond = y2 < rmax - delta
            elif tr.mode == -1:
                cond = y2 > rmin + delta
            else:
                cond = (y2 > rmin + delta) | (y2 < rmax - delta)
            if tr.t_event == tr.t_event:
                cond |= (t[pos:end] - tr.t_event) > tr.stale_limit
            hit = int(np.argmax(cond)) if cond.any() else -1
            last = hit if hit >= 0 else xs.size - 1
            i0 = self._count - size + pos  # absolute index of x[pos]
            if tr.mode >= 0:
                j = int(np.argmax(y2[: last + 1]))
                if y2[j] > tr.hi.value:
                    tr.hi = _Extreme(i0 + j, float(y2[j]))
            if tr.mode <= 0:
                j = int(np.argmin(y2[: last + 1]))
                if y2[j] < tr.lo.value:
                    tr.lo = _Extreme(i0 + j, float(y2[j]))
            b0 = i0 - self._base
            self._buf[4, b0 : b0 + last + 1] = y2[: last + 1]
            tr.ema = float(ema[last])
            tr.k += last + 1
            tr.y1, tr.y2 = float(y1[last]), float(y2[last])
            tr.x1, tr.x2, tr.x3 = float(p3[last + 3]), float(p3[last + 2]), float(p3[last + 1])
            self._t_prev = float(t[pos + last])
            if hit >= 0:
                ti = float(t[pos + hit])
                if not self._check_event(i0 + hit, ti, float(y2[hit]), float(delta[hit]), out):
                    self._on_stale(ti)
            pos += last + 1

    # events --------------------------------------------------------------------
    def _on_stale(self, t: float) -> None:
        self._tr.t_event = math.nan
        self._sigma_env = 0.0
        self._history.clear()
        self._fit = _Fit()
        self._set_verdict(QUIET, t)

    def _on_extreme(self, sign: int, i: int, t: float, out) -> None:
        tr = self._tr
        ext = tr.hi if sign == 1 else tr.lo
        prev_same = tr.peaks.get(sign)
        prev_opp = tr.peaks.get(-sign)
        tr.peaks[sign] = ext
        opp = prev_opp if prev_opp is not None else (tr.lo if sign == 1 else tr.hi)
        ext.time = self._extreme_time(ext.index, 2.0 * (ext.index - opp.index) * tr.dt)
        tr.pp_last = abs(ext.value - opp.value)  # first extreme: swing from the start
        n_half = max(ext.index - opp.index, 1)
        ext.weak = 0.5 * tr.pp_last < self._amp_floor(2 * n_half)
        ext.swing = tr.pp_last
        # the detector now seeks the opposite extreme, starting from the current sample
        y = tr.y2
        if sign == 1:
            tr.mode, tr.lo = -1, _Extreme(i, y)
        else:
            tr.mode, tr.hi = 1, _Extreme(i, y)
        if prev_same is None:
            if self.verdict == QUIET and tr.pp_last > self.params.quiet_amplitude:
                self._set_verdict(UNDETERMINED, t)
            self._mark_event(t)
            return
        est = self._window(prev_same, ext.index, sign, t)
        self._mark_event(t)
        if est is not None:
            out.append(est)
            self.last_estimate = est

    def _extreme_time(self, i: int, period_guess: float) -> float:
        """Parabola through the trigger signal around sample i, minus the low-pass delay."""
        tr = self._tr
        j = i - self._base
        t0 = float(self._buf[0, j])
        if j < 1 or j + 1 >= self._len:
            return t0
        ym, y0, yp = self._buf[4, j - 1 : j + 2]
        curv = ym - 2.0 * y0 + yp
        off = 0.5 * (ym - yp) / curv if curv != 0.0 else 0.0
        off = min(max(off, -0.5), 0.5)
        h = 0.5 * float(self._buf[0, j + 1] - self._buf[0, j - 1])
        period = tr.period if tr.period == tr.period else period_guess
        w = _TWO_PI / max(period, 4.0 * tr.dt)
        # phase of one stage y = a x + (1 - a) y_prev at w, times two stages
        z = complex(math.cos(w * tr.dt), -math.sin(w * tr.dt))
        lag = (
            -2.0
            * math.atan2(
                (tr.alpha / (1.0 - (1.0 - tr.alpha) * z)).imag,
                (tr.alpha / (1.0 - (1.0 - tr.alpha) * z)).real,
            )
            / w
        )
        return t0 + off * h - lag

    def _amp_floor(self, n: int) -> float:
        """Smallest amplitude told apart from white noise by a fit over n samples."""
        p = self.params
        return max(p.quiet_amplitude, p.quiet_snr * self._noise_sigma() * math.sqrt(2.0 / n))

    def _mark_event(self, t: float) -> None:
        """Restart the stale clock: quiet if no extreme follows within a few periods."""
        tr, p = self._tr, self.params
        if tr.period == tr.period:
            half = tr.period
        else:
            since = t - tr.t_event if tr.t_event == tr.t_event else 0.0
            half = max(p.initial_period_s, 2.0 * since)
        tr.t_event = t
        tr.stale_limit = p.stale_periods * half

    def _window(self, start: _Extreme, b: int, sign: int, t: float) -> CycleEstimate | None:
        p, tr = self.params, self._tr
        ia, ib = start.index - self._base, b - self._base
        if ia < 0:
            self._history.clear()
            return None
        seg = self._buf[:, ia : ib + 1]
        ts = seg[0]
        period = float(self._tr.peaks[sign].time - start.time)
        if period < p.min_period_s:
            return None
        if period > p.max_period_s:
            self._history.clear()
            self._fit = _Fit()
            self._set_verdict(UNDETERMINED, t)
            return None
        tr.period = period
        tr.dt = float(ts[-1] - ts[0]) / (ib - ia)
        self._set_alpha()
        n_all = ts.size
        stride = max(1, -(-n_all // p.max_fit_samples))
        tw, xw = ts[::stride], seg[1, ::stride]
        tc = float(tw.mean())
        om0 = om = _TWO_PI / period
        u = (tw - tc) / period
        env = np.exp(self._sigma_env * (tw - tc))
        for it in range(3):
            # offset + drift + sinusoid with the envelope growth rate of the last points
            ph = om * (tw - tc)
            c, sn = env * np.cos(ph), env * np.sin(ph)
            design = np.column_stack((np.ones_like(tw), u, c, sn))
            gram = design.T @ design
            coef = np.linalg.solve(gram, design.T @ xw)
            res = xw - design @ coef
            if it == 2:
                break
            # Gauss-Newton step on ω: the extremes time the period only to a sample or so
            d = (tw - tc) * (coef[3] * c - coef[2] * sn)
            d = d - design @ np.linalg.solve(gram, design.T @ d)
            dd = float(d @ d)
            if dd <= 0.0:
                break
            om = min(max(om + float(d @ res) / dd, 0.8 * om0), 1.25 * om0)
        period = _TWO_PI / om
        s2 = float(res @ res) / max(xw.size - design.shape[1], 1)
        amp = float(math.hypot(coef[2], coef[3]))
        cov = s2 * np.linalg.inv(gram)[2:4, 2:4]
        g = np.array([coef[2], coef[3]]) / amp if amp > 0 else np.zeros(2)
        var_a = float(g @ cov @ g) if amp > 0 else s2
        rho = float(res[1:] @ res[:-1]) / float(res @ res) if s2 > 0 else 0.0
        rho = min(max(rho, 0.0), 0.995)
        # correlated residuals (another mode, coloured noise) carry less information
        n_eff = max(xw.size * (1.0 - rho) / (1.0 + rho), 3.0)
        amp_se = math.sqrt(max(var_a * xw.size / n_eff, 0.0))
        quiet = amp < self._amp_floor(n_all)
        if sign == 1:
            self._cycles += 1
        if quiet:
            tr.peaks[sign].weak = True  # a window starting at this extreme would begin in noise
            self._history.clear()
            self._fit = _Fit()
            self._sigma_env = 0.0
            self._set_verdict(QUIET, t)
        elif start.weak or start.swing < 0.5 * amp or amp_se > p.max_point_se * amp:
            # the window began in noise or at rest (just before an onset), or mixes modes
            return None
        else:
            s = amp_se / amp
            self._history.append(_Point(tc, math.log(amp), max(s, 1e-12), period, float(ts[0])))
            self._judge()
            f = self._fit
            rate = f.slope if f.slope == f.slope else 0.0
            self._sigma_env = min(max(rate, -0.3 / period), 0.3 / period)
        f = self._fit
        return CycleEstimate(
            t=t,
            t_centre=tc,
            section="max" if sign == 1 else "min",
            period_s=period,
            omega_rad_s=om,
            amplitude=amp,
            amplitude_se=amp_se,
            offset=float(coef[0]),
            xi_dot_amplitude=_half_range(seg[2]),
            n_amplitude=_half_range(seg[3]),
            zeta=f.zeta,
            zeta_se=f.zeta_se,
            omega_mean_rad_s=f.omega if f.points else om,
            points=f.points,
            cycles=self._cycles,
            verdict=self.verdict,
        )

    def _slope(self, pts: list[_Point], inflate: float = 1.0) -> _Fit:
        """Weighted least-squares slope of ln A over the points, as ζ with a standard error."""
        m = len(pts)
        periods = np.array([q.period for q in pts])
        t_mean = float(periods.mean())
        fit = _Fit(omega=_TWO_PI / t_mean, points=m)
        fit.mixed = float(np.ptp(periods)) / t_mean > self.params.period_tolerance
        tc = np.array([q.t for q in pts])
        fit.span_cycles = float(tc[-1] - tc[0]) / t_mean + 1.0
        if m < 3:
            return fit
        y = np.array([q.ln_a for q in pts])
        s = np.array([q.s for q in pts])
        v = 1.0 / (s * s)
        xc = tc - float(v @ tc) / float(v.sum())
        sxx = float(v @ (xc * xc))
        if sxx <= 0.0:
            return fit
        w = v * xc / sxx  # weighted least squares: slope = w @ y
        slope = float(w @ y)
        # neighbouring windows share half their samples: correlation 1/2 between their errors
        var = float(np.sum((w * s) ** 2) + np.sum(w[1:] * w[:-1] * s[1:] * s[:-1]))
        if m >= 4:  # scatter beyond the stated errors (model error) widens the interval
            r = y - float(v @ y) / float(v.sum()) - slope * xc
            fit.chi2 = float(v @ (r * r)) / (m - 2)
        var *= max(1.0, fit.chi2, inflate)
        fit.slope = slope
        delta = -slope * t_mean
        root = 4.0 * math.pi**2 + delta * delta
        fit.zeta = delta / math.sqrt(root)
        fit.zeta_se = math.sqrt(var) * t_mean * 4.0 * math.pi**2 / root**1.5
        return fit

    def _judge(self) -> None:
        """Refit the sliding window and update the verdict (growth also on the latest points)."""
        p = self.params
        pts = list(self._history)
        self._fit = fit = self._slope(pts)
        verdict = self._classify(fit) if fit.points >= p.min_half_cycles else UNDETERMINED
        growth = fit if verdict == UNSTABLE else None
        if growth is None and len(pts) >= p.fast_half_cycles:
            # an envelope that is not one exponential (beats of two modes) widens this test too
            fast = self._slope(pts[-p.fast_half_cycles :], inflate=min(fit.chi2, p.chi2_cap))
            if self._classify(fast) == UNSTABLE:
                growth = fast
        if growth is not None:
            # a beat of two modes can swell the envelope for a while: a matrix pencil over the
            # same samples must find the dominant mode growing too, and on the shortest
            # windows no second mode of any size
            zeta, second = self._pencil_check(pts[-growth.points].t_start, growth.omega)
            self.pencil_zeta = zeta
            single = second < p.mix_ratio or growth.points >= p.min_half_cycles
            if zeta < 0.0 and single:
                verdict, self._fit = UNSTABLE, growth
            elif verdict == UNSTABLE:
                verdict = UNDETERMINED
        self._set_verdict(verdict, self._t_prev)

    def _pencil_check(self, t_from: float, omega: float) -> tuple[float, float]:
        """Matrix pencil on the samples since t_from: ζ of the largest mode near ω (at the last
        sample), and the largest other oscillatory mode's amplitude relative to it."""
        p = self.params
        tb = self._buf[0, : self._len]
        # the batch path has already buffered samples beyond the current one: stop at it
        i0, i1 = np.searchsorted(tb, [t_from, self._t_prev], side="right")
        xs = self._buf[1, i0 - 1 if i0 else 0 : i1]
        dt = self._tr.dt
        q = max(1, int(round(_TWO_PI / omega / dt / p.pencil_samples_per_period)))
        n = xs.size // q
        if n < 24:
            return math.nan, math.inf
        y = xs[: n * q].reshape(n, q).mean(axis=1)
        y = y - y.mean()
        pencil = n // 3
        try:
            _, vh = hankel_svd(y, pencil)
            z = pencil_poles(vh, min(p.pencil_order, pencil))
            z = z[np.abs(z) > 1e-12]
            r = residues(y, z)
        except (np.linalg.LinAlgError, ValueError):
            return math.nan, math.inf
        sp = np.log(z.astype(complex)) / (dt * q)
        start = 2.0 * np.abs(r)
        end = start * np.exp(sp.real * (n - 1) * dt * q)
        osc = (sp.imag > 0.05 * omega) & (-sp.real < 0.8 * np.abs(sp))
        near = osc & (sp.imag > 0.5 * omega) & (sp.imag < 2.0 * omega)
        if not near.any():
            return math.nan, math.inf
        j = int(np.flatnonzero(near)[np.argmax(end[near])])
        osc[j] = False
        second = 0.0
        if osc.any():  # the other modes, relative to the dominant one, at either end
            second = max(float(start[osc].max() / start[j]), float(end[osc].max() / end[j]))
        return float(-sp[j].real / abs(sp[j])), second

    def _classify(self, f: _Fit) -> str:
        p = self.params
        if f.mixed or f.zeta != f.zeta:
            return UNDETERMINED
        k = p.significance * f.zeta_se
        if f.zeta < -p.zeta_threshold and f.zeta + k < 0.0:
            return UNSTABLE
        if f.zeta > p.zeta_threshold and f.zeta - k > 0.0:
            return STABLE
        if abs(f.zeta) + k <= p.centre_band and f.span_cycles >= p.centre_min_cycles:
            return LIMIT_CYCLE
        return UNDETERMINED


def _first_order(a: float, x: np.ndarray, y_prev: float) -> np.ndarray:
    """y[n] = a x[n] + (1 − a) y[n−1] from y[−1] = ``y_prev``: the exponential smoothing of the
    trigger, in the very operations of ``scipy.signal.lfilter([a], [1, a − 1], x,
    zi=[(1 − a) y_prev])`` (direct form II transposed, the same bits); a plain loop, since
    importing scipy.signal costs every monitor process 1.5 s of CPU."""
    c = 1.0 - a
    z = c * y_prev
    out = []
    for xi in x.tolist():
        y = a * xi + z
        z = c * y
        out.append(y)
    return np.array(out, dtype=float)


def _half_range(v: np.ndarray) -> float:
    if v.size == 0 or not np.isfinite(v).all():
        return math.nan
    return 0.5 * float(v.max() - v.min())


__all__ = [
    "CycleEstimate",
    "LIMIT_CYCLE",
    "MonitorParams",
    "PhaseSpaceMonitor",
    "QUIET",
    "STABLE",
    "UNDETERMINED",
    "UNSTABLE",
    "VERDICTS",
]
