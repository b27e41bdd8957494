"""Modes from the ambient (turbulence) response: covariance-driven stochastic subspace
identification, SSI-COV (Peeters & De Roeck, MSSP 13(6), 1999), with block-jackknife errors.

A wing in continuous turbulence is a linear system driven by (filtered) noise; for lags k ≥ 1 the
output covariances are R_k = E[y_{t+k} y_tᵀ] = C A^{k−1} G, a sum of the system's discrete poles
μ_j^{k−1} (James, Carne & Lauffer's NExT: correlations behave as free decays). White sensor noise
only adds to R_0, which SSI-COV never uses, so it biases nothing. Steps:

1. Mean removed, block-average decimation by q (non-overlapping boxcars keep white noise white
   and, for lags ≥ 1, the covariances a sum of the same poles e^{s q Δt}).
2. Covariances R_1 … R_{2i} of the m channels (each channel scaled by its rms first).
3. Block Toeplitz T = [R_{i+j−k+1}]_{j,k} (mi × mi), SVD T = U S Vᵀ, observability
   O = U_n S_n^{1/2}; A_d from the shift invariance O↑ A_d = O↓ (least squares); C = O's first
   block row; poles μ = eig A_d, s = ln μ / (q Δt); ζ = −Re s/|s| (negative kept: a growing
   mode is reported as such), ω = Im s.
4. Modes: the oscillatory poles in the band (``omega_min``, ``omega_max``) with |ζ| < 0.5, ranked
   by their share of the output covariance (‖C φ_j‖ ‖ψ_j G‖ / (1 − |μ_j|), G the last block
   column of T's controllability factor); the ``n_modes`` largest are returned, lowest frequency
   first.

Uncertainty: delete-one-block jackknife. The record is cut into ``n_blocks`` contiguous blocks;
the covariance sums of each block (the products whose earlier sample lies in it) are kept, so
the full estimate and the B leave-one-block-out estimates come from the same sums. Each
leave-one-out SSI runs at the same order and its poles are matched to the full estimate's
(nearest in the s-plane relative to |s|); SE² = (B − 1)/B Σ_b (θ_(b) − θ̄)², and the interval
θ ± t_{B−1, (1+c)/2} SE (Student t with B − 1 degrees of freedom). Blocks must be long against the
correlation time 1/(ζ ω) of the modes for the blocks to be nearly independent.

Pulses in turbulence: the free decay after a pulse is one more sum of the same poles, so the same
identification runs unchanged on a window holding pulses and turbulence (it sees both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .identification import Mode

__all__ = [
    "UNRELIABLE",
    "UNRELIABLE_SHARE",
    "AmbientResult",
    "block_covariances",
    "judge",
    "speed_point",
    "ssi_cov",
    "ssi_poles",
    "zw_propagated",
]


@dataclass
class AmbientResult:
    """SSI-COV modes of one record (see the module docstring)."""

    modes: list[Mode]  # lowest frequency first, with jackknife SEs and intervals
    order: int  # model order n
    block_rows: int  # i
    dt: float  # s, after decimation
    decimation: int
    n_blocks: int
    n_jack: int  # leave-one-out replicates that matched every mode
    singular_values: np.ndarray = field(repr=False)
    notes: list[str] = field(default_factory=list)


def _check_record(t, y) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t, dtype=float).ravel()
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != t.size:
        raise ValueError("ssi_cov: y must be (N,) or (N, m) with N = len(t)")
    if t.size < 64:
        raise ValueError(f"ssi_cov: need at least 64 samples, got {t.size}")
    if not (np.isfinite(t).all() and np.isfinite(y).all()):
        raise ValueError("ssi_cov: t and y must be finite")
    d = np.diff(t)
    step = (t[-1] - t[0]) / (t.size - 1)
    if not np.all(d > 0) or np.max(np.abs(d - step)) > 1e-3 * step:
        raise ValueError("ssi_cov: t must be uniformly sampled and strictly increasing")
    return t, y, float(step)


def block_covariances(y: np.ndarray, n_lags: int, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-block sums S[b, k] = Σ_{t in block b} y_{t+k} y_tᵀ for k = 0 … n_lags over the same
    t < N − n_lags for every lag (a growing response then keeps its growth: with fewer products
    at longer lags its largest terms would drop out and the pole come out mirrored, ζ → −ζ), and
    the number of products in each, (B, n_lags + 1, m, m) and (B, n_lags + 1)."""
    N, m = y.shape
    n0 = N - n_lags
    edges = np.linspace(0, n0, n_blocks + 1).round().astype(int)
    S = np.zeros((n_blocks, n_lags + 1, m, m))
    cnt = np.zeros((n_blocks, n_lags + 1))
    for k in range(n_lags + 1):
        prod = y[k : k + n0, :, None] * y[:n0, None, :]  # row t: y_{t+k} y_tᵀ
        c = np.concatenate([np.zeros((1, m, m)), np.cumsum(prod, axis=0)])
        S[:, k] = c[edges[1:]] - c[edges[:-1]]
        cnt[:, k] = np.diff(edges)
    return S, cnt


