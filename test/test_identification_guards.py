"""The matrix pencil never hangs: every window returns a result or a refusal with a reason.

Each identification runs in a forked worker process that measures its own wall time; the test
process waits for it a bounded time, so a hang fails the test instead of stopping the suite
(issue 20: three exact zeros at the end of a decay gave a pole |z| = 2.4e9 whose Vandermonde
matrix overflowed, and LAPACK's least squares on it never returned). Warnings are errors in the
worker: an overflow on the way to a result fails the test too.
"""

from __future__ import annotations

import math
import multiprocessing
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from aeroelastic_ros.model import make_wing
from aeroelastic_ros.model.identification import (
    IdentificationRefused,
    matrix_pencil,
    residues,
    vandermonde,
)
from aeroelastic_ros.model.synthetic import blast_decay

BOUND_S = 5.0  # wall time an identification may take in the worker (it takes ~10 ms)
WAIT_S = 60.0  # how long the test waits for the worker's answer before calling it a hang


def _serve(conn) -> None:
    warnings.simplefilter("error")
    while True:
        msg = conn.recv()
        if msg is None:
            return
        t, x, kw = msg
        t0 = time.perf_counter()
        try:
            r = matrix_pencil(t, x, **kw)
            modes = [(m.zeta, m.omega_rad_s, m.omega_n_rad_s, m.amplitude, m.zeta_se)
                     for m in r.modes]  # fmt: skip
            out = ("result", modes, r.notes, r.residual_rms)
        except IdentificationRefused as e:
            out = ("refused", str(e))
        except Exception as e:  # anything else is a defect: reported, not hidden
            out = ("error", f"{type(e).__name__}: {e}")
        conn.send((out, time.perf_counter() - t0))


class BoundedWorker:
    """A forked process that runs matrix_pencil; :meth:`run` fails on a hang (and restarts)."""

    def __init__(self):
        self._start()

    def _start(self):
        ctx = multiprocessing.get_context("fork")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child,), daemon=True)
        self.proc.start()

    def run(self, t, x, **kw):
        self.conn.send((np.asarray(t), np.asarray(x), kw))
        if not self.conn.poll(WAIT_S):
            self.proc.kill()
            self.proc.join()
            self._start()
            pytest.fail(f"matrix_pencil did not return within {WAIT_S:g} s ({kw})")
        out, wall = self.conn.recv()
        assert wall < BOUND_S, f"matrix_pencil took {wall:.2f} s ({kw})"
        assert out[0] != "error", out[1]
        if out[0] == "refused":
            assert out[1].startswith(("matrix_pencil:", "identification:")), out[1]
            assert "\n" not in out[1] and len(out[1]) < 300
        else:
            for mode in out[1]:
                assert all(math.isfinite(v) for v in mode[:4]), mode
            assert math.isfinite(out[3])
        return out

    def close(self):
        self.conn.send(None)
        self.proc.join(5.0)
        if self.proc.is_alive():
            self.proc.kill()


@pytest.fixture(scope="module")
def worker():
    w = BoundedWorker()
    yield w
    w.close()


@pytest.fixture(scope="module")
def issue20_decay():
    t, xi, _ = blast_decay(make_wing({"speed_m_s": 82.3234017391735}), duration_s=1.5, dt=1e-3)
    return t, xi


# --- the reproducers of issue 20 ---------------------------------------------------------------
def test_three_zeros_at_the_end_of_a_decay_are_refused_not_a_hang(worker, issue20_decay):
    t, xi = issue20_decay
    x = xi.copy()
    x[-3:] = 0
    out = worker.run(t, x, n_modes=2, n_boot=0)  # before the fix: never returned
    assert out[0] == "refused" and "3 identical samples in a row" in out[1]
    assert "reset to rest" in out[1]


def test_without_the_repeat_check_the_spurious_pole_is_dropped(worker, issue20_decay):
    """The pole guard on its own: the pencil of the same window still returns, the pole of the
    zeros (|z| ~ 2.4e9) dropped with a note, and the modes of the clean decay."""
    t, xi = issue20_decay
    clean = worker.run(t, xi, n_modes=2, n_boot=0)
    assert clean[0] == "result" and len(clean[1]) == 2
    for zeros in (3, 8, 30):
        x = xi.copy()
        x[-zeros:] = 0
        out = worker.run(t, x, n_modes=2, n_boot=0, max_repeats=None)
        assert out[0] == "result", out
        assert any("spurious pole" in n for n in out[2]), out[2]
        got = sorted(out[1], key=lambda m: m[1])
        ref = sorted(clean[1], key=lambda m: m[1])
        for a, b in zip(got, ref, strict=True):
            assert a[0] == pytest.approx(b[0], abs=1e-4)  # ζ
            assert a[1] == pytest.approx(b[1], rel=1e-5)  # ω


def test_thirty_zeros_are_refused_with_a_reason_not_an_svd_failure(worker, issue20_decay):
    t, xi = issue20_decay
    x = xi.copy()
    x[-30:] = 0
    out = worker.run(t, x, n_modes=2, n_boot=50, seed=1)
    assert out[0] == "refused" and "30 identical samples" in out[1], out


