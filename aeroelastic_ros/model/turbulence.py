"""Continuous vertical turbulence w_g(t): Dryden and von Kármán, MIL-F-8785C (docs/turbulence.md).

Spectra, one-sided (∫₀^∞ Φ dΩ = σ_w²), spatial frequency Ω in rad/m, in time Φ(ω) = Φ(ω/V)/V:

* Dryden:      Φ_w(Ω) = σ_w² (L_w/π) (1 + 3 (L_w Ω)²) / (1 + (L_w Ω)²)²
* von Kármán:  Φ_w(Ω) = σ_w² (L_w/π) (1 + (8/3)(a L_w Ω)²) / (1 + (a L_w Ω)²)^(11/6),  a = 1.339

Shaping filters H(s) in time for a speed V, with |H(iω)|² the spectrum they give:

* Dryden (exact, two states): σ_w √(L_w/(π V)) (1 + √3 T s) / (1 + T s)²,  T = L_w/V;
* von Kármán has no rational filter; Campbell's approximation (AIAA J. 24(1), 1986), four
  states, T = a L_w/V:  σ_w √(L_w/(π V)) (1 + √(8/3) T s)/(1 + T s) ·
  ((91/12)(Ts)² + 52 Ts + 60) / ((935/216)(Ts)³ + (561/12)(Ts)² + 102 Ts + 60).
  It rolls off as ω⁻² where the exact spectrum falls as ω⁻⁵ᐟ³; :func:`campbell_error` gives its
  error against the exact spectrum (docs/turbulence.md has the numbers).

Each filter is driven by white noise n(t) of unit one-sided PSD (autocorrelation π δ(τ)); sampled
and held over a step dt that is n_k ~ N(0, π/dt) (with 1/dt the variance would come out σ_w²/π).
The filter is discretised exactly for that zero-order-held input: x_{k+1} = Φ x_k + Γ n_k,
Φ = e^{A dt}, Γ = ∫₀^dt e^{As} ds B; w_k = σ_w C x_k. It starts in its stationary state.

The states are those of the frozen field in space (dx/dX = A_X x + B_X ν(X), X = V t), so a change
of speed keeps them (Taylor's hypothesis) and only rescales A = V A_X, B = √V B_X.

Noise is counter-based: sample k of stream ``stream`` comes from block k // BLOCK of
``numpy.random.default_rng([seed, stream, block])``, so the samples do not depend on how many are
asked for at once, and the same seed gives the same samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

FT = 0.3048  # m per ft

KINDS = ("none", "dryden", "von_karman")
VK_A = 1.339  # von Kármán's scale constant: (a L_w Ω) in the spectrum
SEVERITIES = ("light", "moderate", "severe")
PROBABILITY_OF_EXCEEDANCE = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}
"""MIL-F-8785C 3.7.2.1: light, moderate and severe turbulence are the intensities exceeded with
these probabilities (the curves of its Fig. 7)."""

# MIL-F-8785C Fig. 7 (medium/high altitude, above 2000 ft), σ_w in ft/s at altitude h (ft), for
# the curves of probability of exceedance 1e-2 (light), 1e-3 (moderate), 1e-5 (severe); values as
# tabulated by JSBSim (src/models/atmosphere/FGWinds.cpp, POE_Table rows 3, 4, 6).
_FIG7_ALT_FT = (3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0)
_FIG7_SIGMA_FT_S = {
    "light": (7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0),
    "moderate": (10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0),
    "severe": (23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2),
}
PRESET_ALTITUDE_M = 3750.0 * FT
"""The altitude at which the presets take their σ_w: 3750 ft (1143 m), the lowest tabulated point
of Fig. 7 above 2000 ft, where the scale lengths are constant."""
SCALE_LENGTH_M = {"dryden": 1750.0 * FT, "von_karman": 2500.0 * FT}
"""MIL-F-8785C 3.7.2.1 above 2000 ft: L_w = 1750 ft (Dryden form), 2500 ft (von Kármán form)."""

BLOCK = 4096  # noise samples per counter block
_X0_KEY = 2**62  # the counter key of the stationary initial state (no block reaches it)


def sigma_w_mil_f_8785c(severity: str, altitude_m: float = PRESET_ALTITUDE_M) -> float:
    """σ_w (m/s) of MIL-F-8785C Fig. 7 for a severity at an altitude from 3750 to 75000 ft
    (linear in altitude between the tabulated points)."""
    if severity not in SEVERITIES:
        raise ValueError(
            f"parameter 'turbulence_preset' = {severity!r} is invalid: allowed one of "
            + ", ".join(repr(s) for s in SEVERITIES)
        )
    h_ft = float(altitude_m) / FT
    lo, hi = _FIG7_ALT_FT[0], _FIG7_ALT_FT[-1]
    if not (math.isfinite(h_ft) and lo - 1e-9 <= h_ft <= hi + 1e-9):
        raise ValueError(
            f"parameter 'altitude_m' = {altitude_m!r} is invalid: allowed "
            f"[{lo * FT:g}, {hi * FT:g}] (MIL-F-8785C Fig. 7 above 2000 ft)"
        )
    return float(np.interp(h_ft, _FIG7_ALT_FT, _FIG7_SIGMA_FT_S[severity])) * FT


@dataclass(frozen=True)
class Turbulence:
    """A vertical turbulence field: kind, intensity σ_w (m/s), scale length L_w (m), seed.

    ``kind`` 'none' is still air. The L_w is MIL-F-8785C's (not MIL-HDBK-1797's halved one).
    """

    kind: str = "none"
    sigma_w_m_s: float = 0.0
    scale_length_m: float = SCALE_LENGTH_M["dryden"]
    seed: int = 0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(
                f"parameter 'turbulence' = {self.kind!r} is invalid: allowed one of "
                + ", ".join(repr(k) for k in KINDS)
            )
        s, L = self.sigma_w_m_s, self.scale_length_m
        if isinstance(s, bool) or not isinstance(s, int | float) or not (0 <= s <= 100):
            raise ValueError(f"parameter 'sigma_w_m_s' = {s!r} is invalid: allowed [0, 100]")
        if isinstance(L, bool) or not isinstance(L, int | float) or not (0 < L <= 1e5):
            raise ValueError(f"parameter 'scale_length_m' = {L!r} is invalid: allowed (0, 100000]")
        sd = self.seed
        if isinstance(sd, bool) or not isinstance(sd, int | np.integer) or not 0 <= sd < 2**63:
            raise ValueError(f"parameter 'turbulence_seed' = {sd!r} is invalid: allowed [0, 2^63)")

    @classmethod
    def preset(
        cls, severity: str, kind: str = "dryden", seed: int = 0, altitude_m=PRESET_ALTITUDE_M
    ) -> Turbulence:
        """MIL-F-8785C light / moderate / severe at ``altitude_m`` (default 3750 ft), with the
        specification's scale length for the kind."""
        if kind not in ("dryden", "von_karman"):
            raise ValueError(
                f"parameter 'turbulence' = {kind!r} is invalid for a preset: allowed 'dryden', "
                "'von_karman'"
            )
        return cls(kind, sigma_w_mil_f_8785c(severity, altitude_m), SCALE_LENGTH_M[kind], seed)

    @property
    def on(self) -> bool:
        return self.kind != "none" and self.sigma_w_m_s > 0

    def with_sigma(self, sigma_w_m_s: float) -> Turbulence:
        return replace(self, sigma_w_m_s=sigma_w_m_s)

    # -- spectra ---------------------------------------------------------------------------
    def spectrum(self, omega, V: float) -> np.ndarray:
        """The exact one-sided spectrum Φ_w(ω) in time, (m/s)²/(rad/s), at speed V (m/s)."""
        om = np.asarray(omega, dtype=float)
        L, s2 = self.scale_length_m, self.sigma_w_m_s**2
        x = L * om / V
        if self.kind == "dryden":
            return s2 * L / (math.pi * V) * (1 + 3 * x**2) / (1 + x**2) ** 2
        if self.kind == "von_karman":
            y = (VK_A * x) ** 2
            return s2 * L / (math.pi * V) * (1 + (8 / 3) * y) / (1 + y) ** (11 / 6)
        return np.zeros_like(om)

    def filter_spectrum(self, omega, V: float) -> np.ndarray:
        """|H(iω)|² of the shaping filter (what the generator produces): Dryden's equals
        :meth:`spectrum`; von Kármán's is Campbell's approximation."""
        if self.kind == "none":
            return np.zeros_like(np.asarray(omega, dtype=float))
        A, B, C, D = self.filter(V)
        s = 1j * np.atleast_1d(np.asarray(omega, dtype=float))
        n = A.shape[0]
        H = np.array([(C @ np.linalg.solve(si * np.eye(n) - A, B))[0, 0] for si in s]) + D[0, 0]
        return (np.abs(H) ** 2).reshape(np.shape(omega))

    # -- filters ---------------------------------------------------------------------------
    def filter(self, V: float):
        """(A, B, C, D) in time t (s) at speed V (m/s): x' = A x + B n, w_g = C x + D n, with n
        white of unit one-sided PSD. D = 0 (both filters are strictly proper)."""
        A, B, C = _unit_filter(self.kind, self.scale_length_m, V)
        return A, B, self.sigma_w_m_s * C, np.zeros((1, 1))

    def generator(self, dt: float, V: float, stream: int = 0) -> GustGenerator:
        return GustGenerator(self, dt, V, stream)


