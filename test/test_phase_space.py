"""PhaseSpaceMonitor on synthetic free responses: verdicts, estimates, false alarms, latency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeroelastic_ros.model.phase_space import (
    LIMIT_CYCLE,
    QUIET,
    STABLE,
    UNDETERMINED,
    UNSTABLE,
    MonitorParams,
    PhaseSpaceMonitor,
)

DT = 1e-3  # the simulator's 1 kHz


def modes(t, *specs):
    """Sum of damped cosines; each spec (amplitude, ω_n rad/s, ζ, phase)."""
    x = np.zeros_like(t)
    for a, w, z, ph in specs:
        x += a * np.exp(-z * w * t) * np.cos(w * math.sqrt(1 - z * z) * t + ph)
    return x


def feed(x, t=None, params=None):
    t = DT * np.arange(x.size) if t is None else t
    m = PhaseSpaceMonitor(params)
    return m, m.update(t, x)


def verdicts(est):
    return {e.verdict for e in est}


def first_time(est, verdict):
    return next((e.t for e in est if e.verdict == verdict), math.inf)


# --- parameters ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kw", [{"significance": -1.0}, {"min_half_cycles": 2}, {"min_period_s": 30.0}]
)
def test_bad_parameters_are_refused_in_one_line(kw):
    with pytest.raises(ValueError) as e:
        MonitorParams(**kw)
    assert next(iter(kw)) in str(e.value) and "\n" not in str(e.value)


# --- quiet -------------------------------------------------------------------------------


def test_quiet_at_rest_and_on_pure_noise():
    t = DT * np.arange(5000)
    m, est = feed(np.zeros_like(t))
    assert m.verdict == QUIET and est == [] and m.state()["cycles"] == 0
    for seed in range(20):
        x = np.random.default_rng(seed).normal(0.0, 0.01, t.size)
        m, est = feed(x)
        assert verdicts(est) | {m.verdict} <= {QUIET, UNDETERMINED}, seed


def test_decay_into_the_noise_ends_quiet_and_stale_motion_goes_quiet():
    t = DT * np.arange(8000)
    x = modes(t, (1.0, 60.0, 0.03, 0.0)) + np.random.default_rng(0).normal(0, 0.01, t.size)
    m, est = feed(x)
    assert STABLE in verdicts(est) and m.verdict == QUIET
    # oscillation that stops dead: quiet within a few periods
    x = np.where(t < 2.0, np.sin(60.0 * t), 0.0)
    m, est = feed(x)
    assert m.verdict == QUIET and 2.0 < m.verdict_time < 2.0 + 4 * 2 * math.pi / 60.0


# --- estimates ---------------------------------------------------------------------------


@pytest.mark.parametrize("w, z", [(50.0, 0.01), (20.0, 0.05), (150.0, 0.005), (70.0, -0.01)])
def test_noiseless_damping_and_frequency(w, z):
    t = DT * np.arange(int(25 * 2 * math.pi / w / DT))
    m, est = feed(modes(t, (1.0, w, z, 0.7)))
    good = [e for e in est if math.isfinite(e.zeta)]
    assert len(good) >= 20
    late = good[-10:]
    assert max(abs(e.zeta - z) for e in late) < 5e-4
    wd = w * math.sqrt(1 - z * z)
    assert max(abs(e.omega_rad_s / wd - 1) for e in late) < 2e-3
    assert m.verdict == (STABLE if z > 0 else UNSTABLE)
    amp = [e.amplitude for e in late]
    expect = [math.exp(-z * w * e.t_centre) for e in late]
    assert np.allclose(amp, expect, rtol=5e-3)


def test_batch_and_sample_by_sample_agree():
    t = DT * np.arange(6000)
    rng = np.random.default_rng(7)
    x = modes(t, (1.0, 45.0, 0.02, 0.3), (0.4, 95.0, 0.1, 1.0)) + rng.normal(0, 0.02, t.size)
    xd, n = np.gradient(x, DT) / 50.0, 1.0 + 0.3 * x
    m1 = PhaseSpaceMonitor()
    batch = m1.update(t, x, xd, n)
    m2 = PhaseSpaceMonitor()
    one = []
    for row in zip(t.tolist(), x.tolist(), xd.tolist(), n.tolist(), strict=True):
        one += m2.update(*row)
    assert len(batch) == len(one) > 50
    for a, b in zip(batch, one, strict=True):
        assert (a.t, a.section, a.verdict) == (b.t, b.section, b.verdict)
        assert a.amplitude == pytest.approx(b.amplitude, rel=1e-9)
        # NaN (no estimate yet) must be NaN on both routes, a number the same number
        assert a.zeta == pytest.approx(b.zeta, rel=1e-9, abs=1e-12, nan_ok=True)
    assert any(math.isfinite(a.zeta) for a in batch)  # the comparison above compared numbers
    assert m1.state() == pytest.approx(m2.state(), nan_ok=True)  # every field, verdict included
    assert batch[-1].xi_dot_amplitude > 0 and batch[-1].n_amplitude > 0


def test_bad_samples_are_counted_and_change_nothing():
    t = DT * np.arange(4000)
    x = modes(t, (1.0, 50.0, 0.02, 0.0))
    ref, ref_est = feed(x)
    m = PhaseSpaceMonitor()
    tt = np.insert(t, [100, 2000, 3000], [np.nan, t[1999], t[2999]])  # NaN stamp + repeats
    xx = np.insert(x, [100, 2000, 3000], [1.0, 5.0, 5.0])
    est = m.update(tt, xx)
    est += m.update(t[-1] + DT, math.inf)
    est += m.update(t[-1] + DT, 0.0, math.nan, 1.0)
    assert m.rejected == 5
    assert [e.amplitude for e in est] == pytest.approx([e.amplitude for e in ref_est])
    assert m.verdict == ref.verdict


def test_time_going_back_starts_a_new_run_and_a_gap_restarts_the_trigger():
    t = DT * np.arange(3000)
    x = modes(t, (1.0, 50.0, 0.02, 0.0))
    m = PhaseSpaceMonitor()
    m.update(t, x)
    assert m.verdict == STABLE
    m.update(t[:10], np.zeros(10))
    assert m.restarts == 1 and m.state()["samples"] == 10 and m.verdict == QUIET
    m2 = PhaseSpaceMonitor()
    est = m2.update(np.concatenate((t, t + 10.0)), np.concatenate((x, x)))
    assert m2.restarts == 1 and STABLE in verdicts([e for e in est if e.t > 10.0])


def test_memory_stays_bounded():
    m = PhaseSpaceMonitor()
    w = 30.0
    for k in range(12):  # 120 s of a steady oscillation
        t = 10.0 * k + DT * np.arange(10_000)
        m.update(t, np.sin(w * t))
    assert m._buf.shape[1] <= 16384 and m.verdict == LIMIT_CYCLE


# --- false alarms ------------------------------------------------------------------------


def _decay_case(seed: int, noise: str, two_modes: bool):
    rng = np.random.default_rng(seed)
    w, z, ph = rng.uniform(30, 200), rng.uniform(0.005, 0.05), rng.uniform(0, 2 * math.pi)
    t = DT * np.arange(int(min(30 * 2 * math.pi / w, 3.0) / DT))
    specs = [(1.0, w, z, ph)]
    if two_modes:  # a second mode, well damped, above or below the first
        r = rng.uniform(1.6, 2.5) if rng.random() < 0.5 else 1 / rng.uniform(1.6, 2.5)
        specs.append((rng.uniform(0.3, 1.0), w * r, rng.uniform(0.08, 0.2), rng.uniform(0, 6.3)))
    x = modes(t, *specs)
    sd = math.sqrt(np.mean(x * x)) / 10.0 if noise == "20dB" else 0.05  # 20 dB SNR / 5 % of A0
    return t, x + rng.normal(0.0, sd, x.size)


@pytest.mark.parametrize("noise", ["20dB", "5pc"])
def test_no_false_growth_on_noisy_single_mode_decays(noise):
    """100 random decays (ζ 0.005-0.05, ω 30-200 rad/s) per noise model: never unstable."""
    stable = 0
    for seed in range(100):
        t, x = _decay_case(seed, noise, two_modes=False)
        m, est = feed(x, t)
        assert UNSTABLE not in verdicts(est), f"seed {seed}"
        stable += STABLE in verdicts(est)
    assert stable >= 97


@pytest.mark.parametrize("noise", ["20dB", "5pc"])
def test_no_false_growth_on_two_mode_decays_and_late_verdict_is_stable(noise):
    stable = 0
    for seed in range(1000, 1060):
        t, x = _decay_case(seed, noise, two_modes=True)
        m, est = feed(x, t)
        assert UNSTABLE not in verdicts(est), f"seed {seed}"
        decisive = [e.verdict for e in est if e.verdict not in (QUIET, UNDETERMINED)]
        stable += bool(decisive) and decisive[-1] == STABLE
    assert stable >= 48  # the rest end undetermined or centre (ζ near 0.005, 3 s of data)


# --- growth and centre -----------------------------------------------------------------


def _growth_from_rest(seed: int, zeta: float, noise: float):
    rng = np.random.default_rng(seed)
    w = rng.uniform(20, 120)
    t_on, period = 0.3, 2 * math.pi / w
    t = DT * np.arange(int((t_on + 8 * period) / DT))
    tau = np.maximum(t - t_on, 0.0)
    x = np.where(t >= t_on, np.exp(-zeta * w * tau) * np.sin(w * tau), 0.0)
    return t, x + rng.normal(0.0, noise, t.size), t_on, period


@pytest.mark.parametrize("zeta, noise, within3", [(-0.02, 0.0, 1.0), (-0.02, 0.05, 0.95)])
def test_growth_from_rest_is_flagged_within_three_cycles(zeta, noise, within3):
    delays = []
    for seed in range(60):
        t, x, t_on, period = _growth_from_rest(seed, zeta, noise)
        m, est = feed(x, t)
        assert not [e for e in est if e.verdict == UNSTABLE and e.t < t_on]
        delays.append((first_time(est, UNSTABLE) - t_on) / period)
    delays = np.array(delays)
    assert np.mean(delays <= 3.0) >= within3, np.sort(delays)[-5:]
    assert delays.max() <= 6.0


def test_growth_after_a_decay_without_reset_is_flagged():
    """Decay, then the same mode turns unstable (no reset in between): a kink in the envelope."""
    delays = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        w = rng.uniform(20, 120)
        period = 2 * math.pi / w
        t_on = rng.uniform(10, 20) * period
        t = DT * np.arange(int((t_on + 10 * period) / DT))
        s = np.where(t < t_on, -0.02 * w * t, -0.02 * w * t_on + 0.05 * w * (t - t_on))
        x = np.exp(s) * np.cos(w * t) + rng.normal(0, 0.01, t.size)
        m, est = feed(x, t)
        assert STABLE in verdicts([e for e in est if e.t < t_on])
        delays.append((first_time(est, UNSTABLE) - t_on) / period)
    assert np.median(delays) <= 3.0 and max(delays) <= 4.0


def test_two_mode_flutter_is_judged_by_the_growing_mode():
    t = DT * np.arange(4000)
    rng = np.random.default_rng(3)
    x = modes(t, (0.2, 60.0, -0.01, 0.0), (1.0, 130.0, 0.08, 1.0)) + rng.normal(0, 0.005, t.size)
    m, est = feed(x, t)
    assert m.verdict == UNSTABLE
    assert m.state()["damping_ratio"] == pytest.approx(-0.01, abs=0.004)
    assert m.state()["frequency_rad_s"] == pytest.approx(60.0, rel=0.02)


def test_constant_amplitude_is_a_centre():
    hits, first = 0, []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        w = rng.uniform(20, 150)
        t = DT * np.arange(int(20 * 2 * math.pi / w / DT))
        x = 0.5 * np.sin(w * t + rng.uniform(0, 6)) + rng.normal(0, 0.025, t.size)
        m, est = feed(x, t)
        assert not verdicts(est) & {UNSTABLE, STABLE}, seed
        hits += m.verdict == LIMIT_CYCLE
        first.append(first_time(est, LIMIT_CYCLE) * w / (2 * math.pi))
    assert hits >= 38 and np.median(first) <= 5.0


# --- the project's own wing model ----------------------------------------------------------


@pytest.mark.parametrize("frac, verdict", [(0.9, STABLE), (1.0, LIMIT_CYCLE), (1.08, UNSTABLE)])
def test_goland_blast_response_below_at_and_above_flutter(config_dir, frac, verdict):
    """The model's own free response after a blast (1 kHz): the verdict and ζ, ω of the orbit."""
    from aeroelastic_ros.model.config import load_wing
    from aeroelastic_ros.model.flutter import flutter
    from aeroelastic_ros.model.loads import Blast
    from aeroelastic_ros.model.statespace import build
    from aeroelastic_ros.model.stepping import simulate

    base = load_wing(f"{config_dir}/goland.yaml")
    fr = flutter(base, "statespace")
    wing = base.replace(speed_m_s=base.values["speed_m_s"] * frac * fr.V_F / base.V)
    h = wing.U * DT / wing.b  # one sample per ms of sim time, as the simulator publishes
    hist = simulate(build(wing), Blast(amplitude=0.01, tau_p=15.0), 3.0 / DT * h, h)
    t = hist.tau * wing.b / wing.U
    m = PhaseSpaceMonitor()
    est = m.update(t, hist["xi"], hist["xi_dot"], hist["N"])
    decisive = [e.verdict for e in est if e.verdict not in (QUIET, UNDETERMINED)]
    assert decisive[-1] == verdict and m.verdict in (verdict, QUIET)  # quiet: below 1e-6
    assert UNSTABLE not in verdicts(est) or verdict == UNSTABLE
    st = m.state()
    assert st["frequency_rad_s"] == pytest.approx(fr.omega_F_rad_s, rel=0.1)
    if verdict == UNSTABLE:  # flagged within 3 cycles of the end of the pulse
        t_pulse = 15.0 * wing.b / wing.U
        period = 2 * math.pi / fr.omega_F_rad_s
        assert (m.verdict_time - t_pulse) / period <= 3.0
