"""Ambient identification (SSI-COV, model/ambient.py), sensor noise (model/sensors.py) and the
wing in sampled turbulence (model/turbulent_flight.py): issue 20, items 2-4."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeroelastic_ros.model.ambient import UNRELIABLE, judge, speed_point, ssi_cov
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.flutter_margin import Prediction
from aeroelastic_ros.model.sensors import SensorNoise, counter_normal
from aeroelastic_ros.model.turbulent_flight import (
    _discrete_gust,
    gust_response,
    structural_modes,
)


# ---------------------------------------------------------------------------- sensors
def test_sensor_noise_does_not_depend_on_chunking():
    n = SensorNoise({"xi": 1e-3, "alpha": 2e-4}, seed=11)
    x = np.linspace(0.0, 1.0, 1000)
    whole = n.apply("xi", x, k0=500)
    parts = np.concatenate(
        [n.apply("xi", x[a:b], k0=500 + a) for a, b in ((0, 1), (1, 17), (17, 400), (400, 1000))]
    )
    assert np.array_equal(whole, parts)
    # another channel, another seed: other numbers; the same seed again: the same numbers
    assert not np.allclose(n.noise("alpha", 1000), n.noise("xi", 1000) * 0.2)
    assert not np.array_equal(SensorNoise({"xi": 1e-3}, seed=12).noise("xi", 50), n.noise("xi", 50))
    assert np.array_equal(SensorNoise({"xi": 1e-3}, seed=11).noise("xi", 50), n.noise("xi", 50))


def test_sensor_noise_zero_is_the_ground_truth_and_sd_is_in_the_channels_unit():
    x = np.sin(np.arange(2000) * 0.01)
    assert np.array_equal(SensorNoise({"xi": 0.0}, seed=3).apply("xi", x), x)
    assert np.array_equal(SensorNoise({}, seed=3).apply("alpha", x), x)
    z = counter_normal(5, "xi", np.arange(200_000))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.01  # white
    assert abs(np.corrcoef(z, counter_normal(5, "alpha", np.arange(200_000)))[0, 1]) < 0.01
    e = SensorNoise({"alpha": 0.003}, seed=5).noise("alpha", 100_000)
    assert abs(e.std() / 0.003 - 1.0) < 0.01


@pytest.mark.parametrize(
    "sd, seed", [({"xi": -1.0}, 0), ({"xi": math.nan}, 0), ({"xi": "1"}, 0), ({}, -1), ({}, 1.5)]
)
def test_sensor_noise_refuses_bad_settings(sd, seed):
    with pytest.raises(ValueError, match="sensor noise"):
        SensorNoise(sd, seed)


# ---------------------------------------------------------------------------- the wing in a gust
def test_gust_response_is_the_exact_zoh_recursion():
    wing = load_wing("config/goland.yaml")
    w_g = np.random.default_rng(0).normal(size=1500)
    Y = gust_response(wing, w_g, 1e-3)
    _, Phi, Gam = _discrete_gust(wing, 1e-3)
    x, ref = np.zeros(Phi.shape[0]), []
    for wk in w_g:
        ref.append(x[:2].copy())
        x = Phi @ x + Gam * wk
    assert np.max(np.abs(np.array(ref) - Y)) < 1e-10 * np.max(np.abs(Y))


def test_structural_modes_are_the_eigenvalues_at_flutter():
    wing = load_wing("config/goland.yaml")
    from aeroelastic_ros.model.flutter import flutter_statespace

    VF = flutter_statespace(wing, branches=False).V_F
    m = structural_modes(wing.at_speed(VF))
    assert min(abs(x.zeta) for x in m) < 1e-8  # one mode at zero damping: the flutter point
    assert 60.0 < m[1].omega < 80.0  # Goland's flutter frequency, 70.7 rad/s in the paper


# ---------------------------------------------------------------------------- SSI-COV
def _modes_in_noise(poles, dt, n, seed, mix=((1.0, 0.3), (0.4, 1.0))):
    """Two channels, each a mix of independent modes z_{k+1} = μ z_k + e_k (complex white e):
    Re z has exactly the poles μ = e^{s Δt}, μ*."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    Z = []
    for s in poles:
        e = rng.normal(size=n) + 1j * rng.normal(size=n)
        Z.append(lfilter([1.0], [1.0, -np.exp(s * dt)], e).real)
    Z = np.array(Z)
    return np.column_stack([sum(c * z for c, z in zip(row, Z, strict=True)) for row in mix])


def _pole(zeta, omega_n):
    return complex(-zeta * omega_n, omega_n * math.sqrt(1 - zeta * zeta))


def test_ssi_cov_finds_known_modes_within_their_intervals():
    dt, n = 0.005, 12_000  # 60 s
    true = [(0.08, 30.0), (0.03, 55.0)]
    Y = _modes_in_noise([_pole(z, w) for z, w in true], dt, n, seed=1)
    Y += 0.05 * Y.std(axis=0) * np.random.default_rng(2).normal(size=Y.shape)
    r = ssi_cov(np.arange(n) * dt, Y, order=8)
    assert len(r.modes) == 2 and r.n_jack >= 10
    for m, (z, w) in zip(r.modes, true, strict=True):
        assert abs(m.omega_n_rad_s - w) < 0.02 * w
        assert m.zeta_se > 0 and abs(m.zeta - z) < 3.5 * m.zeta_se, (m.zeta, m.zeta_se, z)
        assert m.zeta_ci[0] < m.zeta < m.zeta_ci[1]