def _normalised(kind: str):
    """Numerator and monic denominator of G(q), q = L_w p (p the Laplace variable in space, 1/m),
    G(0) = 1; H_X(p) = σ_w √(L_w/π) G(L_w p)."""
    if kind == "dryden":
        num, den = np.array([math.sqrt(3.0), 1.0]), np.array([1.0, 2.0, 1.0])
    elif kind == "von_karman":
        a = VK_A
        num = np.polymul([math.sqrt(8 / 3) * a, 1.0], [91 / 12 * a**2, 52 * a, 60.0])
        den = np.polymul([a, 1.0], [935 / 216 * a**3, 561 / 12 * a**2, 102 * a, 60.0])
    else:
        raise ValueError(f"no filter for turbulence kind {kind!r}")
    return num / den[0], den / den[0]


def _unit_filter(kind: str, L: float, V: float):
    """Controllable canonical form of G(q) in q, mapped to time: A = (V/L) A_q,
    B = (√V/L) B_q, C = √(L/π) C_q (σ_w = 1)."""
    if not (math.isfinite(V) and V > 0):
        raise ValueError(f"parameter 'speed_m_s' = {V!r} is invalid for turbulence: allowed > 0")
    num, den = _normalised(kind)
    n = den.size - 1
    Aq = np.zeros((n, n))
    Aq[:-1, 1:] = np.eye(n - 1)
    Aq[-1, :] = -den[1:][::-1]
    Bq = np.zeros((n, 1))
    Bq[-1, 0] = 1.0
    Cq = np.zeros((1, n))
    Cq[0, : num.size] = num[::-1]
    return (V / L) * Aq, (math.sqrt(V) / L) * Bq, math.sqrt(L / math.pi) * Cq


