"""The settled limit cycle of a wing with cubic stiffness, by batch integration (issue 20).

Past the linear flutter speed a hardening cubic stiffness (β > 0 in Eqs. 28-29's K_s q + f_c(q))
bounds the growth: the orbit settles into a limit-cycle oscillation (LCO). :func:`settled_lco`
integrates the same model the simulator steps (:class:`~.stepping.Stepper`, the same step h =
U dt / b), from rest under a blast of Eq. 30 like a flight's test point, in chunks of
``chunk_s``, and stops when the amplitude of ξ over the last chunk has changed by less than
``rtol`` over each of the last two chunks. The amplitude is the fundamental's: the least-squares
fit of c + a cos ωt + b sin ωt over a whole number of periods of the last chunk, A = hypot(a, b)
(the quantity the phase-space monitor fits over each period); half the peak-to-peak is given too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .loads import Blast
from .params import Wing
from .statespace import build
from .stepping import Stepper

__all__ = ["LCO", "settled_lco"]


@dataclass(frozen=True)
class LCO:
    """A settled limit cycle: amplitudes of ξ (= h/b, −) and α (rad), its frequency."""

    amplitude_xi: float  # fundamental amplitude of ξ
    amplitude_alpha: float  # fundamental amplitude of α, rad
    half_peak_to_peak_xi: float  # (max − min)/2 of ξ over the last chunk
    omega_rad_s: float  # 2π / period
    period_s: float
    settled_at_s: float  # sim time at which the test was met
    change: float  # relative change of the ξ amplitude over the last chunk
    settled: bool  # False: the amplitude limit or t_max came first
    U_inf: float  # m/s
    semichord_m: float  # b, for h = b ξ

    @property
    def amplitude_h_m(self) -> float:
        """The plunge amplitude h = b ξ (m)."""
        return self.amplitude_xi * self.semichord_m


def _fundamental(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(amplitude, ω, period) of the fundamental of a periodic record: the period from the
    mean spacing of the upward zero crossings of y − mean, the fit over whole periods."""
    yc = y - y.mean()
    up = np.nonzero((yc[:-1] < 0) & (yc[1:] >= 0))[0]
    if up.size < 3:
        return math.nan, math.nan, math.nan
    tz = t[up] - yc[up] * (t[up + 1] - t[up]) / (yc[up + 1] - yc[up])  # interpolated crossings
    period = float((tz[-1] - tz[0]) / (tz.size - 1))
    w = 2.0 * math.pi / period
    sel = (t >= tz[0]) & (t < tz[-1])
    ts = t[sel] - tz[0]
    M = np.column_stack([np.ones(ts.size), np.cos(w * ts), np.sin(w * ts)])
    c = np.linalg.lstsq(M, y[sel], rcond=None)[0]
    return float(math.hypot(c[1], c[2])), w, period


def settled_lco(wing: Wing, dt: float = 1e-3, amplitude: float = 0.02, tau_p: float = 15.0,
                chunk_s: float = 5.0, rtol: float = 2e-4, t_max_s: float = 1200.0,
                xi_limit: float = 2.0, alpha_limit: float = 0.5) -> LCO:  # fmt: skip
    """The limit cycle the wing settles into after a blast (``amplitude``, ``tau_p``) at rest.

    ``dt`` is the simulator's step (s); integration stops at ``t_max_s`` or when |ξ| or |α|
    pass the simulator's amplitude limits (then ``settled`` is False). Raises ValueError for a
    wing without cubic stiffness (a linear wing past flutter has no limit cycle)."""
    if not wing.nonlinear:
        raise ValueError("settled_lco: the wing has no cubic stiffness (cubic_plunge, cubic_pitch)")
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(chunk_s) and chunk_s > 0):
        raise ValueError(f"settled_lco: dt = {dt!r} and chunk_s = {chunk_s!r} must be > 0")
    model = build(wing)
    tau_per_s = wing.U / wing.b
    st = Stepper(model, tau_per_s * dt)
    st.add_load(Blast(amplitude=amplitude, tau_p=tau_p, tau0=0.0))
    n = max(int(round(chunk_s / dt)), 10)
    amps: list[float] = []
    k = 0
    while True:
        X, _ = st.run(n)
        k += n
        t = (np.arange(k - n, k) + 1) * dt
        xi, al = X[:, 0], X[:, 1]
        t_now = float(t[-1])
        bad = not (np.all(np.isfinite(X[:, :2])) and np.abs(xi).max() <= xi_limit
                   and np.abs(al).max() <= alpha_limit)  # fmt: skip
        a_xi, w, period = _fundamental(t, xi) if not bad else (math.nan,) * 3
        amps.append(a_xi)
        change = (
            max(abs(amps[-1] / amps[-2] - 1.0), abs(amps[-2] / amps[-3] - 1.0))
            if len(amps) >= 3 and all(a > 0 for a in amps[-3:])
            else math.inf
        )
        settled = change <= rtol
        if settled or bad or t_now >= t_max_s:
            a_al = _fundamental(t, al)[0] if not bad else math.nan
            lco = LCO(a_xi, a_al, float(0.5 * (xi.max() - xi.min())) if not bad else math.nan,
                      w, period, t_now, change, settled, wing.U_inf, wing.b)  # fmt: skip
            return lco
