"""Damping identification from free decays: matrix pencil (with bootstrap intervals), log dec."""

from __future__ import annotations

import ctypes
import glob
import math
import os

import numpy as np
import pytest
import scipy

from aeroelastic_ros.model.identification import log_decrement, matrix_pencil, select_order


def _single_thread_blas():
    """OpenBLAS threads only contend on this shared 2-core machine (100x slower SVDs)."""
    for mod in (np, scipy):
        libs = os.path.join(os.path.dirname(os.path.dirname(mod.__file__)), mod.__name__ + ".libs")
        for path in glob.glob(os.path.join(libs, "*openblas*")):
            lib = ctypes.CDLL(path)
            for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads"):
                if hasattr(lib, name):
                    getattr(lib, name)(1)
                    break


_single_thread_blas()

DT = 1e-3
TRUE = [(1.0, 50.0, 0.02, 0.3), (0.6, 120.0, 0.05, 1.0)]  # amplitude, ω_n, ζ, phase


def decay(t, specs, offset=0.0):
    x = np.full_like(t, offset)
    for a, w, z, ph in specs:
        x += a * np.exp(-z * w * t) * np.cos(w * math.sqrt(1 - z * z) * t + ph)
    return x


def by_frequency(result):
    return sorted(result.modes, key=lambda m: m.omega_n_rad_s)


def test_noiseless_two_modes_are_recovered_exactly():
    t = DT * np.arange(3000)
    r = matrix_pencil(t, decay(t, TRUE), n_boot=0)
    assert r.order == 4 and r.decimation > 1 and not r.real_poles
    for m, (a, w, z, ph) in zip(by_frequency(r), TRUE, strict=True):
        assert abs(m.zeta - z) < 1e-3 and m.zeta == pytest.approx(z, abs=1e-9)
        assert m.omega_n_rad_s == pytest.approx(w, rel=1e-9)
        assert m.omega_rad_s == pytest.approx(w * math.sqrt(1 - z * z), rel=1e-9)
        assert m.amplitude == pytest.approx(a, rel=1e-8)  # boxcar decimation undone exactly
        assert m.phase == pytest.approx(ph, abs=1e-8)
        assert m.sigma == pytest.approx(-z * w)
    assert r.residual_rms < 1e-9
    assert r.dominant().omega_n_rad_s == pytest.approx(50.0)  # least damped


def test_an_offset_is_a_real_pole_and_the_window_may_start_anywhere():
    t = 7.25 + DT * np.arange(2500)  # amplitudes refer to t[0]
    x = decay(t - t[0], TRUE, offset=0.3)
    r = matrix_pencil(t, x, n_boot=0)
    assert r.order == 5 and r.t0 == 7.25
    assert len(r.real_poles) == 1
    rate, amp = r.real_poles[0]
    assert abs(rate) < 1e-6 and amp == pytest.approx(0.3, rel=1e-6)
    assert [m.zeta for m in by_frequency(r)] == pytest.approx([0.02, 0.05], abs=1e-8)


def test_explicit_order_and_singular_value_gap():
    t = DT * np.arange(3000)
    r = matrix_pencil(t, decay(t, TRUE), order=2, n_boot=0)
    assert r.order == 2 and len(r.modes) == 1
    sv = r.singular_values
    assert select_order(sv, 12) == 4 and sv[3] / sv[4] > 1e8
    with pytest.raises(ValueError, match="order must lie in"):
        matrix_pencil(t, decay(t, TRUE), order=500, n_boot=0)


def _noisy(seed, snr_db=20.0):
    rng = np.random.default_rng(seed)
    specs = [(a, w, z, rng.uniform(0, 2 * math.pi)) for a, w, z, _ in TRUE]
    t = DT * np.arange(3000)
    x = decay(t, specs)
    sd = math.sqrt(np.mean(x * x)) / 10 ** (snr_db / 20)
    return t, x + rng.normal(0.0, sd, x.size)


def test_twenty_db_two_modes_within_0005():
    for seed in range(20):
        t, x = _noisy(seed)
        r = matrix_pencil(t, x, n_modes=2, n_boot=0)
        assert len(r.modes) == 2, seed
        for m, (_, w, z, _) in zip(by_frequency(r), TRUE, strict=True):
            assert abs(m.zeta - z) < 0.005, (seed, m)
            assert m.omega_n_rad_s == pytest.approx(w, rel=0.01)


