"""The cubic-stiffness step (model/stepping.py ``_cubic_step``): a Newton solve with the analytic
Jacobian in place of the fixed point of up to 50 numpy iterations it replaced (issue 20).

Checked against two independent routes: that old fixed point (written out here, as it was) step
by step, and scipy's DOP853 at rtol 1e-12 on the same ODE x' = A x + B_nl (−f_c(x)) through the
growth into the Goland wing's limit cycle, where the step must converge as h².
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.statespace import build
from aeroelastic_ros.model.stepping import Stepper

ROOT = Path(__file__).resolve().parent.parent


def _cubic_goland(speed=145.0, cubic=30.0):
    wing = load_wing(str(ROOT / "config" / "goland.yaml")).replace(speed_m_s=speed,
                                                                    cubic_pitch=cubic)  # fmt: skip
    return build(wing)


def _fixed_point_step(st: Stepper) -> np.ndarray:
    """The step as it was before the Newton solve: iterate x₁ = base + G1n (f(x₁) − f₀) / h."""
    d, m, h = st.disc, st.model, st.h
    f0 = m.cubic_force(st.x)
    base = d.Phi @ st.x + d.G0n @ f0
    x1 = base
    for _ in range(50):
        x_new = base + d.G1n @ ((m.cubic_force(x1) - f0) / h)
        if np.max(np.abs(x_new - x1)) <= 1e-14 * (1.0 + np.max(np.abs(x_new))):
            x1 = x_new
            break
        x1 = x_new
    st.x = x1
    return x1


CASES = [
    ("paper_section.yaml", {"cubic_pitch": 20.0}, 0.05),
    ("goland.yaml", {"cubic_pitch": 30.0, "speed_m_s": 145.0}, 0.159),
    ("goland.yaml", {"cubic_plunge": 50.0, "cubic_pitch": 30.0, "speed_m_s": 160.0}, 0.17),
]


@pytest.mark.parametrize("cfg, cubic, h", CASES)
def test_newton_step_is_the_old_fixed_point(cfg, cubic, h):
    model = build(load_wing(str(ROOT / "config" / cfg)).replace(**cubic))
    x0 = np.full(model.n, 5e-2)
    old, new = Stepper(model, h, x0=x0), Stepper(model, h, x0=x0)
    ref = np.array([_fixed_point_step(old).copy() for _ in range(5000)])
    X, _ = new.run(5000)
    scale = np.abs(ref).max()
    assert scale > 1e-2 and np.all(np.isfinite(X))  # a large orbit, not a decay to rest
    assert np.abs(X - ref).max() <= 1e-12 * scale


def test_newton_step_converges_as_h_squared_to_an_independent_integrator():
    m = _cubic_goland()
    x0 = np.zeros(m.n)
    x0[1] = 0.02  # α = 0.02 rad: past flutter it grows into the limit cycle
    T = 400.0
    sol = solve_ivp(lambda t, x: m.A @ x + m.B_nl @ m.cubic_force(x), (0.0, T), x0,
                    method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)  # fmt: skip
    errs = []
    for h in (0.04, 0.02):
        n = int(round(T / h))
        X, Y = Stepper(m, h, x0=x0).run(n)
        ref = sol.sol(h * np.arange(1, n + 1)).T
        amp = np.abs(ref[-n // 10 :, 1]).max()
        errs.append(np.abs(X[:, :2] - ref[:, :2]).max() / amp)
        assert np.array_equal(Y[:, 1], X[:, 1])  # the α output is the state
    assert amp > 0.03  # a limit cycle of a few degrees, not a decay
    assert errs[1] < 1e-5
    assert 3.5 < errs[0] / errs[1] < 4.5  # second order


def test_run_and_advance_agree_bit_for_bit_in_the_limit_cycle_with_a_blast():
    from aeroelastic_ros.model.loads import Blast

    m = _cubic_goland()
    a, b = (Stepper(m, 0.159, x0=np.full(m.n, 1e-2)) for _ in range(2))
    for st in (a, b):
        st.add_load(Blast(amplitude=0.02, tau_p=15.0, tau0=10.0))
    ref = [(a.advance().copy(), a.outputs()) for _ in range(1500)]
    X, Y = (np.concatenate(p) for p in zip(*(b.run(n) for n in (7, 500, 1, 992)), strict=True))
    assert np.array_equal(X, [x for x, _ in ref]) and np.array_equal(Y, [y for _, y in ref])
