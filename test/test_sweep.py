"""The flight-flutter-test instrument on simulated blast responses: identification per speed,
ZW and damping-extrapolation predictions against the eigenvalue flutter speed."""

from __future__ import annotations

import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small SVDs: threads only contend

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from aeroelastic_ros.core.sweep_tracker import DecayWindow, SweepTracker, sweep_config  # noqa: E402
from aeroelastic_ros.model.config import load_wing  # noqa: E402
from aeroelastic_ros.model.flutter import flutter  # noqa: E402
from aeroelastic_ros.model.statespace import build  # noqa: E402
from aeroelastic_ros.model.sweep import SweepPredictor  # noqa: E402
from aeroelastic_ros.model.synthetic import blast_decay, with_noise  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = ("goland", "paper_section")
FRACTIONS = (0.5, 0.6, 0.7, 0.8, 0.9)


def eigen_modes(wing):
    """(ζ, ω_d rad/s) of the two oscillatory eigenvalues of A, lower frequency first."""
    lam = np.linalg.eigvals(build(wing).A)
    s = sorted(lam[lam.imag > 1e-9] * wing.U / wing.b, key=lambda x: x.imag)
    assert len(s) == 2
    return [(-x.real / abs(x), x.imag) for x in s]


@pytest.fixture(scope="module", params=CONFIGS)
def sweep(request):
    """A simulated sweep: wing, V_F, unit scale and per speed (speed, t, ξ, α, eigen modes)."""
    wing = load_wing(os.path.join(ROOT, "config", request.param + ".yaml"))
    V_F = flutter(wing).V_F
    scale = wing.speed_for(1.0) if wing.form == "dimensional" else 1.0
    steps = []
    for f in FRACTIONS:
        w = wing.at_speed(f * V_F)
        t, xi, al = blast_decay(w, duration_s=1.5)
        steps.append((f * V_F * scale, t, xi, al, eigen_modes(w)))
    return request.param, V_F * scale, steps


def run(steps, snr=None, seed=0, **kw):
    rng = np.random.default_rng(1000 + seed)
    sp = SweepPredictor(seed=seed, **kw)
    errors = []
    for speed, t, xi, al, eig in steps:
        if snr is not None:
            xi, al = with_noise(xi, snr, rng), with_noise(al, snr, rng)
        p = sp.add(speed, t, xi, al)
        errors.append([m.zeta - e[0] for m, e in zip(p.modes, eig, strict=True)])
    return sp, np.array(errors)


@pytest.fixture(scope="module")
def noiseless(sweep):
    name, U_F, steps = sweep
    sp, err = run(steps, n_boot=50, n_draws=100)
    return name, U_F, sp, err


def test_noiseless_sweep_to_0p9_zw_within_1pct_damping_extrapolation_high(noiseless):
    name, U_F, sp, err = noiseless
    assert np.max(np.abs(err)) < 1e-4  # both modes at every speed (the brief: 0.005)
    pr = sp.predict()
    assert pr.flutter_mode == 1  # the torsion branch, whose damping peaks and falls
    assert pr.n_points == len(FRACTIONS)
    assert abs(pr.zw.V_F / U_F - 1) < 0.01  # measured: +0.07 % (Goland), +0.06 % (section)
    assert pr.zw.lower <= pr.zw.V_F <= pr.zw.upper
    assert pr.best is pr.zw
    # ζ(q) bends down just before flutter: extrapolated from <= 0.9 V_F it lands high (the
    # hump mode, docs/flutter_from_response.md); by how much is pinned below, not physics
    assert pr.damping.V_F > 1.05 * U_F
    assert pr.damping.lower <= pr.damping.V_F <= pr.damping.upper
    assert not pr.damping.lower <= U_F <= pr.damping.upper  # its interval misses the truth too
    assert 0 < pr.margin_rel < 0.5  # F falls towards 0 as the sweep nears flutter
    F = sp.margins()
    assert all(a > b > 0 for a, b in zip(F, F[1:], strict=False))


# --- regression pins: values copied from the code's own output ----------------------------


@pytest.mark.regression
def test_pin_damping_extrapolation_ratio(noiseless):
    """Pins of the damping extrapolation's noiseless overshoot: printed by
    ``python -m aeroelastic_ros.model.sweep config/goland.yaml`` (and paper_section.yaml) when the
    instrument was written (docs/flutter_from_response.md quotes 150.88 m/s = +10.0 % and
    2.0135 = +19.9 %). No independent reference: a change means the fit or the identification
    changed."""
    name, U_F, sp, _ = noiseless
    expect = {"goland": 1.0996, "paper_section": 1.1987}[name]
    assert sp.predict().damping.V_F / U_F == pytest.approx(expect, abs=0.005)


