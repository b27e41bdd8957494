"""The response agrees with the eigenvalues, and shows the paper's trends (Figs. 5-9, 12).

Baseline: the paper's Sec. IV.A section (config/paper_section.yaml: V = 1, μ = 10, ω̄ = 0.5,
r_α = 0.5, x_α = 0.125, a = −0.2, Λ = 15°, AR = 6 assumed), ℘_m = w₀ = 1, τ_p = 15. Where the
model disagrees with a stated trend the test is a strict xfail, with the reason (docs/model.md).
"""

import numpy as np
import pytest

from aeroelastic_ros.model import Blast, Gust1Cos, build, simulate
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter import flutter

T_END, H = 300.0, 0.05


@pytest.fixture(scope="module")
def wing(config_dir):
    return load_wing(f"{config_dir}/paper_section.yaml")


def peaks(tau, x):
    """Local maxima of x, refined by a parabola through the three samples: (τ_k, x_k)."""
    i = np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]))[0] + 1
    y0, y1, y2 = x[i - 1], x[i], x[i + 1]
    d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return tau[i] + d * (tau[1] - tau[0]), y1 - 0.25 * (y0 - y2) * d


def run(wing, load, T=T_END, h=H, tau_w=1.0):
    return simulate(build(wing, tau_w), load, T, h)


# --- the response agrees with the eigenvalues ---------------------------------------------------


@pytest.fixture(scope="module")
def V_F(wing):
    return flutter(wing).V_F


@pytest.mark.parametrize("factor", [0.97, 1.0, 1.03])
def test_growth_rate_matches_eigenvalue(wing, V_F, factor):
    """Blast at 0.97, 1.00, 1.03 V_F: late/early envelope < 1, = 1, > 1, and the growth rate
    fitted to the peaks of ξ and α equals max Re λ(A) within 1 %."""
    m = build(wing.at_speed(factor * V_F))
    re = np.linalg.eigvals(m.A).real.max()
    hist = simulate(m, Blast(1.0, 15.0, 1.0), 600.0, 0.1)
    for name in ("xi", "alpha"):
        tp, pv = peaks(hist.tau, hist[name])
        early = pv[(tp > 50) & (tp < 120)].max()
        late = pv[tp > 500].max()
        late_fit = tp > 200  # the other roots (Re λ ≤ −0.04) have died out
        slope = np.polyfit(tp[late_fit], np.log(pv[late_fit]), 1)[0]
        if factor < 1:
            assert late / early < 0.05 and re < 0
        elif factor > 1:
            assert late / early > 20 and re > 0
        else:  # the centre of Sec. IV.B: a constant-amplitude orbit
            assert abs(re) < 1e-9 and abs(late / early - 1) < 0.01
            assert abs(slope) < 1e-5
            continue
        assert slope == pytest.approx(re, rel=0.01), (name, slope, re)


# --- the paper's trends --------------------------------------------------------------------------

SWEEPS = [0.0, 15.0, 30.0, 45.0]


@pytest.mark.parametrize("r", [1.0, 2.0], ids=["blast_fig6", "sonic_boom_fig9"])
def test_more_sweep_lowers_plunge_and_load_factor(wing, r):
    """Figs. 6, 9: more sweep, lower peak |ξ| and peak N; Fig. 12: the motion damps out sooner
    (smaller free-response amplitude for τ > 100)."""
    hs = [run(wing.replace(sweep_deg=L), Blast(1.0, 15.0, r)) for L in SWEEPS]
    xi = [np.abs(h["xi"]).max() for h in hs]
    N = [h["N"].max() for h in hs]
    late = [np.abs(h["xi"][h.tau > 100]).max() for h in hs]
    assert np.all(np.diff(xi) < 0), xi
    assert np.all(np.diff(N) < 0), N
    assert np.all(np.diff(late) < 0), late


def test_load_factor_peaks_at_the_blast_arrival(wing):
    """Sec. IV.A.2: N has its maximum at τ = 0, when the blast arrives; the N-wave's end at
    τ = r τ_p = 30 makes N jump (Fig. 9b), the triangular blast's end at 15 does not (Fig. 6b)."""
    for r in (1.0, 2.0):
        h = run(wing, Blast(1.0, 15.0, r))
        assert np.argmax(h["N"]) == 0
        k = int(round(r * 15.0 / H))
        jump = abs(h["N"][k] - h["N"][k - 1])
        typical = np.abs(np.diff(h["N"][k - 20 : k - 1])).max()
        assert (jump > 50 * typical) if r == 2.0 else (jump < 2 * typical)


def test_larger_speed_raises_the_amplitude(wing):
    """Fig. 7 (Λ = 15°): the amplitude grows with V (below V_F)."""
    hs = [run(wing.replace(speed=V), Blast(1.0, 15.0, 1.0)) for V in (0.5, 1.0, 1.5)]
    for name in ("xi", "alpha"):
        amp = [np.abs(h[name]).max() for h in hs]
        assert np.all(np.diff(amp) > 0), (name, amp)


MUS = [5.0, 10.0, 20.0, 50.0]


def test_larger_mass_ratio_raises_plunge_and_free_motion(wing):
    """Fig. 8: larger μ, larger plunge amplitude, and the free motion (τ > τ_p) damps out later:
    larger ξ and α after the pulse."""
    hs = [run(wing.replace(mass_ratio=mu), Blast(1.0, 15.0, 1.0)) for mu in MUS]
    xi = [np.abs(h["xi"]).max() for h in hs]
    assert np.all(np.diff(xi) > 0), xi
    for name in ("xi", "alpha"):
        free = [np.abs(h[name][h.tau > 15.0]).max() for h in hs]
        assert np.all(np.diff(free) > 0), (name, free)


@pytest.mark.xfail(
    strict=True,
    reason="paper (Fig. 8): larger μ raises the pitching amplitude too; in the model the peak "
    "|α| (reached at τ ≈ 6, during the pulse) falls slightly with μ (1.45, 1.37, 1.32, 1.29 for "
    "μ = 5, 10, 20, 50); only the free-motion pitch amplitude rises",
)
def test_larger_mass_ratio_raises_peak_pitch(wing):
    hs = [run(wing.replace(mass_ratio=mu), Blast(1.0, 15.0, 1.0)) for mu in MUS]
    amp = [np.abs(h["alpha"]).max() for h in hs]
    assert np.all(np.diff(amp) > 0), amp


@pytest.mark.parametrize("tau_w", [1.0, 0.75, 0.5, 0.25])
def test_gust_swept_back_plunge_below_swept_forward(wing, tau_w):
    """Fig. 5 (1-cosine gust, Λ = ±15°, traveling τ_w): swept-back plunge below swept-forward."""
    fwd, back = (
        run(wing.replace(sweep_deg=L), Gust1Cos(1.0, 15.0, tau_w=tau_w), 100.0) for L in (-15, 15)
    )
    assert np.abs(back["xi"]).max() < np.abs(fwd["xi"]).max()


def test_gust_speed_shifts_the_peak_earlier_and_changes_it_slightly(wing):
    """Fig. 5: as the gust gets faster (τ_w smaller) the maximum comes earlier and changes only
    slightly (within 10 % of the Küssner case)."""
    t_max, amp = [], []
    for tw in (1.0, 0.75, 0.5, 0.25):
        h = run(wing, Gust1Cos(1.0, 15.0, tau_w=tw), 60.0)
        x = np.abs(h["xi"])
        t_max.append(h.tau[np.argmax(x)])
        amp.append(x.max())
    assert np.all(np.diff(t_max) < 0), t_max
    assert max(amp) / min(amp) < 1.1, amp