def campbell_error(omega, V: float, scale_length_m: float = SCALE_LENGTH_M["von_karman"]):
    """Campbell's filter spectrum over the exact von Kármán spectrum at ω (rad/s), speed V."""
    t = Turbulence("von_karman", 1.0, scale_length_m)
    return t.filter_spectrum(omega, V) / t.spectrum(omega, V)


def noise_block(seed: int, stream: int, block: int) -> np.ndarray:
    """The BLOCK standard normal samples of counter block ``block`` of (seed, stream)."""
    return np.random.default_rng([int(seed), int(stream), int(block)]).standard_normal(BLOCK)


def white_noise(seed: int, start: int, n: int, stream: int = 0, cache=None) -> np.ndarray:
    """Standard normal samples start … start + n − 1 of (seed, stream), counter-based;
    ``cache`` (a dict) keeps the last block between calls."""
    out = np.empty(n)
    k, i = int(start), 0
    while i < n:
        blk, off = divmod(k, BLOCK)
        take = min(BLOCK - off, n - i)
        key = (int(seed), int(stream), blk)
        if cache is not None and cache.get("key") == key:
            z = cache["z"]
        else:
            z = noise_block(seed, stream, blk)
            if cache is not None:
                cache["key"], cache["z"] = key, z
        out[i : i + take] = z[off : off + take]
        i += take
        k += take
    return out


