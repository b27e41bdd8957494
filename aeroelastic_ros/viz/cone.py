"""``aeroelastic-ros cone CONFIG -o cone.rrd``: the paper's Fig. 13 "cone of stability".

For a few speeds (fractions of the wing's flutter speed at its own sweep) and sweep angles Λ
(default −45..45° every 5°), the response to one blast (Eq. 30, r = 1) is simulated. Written to
an .rrd:

* ``cone/peak_xi``, ``cone/peak_alpha``: peak |ξ| and |α| of the response against Λ, one curve
  per speed (2-D charts);
* ``cone/xi``, ``cone/alpha``: at the highest speed, the time histories ξ(τ), α(τ) at every Λ
  side by side with the envelope ±(upper bound of |ξ|, |α| from τ on) as rings: the cone, which
  closes where the motion decays and opens into a cylinder at the flutter boundary (3-D);
* ``poincare/section``, ``poincare/portraits``: at the wing's own sweep, the Poincaré section
  and the (ξ, ξ', N) portrait of every speed (:mod:`viz.poincare`).

A section wing keeps its speed parameter V as Λ changes, a dimensional one its freestream U∞
(so its V = U∞ cos Λ/(b ω_α) changes with Λ).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .blueprint import chart_view, space_view
from .chart import Chart, padded_range
from .logging import LINE_RADIUS_UI, _log_chart, labels_2d, log_static
from .poincare import POINCARE, PORTRAITS, StepOrbit, log_box, log_poincare, log_portraits
from .poincare import step_colors as speed_colors

PEAK_XI, PEAK_ALPHA = "cone/peak_xi", "cone/peak_alpha"
CONE_XI, CONE_ALPHA = "cone/xi", "cone/alpha"
MAX_LINE_POINTS = 600  # per time history in the 3-D views
RINGS = 16  # envelope rings along τ
CONE_EYE = (3.0, -3.0, 2.0)  # box (τ, Λ, value); headless screenshots showed rerun's default eye


@dataclass
class ConeData:
    """Responses over speeds (rows) and sweep angles (columns)."""

    sweep_deg: np.ndarray  # (nΛ,)
    labels: list[str]  # one per speed
    tau: np.ndarray  # (nτ,) common grid
    xi: np.ndarray  # (nS, nΛ, nτ) time histories
    alpha_deg: np.ndarray
    peak_xi: np.ndarray  # (nS, nΛ)
    peak_alpha_deg: np.ndarray
    orbits: list[StepOrbit]  # per speed, at the wing's own sweep
    V_F: float  # of the wing at its own sweep (normal speed parameter)

    @staticmethod
    def upper_bound(x: np.ndarray) -> np.ndarray:
        """max |x| from each sample to the end: the cone's radius (non-increasing)."""
        return np.maximum.accumulate(np.abs(x)[..., ::-1], axis=-1)[..., ::-1]


def speed_label(wing, V: float) -> str:
    if wing.form == "dimensional":
        return f"U∞ = {wing.speed_for(V):.4g} m/s"
    return f"V = {V:.4g}"


def compute(wing, fractions, sweeps_deg, *, tau_end=300.0, h=0.1, amplitude=1.0, tau_p=15.0):
    """The cone data of a wing (ValueError if it has no flutter point to take fractions of)."""
    from ..model.flutter import flutter
    from ..model.loads import Blast
    from ..model.statespace import build
    from ..model.stepping import simulate

    res = flutter(wing)
    if res.kind != "flutter":
        raise ValueError("the wing has no flutter point below V = 20: no speeds to take")
    blast = Blast(amplitude=amplitude, tau_p=tau_p)
    xi, al, labels, orbits = [], [], [], []
    tau = None
    for f in fractions:
        w0 = wing.at_speed(f * res.V_F)
        labels.append(speed_label(wing, f * res.V_F))
        row_xi, row_al = [], []
        for lam in sweeps_deg:
            hist = simulate(build(w0.replace(sweep_deg=float(lam))), blast, tau_end, h)
            tau = hist.tau
            row_xi.append(hist["xi"])
            row_al.append(np.degrees(hist["alpha"]))
        xi.append(row_xi)
        al.append(row_al)
        hist = simulate(build(w0), blast, tau_end, h)
        orbits.append(StepOrbit.of(labels[-1], hist.t, hist["xi"], hist["xi_dot"], hist["N"]))
    xi, al = np.array(xi), np.array(al)
    return ConeData(
        sweep_deg=np.asarray(sweeps_deg, float),
        labels=labels,
        tau=tau,
        xi=xi,
        alpha_deg=al,
        peak_xi=np.abs(xi).max(axis=-1),
        peak_alpha_deg=np.abs(al).max(axis=-1),
        orbits=orbits,
        V_F=float(res.V_F),
    )


