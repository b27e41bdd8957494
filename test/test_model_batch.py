"""The batch route of :func:`simulate` (model/batch.py: real modal basis, one block) against the
per-step :class:`Stepper` and against a plain complex modal recurrence written out here.

The batch route runs the recurrence in the real basis [v_r, Re v_c, Im v_c] with one complex
filter per conjugate pair; the reference below filters every complex eigenvalue separately with
a Python loop, so a slip in the pairing, the basis or the buffer layout shows up as a mismatch.
"""

import numpy as np
import pytest

from aeroelastic_ros.model import Blast, Gust1Cos, GustSharp, build, simulate
from aeroelastic_ros.model.batch import simulate_stepwise
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.stepping import _add_forcing, _discrete

LOADS = {
    "blast": Blast(amplitude=1.0, tau_p=15.0, r=1.0, tau0=1.234),
    "sonic_boom": Blast(amplitude=0.5, tau_p=10.0, r=2.0),
    "gust_1cos": Gust1Cos(amplitude=0.02, tau_p=12.0, tau0=0.5),
    "gust_sharp": GustSharp(amplitude=0.01, tau0=3.0),
}


@pytest.fixture(scope="module", params=["goland", "paper_section"])
def model(request, config_dir):
    return build(load_wing(f"{config_dir}/{request.param}.yaml"))


def complex_modal(model, load, n, h, x0):
    """x_{k+1} = Φ x_k + F_k per complex eigenvalue, by a Python loop (slow, obvious)."""
    lam, V = np.linalg.eig(model.A)
    F = np.zeros((n - 1, model.n))
    U = np.zeros((n, 2))
    _add_forcing(F, U, load, _discrete(model, h), model, np.arange(n) * h, h)
    Vinv = np.linalg.inv(V)
    z = np.empty((n, model.n), complex)
    z[0] = Vinv @ x0
    mu = np.exp(lam * h)
    for k in range(n - 1):
        z[k + 1] = mu * z[k] + Vinv @ F[k]
    return (z @ V.T).real, U


@pytest.mark.parametrize("name", list(LOADS))
def test_batch_equals_complex_recurrence_and_stepper(model, name):
    load, h, tau_end = LOADS[name], 0.07, 80.0
    x0 = 1e-3 * np.linspace(1.0, -1.0, model.n)  # every mode excited from the start
    hist = simulate(model, load, tau_end, h, x0=x0)
    n = hist.tau.size
    ref_x, ref_u = complex_modal(hist.model, load, n, h, x0)
    peak = np.abs(ref_x).max(axis=0) + 1e-300
    assert np.all(np.abs(hist.x - ref_x).max(axis=0) <= 1e-12 * peak.max())
    np.testing.assert_array_equal(hist.u, ref_u)
    step = simulate_stepwise(hist.model, [load], n, h, x0)
    assert np.all(np.abs(hist.x - step.x).max(axis=0) <= 1e-10 * peak.max())
    y_ref = hist.model.outputs(ref_x, ref_u)
    scale = np.abs(y_ref).max(axis=0) + 1e-300
    assert np.all(np.abs(hist.y - y_ref).max(axis=0) <= 1e-11 * scale)


def test_batch_arrays_are_views_of_one_block(model):
    """x, u and y are disjoint views of one allocation: nothing else of size (n, ·) is kept."""
    hist = simulate(model, LOADS["blast"], 30.0, 0.05)
    assert hist.x.base is not None and hist.x.base is hist.u.base is hist.y.base
    assert not np.shares_memory(hist.x, hist.y) and not np.shares_memory(hist.u, hist.y)
    assert hist.x.shape == (hist.tau.size, model.n) and hist.u.shape == (hist.tau.size, 2)
    assert np.isfinite(hist.y).all() and hist.y.shape == (hist.tau.size, model.C.shape[0])


def test_free_tail_powers_are_exact_to_rounding():
    """The free tail's scale · e^{λh k}, k = 1 … m, against e^{λh k} in extended precision and
    against the filter's own recursion run here in a loop: both within ~2e-13 of the exact
    value after 12000 steps (the rounding of the phase k Im λh), neither drifting further."""
    from aeroelastic_ros.model.batch import _powers

    lh = np.log(np.array([0.999 * np.exp(0.3j), np.exp(-0.02 + 0.05j), 1.0001 + 0j]))
    scale = np.array([1.0, -2.0 + 0.5j, 1e-3])
    for m in (0, 1, 2, 63, 64, 65, 1000, 12001):
        P = _powers(lh, m, scale)
        k = np.arange(1, m + 1, dtype=np.longdouble)[:, None]
        exact = np.exp(k * lh.astype(np.clongdouble)) * scale
        loop = np.empty((m, 3), complex)
        z = scale.copy()
        for j in range(m):
            z = z * np.exp(lh)
            loop[j] = z
        assert P.shape == (m, 3)
        for got in (P, loop):
            assert np.all(np.abs(got - exact) <= 1e-12 * np.abs(exact))
    real = _powers(np.log(np.array([0.5, 0.99])), 50, np.ones(2))
    assert real.dtype == float and np.allclose(real[:, 0], 0.5 ** np.arange(1, 51), rtol=1e-14)