def test_gap_selection_finds_both_modes_at_twenty_db():
    t, x = _noisy(99)
    assert matrix_pencil(t, x, n_boot=0).order == 4


def test_bootstrap_intervals_cover_the_truth_at_about_their_rate():
    """95 % intervals, 40 noisy windows, two modes: coverage >= 80 %, SE matches the scatter."""
    cover, err, se = np.zeros(2), [], []
    for seed in range(40):
        t, x = _noisy(seed)
        r = matrix_pencil(t, x, n_modes=2, n_boot=100, seed=seed)
        assert r.n_boot >= 90
        ms = by_frequency(r)
        for i, (m, (_, _, z, _)) in enumerate(zip(ms, TRUE, strict=True)):
            lo, hi = m.zeta_ci
            assert lo < m.zeta < hi and m.zeta_se > 0
            cover[i] += lo <= z <= hi
        err.append([m.zeta - z for m, (_, _, z, _) in zip(ms, TRUE, strict=True)])
        se.append([m.zeta_se for m in ms])
    assert (cover / 40 >= 0.8).all(), cover / 40
    rmse = np.sqrt(np.mean(np.square(err), axis=0))
    assert np.all((0.6 < rmse / np.mean(se, axis=0)) & (rmse / np.mean(se, axis=0) < 1.6))


def test_bootstrap_is_reproducible_and_noiseless_intervals_are_tight():
    t, x = _noisy(5)
    a = matrix_pencil(t, x, n_modes=2, n_boot=30, seed=1)
    b = matrix_pencil(t, x, n_modes=2, n_boot=30, seed=1)
    assert [m.zeta_ci for m in a.modes] == [m.zeta_ci for m in b.modes]
    t = DT * np.arange(3000)
    r = matrix_pencil(t, decay(t, TRUE), n_boot=30, seed=1)
    assert all(m.zeta_se < 1e-6 and m.zeta_ci[0] <= m.zeta <= m.zeta_ci[1] for m in r.modes)


def test_non_uniform_sampling_is_interpolated_with_a_note():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 3.0, 3000))
    r = matrix_pencil(t, decay(t, TRUE), n_modes=2, n_boot=0)
    assert any("non-uniform" in n for n in r.notes)
    assert [m.zeta for m in by_frequency(r)] == pytest.approx([0.02, 0.05], abs=2e-3)


@pytest.mark.parametrize(
    "t, x, match",
    [
        (np.arange(10.0), np.arange(9.0), "same length"),
        (np.arange(10.0), np.r_[np.arange(9.0), np.nan], "finite"),
        (np.arange(5.0), np.arange(5.0), "at least 8 samples"),
        (np.r_[0.0, 0.0, np.arange(2.0, 20.0)], np.arange(20.0), "strictly increasing"),
    ],
)
def test_bad_windows_are_refused_in_one_line(t, x, match):
    with pytest.raises(ValueError, match=match) as e:
        matrix_pencil(t, x, n_boot=0)
    assert "\n" not in str(e.value)


# --- logarithmic decrement ----------------------------------------------------------------


def test_log_decrement_single_mode():
    t = DT * np.arange(4000)
    m = log_decrement(t, decay(t, [(2.0, 40.0, 0.015, 0.4)]))
    assert m.zeta == pytest.approx(0.015, abs=2e-4)
    assert m.omega_rad_s == pytest.approx(40.0 * math.sqrt(1 - 0.015**2), rel=2e-3)
    assert m.amplitude == pytest.approx(2.0, rel=0.02)


def test_log_decrement_after_band_separation_and_its_interval():
    hits = 0
    for seed in range(30):
        t, x = _noisy(seed, snr_db=30.0)
        m = log_decrement(t, x, band=(30.0, 80.0))
        assert abs(m.zeta - 0.02) < 0.002, seed
        hits += m.zeta_ci[0] <= 0.02 <= m.zeta_ci[1]
    assert hits >= 20  # the band-pass adds a small bias; the interval is the regression's own
    with pytest.raises(ValueError, match="band"):
        log_decrement(t, x, band=(80.0, 30.0))
    with pytest.raises(ValueError, match="fewer than 4 peaks"):
        log_decrement(t[:60], x[:60])