def log_peaks(rec, origin: str, sweep, peaks, labels, y_title: str) -> int:
    """Peak response against Λ, one curve (with a dot per angle) per speed."""
    chart = Chart(padded_range(sweep, 0.02), padded_range(peaks, 0.08, include=[0.0]))
    _log_chart(rec, origin, chart, "sweep Λ (deg), aft +", y_title)
    colors = speed_colors(len(labels))
    strips = [chart.to_view(sweep, row) for row in peaks]
    log_static(
        rec, f"{origin}/curves", rr.LineStrips2D(strips, colors=colors, radii=-1.5, draw_order=3.0)
    )
    dots = np.vstack(strips)
    dcol = np.repeat(colors, [len(s) for s in strips], axis=0)
    log_static(rec, f"{origin}/points", rr.Points2D(dots, colors=dcol, radii=-2.5, draw_order=4.0))
    ends = np.array([s[-1] for s in strips]) + np.array([-0.12 * chart.width, -0.08])
    log_static(rec, f"{origin}/speed_labels", labels_2d(ends, labels, colors))
    return int(dots.shape[0])


def log_cone(rec, origin: str, sweep, tau, x, name: str, n_histories: int = 5) -> int:
    """The cone: ±(upper bound of |x| from τ on) over (τ, Λ) as a wireframe, with the time
    histories x(τ) at ``n_histories`` of the angles inside it; x is (nΛ, nτ)."""
    space = f"{origin}/space"
    r = ConeData.upper_bound(x)
    top = float(np.max(r)) if r.size else 1.0
    log_box(
        rec, space, [tau[0], sweep.min(), -top], [tau[-1], sweep.max(), top], ["τ", "Λ (deg)", name]
    )
    step = max(1, -(-tau.size // MAX_LINE_POINTS))
    ti = np.arange(0, tau.size, step)
    pick = np.unique(np.linspace(0, sweep.size - 1, min(n_histories, sweep.size)).astype(int))
    colors = speed_colors(pick.size)
    lines = [np.column_stack([tau[ti], np.full(ti.size, sweep[i]), x[i, ti]]) for i in pick]
    log_static(
        rec, f"{space}/histories", rr.LineStrips3D(lines, colors=colors, radii=LINE_RADIUS_UI * 0.5)
    )
    wire = []
    for sign in (1.0, -1.0):
        for k in np.linspace(0, tau.size - 1, RINGS).astype(int):  # across Λ at fixed τ
            wire.append(np.column_stack([np.full(sweep.size, tau[k]), sweep, sign * r[:, k]]))
        for i in range(sweep.size):  # along τ at fixed Λ
            wire.append(np.column_stack([tau[ti], np.full(ti.size, sweep[i]), sign * r[i, ti]]))
    log_static(
        rec,
        f"{space}/envelope",
        rr.LineStrips3D(wire, colors=(200, 200, 210), radii=LINE_RADIUS_UI * 0.35),
    )
    return len(lines) + len(wire)


def log_all(rec, data: ConeData) -> dict[str, int]:
    n = {
        "peak_xi": log_peaks(
            rec, PEAK_XI, data.sweep_deg, data.peak_xi, data.labels, "peak |ξ| = |h|/b (−)"
        ),
        "peak_alpha": log_peaks(
            rec, PEAK_ALPHA, data.sweep_deg, data.peak_alpha_deg, data.labels, "peak |α| (deg)"
        ),
        "cone_xi": log_cone(rec, CONE_XI, data.sweep_deg, data.tau, data.xi[-1], "ξ"),
        "cone_alpha": log_cone(
            rec, CONE_ALPHA, data.sweep_deg, data.tau, data.alpha_deg[-1], "α (deg)"
        ),
        "poincare": log_poincare(rec, data.orbits),
        "portraits": log_portraits(rec, data.orbits),
    }
    return n


def _space_view(origin: str, name: str, eye=(2.6, -3.0, 1.8)) -> rrb.Spatial3DView:
    return space_view(origin, name, eye)


def blueprint(speed_text: str) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                chart_view(PEAK_XI, "Peak plunge |ξ| after a blast vs sweep Λ"),
                chart_view(PEAK_ALPHA, "Peak pitch |α| after a blast vs sweep Λ"),
            ),
            rrb.Vertical(
                _space_view(
                    CONE_XI, f"Cone of stability: ξ(τ) vs Λ ({speed_text}), Fig. 13", CONE_EYE
                ),
                _space_view(CONE_ALPHA, f"Cone of stability: α(τ) vs Λ ({speed_text})", CONE_EYE),
            ),
            rrb.Vertical(
                chart_view(POINCARE, "Poincaré section ξ' = 0↓: ξ vs N, per speed"),
                _space_view(PORTRAITS, "Phase portrait (ξ, ξ', N) per speed, Figs. 11-12"),
            ),
            column_shares=[1, 1, 1],
        ),
        rrb.TimePanel(state="collapsed"),
        rrb.BlueprintPanel(state="hidden"),
        rrb.SelectionPanel(state="hidden"),
        collapse_panels=False,
    )


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{what} {text!r}: expected comma-separated numbers") from None
    if not vals:
        raise ValueError(f"{what} {text!r}: no value")
    return vals