def _toeplitz(R: np.ndarray, i: int, skip: int = 0) -> np.ndarray:
    """T[j, k] block = R_{skip + i + j − k} for j, k = 0 … i − 1 (R indexed by lag)."""
    m = R.shape[1]
    T = np.empty((m * i, m * i))
    for j in range(i):
        for k in range(i):
            T[j * m : (j + 1) * m, k * m : (k + 1) * m] = R[skip + i + j - k]
    return T


def _svd(R: np.ndarray, i: int, skip: int):
    from scipy import linalg

    return linalg.svd(_toeplitz(R, i, skip), lapack_driver="gesvd")


def _poles(U, sv, Vt, m: int, n: int):
    """Poles μ and covariance shares at order n from the Toeplitz SVD."""
    sq = np.sqrt(sv[:n])
    O = U[:, :n] * sq
    G = (sq[:, None] * Vt[:n])[:, -m:]  # the last block column of [A^{i−1} G … A G G]
    Ad, *_ = np.linalg.lstsq(O[:-m], O[m:], rcond=None)
    mu, phi = np.linalg.eig(Ad)
    psi = np.linalg.solve(phi, G)
    cphi = O[:m] @ phi
    with np.errstate(divide="ignore"):
        share = (
            np.linalg.norm(cphi, axis=0) * np.linalg.norm(psi, axis=1) / np.abs(1.0 - np.abs(mu))
        )
    return mu, share


def ssi_poles(R: np.ndarray, i: int, order: int, skip: int = 0):
    """Discrete poles μ and the covariance share of each at ``order``, from the covariances R
    (lags 0 … skip + 2i − 1, shape (≥ skip + 2i, m, m)), and the Toeplitz singular values.
    ``skip`` lags after lag 0 are left out too (the lags a differenced noise is correlated
    over): R_{skip + k} = C A^{k−1} (A^skip G) has the same poles."""
    U, sv, Vt = _svd(R, i, skip)
    mu, share = _poles(U, sv, Vt, R.shape[1], order)
    return mu, share, sv


def _stable(s_cands, s_lower):
    """How many of the lower orders' pole sets hold a pole near each candidate (within 2 % in
    frequency and 0.2 ζ + 0.01 in damping)."""
    out = []
    for sj in s_cands:
        wj, zj = sj.imag, -sj.real / abs(sj)
        c = 0
        for sl in s_lower:
            if sl.size == 0:
                continue
            wl, zl = sl.imag, -sl.real / np.abs(sl)
            if np.any((np.abs(wl - wj) < 0.02 * wj) & (np.abs(zl - zj) < 0.2 * abs(zj) + 0.01)):
                c += 1
        out.append(c)
    return out


