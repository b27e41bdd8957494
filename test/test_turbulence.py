"""Continuous turbulence (model/turbulence.py, docs/turbulence.md): spectra, filters, the π/dt
scaling, seeding, and its entry into the simulator through the Küssner states.

The long verification (5 seeds x 600 s) is scripts/turbulence-check; here shorter records with
tolerances set from their own standard errors (a shorter scale length, so that 4 x 100 s holds
many correlation times), and the same check shown failing for the 1/dt variance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from aeroelastic_ros.core.simulation import SimulationCore, turbulence_of
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.statespace import OUTPUTS
from aeroelastic_ros.model.turbulence import (
    FT,
    GustGenerator,
    Turbulence,
    campbell_error,
    sigma_w_mil_f_8785c,
    white_noise,
)
from aeroelastic_ros.model.turbulence_check import check_records, exact_errors, sigma_se

V, DT = 100.0, 1e-3


def test_presets_are_mil_f_8785c_at_3750_ft():
    # Fig. 7 at 3750 ft: 7.4 / 10.6 / 23.0 ft/s (probability of exceedance 1e-2, 1e-3, 1e-5)
    for sev, ft_s in (("light", 7.4), ("moderate", 10.6), ("severe", 23.0)):
        assert Turbulence.preset(sev).sigma_w_m_s == pytest.approx(ft_s * FT, rel=1e-12)
    assert Turbulence.preset("moderate").scale_length_m == pytest.approx(1750 * FT)
    assert Turbulence.preset("moderate", "von_karman").scale_length_m == pytest.approx(2500 * FT)
    assert sigma_w_mil_f_8785c("severe", 7500 * FT) == pytest.approx(23.6 * FT)
    with pytest.raises(ValueError, match="turbulence_preset"):
        Turbulence.preset("extreme")
    with pytest.raises(ValueError, match="altitude_m"):
        sigma_w_mil_f_8785c("light", 100.0)
    with pytest.raises(ValueError, match="sigma_w_m_s"):
        Turbulence("dryden", -1.0)
    with pytest.raises(ValueError, match="turbulence"):
        Turbulence("gaussian", 1.0)


@pytest.mark.parametrize("kind", ["dryden", "von_karman"])
def test_spectra_integrate_to_sigma_squared(kind):
    t = Turbulence(kind, 2.0, 300.0)
    exact = quad(lambda w: float(t.spectrum(w, V)), 0, np.inf, limit=400)[0]
    assert exact == pytest.approx(4.0, rel=2e-5)  # 1.339 is von Kármán's rounded constant
    filt = quad(lambda w: float(t.filter_spectrum(w, V)), 0, np.inf, limit=400)[0]
    assert filt == pytest.approx(t.filter_variance(V), rel=1e-6)


def test_dryden_filter_is_its_spectrum_and_campbell_has_the_stated_error():
    t = Turbulence("dryden", 1.5, 533.4)
    om = np.geomspace(1e-3, 1e3, 50)
    assert np.allclose(t.filter_spectrum(om, V), t.spectrum(om, V), rtol=1e-10)
    assert t.filter_variance(V) == pytest.approx(1.5**2, rel=1e-10)
    # Campbell's filter against the exact von Kármán spectrum (docs/turbulence.md): exact at
    # low frequency, +10 % near ωT = 10, then below as ω^(1/3): 0.82 at ωT = 51, 0.31 at 1020
    L = 762.0
    T = 1.339 * L / V
    err = campbell_error(np.array([0.1, 10.0, 51.0, 1020.0]) / T, V, L)
    assert err == pytest.approx([1.0, 1.101, 0.816, 0.305], abs=0.002)
    vk = Turbulence("von_karman", 1.0, L)
    assert vk.filter_variance(V) == pytest.approx(0.9815, abs=1e-4)  # σ 0.93 % below σ_w


@pytest.mark.parametrize("kind", ["dryden", "von_karman"])
def test_discretisation_is_exact_for_the_held_noise(kind):
    spec, var = exact_errors(Turbulence(kind, 3.0, 533.4), V, DT)
    assert spec < 2e-3  # the hold's sinc² and aliasing at 100 rad/s, dt = 1 ms
    assert abs(var) < 1e-6


def test_same_seed_same_samples_however_requested():
    t = Turbulence("von_karman", 2.0, 762.0, seed=42)
    a = GustGenerator(t, DT, V).samples(10_000)
    g = GustGenerator(t, DT, V)
    parts = [g.samples(1), g.samples(4095), [g.next() for _ in range(700)], g.samples(5204)]
    assert np.array_equal(a, np.concatenate([np.atleast_1d(p) for p in parts]))
    assert not np.array_equal(a, GustGenerator(Turbulence("von_karman", 2.0, 762.0, 43), DT, V)
                              .samples(10_000))  # fmt: skip
    z = white_noise(7, 4000, 300)
    assert np.array_equal(z, white_noise(7, 0, 4300)[4000:])


def _short(kind, generator=None):
    t = Turbulence(kind, 2.0, 100.0)
    return t, check_records(t, V, DT, (11, 12, 13, 14), 100.0, band_se=0.05, generator=generator)


@pytest.mark.parametrize("kind", ["dryden", "von_karman"])
def test_welch_psd_and_sigma_of_short_records(kind):
    t, r = _short(kind)
    se_sigma = sigma_se(t, V, 100.0) / 2  # four records pooled
    assert abs(r.sigma_pooled / r.sigma_filter - 1) < 4 * se_sigma  # ≈ 11 %
    assert r.worst_band < 0.25  # 5 standard errors of 5 % per band
    assert len(r.rows) >= 6


def test_the_check_fails_with_the_1_over_dt_variance():
    class OneOverDt(GustGenerator):  # noise N(0, 1/dt) instead of N(0, π/dt)
        NOISE_VAR_DT = 1.0

    t, r = _short("dryden", lambda tt: OneOverDt(tt, DT, V))
    assert r.sigma_pooled / r.sigma_filter == pytest.approx(1 / math.sqrt(math.pi), rel=0.12)
    assert abs(r.sigma_pooled / r.sigma_filter - 1) > 4 * sigma_se(t, V, 100.0) / 2
    assert r.worst_band > 0.25


# ---- in the simulator --------------------------------------------------------------------
WING = "config/goland.yaml"


def test_simulator_parameters_give_the_turbulence():
    t = turbulence_of({"turbulence": "von_karman", "turbulence_preset": "severe"})
    assert (t.kind, t.sigma_w_m_s, t.scale_length_m) == ("von_karman", 23.0 * FT, 2500 * FT)
    t = turbulence_of({"turbulence": "dryden", "sigma_w_m_s": 1.5, "scale_length_m": 200.0,
                       "turbulence_seed": 9})  # fmt: skip
    assert (t.kind, t.sigma_w_m_s, t.scale_length_m, t.seed) == ("dryden", 1.5, 200.0, 9)
    assert not turbulence_of({}).on


def test_the_gust_enters_through_the_kussner_states():
    """The simulator's response to its own turbulence against scipy's lsim (an independent
    integrator, linear interpolation of the input) of the model's (A, B) in τ, w_G = w_g/U."""
    from scipy.signal import lsim

    wing = load_wing(WING)
    core = SimulationCore(wing, 1_000_000, turbulence=Turbulence("dryden", 3.0, 533.4, 3))
    n = 3000
    w = [core.w_g] + [None] * n
    Y = [core.outputs()]
    for k in range(n):
        Y.append(core.advance()[1])
        w[k + 1] = core.w_g
    w, Y = np.array(w), np.array(Y)
    assert np.array_equal(w, GustGenerator(core.turbulence, DT, wing.U_inf).samples(n + 1))
    m = core.stepper.model
    tau = np.arange(n + 1) * core.stepper.h
    u = np.column_stack([np.zeros(n + 1), w / wing.U])
    _, y, _ = lsim((m.A, m.B, m.C, m.D), u, tau, interp=True)
    y += m.y0
    xi = OUTPUTS.index("xi")
    scale = np.abs(y[:, xi]).max()
    assert scale > 1e-4  # the wing does move
    assert np.abs(Y[:, xi] - y[:, xi]).max() < 1e-6 * scale


