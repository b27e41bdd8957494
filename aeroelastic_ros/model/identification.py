"""Damping identification from free decays: matrix pencil (Hua & Sarkar 1990), log decrement.

:func:`matrix_pencil` fits ``x(t) = Σ R_i exp(s_i (t - t0))`` to one uniformly sampled free-decay
window (after a pulse, say) and returns one :class:`Mode` per oscillatory conjugate pair, with
frequency, damping ratio, amplitude and bootstrap uncertainties. Steps:

1. Block-average decimation to at most ``max_samples`` points (the boxcar's exact effect on each
   exponential is divided out of the amplitudes afterwards).
2. Hankel matrix ``Y`` (N - L rows, L + 1 columns, pencil parameter L = N/3 by default), SVD.
3. Model order M: explicit, or at the gap between the signal singular values and the noise
   bulk (the values above 3x the median of those beyond ``max_order``), and at least
   ``2 n_modes`` when the number of modes is given.
4. Poles ``z_i`` = eigenvalues of ``V1⁺ V2`` (V = leading M right singular vectors, V1 without its
   last row, V2 without its first); ``s_i = ln z_i / Δt``, ``ζ = -Re s / |s|``, ``ω_d = |Im s|``.
5. Residues by linear least squares on the Vandermonde matrix.

Uncertainty: residual bootstrap. The residuals of the fit are resampled with replacement onto the
fitted signal, the pencil is rerun with the same order and pencil parameter, and each bootstrap
pole is matched to the nearest original one; standard errors are the bootstrap standard
deviations and intervals the percentile intervals (``confidence``, default 95 %). This assumes
white residuals, which block averaging of white measurement noise preserves.

Guards (every window returns a result or an :class:`IdentificationRefused`, a ValueError with a
one-line reason, in bounded time): the window is scaled to unit peak before any arithmetic (a
decay of 1e300 or 1e-300 identifies as one of 1; a peak beyond :data:`MAX_PEAK` is refused); a
run of more than ``max_repeats`` identical consecutive samples (a state reset to rest, a held
sensor) is refused; every matrix handed to LAPACK is checked finite first and a LAPACK failure
is a refusal; a pole that would grow by more than :data:`MAX_GROWTH` over the window
(``|z|^(N-1)``, a fit of the window's edge, never a mode) or is not finite is dropped with a note
before it reaches the Vandermonde matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

_TWO_PI = 2.0 * math.pi
MAX_GROWTH = 1e8  # a pole growing by more than this over the window is spurious (dropped)
MIN_POLE = 1e-12  # |z| below this: decayed to nothing in one sample (dropped)
MAX_PEAK = 1e300  # a window beyond this peak is refused (its singular values would overflow)


class IdentificationRefused(ValueError):
    """A window the pencil does not identify; the message is the one-line reason."""


def _finite(name: str, a: np.ndarray) -> np.ndarray:
    """``a`` if every entry is finite, else IdentificationRefused (never hand LAPACK inf/NaN)."""
    if not np.isfinite(a).all():
        raise IdentificationRefused(f"matrix_pencil: {name} is not finite (window refused)")
    return a


def admissible_poles(z: np.ndarray, n: int) -> tuple[np.ndarray, list[str]]:
    """The poles that may enter ``z^k`` for k < n: finite, |z| >= MIN_POLE and growing by at most
    MAX_GROWTH over the n samples; and a note per dropped one."""
    z = np.asarray(z, dtype=complex)
    notes = []
    mag = np.abs(z)
    ok = np.isfinite(z) & (mag >= MIN_POLE)
    with np.errstate(divide="ignore", invalid="ignore"):
        growth = (max(n, 2) - 1) * np.log(np.where(ok, mag, 1.0))
    big = ok & (growth > math.log(MAX_GROWTH))
    for zi in z[big]:
        notes.append(f"spurious pole |z| = {abs(zi):.3g} (grows by more than {MAX_GROWTH:g} "
                     "over the window) dropped")  # fmt: skip
    if not np.isfinite(z).all():
        notes.append(f"{int(np.count_nonzero(~np.isfinite(z)))} non-finite pole(s) dropped")
    return z[ok & ~big], notes


@dataclass(frozen=True)
class Mode:
    """One identified oscillatory mode of a free decay."""

    omega_rad_s: float  # damped frequency |Im s|
    omega_n_rad_s: float  # natural frequency |s|
    zeta: float  # damping ratio -Re s / |s| (negative: growing)
    amplitude: float  # amplitude of the real oscillation at t0 (2 |R|)
    phase: float  # rad, x = amplitude e^{Re s (t - t0)} cos(ω_d (t - t0) + phase)
    zeta_se: float = math.nan
    omega_se: float = math.nan
    amplitude_se: float = math.nan
    zeta_ci: tuple[float, float] = (math.nan, math.nan)
    omega_ci: tuple[float, float] = (math.nan, math.nan)

    @property
    def sigma(self) -> float:
        """Real part of the pole, 1/s (negative: decaying)."""
        return -self.zeta * self.omega_n_rad_s


@dataclass
class PencilResult:
    """Matrix-pencil fit of one window."""

    modes: list[Mode]  # oscillatory modes, largest amplitude first
    real_poles: list[tuple[float, float]]  # (rate 1/s, amplitude) of non-oscillatory terms
    order: int  # number of complex exponentials fitted
    singular_values: np.ndarray  # of the Hankel matrix, descending
    t0: float  # s, time origin of amplitudes and phases
    dt: float  # s, sample interval after decimation
    shift: float  # s, first decimated sample's time after t0
    decimation: int
    pencil: int  # pencil parameter L
    residual_rms: float  # of the fit, on the decimated samples
    n_boot: int = 0  # bootstrap replicates that matched every mode (0: no uncertainty)
    notes: list[str] = field(default_factory=list)

    def dominant(self) -> Mode | None:
        """The least damped mode among those holding at least 5 % of the largest amplitude."""
        if not self.modes:
            return None
        big = max(m.amplitude for m in self.modes)
        return min((m for m in self.modes if m.amplitude >= 0.05 * big), key=lambda m: m.zeta)


# ---------------------------------------------------------------------------- pencil core
def hankel_svd(y: np.ndarray, pencil: int) -> tuple[np.ndarray, np.ndarray]:
    """Singular values and right singular vectors (as rows) of the (N-L) x (L+1) Hankel matrix."""
    n = y.size
    rows = n - pencil
    idx = np.arange(rows)[:, None] + np.arange(pencil + 1)[None, :]
    from scipy import linalg  # here: the flutter and map commands import this module, not scipy

    h = _finite("the Hankel matrix", y[idx])
    for driver in ("gesdd", "gesvd"):  # gesvd is slower but converges where gesdd may not
        try:
            _, sv, vh = linalg.svd(h, full_matrices=False, lapack_driver=driver)
            return sv, vh
        except (np.linalg.LinAlgError, ValueError):
            continue
    raise IdentificationRefused("matrix_pencil: the SVD of the Hankel matrix did not converge")


def select_order(sv: np.ndarray, max_order: int, ratio: float = 3.0) -> int:
    """Model order at the gap between the signal singular values and the noise bulk.

    The bulk level is the median of the singular values beyond ``max_order``; the order is the
    number of values above ``ratio`` times it (and above 1e-10 of the largest, for exact data).
    """
    k = min(max_order, sv.size - 1)
    if k < 1 or sv[0] <= 0.0:
        return 1
    tail = sv[k:]
    bulk = float(np.median(tail)) if tail.size else 0.0
    above = sv[:k] > max(ratio * bulk, 1e-10 * float(sv[0]))
    return max(int(np.count_nonzero(above)), 1)


def top_right_vectors(y: np.ndarray, pencil: int, order: int) -> np.ndarray:
    """Leading right singular vectors (as rows) from the Gram matrix: fast, for noisy data."""
    n = y.size
    idx = np.arange(n - pencil)[:, None] + np.arange(pencil + 1)[None, :]
    h = y[idx]
    g = _finite("the Gram matrix", h.T @ h)
    try:
        _, vec = np.linalg.eigh(g)
    except np.linalg.LinAlgError as e:
        raise IdentificationRefused(
            f"matrix_pencil: eigh of the Gram matrix failed ({e})"
        ) from None
    return vec[:, : -order - 1 : -1].T


def pencil_poles(vh: np.ndarray, order: int) -> np.ndarray:
    """Discrete poles z_i from the leading `order` right singular vectors."""
    v = _finite("the singular vectors", vh[:order].conj().T)  # (L+1) x M
    v1, v2 = v[:-1], v[1:]
    try:
        return np.linalg.eigvals(_finite("the pencil", np.linalg.pinv(v1) @ v2))
    except np.linalg.LinAlgError as e:
        raise IdentificationRefused(
            f"matrix_pencil: the pencil's eigenvalues failed ({e})"
        ) from None


def residues(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Least-squares R in y_k = Σ R_i z_i^k (the poles as :func:`admissible_poles` leaves them)."""
    vand = _finite("the Vandermonde matrix", vandermonde(z, y.size))
    try:
        r, *_ = np.linalg.lstsq(vand, _finite("the window", y).astype(complex), rcond=None)
    except np.linalg.LinAlgError as e:
        raise IdentificationRefused(f"matrix_pencil: residues not found ({e})") from None
    return r