def test_ssi_cov_keeps_negative_damping():
    dt, n = 0.005, 6000  # 30 s of a mode growing at ζ = −0.004 beside a damped one
    true = [(0.06, 30.0), (-0.004, 55.0)]
    Y = _modes_in_noise([_pole(z, w) for z, w in true], dt, n, seed=4)
    r = ssi_cov(np.arange(n) * dt, Y, order=8, n_modes=1)  # the growing mode dominates
    (grow,) = r.modes
    assert abs(grow.omega_rad_s - 55.0) < 0.5
    assert grow.zeta < 0 and abs(grow.zeta + 0.004) < 0.002, grow


def test_ssi_cov_identifies_the_flutter_mode_of_the_wing_in_turbulence():
    """The wing at 0.8 V_F in moderate Dryden turbulence with 5 % sensor noise, 60 s: the
    flutter (torsion) mode's ζ within 3 SE of the eigenvalue's."""
    from aeroelastic_ros.model.turbulence import Turbulence

    wing0 = load_wing("config/goland.yaml")
    wing = wing0.at_speed(0.8 * 1.722896609405983)
    true = structural_modes(wing)
    g = Turbulence.preset("moderate", "dryden", seed=3).generator(1e-3, wing.U_inf)
    Y = gust_response(wing, g.samples(65_000), 1e-3)[5000:]
    sens = SensorNoise({"xi": 0.05 * Y[:, 0].std(), "alpha": 0.05 * Y[:, 1].std()}, seed=3)
    Ym = np.column_stack([sens.apply("xi", Y[:, 0]), sens.apply("alpha", Y[:, 1])])
    r = ssi_cov(np.arange(60_000) * 1e-3, Ym, max_rate=120.0)
    fl = r.modes[1]
    assert abs(fl.omega_rad_s - true[1].omega) < 0.02 * true[1].omega
    assert abs(fl.zeta - true[1].zeta) < 3 * fl.zeta_se
    p = speed_point(wing.U_inf, r, 60.0)
    assert p.modes[1].zeta == fl.zeta and p.modes[0].omega < p.modes[1].omega


def test_ssi_cov_identifies_a_pulse_in_turbulence():
    """A free decay on top of the ambient response is one more sum of the same poles."""
    dt, n = 0.005, 6000
    true = [(0.08, 30.0), (0.03, 55.0)]
    Y = 0.05 * _modes_in_noise([_pole(z, w) for z, w in true], dt, n, seed=5)
    t = np.arange(n) * dt
    for t0 in (5.0, 15.0, 25.0):  # three impulses: decays of both modes from t0
        k = t >= t0
        for (z, w), a in zip(true, ((1.0, 0.3), (0.4, 1.0)), strict=True):
            s = _pole(z, w)
            d = np.exp(s.real * (t[k] - t0)) * np.sin(s.imag * (t[k] - t0))
            Y[k, 0] += a[0] * d
            Y[k, 1] += a[1] * d
    r = ssi_cov(t, Y, order=8, n_blocks=6)
    for m, (z, w) in zip(r.modes, true, strict=True):
        assert abs(m.omega_n_rad_s - w) < 0.02 * w
        assert abs(m.zeta - z) < 0.25 * z


@pytest.mark.parametrize(
    "t, y, match",
    [
        (np.arange(10.0), np.zeros(10), "at least 64"),
        (np.arange(100.0), np.r_[np.zeros(99), np.nan], "finite"),
        (np.r_[np.arange(99.0), 200.0], np.ones(100), "uniformly"),
        (np.arange(1000.0) * 0.01, np.ones(1000), "constant"),
    ],
)
def test_ssi_cov_refuses_unusable_records(t, y, match):
    with pytest.raises(ValueError, match=match):
        ssi_cov(t, y)


def test_judge_calls_wide_or_open_intervals_unreliable():
    assert judge(Prediction(100.0, 95.0, 106.0, "zw", 4)) == "ok"
    assert judge(Prediction(100.0, 90.0, 106.0, "zw", 4)) == UNRELIABLE
    assert judge(Prediction(100.0, 90.0, 106.0, "zw", 4), max_share=0.2) == "ok"
    assert judge(Prediction(100.0, 95.0, math.inf, "zw", 4)) == UNRELIABLE
    assert judge(Prediction(math.nan, math.nan, math.nan, "zw", 4)) == UNRELIABLE


def test_zw_from_eigenvalue_points_and_its_verdicts():
    """Points carrying the eigenvalues themselves: ZW lands within 0.2 % of the state-space
    flutter speed; tiny standard errors give a narrow interval ("ok"), large ones "unreliable"."""
    from aeroelastic_ros.model.ambient import zw_propagated
    from aeroelastic_ros.model.sweep import ModeEstimate, SpeedPoint, SweepPredictor

    wing0 = load_wing("config/goland.yaml")
    VF = 1.722896609405983
    UF = wing0.speed_for(VF)
    verdicts = []
    for rel_se in (1e-4, 0.3):
        sp = SweepPredictor(n_draws=400)
        for f in (0.6, 0.7, 0.8, 0.9):
            w = wing0.at_speed(f * VF)
            ms = tuple(
                ModeEstimate(
                    m.zeta, rel_se * m.zeta, m.omega, rel_se * m.omega / 50, m.omega_n, ("eig",)
                )
                for m in structural_modes(w)
            )
            sp.add_point(SpeedPoint(w.U_inf, ms, 0, 60.0))
        p = zw_propagated(sp)
        assert abs(p.V_F - UF) < 2e-3 * UF
        verdicts.append(judge(p))
        assert (p.lower <= p.V_F <= p.upper) or math.isnan(p.lower)
    assert verdicts == ["ok", UNRELIABLE]
