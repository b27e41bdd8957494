"""Monte Carlo of the ambient instrument (issue 20, "Must show"): seeded flights in moderate
turbulence, model level, and how often the 95 % intervals hold the truth.

    python -m bench.ambient_coverage [--flights 100] [--procs 2] [--fractions 0.6 0.7 0.8 0.9]

Per flight (seed s) and wing (config/goland.yaml, config/paper_section.yaml), per test point at a
fraction f of the state-space flutter speed V_F:

* w_g: MIL-F-8785C moderate Dryden turbulence (model/turbulence.py, ``Turbulence.preset``, seed
  s, one stream per test point), 1 kHz, 65 s; the first 5 s (the wing starting at rest) dropped;
* response: the wing's linear state space driven by w_g through its gust input
  (model/turbulent_flight.py), ξ and α;
* sensors: white noise of 5 % of each channel's rms (model/sensors.py, seed s);
* ``--pulses K``: K blasts (℘_m 0.02, τ_p 5) spread over each record, their response (the
  exact batch route) added to the turbulence response: pulses in turbulence;
* identification: SSI-COV with block-jackknife intervals (model/ambient.py);
* truth: the eigenvalues of A(V) (``structural_modes``); the flutter mode is the one whose ζ
  vanishes at V_F.

Then the test points of a flight go into :class:`~aeroelastic_ros.model.sweep.SweepPredictor`
(``add_point``) and its ZW prediction with 95 % interval is compared with V_F; an interval wider
than ``--unreliable`` (0.15) of the predicted V_F is "extrapolation unreliable"
(:func:`~aeroelastic_ros.model.ambient.judge`). Results: a table on stdout and
``bench/results/ambient_coverage.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from aeroelastic_ros.model.ambient import UNRELIABLE

WINGS = ("config/goland.yaml", "config/paper_section.yaml")
DT = 1e-3
BURN_S = 5.0


def _setup(cfg: str, fractions):
    from aeroelastic_ros.model.config import load_wing
    from aeroelastic_ros.model.flutter import flutter_statespace
    from aeroelastic_ros.model.turbulent_flight import structural_modes

    w0 = load_wing(cfg)
    VF = flutter_statespace(w0, branches=False).V_F
    wF = w0.at_speed(VF * (1 - 1e-9))
    fm = int(np.argmin([m.zeta for m in structural_modes(wF)]))
    pts = []
    for f in fractions:
        w = w0.at_speed(f * VF)
        pts.append((f, w, structural_modes(w)))
    return w0, VF, fm, pts


PULSE = (0.02, 5.0)  # blast ℘_m and τ_p (Eq. 30, r = 1), as synthetic.blast_decay


def _pulse_response(wing, k: int, n: int) -> np.ndarray:
    """ξ, α (n, 2) of k blasts spread evenly over the record (the first after one spacing's
    half), by the exact batch route; added to the turbulence response (superposition)."""
    from aeroelastic_ros.model import Blast, build, simulate

    per_s = wing.U / wing.b
    every = n * DT / k
    loads = [
        Blast(amplitude=PULSE[0], tau_p=PULSE[1], tau0=(0.5 + j) * every * per_s) for j in range(k)
    ]
    h = simulate(build(wing), loads, (n - 1) * DT * per_s, DT * per_s)
    return np.column_stack([h["xi"][:n], h["alpha"][:n]])


def fly(args) -> dict:
    """One flight of one wing: every test point identified, and the prediction."""
    from aeroelastic_ros.model.ambient import judge, speed_point, ssi_cov, zw_propagated
    from aeroelastic_ros.model.sensors import SensorNoise
    from aeroelastic_ros.model.sweep import SweepPredictor
    from aeroelastic_ros.model.turbulence import Turbulence
    from aeroelastic_ros.model.turbulent_flight import gust_response

    cfg, seed, fractions, duration, noise, share, severity, pulses, band = args
    w0, VF, fm, pts = _setup(cfg, fractions)
    turb = Turbulence.preset(severity, "dryden", seed=seed)
    n_burn, n = int(round(BURN_S / DT)), int(round(duration / DT))
    sweep = SweepPredictor(seed=seed)
    out = {"cfg": cfg, "seed": seed, "points": [], "U_F": w0.speed_for(VF)}
    for j, (f, w, true) in enumerate(pts):
        wg = turb.generator(DT, w.U_inf, stream=j).samples(n_burn + n)
        Y = gust_response(w, wg, DT)[n_burn:]
        if pulses:
            Y = Y + _pulse_response(w, pulses, n)
        sd = {c: noise * float(np.std(Y[:, k])) for k, c in enumerate(("xi", "alpha"))}
        sens = SensorNoise(sd, seed=seed * 16 + j)
        Ym = np.column_stack([sens.apply(c, Y[:, k], k0=0) for k, c in enumerate(("xi", "alpha"))])
        t = np.arange(n) * DT
        rec = {"f": f, "true": [(m.zeta, m.omega) for m in true]}
        try:
            rate = 1.5 * max(m.omega for m in true)
            top = (
                None
                if band == "rate"
                else 0.8 * math.pi / (DT * int(2 * math.pi / (10 * rate * DT)))
            )
            r = ssi_cov(t, Ym, max_rate=rate, omega_max=top)
        except ValueError as e:
            rec["error"] = str(e)
            out["points"].append(rec)
            continue
        rec["est"] = [(m.zeta, m.zeta_se, m.zeta_ci, m.omega_rad_s, m.omega_se) for m in r.modes]
        out["points"].append(rec)
        sweep.add_point(speed_point(w.U_inf, r, duration))
    p = sweep.predict()
    if p is not None:
        z = p.zw
        out["pred"] = {"V_F": z.V_F, "lo": z.lower, "hi": z.upper, "verdict": judge(z, share)}
        z = zw_propagated(sweep)
        out["pred_prop"] = {"V_F": z.V_F, "lo": z.lower, "hi": z.upper, "verdict": judge(z, share)}
        out["pred_damping"] = {"V_F": p.damping.V_F, "lo": p.damping.lower, "hi": p.damping.upper}
    out["flutter_mode"] = fm
    return out


def _pred_stats(preds, UF: float) -> dict:
    """Error, coverage and verdicts of one kind of prediction over the flights (None: none)."""
    pr = [p for p in preds if p is not None]
    V = np.array([p["V_F"] for p in pr], dtype=float)
    lo = np.array([p["lo"] for p in pr], dtype=float)
    hi = np.array([p["hi"] for p in pr], dtype=float)
    unrel = np.array([p["verdict"] != "ok" for p in pr], dtype=bool)
    fin = np.isfinite(V)
    err = (V - UF) / UF
    cover = (lo <= UF) & (UF <= hi)  # nan bounds: not covered
    rel = fin & ~unrel

    def med(x):
        return float(np.median(x)) if x.size else math.nan

    return {
        "flights": len(preds),
        "predictions": int(fin.sum()),
        "median_abs_err": med(np.abs(err[fin])),
        "err_p5_p95": [float(x) for x in np.percentile(err[fin], [5, 95])] if fin.any() else [],
        "cover": float(np.mean(cover)) if cover.size else math.nan,
        "unreliable": int(unrel.sum()),
        "reliable": int(rel.sum()),
        "cover_reliable": float(np.mean(cover[rel])) if rel.any() else math.nan,
        "median_abs_err_reliable": med(np.abs(err[rel])),
        "max_abs_err_reliable": float(np.max(np.abs(err[rel]))) if rel.any() else math.nan,
    }


def summarise(results, fractions, share) -> dict:
    summ = {}
    for cfg in WINGS:
        rs = [r for r in results if r["cfg"] == cfg]
        if not rs:
            continue
        fm = rs[0]["flutter_mode"]
        rows = []
        for j, f in enumerate(fractions):
            recs = [r["points"][j] for r in rs if "est" in r["points"][j]]
            zt = rs[0]["points"][j]["true"][fm][0]
            z = np.array([p["est"][fm][0] for p in recs])
            lo = np.array([p["est"][fm][2][0] for p in recs])
            hi = np.array([p["est"][fm][2][1] for p in recs])
            se = np.array([p["est"][fm][1] for p in recs])
            ok = np.isfinite(se)
            rows.append(
                {
                    "f": f,
                    "zeta_true": zt,
                    "n": int(z.size),
                    "failed": len(rs) - len(recs),
                    "bias_rel": float((np.mean(z) - zt) / zt),
                    "sd": float(np.std(z, ddof=1)),
                    "mean_se": float(np.mean(se[ok])),
                    "cover": float(np.mean((lo[ok] <= zt) & (zt <= hi[ok]))),
                    "no_se": int(np.sum(~ok)),
                }
            )
        UF = rs[0]["U_F"]
        pd = [r["pred_damping"] for r in rs if "pred_damping" in r]
        Vd = np.array([p["V_F"] for p in pd])
        fd = np.isfinite(Vd)
        summ[cfg] = {
            "U_F": UF,
            "zeta": rows,
            "flights": len(rs),
            "zw": _pred_stats([r.get("pred") for r in rs], UF),
            "zw_propagated": _pred_stats([r.get("pred_prop") for r in rs], UF),
            "damping_median_abs_err": float(np.median(np.abs((Vd[fd] - UF) / UF)))
            if fd.any()
            else math.nan,
            "unreliable_share": share,
        }
    return summ


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flights", type=int, default=100)
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.6, 0.7, 0.8, 0.9])
    ap.add_argument("--duration", type=float, default=60.0, help="s per test point")
    ap.add_argument("--noise", type=float, default=0.05, help="sensor sd / channel rms")
    ap.add_argument("--unreliable", type=float, default=0.15, help="interval / V_F share")
    ap.add_argument("--severity", default="moderate", choices=("light", "moderate", "severe"))
    ap.add_argument("--wings", nargs="+", default=list(WINGS))
    ap.add_argument("--pulses", type=int, default=0, help="blasts per test point (0: none)")
    ap.add_argument("--band", default="rate", choices=("rate", "nyquist"),
                    help="modes sought up to max_rate (default) or 0.8 x Nyquist")  # fmt: skip
    ap.add_argument("--out", default="bench/results/ambient_coverage.json")
    a = ap.parse_args(argv)
    if not 1 <= a.procs <= 2:
        ap.error("--procs: 1 or 2 (the machine is shared)")
    jobs = [
        (
            cfg,
            s,
            tuple(a.fractions),
            a.duration,
            a.noise,
            a.unreliable,
            a.severity,
            a.pulses,
            a.band,
        )
        for s in range(a.flights)
        for cfg in a.wings
    ]
    t0 = time.time()
    with ProcessPoolExecutor(a.procs) as ex:
        results = list(ex.map(fly, jobs, chunksize=4))
    wall = time.time() - t0
    summ = summarise(results, a.fractions, a.unreliable)
    load = os.getloadavg()
    meta = {"wall_s": wall, "procs": a.procs, "loadavg": load, "args": vars(a)}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(
        json.dumps({"meta": meta, "summary": summ, "flights": results}, default=float)
    )
    print(f"{a.flights} flights x {len(a.wings)} wings, {wall:.0f} s wall on {a.procs} processes, "
          f"load average {load[0]:.1f}")  # fmt: skip
    for cfg, s in summ.items():
        print(f"\n{cfg}: U_F {s['U_F']:.4f} m/s")
        print("  f     zeta_true  bias(zeta)  sd      mean SE  cover95  failed")
        for r in s["zeta"]:
            print(f"  {r['f']:.2f}  {r['zeta_true']:.4f}     {100 * r['bias_rel']:+6.2f} %   "
                  f"{r['sd']:.4f}  {r['mean_se']:.4f}   {100 * r['cover']:5.1f} %  "
                  f"{r['failed']}")  # fmt: skip
        for key, name in (("zw", "ZW, SweepPredictor"), ("zw_propagated", "ZW, propagated")):
            z = s[key]
            print(f"  {name}: {z['predictions']}/{z['flights']} predictions, median |error| "
                  f"{100 * z['median_abs_err']:.2f} %, error 5-95 % "
                  f"{[round(100 * x, 2) for x in z['err_p5_p95']]} %, interval covers U_F "
                  f"{100 * z['cover']:.1f} %; '{UNRELIABLE}' (> {100 * a.unreliable:g} %) "
                  f"{z['unreliable']}; the other {z['reliable']}: cover "
                  f"{100 * z['cover_reliable']:.1f} %, median |error| "
                  f"{100 * z['median_abs_err_reliable']:.2f} %, max "
                  f"{100 * z['max_abs_err_reliable']:.2f} %")  # fmt: skip
        print(f"  damping extrapolation: median |error| {100 * s['damping_median_abs_err']:.2f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
