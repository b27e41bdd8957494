"""One case, computed: a flight with the monitor, the gust loads of a batch response, or a
flutter point. :func:`run_case` is what an executor calls; it reads no file (the config's
sections travel in the job) and returns its outputs, the error of a case that raised, and the
case's CPU and wall time.

Loads the model gives (MODEL.md "Outputs"): the load factor N = 1 + ḧ/g, the lift per span
(N/m, up +) and the pitching moment per span about the elastic axis (N·m/m, nose up +) at the
reference station, and the tip plunge ξ and pitch α. It has no spanwise load distribution
reduced to the root, so no root bending moment or root torsion: those columns do not exist.

The tuned gust of CS-25.341(a): U_ds = U_ref F_g (H / 107 m)^(1/6) (EAS), in true airspeed
U_ds √(ρ₀/ρ) (ρ₀ = 1.225 kg/m³); the model's gust input is the angle w_G = w/U (U the speed
normal to the elastic axis), so w₀ = U_ds,TAS / U, and the gust, 2H long, passes in
2H / U∞ s, τ_p = (2H / U∞) U / b: :func:`tuned_gust`.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
import traceback

import numpy as np

__all__ = ["OUTPUTS", "run_case", "split", "tuned_gust"]

RHO0 = 1.225  # kg/m³, sea-level ISA: EAS -> TAS

_PEAKS = (("N", "-"), ("lift", "N/m"), ("moment", "N*m/m"), ("xi", "-"), ("alpha", "rad"))


def _peak_columns() -> list[tuple[str, str]]:
    cols = []
    for n, u in _PEAKS:
        cols += [(f"{n}_max", u), (f"{n}_min", u)]
    return cols + [("dN_abs_max", "-")]


_GUST = [("U_ds_m_s", "m/s EAS"), ("w0", "-"), ("tau_p", "-")]
OUTPUTS: dict[str, list[tuple[str, str]]] = {
    "loads": _GUST + _peak_columns() + [("t_N_peak_s", "s")],
    "flight": _GUST + _peak_columns() + [
        ("samples", "-"), ("events_accepted", "-"), ("events_refused", "-"), ("stopped", "-"),
        ("verdict", "-"), ("zeta_phase", "-"), ("omega_phase_rad_s", "rad/s"),
        ("identified_steps", "-"), ("zeta_id", "-"), ("omega_id_rad_s", "rad/s"),
        ("zeta_exact", "-"), ("omega_exact_rad_s", "rad/s"), ("zeta_error", "-"),
        ("omega_error_rad_s", "rad/s"),
    ],
    "flutter": [("kind", "-"), ("V_F", "-"), ("k_F", "-"), ("omega_ratio_F", "-"),
                ("U_F_m_s", "m/s"), ("omega_F_rad_s", "rad/s"), ("V_D", "-"),
                ("U_F_over_U", "-")],
}  # fmt: skip
"""Each compute's output columns (name, unit), in table order."""


def split(params: dict, pulse: dict) -> dict:
    """A case's parameters by owner: wing, simulator, monitor, pulse (the spec's pulse with the
    case's ``pulse.NAME`` over it)."""
    out = {"wing": {}, "simulator": {}, "monitor": {}, "pulse": dict(pulse)}
    for k, v in params.items():
        if k in ("seed", "sample"):
            continue
        group, dot, key = k.partition(".")
        if dot:
            out[group][key] = v
        else:
            out["wing"][k] = v
    return out


def tuned_gust(wing, H_m: float, U_ref_m_s: float, F_g: float) -> tuple[float, float, float]:
    """(U_ds EAS m/s, w₀ = U_ds,TAS / U, τ_p = (2H/U∞) U/b) of the tuned 1-cosine gust."""
    U_ds = U_ref_m_s * F_g * (H_m / 107.0) ** (1.0 / 6.0)
    w0 = U_ds * math.sqrt(RHO0 / wing.rho) / wing.U
    return U_ds, w0, 2.0 * H_m / wing.U_inf * wing.U / wing.b


def _pulse(wing, p: dict) -> tuple[dict, list[float], dict]:
    """The event fields (kind, amplitude, tau_p, tau_w), the start times and the gust columns."""
    starts = p.get("t_start_s", 0.0)
    starts = list(starts) if isinstance(starts, list) else [starts]
    kind = p.get("kind", "tuned_gust")
    if kind == "tuned_gust":
        U_ds, w0, tau_p = tuned_gust(wing, p.get("H_m", 107.0), p.get("U_ref_m_s", 17.07),
                                     p.get("F_g", 1.0))  # fmt: skip
        fields = {"kind": "gust_1cos", "amplitude": w0, "tau_p": tau_p, "tau_w": 1.0}
        return fields, starts, {"U_ds_m_s": U_ds, "w0": w0, "tau_p": tau_p}
    fields = {"kind": kind, "amplitude": p.get("amplitude", 1.0), "tau_p": p.get("tau_p", 15.0),
              "tau_w": p.get("tau_w", 1.0)}  # fmt: skip
    return fields, starts, {"U_ds_m_s": math.nan, "w0": math.nan, "tau_p": fields["tau_p"]}