def sweep_angles(text: str) -> np.ndarray:
    """'LO:HI:STEP' or a comma list, each angle in (-90, 90) deg."""
    if ":" in text:
        parts = text.split(":")
        try:
            lo, hi, step = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"--sweep {text!r}: expected LO:HI:STEP") from None
        if not (step > 0 and hi >= lo and (hi - lo) / step <= 360):
            raise ValueError(f"--sweep {text!r}: need STEP > 0, HI >= LO, at most 361 angles")
        ang = np.arange(lo, hi + 1e-9 * max(1.0, abs(hi)), step)
    else:
        ang = np.array(_floats(text, "--sweep"))
    if ang.size < 2 or not np.all(np.isfinite(ang)) or np.any(np.abs(ang) >= 90):
        raise ValueError(f"--sweep {text!r}: need at least 2 angles, each in (-90, 90) deg")
    return np.unique(ang)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other refusal
        print(f"cone: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="aeroelastic-ros cone", description=__doc__.split("\n")[0])
    p.add_argument("config")
    p.add_argument("-o", "--output", default="cone.rrd", help="the .rrd to write")
    p.add_argument("--speeds", default="0.6,0.8,0.95", help="fractions of the flutter speed")
    p.add_argument("--sweep", default="-45:45:5", help="LO:HI:STEP or a list, deg")
    p.add_argument("--tau-end", type=float, default=300.0, help="response length in τ")
    p.add_argument("--h", type=float, default=0.1, help="step in τ")
    p.add_argument("--amplitude", type=float, default=0.01, help="blast ℘_m (paper: 1)")
    p.add_argument("--tau-p", type=float, default=15.0, help="blast τ_p (paper: 15)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter")
    return p


def main(argv=None) -> int:
    try:
        args = parser().parse_args(argv)
    except SystemExit as e:  # --help (0) or a refused argument (2)
        return int(e.code or 0)
    try:
        from ..model.config import load_wing, parse_set
        from ..nodes.keys import check_node_sections

        fr = _floats(args.speeds, "--speeds")
        if any(not (0 < f < 2) for f in fr):
            raise ValueError(f"--speeds {args.speeds!r}: each fraction must lie in (0, 2)")
        sweeps = sweep_angles(args.sweep)
        if not (0 < args.tau_end <= 1e4 and 0 < args.h and args.tau_end / args.h <= 2e5):
            raise ValueError("--tau-end must lie in (0, 1e4] and --h > 0 with <= 2e5 steps")
        if not args.output.endswith(".rrd"):
            raise ValueError(f"--output {args.output!r}: expected a .rrd file name")
        wing = load_wing(args.config, parse_set(args.set))
        check_node_sections(args.config)  # the nodes' refusals hold for every command
        data = compute(
            wing,
            sorted(fr),
            sweeps,
            tau_end=args.tau_end,
            h=args.h,
            amplitude=args.amplitude,
            tau_p=args.tau_p,
        )
    except ValueError as e:
        print(f"cone: error: {e}", file=sys.stderr)
        return 2
    tmp = args.output + ".part"
    rec = rr.RecordingStream("aeroelastic_ros_cone")
    rec.save(tmp, default_blueprint=blueprint(data.labels[-1]))
    try:
        n = log_all(rec, data)
    finally:
        rec.flush()
        rec.disconnect()
    os.replace(tmp, args.output)
    worst = int(np.argmax(data.peak_xi[-1]))
    print(
        f"cone: {args.config}: V_F = {data.V_F:.4g}; {len(fr)} speeds x {sweeps.size} angles "
        f"-> {args.output} ({', '.join(f'{k} {v}' for k, v in n.items())}); largest peak |ξ| "
        f"{data.peak_xi[-1, worst]:.4g} at Λ = {data.sweep_deg[worst]:g}° ({data.labels[-1]})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
