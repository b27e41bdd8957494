"""Cubic pitch stiffness (β_α = 10, paper section): a supercritical Hopf bifurcation at V_F.

Above V_F the blast response settles on a limit cycle whose pitch amplitude converges with the
step (as h²), grows like sqrt(V − V_F) and is about 0.446 sqrt(ΔV/V_F) rad (a regression pin:
the model's own number, docs/flutter_from_response.md); below V_F the motion
decays at the linear rate (no cycle); the phase-space monitor calls the cycle a centre, and the
same speed without the cubic term growth.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.signal import find_peaks  # noqa: E402

from aeroelastic_ros.model.config import load_wing  # noqa: E402
from aeroelastic_ros.model.flutter import flutter  # noqa: E402
from aeroelastic_ros.model.loads import Blast  # noqa: E402
from aeroelastic_ros.model.phase_space import LIMIT_CYCLE, UNSTABLE, PhaseSpaceMonitor  # noqa: E402
from aeroelastic_ros.model.statespace import build  # noqa: E402
from aeroelastic_ros.model.stepping import simulate  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER = os.path.join(ROOT, "config", "paper_section.yaml")
BLAST = Blast(amplitude=0.05, tau_p=5.0)


@pytest.fixture(scope="module")
def wing():
    w = load_wing(PAPER, {"cubic_pitch": 10.0})
    assert w.nonlinear
    return w, flutter(w).V_F  # the linearisation about rest flutters where the linear wing does


def run(wing, V, tau_end=1500.0, h=0.2):
    return simulate(build(wing.at_speed(V)), BLAST, tau_end, h)


def peaks(hist, name="alpha"):
    """Times (τ) and heights of the maxima, refined by a parabola through three samples."""
    x, tau = hist[name], hist.tau
    i, _ = find_peaks(x)
    i = i[(i > 0) & (i < x.size - 1)]
    ym, y0, yp = x[i - 1], x[i], x[i + 1]
    off = 0.5 * (ym - yp) / (ym - 2 * y0 + yp)
    return tau[i] + off * (tau[1] - tau[0]), y0 - 0.25 * (ym - yp) * off


def amplitude(hist, at: float | None = None, span: float = 50.0) -> float:
    tp, a = peaks(hist)
    end = tp[-1] if at is None else at
    return float(np.mean(a[(tp > end - span) & (tp <= end)]))


def test_limit_cycle_amplitude_converges_with_the_step(wing):
    w, V_F = wing
    A = [amplitude(run(w, 1.01 * V_F, tau_end=800.0, h=h), at=790.0) for h in (0.4, 0.2, 0.1)]
    d1, d2 = abs(A[0] - A[1]), abs(A[1] - A[2])
    assert d2 < d1 / 3  # second order in h (measured ratio 4.0)
    assert d2 / A[2] < 5e-4


EPS = np.array([0.005, 0.01, 0.02])


@pytest.fixture(scope="module")
def cycles(wing):
    """Pitch amplitudes at (1 + ε) V_F, each checked to have (nearly) settled."""
    w, V_F = wing
    A = []
    for e in EPS:
        hist = run(w, (1 + e) * V_F)
        a_end, a_before = amplitude(hist), amplitude(hist, at=1250.0)
        assert abs(a_end - a_before) < 5e-3 * a_end, (e, a_end, a_before)  # nearly settled
        A.append(a_end)
    return np.array(A)


def test_amplitude_grows_like_sqrt_of_the_excess_speed(cycles):
    """A supercritical Hopf bifurcation: amplitude ∝ sqrt(V − V_F) (normal-form theory)."""
    slope, _ = np.polyfit(np.log(EPS), np.log(cycles), 1)
    assert slope == pytest.approx(0.5, abs=0.05)  # measured 0.503 (settled runs)


@pytest.mark.regression
def test_pin_limit_cycle_coefficient(cycles):
    """Pin, not a reference: the coefficient of A = c sqrt(ΔV/V_F) is the model's own output.
    Settled cycles (``scripts/response_numbers limit-cycles``: h 0.05, amplitude change below
    1e-7 per cycle over the last 20) give A/sqrt(ΔV/V_F) = 0.4453, 0.4459, 0.4472 at ΔV/V_F =
    0.005, 0.01, 0.02 and a fit of 0.453 (ΔV/V_F)^0.503; these shorter runs (τ 1500, h 0.2)
    are within 0.2 % of them."""
    _, icpt = np.polyfit(np.log(EPS), np.log(cycles), 1)
    assert np.exp(icpt) == pytest.approx(0.446, rel=0.03)
    assert cycles[1] == pytest.approx(0.446 * np.sqrt(0.01), rel=0.01)


@pytest.mark.parametrize("eps", [-0.02, -0.01])
def test_below_flutter_the_motion_decays_at_the_linear_rate(wing, eps):
    w, V_F = wing
    hist = run(w, (1 + eps) * V_F)
    tp, a = peaks(hist)
    tail = tp > 700
    rate = np.polyfit(tp[tail], np.log(a[tail]), 1)[0]  # per τ
    lam = np.linalg.eigvals(build(w.at_speed((1 + eps) * V_F)).A)
    assert rate == pytest.approx(lam.real.max(), rel=0.02)  # no floor, no cycle
    assert a[-1] < 0.01 * a.max()


def test_the_monitor_calls_it_a_limit_cycle_and_the_linear_wing_growth(wing):
    w, V_F = wing
    hist = run(w, 1.02 * V_F, tau_end=1200.0)
    t = hist.t
    mon = PhaseSpaceMonitor()
    est = mon.update(t, hist["xi"], hist["xi_dot"], hist["N"])
    assert mon.verdict == LIMIT_CYCLE
    late = [e.verdict for e in est if e.t > t[hist.tau.searchsorted(600.0)]]
    assert late and UNSTABLE not in late and late[-1] == LIMIT_CYCLE
    assert abs(mon.state()["damping_ratio"]) < 1e-3
    linear = w.replace(cubic_pitch=0.0)
    lin = simulate(build(linear.at_speed(1.02 * V_F)), BLAST, 400.0, 0.2)
    mon = PhaseSpaceMonitor()
    mon.update(lin.t, lin["xi"], lin["xi_dot"], lin["N"])
    assert mon.verdict == UNSTABLE
