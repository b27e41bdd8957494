"""What the flight test prints: the monitor against the eigenvalues, and the instrument's health.

Per step the least-damped mode the monitor identified from the free decay (ζ, ω) beside the
least-damped oscillatory eigenvalue of A at that speed; the flutter speed the monitor predicts
from the subcritical steps; and, read from every node's ``/diagnostics``, what the run itself
was worth: the simulator's pacing (re-anchorings, lateness) and the samples each consumer lost.
"""

from __future__ import annotations

import math
import sys

from .model.verdicts import MONITOR_STATUS, SIMULATOR_STATUS

__all__ = ["instrument_health", "lco_columns", "least_damped", "summary", "summary_document"]

CONSUMERS = (  # (status task, the streams it counts)
    (MONITOR_STATUS, ("phase",)),
    ("recorder: bag", ("joint_states", "phase", "load_factor", "aero_load")),
    ("rerun_bridge: logging", ("joint_states", "phase")),
)


def least_damped(wing, V: float) -> tuple[float, float]:
    """ζ and ω (rad/s) of the least-damped oscillatory eigenvalue of A at speed parameter V."""
    import numpy as np

    from .model.statespace import build

    lam = np.linalg.eigvals(build(wing.at_speed(V)).A)
    lam = lam[lam.imag > 1e-9]
    i = int(np.argmax(lam.real))
    return float(-lam[i].real / abs(lam[i])), float(lam[i].imag * V * wing.omega_alpha)


def _int(values: dict, key: str) -> int | None:
    try:
        return int(values[key])
    except (KeyError, ValueError):
        return None


def instrument_health(director) -> dict:
    """The pacing and loss figures the nodes report, by node (None where a node said nothing)."""
    out: dict = {}
    sim = director.snapshot(SIMULATOR_STATUS)
    if sim:
        v = sim[2]
        out["simulator"] = {k: v.get(k) for k in ("samples", "resyncs", "late_ticks_caught_up",
                                                   "lateness_p99_ms", "lateness_max_ms",
                                                   "realtime")}  # fmt: skip
    for task, streams in CONSUMERS:
        got = director.snapshot(task)
        if got is None:
            out[task.split(":")[0]] = None
            continue
        v = got[2]
        out[task.split(":")[0]] = {
            "received": sum(_int(v, f"{s}_received") or 0 for s in streams),
            "lost": sum(_int(v, f"{s}_lost") or 0 for s in streams),
        }
    return out


def summary_document(steps, U_F, unit, res, wing, health=None) -> dict:
    """The summary as data (what ``--summary-json`` writes): the table, the prediction, the
    computed flutter point and the instrument's health."""
    rows = []
    for st in steps:
        z_e, w_e = least_damped(wing, st.fraction * res.V_F)
        z_m, w_m = st.mode()
        rows.append({"fraction": st.fraction, "speed": st.U_inf, "zeta_monitor": z_m,
                     "zeta_eigen": z_e, "omega_monitor": w_m, "omega_eigen": w_e,
                     "verdict": st.verdict, "stopped": st.stopped,
                     "predicted": st.predicted(), "repeats": list(getattr(st, "repeats", [])),
                     "refused": getattr(st, "refused", None), **lco_columns(st)})  # fmt: skip
    below = [r["predicted"] for r in rows if r["fraction"] < 1.0 and r["predicted"]]
    return {
        "unit": unit, "computed_flutter_speed": U_F, "k_F": res.k_F, "steps": rows,
        "prediction": below[-1] if below else None, "health": health,
    }  # fmt: skip


def lco_columns(st) -> dict:
    """A step's limit cycle: the monitor's amplitude of ξ and frequency beside the model's
    settled ones (``model.lco.settled_lco``) and their relative difference; {} if neither."""
    mon, mod = getattr(st, "lco", None), getattr(st, "model_lco", None)
    if mon is None and mod is None:
        return {}
    a_m = mon["amplitude"] if mon else None
    a_b = mod.amplitude_xi if mod is not None and mod.settled else None
    return {
        "lco_amplitude_monitor": a_m, "lco_omega_monitor": mon["omega_rad_s"] if mon else None,
        "lco_amplitude_model": a_b,
        "lco_omega_model": mod.omega_rad_s if mod is not None and mod.settled else None,
        "lco_amplitude_error": a_m / a_b - 1.0 if a_m is not None and a_b else None,
    }  # fmt: skip