@pytest.mark.parametrize("scale", [1e300, 1e-300, 1e-310])
def test_a_decay_at_any_scale_identifies_as_at_unit_scale(worker, issue20_decay, scale):
    """Before the fix a decay scaled by 1e300 returned modes (nan, nan)."""
    t, xi = issue20_decay
    ref = worker.run(t, xi, n_modes=2, n_boot=20, seed=3)
    out = worker.run(t, xi * scale, n_modes=2, n_boot=20, seed=3)
    assert out[0] == "result" and len(out[1]) == 2
    rel = 1e-9 if scale >= 1e-300 else 1e-3  # 1e-310 is subnormal: fewer digits
    for a, b in zip(out[1], ref[1], strict=True):
        assert a[0] == pytest.approx(b[0], rel=rel) and a[1] == pytest.approx(b[1], rel=rel)
        assert a[3] == pytest.approx(b[3] * scale, rel=rel)


def test_the_vandermonde_matrix_refuses_a_pole_that_would_overflow():
    y = np.cos(0.3 * np.arange(200.0))
    with pytest.raises(IdentificationRefused, match="spurious pole"):
        vandermonde(np.array([2.4e9, 0.9]), 200)
    with pytest.raises(IdentificationRefused, match="spurious pole"):
        residues(y, np.array([np.exp(0.3j), 2.4e9]))
    with pytest.raises(IdentificationRefused, match="not finite"):
        residues(np.r_[y[:-1], np.inf], np.array([np.exp(0.3j), np.exp(-0.3j)]))
    assert np.isfinite(vandermonde(np.array([1.05, 0.5j]), 200)).all()  # 1.05^199 = 1.6e4


def test_the_sweep_refuses_the_reset_window_with_its_reason(issue20_decay):
    from aeroelastic_ros.model.sweep import SweepPredictor

    t, xi = issue20_decay
    x = xi.copy()
    x[-3:] = 0
    with pytest.raises(ValueError, match="identical samples in a row") as e:
        SweepPredictor(n_boot=0, n_draws=0).identify(82.3234017391735, t, x)
    assert "\n" not in str(e.value)


# --- property-based: every window returns in bounded time or is refused with a reason -------
KINDS = ("decay", "growing", "noise", "constant", "steps", "two_modes")


@st.composite
def windows(draw):
    kind = draw(st.sampled_from(KINDS))
    n = draw(st.one_of(st.integers(2, 40), st.integers(40, 3000)))
    dt = draw(st.sampled_from([1e-4, 1e-3, 4e-3, 0.05]))
    t = 1.7 + dt * np.arange(n)
    tt = t - t[0]
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    w = draw(st.floats(0.5, 2000.0))
    if kind == "decay":
        x = np.exp(-draw(st.floats(0.0, 0.5)) * w * tt) * np.cos(w * tt + draw(st.floats(0, 6)))
    elif kind == "growing":
        with np.errstate(over="ignore", invalid="ignore"):
            x = np.exp(draw(st.floats(0.0, 50.0)) * tt) * np.sin(w * tt)
    elif kind == "noise":
        x = rng.standard_normal(n)
    elif kind == "constant":
        x = np.full(n, draw(st.floats(-1e3, 1e3)))
    elif kind == "steps":
        x = np.repeat(rng.normal(size=n // 7 + 1), 7)[:n]
    else:
        x = np.cos(w * tt) * np.exp(-0.01 * w * tt) + 0.3 * np.cos(2.7 * w * tt)
    if draw(st.booleans()):
        x = x + draw(st.floats(0.0, 0.5)) * rng.standard_normal(n)  # measurement noise
    with np.errstate(over="ignore", invalid="ignore"):  # beyond the float range: inf, refused
        x = x * 10.0 ** draw(st.integers(-300, 300))
    corrupt = draw(st.sampled_from(["none", "none", "nan", "inf", "zeros", "huge"]))
    if corrupt != "none" and n > 1:
        i = draw(st.integers(0, n - 1))
        if corrupt == "nan":
            x[i] = math.nan
        elif corrupt == "inf":
            x[i] = -math.inf
        elif corrupt == "zeros":
            x[i:] = 0.0
        else:
            x[i] = 1e308
    kw = {"n_boot": draw(st.sampled_from([0, 0, 20])), "seed": 0}
    if draw(st.booleans()):
        kw["n_modes"] = draw(st.integers(1, 3))
    if draw(st.booleans()):
        kw["max_repeats"] = None  # the pole and LAPACK guards alone
    return t, x, kw


@settings(
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(windows())
def test_every_window_returns_in_bounded_time_or_is_refused_with_a_reason(worker, window):
    t, x, kw = window
    out = worker.run(t, x, **kw)
    event(
        out[0] if out[0] == "result" else "".join(c for c in out[1][:40] if not c.isdigit())
    )  # --hypothesis-show-statistics
    if not np.isfinite(x).all():
        assert out[0] == "refused" and "finite" in out[1]