def test_twenty_db_zw_within_3pct_and_flutter_mode_zeta_within_0005(sweep):
    name, U_F, steps = sweep
    for seed in range(3):
        sp, err = run(steps, snr=20.0, seed=seed, n_boot=100, n_draws=200)
        assert np.max(np.abs(err[:, 1])) < 0.005, (name, seed, err[:, 1])
        assert np.max(np.abs(err[:, 0])) < 0.01, (name, seed, err[:, 0])  # heavily damped one
        pr = sp.predict()
        assert pr.flutter_mode == 1
        assert abs(pr.zw.V_F / U_F - 1) < 0.03, (name, seed, pr.zw)
        lo, hi = pr.zw.lower / U_F, pr.zw.upper / U_F
        assert lo <= pr.zw.V_F / U_F <= hi and hi - lo < 0.05, (name, seed, lo, hi)
        assert 1.05 < pr.damping.V_F / U_F < 1.25  # still high, noise or not
        for p in sp.points:  # identification uncertainty is reported, and is small
            assert all(0 < m.zeta_se < 0.005 for m in p.modes)


def test_the_pitch_channel_carries_the_flutter_mode():
    """ξ alone sees the torsion mode at a few % of the bending amplitude: at 20 dB its damping
    is off by more than 0.005 at low speed; with α combined it is not."""
    wing = load_wing(os.path.join(ROOT, "config", "paper_section.yaml"))
    w = wing.at_speed(0.5 * flutter(wing).V_F)
    t, xi, al = blast_decay(w)
    z_true = eigen_modes(w)[1][0]
    worst = {"xi": 0.0, "both": 0.0}
    rng = np.random.default_rng(7)
    for seed in range(6):
        xn, an = with_noise(xi, 20, rng), with_noise(al, 20, rng)
        sp = SweepPredictor(n_boot=0, seed=seed)
        worst["xi"] = max(worst["xi"], abs(sp.identify(1.0, t, xn).modes[1].zeta - z_true))
        p = sp.identify(1.0, t, xn, an)
        worst["both"] = max(worst["both"], abs(p.modes[1].zeta - z_true))
    assert worst["both"] < 0.005 < worst["xi"]


def test_prediction_needs_three_speeds_and_repeats_replace(sweep):
    _, _, steps = sweep
    sp = SweepPredictor(n_boot=0, n_draws=0)
    assert sp.flutter_mode() is None and sp.predict() is None
    for speed, t, xi, al, _ in steps[:2]:
        sp.add(speed, t, xi, al)
    assert sp.flutter_mode() is not None and sp.predict() is None
    speed, t, xi, al, _ = steps[1]
    sp.add(speed, t, xi, al)  # the same speed again replaces, it does not count twice
    assert len(sp.points) == 2 and sp.predict() is None
    speed, t, xi, al, _ = steps[2]
    sp.add(speed, t, xi, al)
    pr = sp.predict()
    assert pr is not None and pr.n_points == 3
    assert pr.zw.lower == pr.zw.upper == pr.zw.V_F  # no draws, no residual dof: no width
    sp.reset()
    assert sp.points == [] and sp.predict() is None


def test_bad_input_is_refused_in_one_line_and_changes_nothing(sweep):
    _, _, steps = sweep
    speed, t, xi, al, _ = steps[0]
    sp = SweepPredictor(n_boot=0, n_draws=0)
    sp.add(speed, t, xi, al)
    before = list(sp.points)
    nan_xi = xi.copy()
    nan_xi[10] = math.nan
    cases = [
        ((math.nan, t, xi), "speed"),
        ((-1.0, t, xi), "speed"),
        ((True, t, xi), "not a number"),
        (("fast", t, xi), "not a number"),
        ((speed, t, nan_xi), "xi must be finite"),
        ((speed, t, xi[:-1]), "samples"),
        ((speed, t[:10], xi[:10]), "at least 64"),
        ((speed, t, xi, al[:-3]), "alpha"),
        ((speed, t, np.zeros_like(xi)), "two modes not identified"),
        ((speed, t[::-1], xi), "strictly increasing"),
        (
            (speed, np.delete(t, np.arange(100, 130)), np.delete(xi, np.arange(100, 130))),
            "samples missing",
        ),
    ]
    for args, match in cases:
        with pytest.raises(ValueError, match=match) as e:
            sp.add(*args)
        assert "\n" not in str(e.value)
    assert sp.points == before
    for kw in ({"n_boot": -1}, {"min_speeds": 2}, {"V_max_factor": 1.0}, {"n_draws": 1.5}):
        with pytest.raises(ValueError, match="SweepPredictor"):
            SweepPredictor(**kw)


