"""External loads u(τ) = [l_b, w_G] with exact breakpoints (MODEL.md "External loads").

* :class:`Blast` — Eq. 30, l_b = ℘_m (1 − (τ−τ₀)/τ_p) on [τ₀, τ₀ + r τ_p): r = 1 triangular blast,
  r = 2 N-wave sonic boom (plunge equation only);
* :class:`Gust1Cos` — w_G = w₀ sin²(π(τ−τ₀)/τ_p) on [τ₀, τ₀ + τ_p] (Fig. 5), optionally traveling;
* :class:`GustSharp` — w_G = w₀ H(τ − τ₀); with ``tau_w < 1`` it is the traveling gust, whose
  indicial function the model must be built with (:func:`statespace.build` ``tau_w``).

Between breakpoints each load is written exactly as a :class:`Piece`,
u(τ_a + s) = c0 + c1 s + Σ (cc cos Ωs + cs sin Ωs). The stepper integrates pieces exactly,
so the histories are exact for any step that honours the breakpoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .params import _is_real


def _check(name: str, value, lo=None, hi=None, lo_open=True, hi_open=False) -> float:
    """A finite float within (lo, hi] (ends as given), or ValueError naming all three."""
    rng = (
        f"{'(' if lo_open else '['}{'-inf' if lo is None else f'{lo:g}'}, "
        f"{'inf' if hi is None else f'{hi:g}'}{')' if hi_open else ']'}"
    )
    if not _is_real(value):
        raise ValueError(f"parameter '{name}' = {value!r} is invalid (wrong type): allowed {rng}")
    try:
        x = float(value)
    except OverflowError:  # an integer too large for a float
        x = math.inf
    ok = math.isfinite(x)
    if ok and lo is not None:
        ok = x > lo if lo_open else x >= lo
    if ok and hi is not None:
        ok = x < hi if hi_open else x <= hi
    if not ok:
        raise ValueError(f"parameter '{name}' = {value!r} is invalid: allowed {rng}")
    return x


@dataclass
class Piece:
    """u(τ_a + s) = c0 + c1 s + Σ_j (cc_j cos Ω_j s + cs_j sin Ω_j s) on one sub-interval."""

    c0: np.ndarray = field(default_factory=lambda: np.zeros(2))
    c1: np.ndarray = field(default_factory=lambda: np.zeros(2))
    harmonics: list = field(default_factory=list)  # (Ω, cc, cs)

    def __iadd__(self, other: Piece) -> Piece:
        self.c0 = self.c0 + other.c0
        self.c1 = self.c1 + other.c1
        self.harmonics = self.harmonics + other.harmonics
        return self

    @property
    def zero(self) -> bool:
        return not (self.c0.any() or self.c1.any() or self.harmonics)

    def at(self, s: float) -> np.ndarray:
        u = self.c0 + self.c1 * s
        for om, cc, cs in self.harmonics:
            u = u + cc * math.cos(om * s) + cs * math.sin(om * s)
        return u


_AMPLITUDE, _TAU_P, _TAU0, _TAU_W = (-1e6, 1e6, False), (0.0, 1e6), (None, None), (0.0, 1.0)


class Load:
    """Base: a load active on [start, end) with the given breakpoints; it starts at its ``tau0``."""

    tau0: float
    end: float
    _limits: dict = {}  # field -> the (lo, hi, lo_open) _check gives it (in this order)
    tau_w: float | None = None  # gusts: the indicial function they need; None: no gust input

    @property
    def start(self) -> float:
        return self.tau0

    def __post_init__(self):
        for name, limits in self._limits.items():
            _check(name, getattr(self, name), *limits)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start, self.end)

    def coefficients(self, tau_a: np.ndarray):
        """Vectorised pieces from each τ_a (inside [start, end)): c0 (N, 2), c1 (N, 2) and a
        list of harmonics (Ω, cc (N, 2), cs (N, 2))."""
        raise NotImplementedError

    def piece(self, tau_a: float) -> Piece:
        """The exact representation from τ_a up to the next breakpoint (τ_a inside [start, end))."""
        c0, c1, harm = self.coefficients(np.array([float(tau_a)]))
        return Piece(c0[0], c1[0], [(om, cc[0], cs[0]) for om, cc, cs in harm])

    def active(self, tau_a: float) -> bool:
        return self.start <= tau_a < self.end

    def value(self, tau) -> np.ndarray:
        """u(τ), right-continuous, for an array of τ: shape (..., 2)."""
        t = np.atleast_1d(np.asarray(tau, dtype=float))
        out = np.zeros(t.shape + (2,))
        on = (t >= self.start) & (t < self.end)
        if on.any():
            c0, _, harm = self.coefficients(t[on])
            out[on] = c0 + sum((cc for _, cc, _ in harm), np.zeros_like(c0))
        return out


@dataclass(frozen=True)
class Blast(Load):
    """Eq. 30: triangular blast (r = 1) or N-wave sonic boom (r = 2), amplitude ℘_m."""

    amplitude: float = 1.0
    tau_p: float = 15.0
    r: float = 1.0
    tau0: float = 0.0

    _limits = {"amplitude": _AMPLITUDE, "tau_p": _TAU_P, "r": (0.0, 10.0), "tau0": _TAU0}

    @property
    def end(self) -> float:
        return self.tau0 + self.r * self.tau_p

    def coefficients(self, tau_a):
        s, p, z = tau_a - self.tau0, self.amplitude, np.zeros_like(tau_a)
        c0 = np.stack([p * (1.0 - s / self.tau_p), z], axis=-1)
        c1 = np.stack([z - p / self.tau_p, z], axis=-1)
        return c0, c1, []


@dataclass(frozen=True)
class Gust1Cos(Load):
    """1-cosine gust w_G = w₀ sin²(π(τ−τ₀)/τ_p) on [τ₀, τ₀ + τ_p]; ``tau_w`` < 1 makes it a
    traveling gust (the paper's Fig. 5)."""

    amplitude: float = 1.0
    tau_p: float = 15.0
    tau0: float = 0.0
    tau_w: float = 1.0

    _limits = {"amplitude": _AMPLITUDE, "tau_p": _TAU_P, "tau0": _TAU0, "tau_w": _TAU_W}

    @property
    def end(self) -> float:
        return self.tau0 + self.tau_p

    def coefficients(self, tau_a):
        om = 2.0 * math.pi / self.tau_p
        th, h, z = om * (tau_a - self.tau0), 0.5 * self.amplitude, np.zeros_like(tau_a)
        cc = np.stack([z, -h * np.cos(th)], axis=-1)
        cs = np.stack([z, h * np.sin(th)], axis=-1)
        return np.stack([z, z + h], axis=-1), np.zeros(tau_a.shape + (2,)), [(om, cc, cs)]


@dataclass(frozen=True)
class GustSharp(Load):
    """Sharp-edged gust w_G = w₀ H(τ − τ₀); ``tau_w`` < 1 makes it a traveling gust."""

    amplitude: float = 1.0
    tau0: float = 0.0
    tau_w: float = 1.0

    _limits = {"amplitude": _AMPLITUDE, "tau0": _TAU0, "tau_w": _TAU_W}

    @property
    def end(self) -> float:
        return math.inf

    def breakpoints(self) -> tuple[float, ...]:
        return (self.tau0,)

    def coefficients(self, tau_a):
        z = np.zeros_like(tau_a)
        return np.stack([z, z + self.amplitude], axis=-1), np.zeros(tau_a.shape + (2,)), []


class LoadSet:
    """A sum of loads: the union of their breakpoints, the sum of their pieces."""

    def __init__(self, loads=()):
        self.loads: list[Load] = list(loads)

    def add(self, load: Load) -> None:
        self.loads.append(load)

    def drop_finished(self, tau: float) -> None:
        """Forget loads that ended at or before τ (they contribute nothing any more)."""
        self.loads = [ld for ld in self.loads if ld.end > tau]

    def breakpoints_in(self, tau_a: float, tau_b: float) -> list[float]:
        """Breakpoints strictly inside (τ_a, τ_b), sorted, without near-duplicates."""
        pts = sorted({p for ld in self.loads for p in ld.breakpoints() if tau_a < p < tau_b})
        tol = 1e-12 * max(1.0, abs(tau_b))
        return [p for p in pts if p - tau_a > tol and tau_b - p > tol]

    def piece(self, tau_a: float, probe: float | None = None) -> Piece:
        """The summed piece from τ_a; activity is decided at ``probe`` (default just after τ_a),
        so a τ_a a rounding error before a breakpoint still sees the load that starts there."""
        if probe is None:
            probe = tau_a + 1e-12 * max(1.0, abs(tau_a))
        pc = Piece()
        for ld in self.loads:
            if ld.active(probe):
                pc += ld.piece(tau_a)
        return pc

    def value(self, tau) -> np.ndarray:
        t = np.atleast_1d(np.asarray(tau, dtype=float))
        out = np.zeros(t.shape + (2,))
        for ld in self.loads:
            out += ld.value(t)
        return out

    def __bool__(self) -> bool:
        return bool(self.loads)


__all__ = ["Piece", "Load", "Blast", "Gust1Cos", "GustSharp", "LoadSet"]