class GustGenerator:
    """Seeded samples w_g(t_k), t_k = k dt, of a :class:`Turbulence` at speed V (m/s).

    ``samples(n)`` returns the next n samples (w_g at t_k before step k) and advances; any split
    of the same total into calls gives the same numbers, bit for bit. ``set_speed`` and
    ``set_sigma`` take effect from the next sample, keeping the filter's state.
    """

    def __init__(self, turb: Turbulence, dt: float, V: float, stream: int = 0):
        if turb.kind == "none":
            raise ValueError("a gust generator needs turbulence 'dryden' or 'von_karman'")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"parameter 'dt' = {dt!r} is invalid: allowed (0, inf)")
        self.turb, self.dt, self.stream = turb, float(dt), int(stream)
        self.k = 0
        self._cache: dict = {}
        self._buf = None  # [unit samples, Schur state and k at their start, samples used]
        self._discretise(V)
        # the stationary state: x₀ ~ N(0, P), P = Φ P Φᵀ + (π/dt) Γ Γᵀ, from its own stream
        from scipy.linalg import cholesky, solve_discrete_lyapunov

        P = solve_discrete_lyapunov(self.Phi, (math.pi / self.dt) * self.Gam @ self.Gam.T)
        R = cholesky(0.5 * (P + P.T) + 1e-300 * np.eye(P.shape[0]), lower=True)
        z0 = np.random.default_rng([turb.seed, self.stream, _X0_KEY]).standard_normal(R.shape[0])
        self._y = self._Z.conj().T @ (R @ z0)  # kept in Schur coordinates between calls

    def _discretise(self, V: float) -> None:
        """Φ, Γ for the step, and their complex Schur form Φ = Z T Zᴴ, in which the recursion is
        a cascade of first-order filters (scipy.signal.lfilter, the same operations per sample
        however the samples are split into calls)."""
        from scipy.linalg import expm, schur

        A, B, C = _unit_filter(self.turb.kind, self.turb.scale_length_m, V)
        n = A.shape[0]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n:] = A, B
        E = expm(M * self.dt)
        self.V = float(V)
        self.Phi, self.Gam, self.C = E[:n, :n].copy(), E[:n, n:].copy(), C[0].copy()
        T, Z = schur(self.Phi.astype(complex), output="complex")
        self._T, self._Z = T, Z
        self._g = (Z.conj().T @ self.Gam[:, 0]) * math.sqrt(math.pi / self.dt)
        self._c = self.C @ Z

    @property
    def x(self) -> np.ndarray:
        """The filter's state at :attr:`index` (that of the frozen field in space, see the
        module's docstring)."""
        self._settle()
        return (self._Z @ self._y).real

    def set_speed(self, V: float) -> None:
        if float(V) != self.V:
            self._settle()
            x = self.x
            self._discretise(V)
            self._y = self._Z.conj().T @ x

    def set_sigma(self, sigma_w_m_s: float) -> None:
        self.turb = self.turb.with_sigma(sigma_w_m_s)

    BUFFER = 256  # unit samples formed ahead for :meth:`next`

    def _raw(self, n: int) -> np.ndarray:
        """The next n samples of the unit (σ_w = 1) process, advancing the filter."""
        from scipy.signal import lfilter

        z = white_noise(self.turb.seed, self.k, n, self.stream, self._cache)
        T, m, y0 = self._T, self._T.shape[0], self._y
        Y = np.empty((m, n), complex)  # Y[i, k]: state i at t_k
        y1 = np.empty(m, complex)  # the states at t_n
        for i in range(m - 1, -1, -1):  # back substitution: y_i ← T_ii y_i + Σ_j>i T_ij y_j + g_i z
            u = self._g[i] * z
            for j in range(i + 1, m):
                u = u + T[i, j] * Y[j]
            # y[k] = T_ii y[k-1] + u[k-1] with y[0] = y0; the final filter state is y[n]
            Y[i], zf = lfilter([0.0, 1.0], [1.0, -T[i, i]], u, zi=[y0[i]])
            y1[i] = zf[0]
        out = np.zeros(n)
        for i in range(m):  # elementwise, in a fixed order (a matmul's rounding depends on n)
            out += (self._c[i] * Y[i]).real
        self._y = y1
        self.k += n
        return out

    def _settle(self) -> None:
        """Bring the filter to the sample :meth:`next` would give next (drop the buffer)."""
        if self._buf is not None:
            y0, k0, pos = self._buf[1], self._buf[2], self._buf[3]
            self._y, self.k = y0, k0
            self._raw(pos)
            self._buf = None

    def samples(self, n: int) -> np.ndarray:
        """The next n samples of w_g (m/s)."""
        n = int(n)
        if n < 0:
            raise ValueError(f"parameter 'n' = {n!r} is invalid: allowed [0, inf)")
        self._settle()
        return self.turb.sigma_w_m_s * self._raw(n)

    def next(self) -> float:
        """The next sample of w_g (m/s): the same as ``samples(1)``, formed BUFFER at a time."""
        b = self._buf
        if b is None or b[3] >= b[0].size:
            y0, k0 = self._y, self.k
            b = self._buf = [self._raw(self.BUFFER), y0, k0, 0]
        w = b[0][b[3]]
        b[3] += 1
        return float(self.turb.sigma_w_m_s * w)

    @property
    def index(self) -> int:
        """k of the sample :meth:`next` gives next (t_k = k dt)."""
        return self.k if self._buf is None else self._buf[2] + self._buf[3]


__all__ = [
    "KINDS", "SEVERITIES", "PRESET_ALTITUDE_M", "SCALE_LENGTH_M", "Turbulence", "GustGenerator",
    "campbell_error", "sigma_w_mil_f_8785c", "white_noise", "noise_block",
]  # fmt: skip