def _lco_line(st, unit: str) -> str | None:
    c = lco_columns(st)
    if not c:
        return None
    a_m, a_b, err = c["lco_amplitude_monitor"], c["lco_amplitude_model"], c["lco_amplitude_error"]
    b = st.model_lco.semichord_m if st.model_lco is not None else math.nan
    mon = (f"amplitude ξ = {a_m:.5f} (h = {100 * a_m * b:.2f} cm) at "
           f"{c['lco_omega_monitor']:.2f} rad/s" if a_m is not None
           else "not judged settled by the monitor")  # fmt: skip
    mod = (f"{a_b:.5f} at {c['lco_omega_model']:.2f} rad/s" if a_b is not None
           else "not settled")  # fmt: skip
    off = f", {100 * err:+.2f} %" if err is not None else ""
    return (f"limit cycle at {st.U_inf:.2f} {unit}: monitor {mon}; model settled amplitude "
            f"{mod}{off}")  # fmt: skip


def _fmt(x, spec="+.4f"):
    return format(x, spec) if x is not None and math.isfinite(x) else "—"


def summary(steps, U_F, unit, res, wing, health=None) -> None:
    """The table, the prediction and the health lines on stdout."""
    print()
    print(f"{'step':>4}  {'speed ' + unit:>12}  {'% V_F':>6}  {'ζ monitor':>10}  {'ζ eigen':>8}  "
          f"{'ω monitor':>10}  {'ω eigen':>8}  verdict")  # fmt: skip
    for i, st in enumerate(steps):
        z_e, w_e = least_damped(wing, st.fraction * res.V_F)
        z_m, w_m = st.mode()
        print(f"{i + 1:>4}  {st.U_inf:>12.2f}  {100 * st.fraction:>6.1f}  {_fmt(z_m):>10}  "
              f"{z_e:>+8.4f}  {_fmt(w_m, '.2f'):>10}  {w_e:>8.2f}  "
              f"{st.verdict}{' + amplitude limit' if st.stopped else ''}")  # fmt: skip
    print("(ζ: damping ratio, negative = growing; ω in rad/s; monitor = the least-damped mode it "
          "identified from the free decay; eigen = the least-damped root of A)")  # fmt: skip
    for i, st in enumerate(steps):
        for k, why in enumerate(getattr(st, "repeats", []), 1):
            print(f"step {i + 1} ({100 * st.fraction:.0f} % V_F) flown again ({k}): the monitor "
                  f"refused the decay: {why}")  # fmt: skip
        if getattr(st, "refused", None):
            print(f"step {i + 1} ({100 * st.fraction:.0f} % V_F) not identified: {st.refused}")
        line = _lco_line(st, unit)
        if line:
            print(line)
    below = [st.predicted() for st in steps if st.fraction < 1.0 and st.predicted()]
    if below:
        p, lo, hi = below[-1]
        off = 100 * (p / U_F - 1)
        print(f"predicted flutter speed from the subcritical steps (monitor): {p:.2f} {unit} "
              f"[{lo:.2f}, {hi:.2f}], {off:+.2f} % from the computed one")  # fmt: skip
    else:
        n = sum(1 for st in steps if st.fraction < 1.0 and st.mode()[0] is not None)
        print(
            f"predicted flutter speed from the subcritical steps: none published ({n} "
            "identified steps, 3 needed)"
        )
    print(f"computed flutter speed (state space): {U_F:.2f} {unit}, k_F = {res.k_F:.3f}")
    if health:
        s = health.get("simulator") or {}
        print(f"instrument: simulator {s.get('samples', '?')} samples, {s.get('resyncs', '?')} "
              f"resyncs, lateness p99 {s.get('lateness_p99_ms', '?')} ms (max "
              f"{s.get('lateness_max_ms', '?')}), {s.get('realtime', '?')}")  # fmt: skip
        parts = []
        for name in ("flutter_monitor", "recorder", "rerun_bridge"):
            h = health.get(name)
            parts.append(f"{name} {h['lost']} of {h['received'] + h['lost']}" if h else
                         f"{name} ?")  # fmt: skip
        print("samples lost: " + ", ".join(parts))
    print()
    sys.stdout.flush()