def test_decay_window_matches_channels_by_stamp_and_completes():
    w = DecayWindow(speed=1.2, t_from=1.0, duration_s=0.5)
    for k in range(900, 1600):  # 1 kHz stamps in ns, from 0.9 s
        t_ns = k * 1_000_000
        w.add_xi(t_ns, math.sin(k))
        if k % 50 != 7:  # 2 % of the α samples lost: α is still used
            w.add_alpha(t_ns, math.cos(k))
        assert w.complete == (k >= 1500)
    t, xi, al = w.arrays()
    assert t[0] == pytest.approx(1.0) and t[-1] == pytest.approx(1.5)
    assert al is not None and t.size == xi.size == al.size == 501 - 10
    assert np.allclose(xi, np.sin(np.round(t * 1000))) and np.allclose(al, np.cos(t * 1000))
    w2 = DecayWindow(speed=1.2, t_from=0.0, duration_s=0.1)
    for k in range(101):
        w2.add_xi(k * 1_000_000, 1.0)
    assert w2.arrays()[2] is None  # no α at all: ξ alone
    w2.add_xi(50_500_000, math.nan)  # ignored
    assert w2.arrays()[0].size == 101
    with pytest.raises(ValueError, match="duration_s"):
        DecayWindow(1.0, 0.0, 0.0)


def config_doc(speed, sweep=15.0, dimensional=False, U=80.0, b=1.0, stamp=1.0):
    key = "speed_m_s" if dimensional else "speed"
    derived = {"b_m": b, "U_m_s": U, "V": speed, "U_inf_m_s": U * 1.03}
    return {
        "schema": "aeroelastic_ros/config@1",
        "params": {key: speed, "sweep_deg": sweep},
        "derived": derived,
        "stamp": stamp,
    }


def test_sweep_config_reads_the_speed_in_its_unit_and_keys_the_rest():
    sec = sweep_config(config_doc(1.2))
    assert sec.speed == 1.2 and sec.unit == "V" and sec.tau_per_s == 80.0
    dim = sweep_config(config_doc(100.0, dimensional=True))
    assert dim.speed == pytest.approx(82.4) and dim.unit == "m/s"  # U∞ from the derived values
    assert sweep_config(config_doc(1.5)).key == sec.key != sweep_config(config_doc(1.2, 20)).key
    broken = config_doc(1.2)
    broken["derived"]["b_m"] = None
    assert sweep_config(broken) is None and sweep_config("text") is None


def test_tracker_opens_a_window_at_the_end_of_each_accepted_pulse():
    tr = SweepTracker(decay_s=0.5, min_decay_s=0.2)
    done, new = tr.on_config(config_doc(1.2, U=50.0, b=1.0))  # 50 τ per second
    assert done == [] and new
    tr.on_event("blast", "b1", 5.0)  # ends 5 τ = 0.1 s after its start
    tr.on_event("gust_sharp", "g1", None)  # never ends: no free decay to identify
    assert tr.on_feedback("g1", True, 2.0) == [] and not tr.collecting
    assert tr.on_feedback("b1", False, 2.0) == [] and not tr.collecting  # refused
    assert tr.on_feedback("b1", True, 2.0) == [] and tr.collecting
    assert tr.window.t_from == pytest.approx(2.1) and tr.window.speed == 1.2
    out = []
    for k in range(2000, 2700):
        tr.on_alpha(k * 1_000_000, 0.1)
        out = tr.on_xi(k * 1_000_000, math.sin(k / 10)) or out
        if out:
            break
    assert len(out) == 1 and k == 2600 and not tr.collecting
    t, xi, al = out[0].arrays()
    assert t[0] == pytest.approx(2.1) and t[-1] == pytest.approx(2.6) and al is not None
    # a second pulse cut short by a speed change at t = 3.45 s: kept if long enough, same sweep
    tr.on_event("sonic_boom", "s1", 5.0)  # r = 2: ends 0.2 s after its start
    tr.on_feedback("s1", True, 3.0)
    assert tr.window.t_from == pytest.approx(3.2)
    for k in range(3200, 3450):
        tr.on_xi(k * 1_000_000, 0.0)
    done, new = tr.on_config(config_doc(1.3, U=54.0, stamp=3.45))
    assert done == [] and not new and tr.collecting  # the sample at 3.45 s has not come yet
    assert tr.window.cut_by.startswith("configuration") and tr.window.t_end == pytest.approx(3.45)
    (done,) = tr.on_xi(3_450_000_000, 0.0)  # the configuration's own sample is the old one's
    t, _, _ = done.arrays()
    assert t[0] == pytest.approx(3.2) and t[-1] == pytest.approx(3.45) and t.size == 251
    assert not tr.collecting
    tr.on_event("blast", "b2", 5.0)
    tr.on_feedback("b2", True, 4.0)
    done, new = tr.on_config(config_doc(1.3, sweep=30.0, stamp=4.1))  # a new wing: dropped
    assert done == [] and new and tr.counts["windows_dropped"] == 1
    assert tr.on_feedback("zz", True, 5.0) == [] and not tr.collecting
    assert tr.counts["pulses_unknown"] == 2  # g1 (no end) and zz (not seen yet)
    assert tr.on_event("blast", "zz", 5.0) == []  # its event after its acceptance
    assert tr.collecting and tr.window.t_from == pytest.approx(5.0 + 5.0 / 80.0)
    with pytest.raises(ValueError, match="min_decay_s"):
        SweepTracker(decay_s=0.5, min_decay_s=1.0)
