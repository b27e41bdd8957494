"""Integrator and flutter-analysis benchmarks (issue 5, items 1 and 6), model only, no ROS.

Every figure is reported with its baseline measured in the same process:
* per-step API (``Stepper.advance``, free response and under a blast) against the floor of one
  10×10 matrix-vector product in the same Python loop;
* batch API (``simulate``) against ``scipy.signal.lsim`` and ``scipy.integrate.solve_ivp``
  (RK45, rtol 1e-8) on the same model and input, each with its error against the exact history;
* flutter: V_F by state space, a 200-speed V-g diagram, p-k and k, Goland and section.
"""

from __future__ import annotations

import time

import numpy as np


def _best(fn, repeat: int) -> float:
    """Best wall time of ``repeat`` calls (s)."""
    return _best_wall_cpu(fn, repeat)[0]


def _best_wall_cpu(fn, repeat: int) -> tuple[float, float]:
    """Best wall time and best CPU time of this process (s) over ``repeat`` calls; on a shared
    machine the CPU time leaves out the time the call spent preempted."""
    wall = cpu = np.inf
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
    return wall, cpu


def per_step(model, n_steps: int, repeat: int) -> dict:
    from aeroelastic_ros.model import Blast, Stepper

    st = Stepper(model, 0.05)

    def free():
        for _ in range(n_steps):
            st.advance()

    def blast():
        s = Stepper(model, 0.05)
        s.add_load(Blast(1.0, 1e6, 1.0, 0.0))  # a load active for the whole run
        for _ in range(n_steps):
            s.advance()

    Phi, x = st.disc.Phi, np.zeros(model.n)

    def floor():
        y = x
        for _ in range(n_steps):
            y = Phi @ y

    t_floor, t_free, t_blast = (_best(f, repeat) for f in (floor, free, blast))
    return {
        "states": model.n,
        "matvec_floor_steps_per_s": n_steps / t_floor,
        "per_step_free_steps_per_s": n_steps / t_free,
        "per_step_blast_steps_per_s": n_steps / t_blast,
        "free_vs_floor": t_free / t_floor,
        "goal_steps_per_s": 200_000,
    }


def batch(model, tau_end: float, h: float, repeat: int) -> dict:
    from scipy.integrate import solve_ivp
    from scipy.signal import lsim

    from aeroelastic_ros.model import Blast, simulate
    from aeroelastic_ros.model.batch import simulate_stepwise

    load = Blast(1.0, 15.0, 1.0, 0.0)
    exact = simulate(model, load, tau_end, h)  # exact: FOH with the breakpoints on the grid
    tau, xi = exact.tau, exact["xi"]
    u = load.value(tau + 1e-12)
    u[np.isclose(tau, load.end)] = 0.0
    Cxi = model.C[0:1]

    def run_batch():
        return simulate(model, load, tau_end, h)["xi"]

    def run_stepwise():
        return simulate_stepwise(model, [load], tau.size, h)["xi"]

    def run_lsim():  # linear interpolation of the sampled input: scipy's own FOH
        return lsim((model.A, model.B, Cxi, np.zeros((1, 2))), u, tau, interp=True)[1]

    def rhs(t, x):
        return model.A @ x + model.B @ load.value(t)[0]

    def run_ivp():
        spans = [(0.0, load.end), (load.end, tau_end)]
        x0, out = np.zeros(model.n), []
        for a, b in spans:
            grid = tau[(tau >= a) & (tau <= b)]
            s = solve_ivp(rhs, (a, b), x0, method="RK45", rtol=1e-8, atol=1e-12, t_eval=grid)
            out.append(s.y[0] if not out else s.y[0][1:])
            x0 = s.y[:, -1]
        return np.concatenate(out)

    res = {"samples": int(tau.size), "tau_end": tau_end, "h": h}
    peak = np.max(np.abs(xi))
    times = {}
    for name, fn, rep in (
        ("batch", run_batch, repeat),
        ("stepwise", run_stepwise, max(1, repeat // 2)),
        ("lsim", run_lsim, repeat),
        ("solve_ivp_rk45", run_ivp, 1),
    ):
        y = fn()
        times[name], res[f"{name}_cpu_s"] = _best_wall_cpu(fn, rep)
        res[f"{name}_s"] = times[name]
        res[f"{name}_err_rel_peak"] = float(np.max(np.abs(y - xi)) / peak)
    res["lsim_over_batch"] = times["lsim"] / times["batch"]
    res["lsim_over_batch_cpu"] = res["lsim_cpu_s"] / res["batch_cpu_s"]
    res["ivp_over_batch"] = times["solve_ivp_rk45"] / times["batch"]
    res["goal_lsim_over_batch"] = 25.0
    return res


def flutter_timing(wing, repeat: int) -> dict:
    from aeroelastic_ros.model.flutter import flutter, k_method, statespace_branches

    V_F = flutter(wing).V_F
    grid = np.linspace(0.05, 2 * V_F, 200)
    return {
        "V_F": V_F,
        "statespace_s": _best(lambda: flutter(wing, "statespace"), repeat),
        "vg_200_speeds_s": _best(lambda: statespace_branches(wing, grid), repeat),
        "pk_s": _best(lambda: flutter(wing, "pk"), 1),
        "k_s": _best(lambda: k_method(wing), 1),
    }  # fmt: skip
