"""What the flutter monitor says on ``/diagnostics``, as plain strings (no NaN: 'n/a')."""

from __future__ import annotations

import math

import numpy as np

from ..model.verdicts import LIMIT_CYCLE

__all__ = ["phase_status", "prediction_values", "refused_status", "sweep_status"]


def _num(v: float, fmt: str = ".6g") -> str:
    return format(v, fmt) if isinstance(v, int | float) and math.isfinite(v) else "n/a"


def phase_status(state: dict, extra: dict, level: str) -> tuple[str, str, dict]:
    """(level, message, values) of the ``phase space`` status from ``PhaseSpaceMonitor.state``."""
    z, se, w = state["damping_ratio"], state["damping_ratio_se"], state["frequency_rad_s"]
    msg = state["verdict"]
    if math.isfinite(z):
        msg += f": zeta = {z:.4f} +/- {se:.4f}"
    if math.isfinite(w):
        msg += f", omega = {w:.4g} rad/s"
    lco = state["verdict"] == LIMIT_CYCLE  # its amplitude and frequency, by name (issue 20)
    if lco:
        msg += f", amplitude xi = {_num(state['amplitude'], '.5g')}"
    msg += f", {state['cycles']} cycles"
    values = {
        "verdict": state["verdict"],
        "damping_ratio": _num(z),
        "damping_ratio_se": _num(se),
        "frequency_rad_s": _num(w),
        "amplitude": _num(state["amplitude"]),
        "cycles": str(state["cycles"]),
        "verdict_stamp": _num(state["verdict_time"], ".9g"),
        "samples": str(state["samples"]),
        "lco_amplitude": _num(state["amplitude"]) if lco else "n/a",
        "lco_frequency_rad_s": _num(w) if lco else "n/a",
    }
    values.update({k: str(v) for k, v in extra.items()})
    return level, msg, values


def prediction_values(pred, points: int) -> dict:
    """The sweep's prediction values (strings, 'n/a' where unknown)."""
    if pred is None:
        keys = ("predicted_V_F", "interval", "flutter_margin", "method", "predicted_V_F_damping")
        return {**dict.fromkeys(keys, "n/a"), "sweep_points": str(points)}
    best = pred.best
    upper = "inf" if best.upper == math.inf else _num(best.upper)
    return {
        "predicted_V_F": _num(best.V_F),
        "interval": f"[{_num(best.lower)}, {upper}]",
        "flutter_margin": _num(pred.margin),
        "method": best.method if best.ok else "n/a",
        "predicted_V_F_damping": _num(pred.damping.V_F),
        "sweep_points": str(points),
    }


def refused_status(window, reason: str, repeat: bool, seq: int = 0) -> dict:
    """The ``sweep`` status (WARN) of a step not identified: {"message", "values", "_log",
    "level"}; ``repeat``: flying the test point again may give it (lost samples, a timeout)."""
    t, _, _ = window.arrays()
    values = {
        "speed": repr(float(window.speed)),  # exact: the director finds its step by it
        "result": "refused",
        "reason": reason,
        "repeat": "yes" if repeat else "no",
        "samples": str(t.size),
        "lost": str(window.lost),
        "t_end": _num(float(t[-1]), ".9g") if t.size else "n/a",
        "step_seq": str(seq),
    }
    msg = f"speed {window.speed:.6g}: not identified: {reason}"
    return {"message": msg, "values": values, "_log": f"sweep: {msg}", "level": "warn"}


def sweep_status(window, t: np.ndarray, alpha, point, pred, seq: int = 0) -> dict:
    """The ``sweep`` status of one identified step: {"message", "values", "_log", "level"}."""
    m = point.modes
    d = np.diff(t)
    gaps = int(np.count_nonzero(d > 1.5 * np.median(d))) if d.size else 0
    least = min(m, key=lambda q: q.zeta)
    values = {
        "speed": repr(float(window.speed)),  # exact: the director finds its step by it
        "samples": str(t.size),
        "gaps": str(gaps),
        "duration_s": _num(float(t[-1] - t[0])),
        "channels": "xi+alpha" if alpha is not None else "xi",
        "t_end": _num(float(t[-1]), ".9g"),
        "result": "identified",
        "lost": str(getattr(window, "lost", 0)),
        "step_seq": str(seq),
    }
    for i, q in enumerate(m, 1):
        values.update({f"zeta_{i}": _num(q.zeta), f"zeta_se_{i}": _num(q.zeta_se),
                       f"omega_{i}_rad_s": _num(q.omega)})  # fmt: skip
    values.update(least_damped_zeta=_num(least.zeta), least_damped_omega_rad_s=_num(least.omega))
    log = (
        f"sweep: speed {window.speed:.6g} ({t.size} samples over {t[-1] - t[0]:.3f} s, {gaps} "
        f"gaps, {values['channels']}): zeta = {m[0].zeta:.4f}, {m[1].zeta:.4f} at "
        f"{m[0].omega:.4g}, {m[1].omega:.4g} rad/s"
    )
    if pred is not None:
        b = pred.best
        log += f"; {b.method} flutter speed {b.V_F:.6g} [{b.lower:.6g}, {b.upper:.6g}]"
        values.update(predicted_V_F=_num(b.V_F), predicted_lower=_num(b.lower),
                      predicted_upper=_num(b.upper), method=b.method if b.ok else "n/a",
                      sweep_points=str(pred.n_points))  # fmt: skip
    msg = (
        f"speed {window.speed:.6g}: least damped zeta = {least.zeta:.4f} at {least.omega:.4g} rad/s"
    )
    return {"message": msg, "values": values, "_log": log, "level": "ok"}