def _wing(base: dict, over: dict):
    from ..model.params import make_wing

    return make_wing({**base["wing"], **over})


class _Peaks:
    def __init__(self):
        from ..model.statespace import OUTPUTS as Y

        self.idx = [Y.index(n) for n, _ in _PEAKS]
        self.hi = np.full(len(_PEAKS), -np.inf)
        self.lo = np.full(len(_PEAKS), np.inf)
        self.dN, self.t_dN = -1.0, math.nan

    def add(self, y: np.ndarray, t: np.ndarray) -> None:
        v = y[:, self.idx]
        self.hi = np.maximum(self.hi, v.max(axis=0))
        self.lo = np.minimum(self.lo, v.min(axis=0))
        d = np.abs(v[:, 0] - 1.0)
        j = int(np.argmax(d))
        if d[j] > self.dN:
            self.dN, self.t_dN = float(d[j]), float(t[j])

    def columns(self) -> dict:
        out = {}
        for i, (n, _) in enumerate(_PEAKS):
            out[f"{n}_max"], out[f"{n}_min"] = float(self.hi[i]), float(self.lo[i])
        out["dN_abs_max"] = self.dN
        return out


def run_loads(job: dict, params: dict) -> dict:
    """The batch response (model.batch.simulate, exact) to the case's pulse(s): peak loads."""
    from ..model.batch import simulate
    from ..model.loads import Blast, Gust1Cos, GustSharp
    from ..model.statespace import build

    parts = split(params, job["pulse"])
    wing = _wing(job["base"], parts["wing"])
    fields, starts, gust = _pulse(wing, parts["pulse"])
    s = wing.U / wing.b  # τ per second
    kind, loads = fields["kind"], []
    for t in starts:
        a, tp, tw, tau0 = fields["amplitude"], fields["tau_p"], fields["tau_w"], t * s
        if kind in ("blast", "sonic_boom"):
            loads.append(Blast(a, tp, 1.0 if kind == "blast" else 2.0, tau0))
        elif kind == "gust_1cos":
            loads.append(Gust1Cos(a, tp, tau0, tw))
        else:
            loads.append(GustSharp(a, tau0, tw if kind == "gust_traveling" else 1.0))
    hist = simulate(build(wing), loads, job["settings"]["duration_s"] * s, job["settings"]["h"])
    pk = _Peaks()
    pk.add(hist.y, hist.t)
    return {**gust, **pk.columns(), "t_N_peak_s": pk.t_dN}


def _exact_modes(wing) -> tuple[np.ndarray, np.ndarray]:
    """ζ = −Re λ/|λ| and ω = Im λ U/b (rad/s) of the oscillatory eigenvalues of A."""
    from ..model.statespace import build

    lam = np.linalg.eigvals(build(wing).A)
    lam = lam[lam.imag > 0]
    return -lam.real / np.abs(lam), lam.imag * wing.U / wing.b


