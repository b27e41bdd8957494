"""The check of generated turbulence against its spectrum (docs/turbulence.md "Verification").

Two routes, both against the analytic one-sided spectrum |H(iω)|² of the shaping filter:

* **exact** (no statistics): the spectrum of the discrete sequence the generator produces,
  |H_d(e^{iω dt})|² (π/dt) dt/π = |C (e^{iω dt} I − Φ)⁻¹ Γ|², and its stationary variance
  σ_w² C P Cᵀ (P = Φ P Φᵀ + (π/dt) Γ Γᵀ), which check the discretisation and the π/dt scaling;
* **statistical**: the Welch PSD of seeded records, pooled, in bands over 0.05–100 rad/s, and
  the pooled σ. A band's standard error is set by the record, not by the generator: a band of
  width B (rad/s) in a total record T holds at most ν = B T/π degrees of freedom, a relative
  standard error √(2/ν) = √(2π/(B T)); Welch's Hann segments with 50 % overlap reach
  κ √(2π/(B T)), κ² ≈ 1.25 (the spread of the generator's own white noise in the bands,
  scripts/turbulence-check: median κ² 1.18 over 5 records of 600 s, 1.27 over 40). Bands are
  therefore widened at the low end (merged from ten a decade) until that is at most
  ``band_se`` (3.3 % by default: ±10 % is 3 standard errors). The σ estimate of one record of
  length T has the relative standard error √(2π ∫Φ² dω / T) / (2σ²) (a Gaussian process),
  stated beside the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .turbulence import GustGenerator, Turbulence

__all__ = ["BandRow", "Report", "bands", "check_records", "exact_errors", "sigma_se"]

W_LO, W_HI = 0.05, 100.0  # rad/s, the band of the check
KAPPA2 = 1.25  # variance factor of Welch (Hann, 50 % overlap) over the ideal B T/π dof


@dataclass
class BandRow:
    lo: float  # rad/s
    hi: float
    measured_over_filter: float  # Welch over |H|², band-integrated
    se: float  # its relative standard error from the spread of the records
    filter_over_exact: float  # |H|² over the exact spectrum (1 for Dryden), band-integrated


@dataclass
class Report:
    kind: str
    V: float
    dt: float
    seeds: tuple
    duration_s: float
    sigma_w: float
    sigma_pooled: float  # from all records together
    sigma_each: list  # per record
    sigma_filter: float  # √ of the filter's own variance (Campbell's is below σ_w)
    sigma_se_each: float  # relative standard error of one record's σ (theory)
    rows: list

    @property
    def worst_band(self) -> float:
        return max(abs(r.measured_over_filter - 1) for r in self.rows)

    def passed(self, band_tol: float = 0.10, sigma_tol: float = 0.03) -> bool:
        """Every band within ±band_tol of the filter's spectrum and the pooled σ within
        ±sigma_tol of the filter's σ."""
        return (
            self.worst_band <= band_tol
            and abs(self.sigma_pooled / self.sigma_filter - 1) <= sigma_tol
        )


def bands(total_s: float, band_se: float = 0.033, per_decade: int = 10) -> list[tuple]:
    """Edges (lo, hi) over [0.05, 100] rad/s: ``per_decade`` a decade, merged from the low end
    until each band's width B gives κ √(2π/(B T)) ≤ band_se."""
    n = math.ceil(per_decade * math.log10(W_HI / W_LO))
    edges = W_LO * (W_HI / W_LO) ** (np.arange(n + 1) / n)
    b_min = KAPPA2 * 2 * math.pi / (total_s * band_se**2)
    out, lo = [], edges[0]
    for hi in edges[1:]:
        if hi - lo >= b_min or hi >= W_HI * (1 - 1e-12):
            out.append((float(lo), float(hi)))
            lo = hi
    if len(out) > 1 and out[-1][1] - out[-1][0] < b_min:  # a short last band joins the one before
        out[-2:] = [(out[-2][0], out[-1][1])]
    return out