def _modes_of(mu, share, dt, omega_min, omega_max, n_modes, s_lower=()):
    """The ``n_modes`` poles in the band with the largest shares, among those stable over at
    least half the lower orders (all in the band if too few are); lowest frequency first."""
    s = np.log(mu.astype(complex)) / dt
    pick = []
    for sj, sh in zip(s, share, strict=True):
        if sj.imag <= 0:
            continue
        wn = abs(sj)
        z = -sj.real / wn
        if omega_min <= sj.imag <= omega_max and abs(z) < 0.5:
            pick.append((sh, sj))
    if s_lower:
        st = _stable([p[1] for p in pick], s_lower)
        good = [p for p, c in zip(pick, st, strict=True) if 2 * c >= len(s_lower)]
        if len(good) >= n_modes:
            pick = good
    pick.sort(key=lambda p: -p[0])
    return sorted([p[1] for p in pick[:n_modes]], key=lambda sj: sj.imag)


def ssi_cov(
    t,
    y,
    *,
    n_modes: int = 2,
    order: int = 12,
    block_rows: int | None = None,
    lag_s: float | None = None,
    omega_min: float = 1.0,
    omega_max: float | None = None,
    max_rate: float | None = None,
    n_blocks: int = 12,
    difference: int = 1,
    confidence: float = 0.95,
) -> AmbientResult:
    """Identify ``n_modes`` modes of the ambient record ``(t, y)``; see the module docstring.

    Parameters
    ----------
    t : array_like
        Uniform sample times, s (N >= 64).
    y : array_like
        (N,) or (N, m) channels (e.g. ξ and α), finite.
    n_modes : int
        Oscillatory modes to return (the largest covariance shares in the band).
    order : int
        Model order n (even, <= m i); spare order takes up the lag, gust and turbulence poles
        and the noise.
    block_rows : int, optional
        i, the Toeplitz block rows (default 20, or from ``lag_s``).
    lag_s : float, optional
        The longest lag 2 i Δt (s) of the Toeplitz matrix, instead of ``block_rows``.
    omega_min, omega_max : float
        Band of the modes sought, rad/s (``omega_max`` default: ``max_rate``, or without it
        0.8 × the decimated Nyquist, where noise-fitting poles of near-zero damping can outrank
        a heavily damped mode).
    max_rate : float, optional
        Highest frequency of interest (rad/s): the decimation keeps >= 10 samples per its
        period (default: no decimation below 250 Hz), and the band ends there.
    n_blocks : int
        Jackknife blocks (>= 4; 0 for no uncertainty).
    difference : int
        First differences taken after decimation (0-2; 1 removes the quasi-static response to
        slow gusts); the covariances then start at lag 1 + ``difference``.
    confidence : float
        Level of the intervals.

    Returns
    -------
    AmbientResult
        ``modes`` (:class:`~aeroelastic_ros.model.identification.Mode`, lowest frequency first;
        ``amplitude`` holds the covariance share, ``phase`` nan) with ``zeta_se``, ``omega_se``
        and intervals; ``n_jack`` the leave-one-out replicates that matched every mode.

    Raises
    ------
    ValueError
        Unusable record or settings, or fewer than ``n_modes`` modes in the band.
    """
    from scipy import stats

    t, y, step = _check_record(t, y)
    if not 0.0 < confidence < 1.0:
        raise ValueError("ssi_cov: confidence must lie in (0, 1)")
    if n_blocks != 0 and n_blocks < 4:
        raise ValueError(f"ssi_cov: n_blocks = {n_blocks} is invalid: allowed 0 or >= 4")
    if max_rate is not None:
        q = max(1, int(2.0 * math.pi / (10.0 * max_rate * step)))
    else:
        q = max(1, int(1.0 / (250.0 * step)))
    n = (t.size // q) * q
    yd = y[:n].reshape(-1, q, y.shape[1]).mean(axis=1)
    dt = step * q
    yd = yd - yd.mean(axis=0)
    if not 0 <= difference <= 2:
        raise ValueError(f"ssi_cov: difference = {difference!r} is invalid: allowed 0, 1, 2")
    if difference:
        yd = np.diff(yd, n=difference, axis=0)
    rms = np.sqrt(np.mean(yd * yd, axis=0))
    if not np.all(rms > 0):
        raise ValueError("ssi_cov: a channel is constant")
    yd = yd / rms
    N, m = yd.shape
    if block_rows is None:
        block_rows = 20 if lag_s is None else int(round(lag_s / (2.0 * dt)))
        block_rows = max(block_rows, order // m + 1)
    i = int(block_rows)
    if not (order >= 2 and order <= m * i - m):
        raise ValueError(f"ssi_cov: order {order} is invalid: allowed [2, {m * i - m}] (m i − m)")
    if omega_max is None:
        omega_max = max_rate if max_rate is not None else 0.8 * math.pi / dt
    B = n_blocks if n_blocks else 1
    if N // B < 4 * 2 * i:
        raise ValueError(
            f"ssi_cov: {N} samples in {B} blocks are too few for lags up to {2 * i}: "
            "use a longer record or fewer blocks"
        )
    S, cnt = block_covariances(yd, difference + 2 * i, B)
    R = S.sum(axis=0) / cnt.sum(axis=0)[:, None, None]
    U, sv, Vt = _svd(R, i, difference)
    mu, share = _poles(U, sv, Vt, m, order)
    s_lower = [
        np.log(_poles(U, sv, Vt, m, k)[0].astype(complex)) / dt
        for k in range(max(2 * n_modes, 2), order, 2)
    ]
    s_lower = [x[x.imag > 0] for x in s_lower]
    s_full = _modes_of(mu, share, dt, omega_min, omega_max, n_modes, s_lower)
    notes: list[str] = []
    if len(s_full) < n_modes:
        raise ValueError(
            f"ssi_cov: {len(s_full)} oscillatory mode(s) in ({omega_min:g}, {omega_max:g}) rad/s,"
            f" {n_modes} needed"
        )
    jack = []
    if n_blocks:
        tot, ctot = S.sum(axis=0), cnt.sum(axis=0)
        for b in range(B):
            Rb = (tot - S[b]) / (ctot - cnt[b])[:, None, None]
            try:
                mb, _, _ = ssi_poles(Rb, i, order, difference)
            except (np.linalg.LinAlgError, ValueError):
                continue
            sb = np.log(mb.astype(complex)) / dt
            sb = sb[sb.imag > 0]
            if sb.size < n_modes:
                continue
            pick = [sb[int(np.argmin(np.abs(sb - s0) / abs(s0)))] for s0 in s_full]
            if len({complex(p) for p in pick}) < len(pick):
                continue
            if any(abs(p - s0) > 0.25 * abs(s0) for p, s0 in zip(pick, s_full, strict=True)):
                continue
            jack.append(pick)
    tq = float(stats.t.ppf(0.5 * (1.0 + confidence), max(len(jack) - 1, 1)))
    modes = []
    J = np.array(jack) if len(jack) >= max(4, B // 2) else None
    if n_blocks and J is None:
        notes.append(f"jackknife: only {len(jack)} of {B} replicates matched every mode")
    for j, sj in enumerate(s_full):
        wn = abs(sj)
        z = float(-sj.real / wn)
        w = float(sj.imag)
        zse = wse = math.nan
        if J is not None:
            nb = J.shape[0]
            zj = -J[:, j].real / np.abs(J[:, j])
            wj = J[:, j].imag
            zse = float(math.sqrt((nb - 1) / nb * np.sum((zj - zj.mean()) ** 2)))
            wse = float(math.sqrt((nb - 1) / nb * np.sum((wj - wj.mean()) ** 2)))
        k = int(np.argmin(np.abs(np.log(mu.astype(complex)) / dt - sj)))
        modes.append(
            Mode(
                omega_rad_s=w,
                omega_n_rad_s=float(wn),
                zeta=z,
                amplitude=float(share[k]),
                phase=math.nan,
                zeta_se=zse,
                omega_se=wse,
                zeta_ci=(z - tq * zse, z + tq * zse),
                omega_ci=(w - tq * wse, w + tq * wse),
            )
        )
    return AmbientResult(
        modes=modes,
        order=order,
        block_rows=i,
        dt=dt,
        decimation=q,
        n_blocks=n_blocks,
        n_jack=0 if J is None else int(J.shape[0]),
        singular_values=sv,
        notes=notes,
    )


# ---------------------------------------------------------------------------- the sweep
UNRELIABLE = "extrapolation unreliable"
UNRELIABLE_SHARE = 0.15  # an interval wider than this share of V_F is no prediction


def speed_point(V: float, result: AmbientResult, duration_s: float, n_samples: int = 0):
    """The two lowest-frequency modes of an ambient identification as a sweep
    :class:`~aeroelastic_ros.model.sweep.SpeedPoint` (for ``SweepPredictor.add_point``)."""
    from .sweep import ModeEstimate, SpeedPoint

    if len(result.modes) < 2:
        raise ValueError(f"speed_point: {len(result.modes)} mode(s) identified, 2 needed")
    ms = sorted(result.modes, key=lambda m: m.omega_rad_s)[:2]
    est = tuple(
        ModeEstimate(
            zeta=m.zeta,
            zeta_se=m.zeta_se,
            omega=m.omega_rad_s,
            omega_se=m.omega_se,
            omega_n=m.omega_n_rad_s,
            channels=("ambient",),
        )
        for m in ms
    )
    return SpeedPoint(V=float(V), modes=est, n_samples=int(n_samples), duration_s=float(duration_s))


def judge(prediction, max_share: float = UNRELIABLE_SHARE) -> str:
    """ "ok" if the prediction's interval is finite and no wider than ``max_share`` of its V_F,
    else :data:`UNRELIABLE` (the extrapolation is not supported by the data)."""
    V, lo, hi = prediction.V_F, prediction.lower, prediction.upper
    if not (math.isfinite(V) and math.isfinite(lo) and math.isfinite(hi)) or V <= 0:
        return UNRELIABLE
    return "ok" if (hi - lo) <= max_share * V else UNRELIABLE


def zw_propagated(sweep, confidence: float = 0.95):
    """The ZW flutter speed of a :class:`~aeroelastic_ros.model.sweep.SweepPredictor`'s points
    with the interval of the identification errors alone: the percentile interval of its draws
    (every ζ, ω perturbed by its standard error, ZW refitted; a draw without a zero is "flutter
    beyond", +inf). Unlike ``SweepPredictor.predict`` it leaves out the residual bootstrap of
    the fit (whose 1-2 residual degrees of freedom show the same identification scatter again).
    None before three points."""
    from .flutter_margin import Prediction, zw_prediction

    if len(sweep.points) < 3:
        return None
    tab = sweep.table()
    p = zw_prediction(
        tab["V"], tab["beta_1"], tab["omega_1"], tab["beta_2"], tab["omega_2"],
        V_max_factor=sweep.V_max_factor, n_boot=0,
    )  # fmt: skip
    draws, _ = sweep._draws(tab, sweep.flutter_mode())
    d = draws[~np.isnan(draws)]
    if d.size < max(10, draws.size // 2):
        return Prediction(p.V_F, math.nan, math.nan, "zw", p.n_points)
    a = 0.5 * (1.0 - confidence)
    lo, hi = np.quantile(d, [a, 1.0 - a], method="inverted_cdf")
    return Prediction(p.V_F, float(lo), float(hi), "zw", p.n_points)