def run_flight(job: dict, params: dict) -> dict:
    """An offline flight (:func:`~aeroelastic_ros.offline.fly`'s route) with the monitor."""
    from ..core.injector import SPECS as INJECTOR_SPECS
    from ..core.injector import check_params
    from ..core.simulation import NODE_SPECS, Limits
    from ..offline import _SIM_KEYS, FlightSetup, _Flight
    from ..offline_monitor import OfflineMonitor

    base, parts = job["base"], split(params, job["pulse"])
    wing = _wing(base, parts["wing"])
    sim = {k: NODE_SPECS[k].default for k in _SIM_KEYS}
    sim.update({k: v for k, v in base["simulator"].items() if k in _SIM_KEYS})
    sim.update(parts["simulator"])
    fields, starts, gust = _pulse(wing, parts["pulse"])
    given = {k: v for k, v in base["pulse_injector"].items() if k in INJECTOR_SPECS}
    given.update({"schedule_kind": [fields["kind"]] * len(starts), "schedule_t_start": starts,
                  **{f"schedule_{f}": [float(fields[f])] * len(starts)
                     for f in ("amplitude", "tau_p", "tau_w")}})  # fmt: skip
    setup = FlightSetup(wing, round(sim["dt"] * 1e9), round(sim["t0"] * 1e9),
                        round(sim["clock_period_s"] * 1e9), sim["publish_clock"],
                        Limits(sim["amplitude_limit_xi"], sim["amplitude_limit_alpha"]),
                        sim["max_event_lead_s"], check_params(given))  # fmt: skip
    monitor = None
    if job["settings"]["monitor"]:
        from ..core.monitor import MONITOR_SPECS
        from ..core.monitor import NODE_SPECS as MON_SPECS

        specs = {**MONITOR_SPECS, **MON_SPECS}
        mon = {k: specs[k].check(v) for k, v in base["monitor"].items() if k in specs}
        monitor = OfflineMonitor({**mon, **parts["monitor"]})
    pk = _Peaks()

    class Flight(_Flight):
        def samples(self, stamps, y, first_k, w_g=None):
            pk.add(y, stamps / 1e9)
            super().samples(stamps, y, first_k, w_g)

    keep = job.get("bags")
    tmp = None if keep else tempfile.mkdtemp(prefix="campaign-")
    bag = os.path.join(keep or tmp, f"{job['hash']}.mcap")
    try:
        if keep and os.path.exists(bag):
            os.remove(bag)  # a flight cut short by Ctrl-C: flown again whole
        f = Flight(setup, bag, "case-", job["settings"]["compression"], monitor)
        try:
            f.run(max(1, round(job["settings"]["duration_s"] * 1e9 / setup.dt_ns)), lambda k: 0)
        finally:
            f.out.close()
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    out = {**gust, **pk.columns(), "samples": f.core.k + 1,
           "events_accepted": f.answers["accepted"], "events_refused": f.answers["refused"],
           "stopped": f.core.stopped or ""}  # fmt: skip
    zeta, omega = _exact_modes(wing)
    j = int(np.argmin(zeta))
    out.update(zeta_exact=float(zeta[j]), omega_exact_rad_s=float(omega[j]))
    nan = math.nan
    out.update(
        verdict="",
        zeta_phase=nan,
        omega_phase_rad_s=nan,
        identified_steps=0,
        zeta_id=nan,
        omega_id_rad_s=nan,
        zeta_error=nan,
        omega_error_rad_s=nan,
    )
    if monitor is not None:
        st = monitor.core.mon.state()
        vals = monitor.last_step.get("values", {})
        out.update(verdict=st["verdict"], zeta_phase=float(st["damping_ratio"]),
                   omega_phase_rad_s=float(st["frequency_rad_s"]),
                   identified_steps=monitor.counts["identified_steps"])  # fmt: skip
        if "least_damped_zeta" in vals:
            zi, wi = float(vals["least_damped_zeta"]), float(vals["least_damped_omega_rad_s"])
            k = int(np.argmin(np.abs(omega - wi)))  # the exact mode nearest in frequency
            out.update(zeta_id=zi, omega_id_rad_s=wi, zeta_error=zi - float(zeta[k]),
                       omega_error_rad_s=wi - float(omega[k]))  # fmt: skip
    return out


def run_flutter(job: dict, params: dict) -> dict:
    """The flutter point (model.flutter.flutter) and divergence speed of the case's wing."""
    from ..model.flutter import divergence_speed, flutter

    wing = _wing(job["base"], split(params, {})["wing"])
    r = flutter(wing, job["settings"]["method"], **({"branches": False}
                if job["settings"]["method"] == "statespace" else {}))  # fmt: skip
    d = r.as_dict()
    U_F = d.get("U_F_m_s", math.nan)
    return {"kind": r.kind, "V_F": r.V_F, "k_F": r.k_F, "omega_ratio_F": r.omega_ratio_F,
            "U_F_m_s": U_F, "omega_F_rad_s": d.get("omega_F_rad_s", math.nan),
            "V_D": divergence_speed(wing),
            "U_F_over_U": r.V_F / wing.V if wing.V > 0 else math.nan}  # fmt: skip


RUNNERS = {"loads": run_loads, "flight": run_flight, "flutter": run_flutter}


def run_case(job: dict, params: dict, key: str = "case") -> dict:
    """{"outputs": {...}, "error": "" or one line, "cpu_s", "wall_s"} of one case; a case that
    raises is an error row, never an exception (the campaign goes on)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        out, err = RUNNERS[job["compute"]]({**job, "hash": key}, params), ""
    except Exception as e:  # noqa: BLE001 - recorded in the table, the campaign goes on
        out = {}
        tb = traceback.extract_tb(e.__traceback__)
        where = f" ({os.path.basename(tb[-1].filename)}:{tb[-1].lineno})" if tb else ""
        err = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}{where}"
    return {"outputs": out, "error": err, "cpu_s": time.process_time() - c0,
            "wall_s": time.perf_counter() - w0}  # fmt: skip