def sigma_se(turb: Turbulence, V: float, T: float) -> float:
    """Relative standard error of σ estimated from one record of length T (s): half that of
    σ², √(2π ∫Φ² dω / T)/σ² (Gaussian)."""
    from scipy.integrate import quad

    f = lambda w: float(turb.filter_spectrum(w, V)) ** 2  # noqa: E731
    corner = V / turb.scale_length_m
    I2 = sum(quad(f, a, b, limit=200)[0] for a, b in ((0, corner), (corner, 100 * corner)))
    I2 += quad(f, 100 * corner, np.inf, limit=200)[0]
    var2 = turb.filter_variance(V)
    return 0.5 * math.sqrt(2 * math.pi * I2 / T) / var2


def exact_errors(turb: Turbulence, V: float, dt: float, n: int = 400) -> tuple[float, float]:
    """(largest |Φ_d/|H|² − 1| over 0.05–100 rad/s, C P Cᵀ σ_w² / filter variance − 1): the
    discrete sequence's own spectrum and variance against the continuous filter's."""
    from scipy.linalg import solve_discrete_lyapunov

    g = GustGenerator(turb, dt, V)
    om = np.geomspace(W_LO, W_HI, n)
    z = np.exp(1j * om * dt)
    m = g.Phi.shape[0]
    Hd = np.array([g.C @ np.linalg.solve(zi * np.eye(m) - g.Phi, g.Gam[:, 0]) for zi in z])
    phi_d = turb.sigma_w_m_s**2 * np.abs(Hd) ** 2  # (π/dt) dt/π = 1
    spec = np.max(np.abs(phi_d / turb.filter_spectrum(om, V) - 1))
    P = solve_discrete_lyapunov(g.Phi, (math.pi / dt) * g.Gam @ g.Gam.T)
    var = turb.sigma_w_m_s**2 * float(g.C @ P @ g.C)
    return float(spec), var / turb.filter_variance(V) - 1


def check_records(turb: Turbulence, V: float, dt: float, seeds, duration_s: float,
                  band_se: float = 0.033, generator=None) -> Report:  # fmt: skip
    """Generate one record per seed and compare (see the module's docstring). ``generator``
    (seed -> a :class:`GustGenerator`-like object with ``samples(n)``) replaces the default
    one (a test shows a wrong variance failing)."""
    from scipy.signal import welch

    n = round(duration_s / dt)
    nper = min(n, round(2 * math.pi / (W_LO * dt)))  # the first bin at 0.05 rad/s
    psd, sig = [], []
    for s in seeds:
        t = Turbulence(turb.kind, turb.sigma_w_m_s, turb.scale_length_m, int(s))
        gen = generator(t) if generator else GustGenerator(t, dt, V)
        w = gen.samples(n)
        f, P = welch(w, fs=1 / dt, nperseg=nper, window="hann", detrend=False)
        psd.append(P / (2 * math.pi))  # one-sided per Hz -> per rad/s
        sig.append(float(np.sqrt(np.mean(w**2))))
    om, psd = 2 * math.pi * f, np.array(psd)
    filt, exact = turb.filter_spectrum(om, V), turb.spectrum(om, V)
    rows = []
    for lo, hi in bands(len(seeds) * duration_s, band_se):
        sel = (om >= lo) & (om < hi) if hi < W_HI else (om >= lo) & (om <= hi)
        if not sel.any():
            continue
        each = psd[:, sel].sum(axis=1) / filt[sel].sum()
        se = float(np.std(each, ddof=1) / math.sqrt(len(each))) if len(each) > 1 else math.nan
        rows.append(
            BandRow(lo, hi, float(each.mean()), se, float(filt[sel].sum() / exact[sel].sum()))
        )
    return Report(
        turb.kind, V, dt, tuple(seeds), duration_s, turb.sigma_w_m_s,
        float(np.sqrt(np.mean(np.square(sig)))), sig, math.sqrt(turb.filter_variance(V)),
        sigma_se(turb, V, duration_s), rows,
    )  # fmt: skip