def vandermonde(z: np.ndarray, n: int) -> np.ndarray:
    """``z_i^k`` for k = 0..n-1 (n x M); a pole outside :func:`admissible_poles` is refused."""
    z = np.asarray(z, dtype=complex)
    kept, why = admissible_poles(z, n)
    if kept.size != z.size:
        raise IdentificationRefused(f"matrix_pencil: {why[0] if why else 'pole refused'}")
    k = np.arange(n)[:, None]
    return np.exp(k * np.log(z)[None, :])


def _fit_window(y: np.ndarray, pencil: int, order: int):
    vh = top_right_vectors(y, pencil, order)
    z, _ = admissible_poles(pencil_poles(vh, order), y.size)
    r = residues(y, z)
    fitted = (vandermonde(z, y.size) @ r).real
    return z, r, fitted


def _boxcar(t: np.ndarray, x: np.ndarray, q: int):
    n = (x.size // q) * q
    return t[:n].reshape(-1, q).mean(axis=1), x[:n].reshape(-1, q).mean(axis=1)


def _uniform(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Check or restore uniform sampling (linear interpolation onto the mean step)."""
    notes = []
    d = np.diff(t)
    if d.size == 0 or not np.all(d > 0):
        raise IdentificationRefused(
            "identification: t must be strictly increasing with >= 2 samples"
        )
    step = (t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(d - step)) > 1e-3 * step:
        tu = t[0] + step * np.arange(t.size)
        x = np.interp(tu, t, x)
        t = tu
        notes.append("non-uniform sampling: interpolated onto a uniform grid")
    return t, x, notes


def _modes_from(z, r, dt, q, shift):
    """Continuous poles and amplitudes (boxcar undone, referred back by `shift` s)."""
    s = np.log(z.astype(complex)) / dt
    # block averaging of q raw samples multiplies e^{s t} (at block centre) by this factor
    h = dt / q
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = np.where(
            np.abs(s * h) > 1e-12, np.sinh(s * q * h / 2) / (q * np.sinh(s * h / 2)), 1.0
        )
    r = r / gain * np.exp(-s * shift)
    osc, real = [], []
    for si, ri in zip(s, r, strict=True):
        if si.imag > 1e-9 / dt:
            wn = abs(si)
            osc.append((si, 2.0 * abs(ri), float(np.angle(ri)), wn))
        elif abs(si.imag) <= 1e-9 / dt:
            real.append((float(si.real), float(ri.real)))
    osc.sort(key=lambda m: -m[1])
    modes = [
        Mode(
            omega_rad_s=float(si.imag),
            omega_n_rad_s=float(wn),
            zeta=float(-si.real / wn),
            amplitude=float(a),
            phase=ph,
        )
        for si, a, ph, wn in osc
    ]
    return modes, real


def matrix_pencil(
    t,
    x,
    order: int | None = None,
    *,
    n_modes: int | None = None,
    pencil_fraction: float = 1.0 / 3.0,
    max_order: int = 12,
    max_samples: int = 240,
    max_omega: float | None = None,
    n_boot: int = 200,
    confidence: float = 0.95,
    seed: int | None = None,
    max_repeats: int | None = 2,
) -> PencilResult:
    """Identify the modes of one free-decay window ``(t, x)``; see the module docstring.

    Parameters
    ----------
    t, x : array_like
        Sample times (s) and values of one free decay, finite and of equal length; a few
        missing samples are filled (see ``notes``), then the window is boxcar-decimated to at
        most ``max_samples``.
    order : int, optional
        Complex exponentials to fit (a real damped sinusoid counts 2, an offset 1); None
        selects it at the singular-value gap.
    n_modes : int, optional
        Raise the order to at least 2 ``n_modes`` and keep only the ``n_modes`` largest modes.
    pencil_fraction : float
        The pencil parameter L as a fraction of the decimated samples, in (0, 1).
    max_order : int
        The highest order the gap selection may choose.
    max_samples : int
        Samples after decimation, at most.
    max_omega : float, optional
        Highest frequency of interest (rad/s): decimation keeps >= 8 samples per its period.
    n_boot : int
        Residual-bootstrap replicates for the standard errors and intervals (0: none).
    confidence : float
        Level of the bootstrap intervals, in (0, 1).
    seed : int, optional
        Seed of the bootstrap's random generator.
    max_repeats : int or None
        The longest run of identical consecutive samples accepted (default 2); a longer one (a
        state reset to rest or a held sensor inside the window, never a free decay) is refused.
        None: no such check.

    Returns
    -------
    PencilResult
        ``modes`` (largest amplitude first), each a :class:`Mode` with ``omega_rad_s``
        (damped), ``omega_n_rad_s``, ``zeta``, ``amplitude`` and ``phase`` at ``t0`` and, with
        the bootstrap, their standard errors and intervals; ``real_poles``, the ``order`` and
        the fit's ``residual_rms``; :meth:`PencilResult.dominant` is the least damped
        significant mode.

    Raises
    ------
    IdentificationRefused
        (a ValueError) with a one-line reason, if t and x differ in length or are not finite, a
        setting is out of range, fewer than 8 samples remain after decimation, the window is all
        zero or holds more than ``max_repeats`` identical samples in a row, or LAPACK fails.

    Examples
    --------
    A decay of 1 Hz with ζ = 0.02, 5 s at 100 Hz:

    >>> t = np.arange(0.0, 5.0, 0.01)
    >>> x = np.exp(-0.02 * 2 * np.pi * t) * np.cos(2 * np.pi * t)
    >>> r = matrix_pencil(t, x, n_boot=0)
    >>> m = r.dominant()
    >>> r.order, round(m.omega_rad_s, 4), round(m.zeta, 4), round(m.amplitude, 4)
    (2, 6.2832, 0.02, 1.0)
    """
    t = np.asarray(t, dtype=float).ravel()
    x = np.asarray(x, dtype=float).ravel()
    if t.shape != x.shape:
        raise IdentificationRefused("matrix_pencil: t and x must have the same length")
    if not (np.isfinite(t).all() and np.isfinite(x).all()):
        raise IdentificationRefused("matrix_pencil: t and x must be finite")
    if not 0.0 < pencil_fraction < 1.0:
        raise IdentificationRefused("matrix_pencil: pencil_fraction must lie in (0, 1)")
    if not 0.0 < confidence < 1.0:
        raise IdentificationRefused("matrix_pencil: confidence must lie in (0, 1)")
    if max_repeats is not None:
        run, at = longest_repeat(x)
        if run > max_repeats:
            raise IdentificationRefused(
                f"matrix_pencil: {run} identical samples in a row from t = {t[at]:.6g} s "
                f"(more than {max_repeats}): a reset to rest or a held signal, not a free decay"
            )
    scale = float(np.max(np.abs(x))) if x.size else 0.0
    if scale == 0.0:
        raise IdentificationRefused("matrix_pencil: every sample is zero: nothing to identify")
    if scale > MAX_PEAK:
        raise IdentificationRefused(
            f"matrix_pencil: peak |x| = {scale:.3g} is beyond {MAX_PEAK:g}: its fit would "
            "overflow the float range"
        )
    x = x / scale  # unit peak: no overflow in the boxcar, the Gram matrix or the residues
    t, x, notes = _uniform(t, x)
    dt_raw = (t[-1] - t[0]) / (t.size - 1)
    q = max(1, -(-x.size // max_samples))
    if max_omega is not None:
        q = max(1, min(q, int(_TWO_PI / (8.0 * max_omega * dt_raw))))
    td, y = _boxcar(t, x, q)
    n = y.size
    if n < 8:
        raise IdentificationRefused(
            f"matrix_pencil: need at least 8 samples after decimation, got {n}"
        )
    dt = dt_raw * q
    pencil = int(min(max(round(pencil_fraction * n), 2), n - 2))
    sv, vh = hankel_svd(y, pencil)
    max_rank = min(n - pencil, pencil + 1) - 1
    if order is None:
        order = select_order(sv, min(max_order, max_rank))
        if n_modes:
            order = min(max(order, 2 * n_modes), max_rank)
    if not 1 <= order <= max_rank:
        raise IdentificationRefused(
            f"matrix_pencil: order must lie in [1, {max_rank}], got {order}"
        )
    z, dropped = admissible_poles(pencil_poles(vh, order), n)
    notes += dropped
    r = residues(y, z)
    fitted = (vandermonde(z, n) @ r).real
    res = y - fitted
    t0 = float(t[0])
    shift = float(td[0] - t0)  # the first block's centre lies this far after t[0]
    modes, real = _modes_from(z, r, dt, q, shift)
    if n_modes is not None:
        modes = modes[:n_modes]
    out = PencilResult(
        modes=modes,
        real_poles=real,
        order=order,
        singular_values=sv,
        t0=t0,
        dt=dt,
        shift=shift,
        decimation=q,
        pencil=pencil,
        residual_rms=float(np.sqrt(np.mean(res * res))),
        notes=notes,
    )
    if n_boot > 0 and modes:
        _bootstrap(out, y, fitted, res - res.mean(), n_boot, confidence, seed)
    return _rescaled(out, scale)


def longest_repeat(x: np.ndarray) -> tuple[int, int]:
    """(length, start index) of the longest run of identical consecutive samples of ``x``."""
    if x.size == 0:
        return 0, 0
    change = np.flatnonzero(np.diff(x) != 0.0) + 1
    starts = np.r_[0, change]
    lengths = np.diff(np.r_[starts, x.size])
    i = int(np.argmax(lengths))
    return int(lengths[i]), int(starts[i])


def _rescaled(out: PencilResult, scale: float) -> PencilResult:
    """The result of a window fitted at unit peak, in the window's own scale; a mode or real
    pole whose values are not finite there (an amplitude beyond the float range, a boxcar gain
    of zero) is dropped with a note."""
    modes = []
    for m in out.modes:
        m = replace(m, amplitude=m.amplitude * scale, amplitude_se=m.amplitude_se * scale)
        if all(math.isfinite(v) for v in (m.zeta, m.omega_rad_s, m.omega_n_rad_s, m.amplitude)):
            modes.append(m)
        else:
            out.notes.append(f"mode at {m.omega_rad_s:.6g} rad/s dropped: not finite")
    out.modes = modes
    real = [(rate, a * scale) for rate, a in out.real_poles]
    out.real_poles = [(r, a) for r, a in real if math.isfinite(r) and math.isfinite(a)]
    if len(out.real_poles) < len(real):
        out.notes.append(f"{len(real) - len(out.real_poles)} real pole(s) dropped: not finite")
    out.singular_values = out.singular_values * scale
    out.residual_rms *= scale
    return out


def _bootstrap(out: PencilResult, y, fitted, res, n_boot, confidence, seed) -> None:
    rng = np.random.default_rng(seed)
    ref = np.array([complex(-m.zeta * m.omega_n_rad_s, m.omega_rad_s) for m in out.modes])
    samples = []
    for _ in range(n_boot):
        yb = fitted + rng.choice(res, size=res.size, replace=True)
        try:
            zb, rb, _ = _fit_window(yb, out.pencil, out.order)
        except (np.linalg.LinAlgError, ValueError):
            continue
        mb, _ = _modes_from(zb, rb, out.dt, out.decimation, out.shift)
        if len(mb) < len(ref):
            continue
        sb = np.array([complex(-m.zeta * m.omega_n_rad_s, m.omega_rad_s) for m in mb])
        pick = []
        for s0 in ref:  # nearest bootstrap pole, relative to the mode's own size
            j = int(np.argmin(np.abs(sb - s0) / abs(s0)))
            pick.append(mb[j])
        if len({id(p) for p in pick}) < len(pick):
            continue
        samples.append([(p.zeta, p.omega_rad_s, p.amplitude) for p in pick])
    if len(samples) < max(10, n_boot // 4):
        out.notes.append(f"bootstrap: only {len(samples)} of {n_boot} replicates matched")
        return
    arr = np.asarray(samples)  # (B, modes, 3)
    lo, hi = 50.0 * (1.0 - confidence), 50.0 * (1.0 + confidence)
    new = []
    for i, m in enumerate(out.modes):
        z_b, w_b, a_b = arr[:, i, 0], arr[:, i, 1], arr[:, i, 2]
        new.append(
            Mode(
                omega_rad_s=m.omega_rad_s,
                omega_n_rad_s=m.omega_n_rad_s,
                zeta=m.zeta,
                amplitude=m.amplitude,
                phase=m.phase,
                zeta_se=float(np.std(z_b, ddof=1)),
                omega_se=float(np.std(w_b, ddof=1)),
                amplitude_se=float(np.std(a_b, ddof=1)),
                zeta_ci=_percentile_ci(m.zeta, z_b, lo, hi),
                omega_ci=_percentile_ci(m.omega_rad_s, w_b, lo, hi),
            )
        )
    out.modes = new
    out.n_boot = len(samples)


def _percentile_ci(est: float, boot: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Basic percentile interval, re-centred on the estimate (removes the bootstrap's bias)."""
    b_lo, b_hi = np.percentile(boot, [lo, hi])
    centre = float(np.median(boot))
    return (float(est - (centre - b_lo)), float(est + (b_hi - centre)))


# ---------------------------------------------------------------------------- log decrement
def log_decrement(
    t, x, band: tuple[float, float] | None = None, *, confidence: float = 0.95, trim: float = 1.5
) -> Mode:
    """Single-mode damping from the decay of |peaks| (both signs) of ``x``.

    ``band = (ω_lo, ω_hi)`` rad/s first isolates one mode with a zero-phase 4th-order Butterworth
    band-pass; ``trim`` periods of ω_lo are then dropped at both ends (filter edge transients).
    Standard errors come from the regression of ln |peak| on peak time.
    """
    from scipy import signal, stats  # only here: importing scipy.signal costs 1.5 s

    t = np.asarray(t, dtype=float).ravel()
    x = np.asarray(x, dtype=float).ravel()
    if t.shape != x.shape or t.size < 8:
        raise ValueError("log_decrement: t and x must have the same length (>= 8)")
    if not (np.isfinite(t).all() and np.isfinite(x).all()):
        raise ValueError("log_decrement: t and x must be finite")
    t, x, _ = _uniform(t, x)
    t0 = float(t[0])
    dt = (t[-1] - t[0]) / (t.size - 1)
    if band is not None:
        lo, hi = band
        nyq = math.pi / dt
        if not 0.0 < lo < hi < nyq:
            raise ValueError(f"log_decrement: band must satisfy 0 < lo < hi < {nyq:.4g} rad/s")
        sos = signal.butter(4, [lo / nyq, hi / nyq], btype="bandpass", output="sos")
        x = signal.sosfiltfilt(sos, x)
        cut = int(trim * _TWO_PI / lo / dt)
        if 2 * cut >= x.size - 8:
            raise ValueError("log_decrement: window too short for the band's edge trim")
        t, x = t[cut:-cut], x[cut:-cut]
    else:
        x = x - np.polyval(np.polyfit(t - t[0], x, 1), t - t[0])
    peaks = []
    for sgn in (1.0, -1.0):
        idx, _ = signal.find_peaks(sgn * x, prominence=0.05 * float(np.max(np.abs(x))))
        for i in idx:
            if 0 < i < x.size - 1:
                ym, y0, yp = sgn * x[i - 1], sgn * x[i], sgn * x[i + 1]
                c = ym - 2 * y0 + yp
                off = 0.5 * (ym - yp) / c if c != 0 else 0.0
                peaks.append((t[i] + off * dt, y0 - 0.25 * (ym - yp) * off))
    peaks.sort()
    peaks = [(tp, a) for tp, a in peaks if a > 0]
    if len(peaks) < 4:
        raise ValueError("log_decrement: fewer than 4 peaks found")
    tp = np.array([p[0] for p in peaks])
    amp = np.array([p[1] for p in peaks])
    half = float(np.median(np.diff(tp)))
    wd = math.pi / half
    res = stats.linregress(tp - tp[0], np.log(amp))
    sigma, sigma_se = float(res.slope), float(res.stderr)
    delta = -sigma * 2 * half
    zeta = delta / math.sqrt(_TWO_PI**2 + delta * delta)
    dz = 2 * half * _TWO_PI**2 / (_TWO_PI**2 + delta * delta) ** 1.5
    tq = float(stats.t.ppf(0.5 * (1 + confidence), tp.size - 2))
    zse = sigma_se * dz
    wn = wd / math.sqrt(max(1.0 - zeta * zeta, 1e-12))
    return Mode(
        omega_rad_s=wd,
        omega_n_rad_s=wn,
        zeta=zeta,
        amplitude=float(math.exp(res.intercept - sigma * (tp[0] - t0))),
        phase=math.nan,
        zeta_se=zse,
        omega_se=float(np.std(np.diff(tp), ddof=1) / math.sqrt(tp.size - 1)) * wd / half,
        zeta_ci=(zeta - tq * zse, zeta + tq * zse),
    )


__all__ = [
    "MAX_GROWTH",
    "IdentificationRefused",
    "Mode",
    "PencilResult",
    "admissible_poles",
    "hankel_svd",
    "longest_repeat",
    "log_decrement",
    "matrix_pencil",
    "pencil_poles",
    "residues",
    "select_order",
    "top_right_vectors",
    "vandermonde",
]