def test_batch_and_per_sample_flights_agree_bit_for_bit_in_turbulence():
    from aeroelastic_ros.contracts import Event

    wing = load_wing(WING)
    turb = Turbulence("von_karman", 5.0, 762.0, 11)
    ev = Event("b1", "blast", 0.02, t_start=0.5, tau_p=15.0)
    a = SimulationCore(wing, 1_000_000, turbulence=turb)
    b = SimulationCore(wing, 1_000_000, turbulence=turb)
    assert a.submit(ev).accepted and b.submit(ev).accepted
    ya = np.array([a.advance()[1] for _ in range(2500)])
    wa = a.w_g
    yb, wb = [], []
    while b.k < 2500:
        st, y = b.advance_many(min(900, 2500 - b.k))
        if st.size == 0:
            y, w = b.advance()[1][None], [b.w_g]
        else:
            w = b.w_block
        yb += list(y)
        wb += list(w)
    assert np.array_equal(ya, np.array(yb))
    assert wb[-1] == wa and len(wb) == 2500


def test_intensity_and_switch_while_running():
    wing = load_wing(WING)
    core = SimulationCore(wing, 1_000_000, turbulence=Turbulence("dryden", 2.0, 533.4, 1))
    for _ in range(100):
        core.advance()
    ref = GustGenerator(Turbulence("dryden", 1.0, 533.4, 1), DT, wing.U_inf).samples(301)
    assert core.w_g == pytest.approx(2.0 * ref[100], rel=1e-12)
    core.set_turbulence(Turbulence("dryden", 4.0, 533.4, 1))  # the same field, stronger
    for _ in range(100):
        core.advance()
    assert core.w_g == pytest.approx(4.0 * ref[200], rel=1e-12)
    core.set_turbulence(Turbulence())  # off: still air, no gust messages
    core.advance()
    assert not core.gust_on and core.w_g == 0.0


def test_the_command_line_offers_the_models_presets_and_kinds():
    from aeroelastic_ros import cli
    from aeroelastic_ros.model import turbulence

    assert cli.TURBULENCE_PRESETS == turbulence.SEVERITIES
    assert cli.TURBULENCE_KINDS == tuple(k for k in turbulence.KINDS if k != "none")
