"""The exact stepping against an independent integrator, and its independence of the step size.

Reference: scipy's DOP853 at rtol 1e-11 on x' = A x + B u(τ), one integration span per smooth
piece of the load (breakpoints τ₀, τ₀ + τ_p, τ₀ + r τ_p), states continuous across them. Both
routes are checked: the batch :func:`simulate` (modal recurrence) and the per-step
:class:`Stepper` that the simulator node uses.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aeroelastic_ros.model import Blast, Gust1Cos, Stepper, build, simulate
from aeroelastic_ros.model.config import load_wing

T_END = 300.0


@pytest.fixture(scope="module")
def model(config_dir):
    return build(load_wing(f"{config_dir}/paper_section.yaml"))


def reference(model, load, tau):
    """DOP853 solution at the grid τ, one span per smooth piece of the load."""
    cuts = sorted({0.0, T_END, *(p for p in load.breakpoints() if 0.0 < p < T_END)})
    x = np.zeros(model.n)
    out = np.empty((tau.size, model.n))
    scale = 1e-14
    for ta, tb in zip(cuts[:-1], cuts[1:], strict=True):
        mid = 0.5 * (ta + tb)

        def f(t, y, mid=mid):
            u = load.piece(load.start).at(t - load.start) if load.active(mid) else np.zeros(2)
            return model.A @ y + model.B @ u

        sel = (tau >= ta) & (tau <= tb)
        extra = not (sel.any() and tau[sel][-1] == tb)
        t_eval = np.append(tau[sel], tb) if extra else tau[sel]
        sol = solve_ivp(f, (ta, tb), x, method="DOP853", rtol=1e-11, atol=scale, t_eval=t_eval)
        assert sol.success
        out[sel] = sol.y.T[:-1] if extra else sol.y.T
        x = sol.y[:, -1]
    return out


def stepper_history(model, load, h):
    """States on the grid τ_k = k h by Stepper.advance (the node's route)."""
    st = Stepper(model, h)
    st.add_load(load)
    n = int(np.floor(T_END / h + 1e-9)) + 1
    X = np.empty((n, model.n))
    X[0] = st.x
    for k in range(1, n):
        X[k] = st.advance()
    return np.arange(n) * h, X


LOADS = {
    "blast": Blast(amplitude=1.0, tau_p=15.0, r=1.0),
    "n_wave": Blast(amplitude=1.0, tau_p=15.0, r=2.0, tau0=3.0),
    "gust_1cos": Gust1Cos(amplitude=1.0, tau_p=15.0, tau0=2.0),
}


@pytest.mark.parametrize("name", list(LOADS))
def test_stepping_equals_solve_ivp(model, name):
    load = LOADS[name]
    hist = simulate(model, load, T_END, 0.25)
    ref = reference(model, load, hist.tau)
    tau_s, x_s = stepper_history(model, load, 0.25)
    assert np.array_equal(tau_s, hist.tau)
    for i, state in enumerate(model.state_names):
        peak = np.abs(ref[:, i]).max()
        for route, x in (("simulate", hist.x), ("Stepper", x_s)):
            err = np.abs(x[:, i] - ref[:, i]).max()
            assert err <= 1e-8 * peak, (route, state, err, peak)
    # the load factor from the reference states and the right-continuous input
    N_ref = model.outputs(ref, load.value(hist.tau))[:, model.output_index("N")]
    assert np.abs(hist["N"] - N_ref).max() <= 1e-8 * np.abs(N_ref - 1).max()


@pytest.mark.parametrize("name", ["blast", "n_wave", "gust_1cos"])
def test_step_size_independence(model, name):
    """h = 0.01, 0.05, 0.3 and 0.07 (divides neither τ₀ = 2.345 nor τ_p = 15) agree at common τ."""
    base = LOADS[name]
    load = type(base)(**{**base.__dict__, "tau0": 2.345})
    fine = simulate(model, load, T_END, 0.01)
    peak = np.abs(fine.x).max(axis=0)
    for h, stride in ((0.05, 5), (0.3, 30), (0.07, 7)):
        coarse = simulate(model, load, T_END, h)
        n = coarse.tau.size
        idx = np.arange(n) * stride
        ok = idx < fine.tau.size
        np.testing.assert_allclose(coarse.tau[ok], fine.tau[idx[ok]], atol=1e-9)
        err = np.abs(coarse.x[ok] - fine.x[idx[ok]]).max(axis=0)
        assert np.all(err <= 1e-10 * peak), (h, err / peak)


@pytest.mark.parametrize("name", list(LOADS))
def test_stepper_equals_batch_route(model, name):
    """The per-step route at h = 0.07 (not dividing τ₀ = 2.345, τ_p) equals the batch route."""
    base = LOADS[name]
    load = type(base)(**{**base.__dict__, "tau0": 2.345})
    hist = simulate(model, load, T_END, 0.07)
    _, x_s = stepper_history(model, load, 0.07)
    peak = np.abs(hist.x).max(axis=0)
    assert np.all(np.abs(x_s - hist.x).max(axis=0) <= 1e-10 * peak)


def test_mid_run_change_keeps_physical_state(model):
    """set_model to another V or Λ: ξ, α, ḣ = U ξ', α̇ = (U/b) α' and the lag states continue."""
    st = Stepper(model, 0.1)
    st.add_load(Blast(1.0, 15.0, 2.0))
    for _ in range(100):
        st.advance()
    w = model.wing
    before = st.x.copy()
    phys = before[0:2].copy(), before[2:4] * w.U
    for new in (w.replace(speed=1.3), w.replace(sweep_deg=30.0)):
        m2 = build(new)
        st.set_model(m2)
        assert np.array_equal(st.x[0:2], phys[0])
        np.testing.assert_allclose(st.x[2:4] * new.U, phys[1], rtol=1e-15)
        assert np.array_equal(st.x[4:], before[4:])
        st.model = model  # back, for the next case
        st.x = before.copy()
    # and the run continues from there exactly like a fresh stepper from that state
    m2 = build(w.replace(speed=1.3))
    st.set_model(m2)
    x0, tau0 = st.x.copy(), st.tau
    fresh = Stepper(m2, 0.1, x0=x0, tau0=tau0)
    fresh.add_load(Blast(1.0, 15.0, 2.0))
    for _ in range(50):
        a, b = st.advance(), fresh.advance()
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)
