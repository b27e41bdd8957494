"""``aeroelastic-ros``: where is flutter, what does a blast do, and the ROS tools around them.

    aeroelastic-ros flutter CONFIG [--method statespace|pk|k] [--json] [--csv FILE] [--set K=V]
    aeroelastic-ros flutter CONFIG --grid NAME=LO:HI:N [--grid NAME2=LO:HI:N] [--method pk]
                                 [--csv FILE|-] [--rrd FILE] [--json]   a flutter map
    aeroelastic-ros simulate CONFIG --pulse blast|sonic_boom|gust_1cos|gust_sharp|gust_traveling
                                  [--amplitude A] [--tau-p T] [--tau0 T] [--r R] [--tau-w W]
                                  --tau-end T [--h H] --csv FILE [--set K=V]
    aeroelastic-ros fly CONFIG --schedule FILE --duration S --bag DIR [--monitor]
        [--turbulence light|moderate|severe]
                                          a flight at batch speed, straight into a bag
    aeroelastic-ros run CONFIG ...        start the nodes as processes (no ROS launch needed)
    aeroelastic-ros flight-test CONFIG    the main job: a scripted flutter test flight
    aeroelastic-ros replay BAG ...        republish a recorded bag, like ros2 bag play
    aeroelastic-ros view BAG [-o RRD]     the rerun views of a recorded bag
    aeroelastic-ros bag reindex BAG       repair a bag that did not finish, like ros2 bag reindex
    aeroelastic-ros cone CONFIG -o RRD    the cone of stability (Fig. 13) over sweep
    aeroelastic-ros campaign SPEC.yaml [--scheduler processes|serial|dask-local|tcp://H:P]
                                          many offline cases (docs/campaigns.md)

Bad input prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys

SIM_COLUMNS = ("tau", "xi", "alpha", "xi_dot", "alpha_dot", "N", "l_a", "m_a")
PULSES = ("blast", "sonic_boom", "gust_1cos", "gust_sharp", "gust_traveling")


# model.turbulence's SEVERITIES and KINDS (less 'none'), spelled here so that parsing the command
# line imports no numpy (test_turbulence checks that they agree)
TURBULENCE_PRESETS = ("light", "moderate", "severe")
TURBULENCE_KINDS = ("dryden", "von_karman")


def add_turbulence_options(p: argparse.ArgumentParser, help: str) -> None:
    """``--turbulence PRESET`` (help ``help``), ``--turbulence-kind`` and ``--turbulence-seed``,
    as ``fly`` and ``flight-test`` take them."""
    p.add_argument("--turbulence", choices=TURBULENCE_PRESETS, default=None, help=help)
    p.add_argument("--turbulence-kind", choices=TURBULENCE_KINDS, default="dryden")
    p.add_argument("--turbulence-seed", type=int, default=None, help="default: the config's")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other refusal
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _wing(args):
    from .model.config import load_wing, parse_set
    from .nodes.keys import check_node_sections

    wing = load_wing(args.config, parse_set(args.set))
    check_node_sections(args.config)  # a key the nodes would refuse is refused here too
    return wing


def cmd_flutter(args) -> int:
    if args.grid:
        return cmd_map(args)
    if args.rrd:
        raise ValueError("--rrd draws a flutter map: give --grid NAME=LO:HI:N")
    from .model.flutter import divergence_speed, flutter

    wing = _wing(args)
    kw = {"branches": bool(args.csv)} if args.method == "statespace" else {}
    res = flutter(wing, args.method, **kw)
    d = res.as_dict()
    d["V_D"] = divergence_speed(wing)
    if args.csv:
        _write_branches(res, args.csv)
    if args.json:
        print(json.dumps({k: _num(v) for k, v in d.items()}, indent=2))
        return 0
    print(f"flutter by {res.method}: {res.kind}")
    print(f"  V_F = {res.V_F:.6g}   k_F = {res.k_F:.6g}   ω_F/ω_α = {res.omega_ratio_F:.6g}")
    if wing.form == "dimensional":
        print(
            f"  U_F = {res.U_F_m_s:.6g} m/s ({3.6 * res.U_F_m_s:.5g} km/h)   "
            f"omega_F = {res.omega_F_rad_s:.6g} rad/s"
        )
    print(f"  divergence V_D = {d['V_D']:.6g}")
    return 0


def cmd_map(args) -> int:
    """The flutter map over the --grid axes: CSV (stdout by default), JSON, a rerun view."""
    import time

    from .model.flutter_map import Axis, flutter_map

    if args.method == "k":
        raise ValueError("--grid: a map is solved by --method statespace or pk, not k")
    if args.rrd and not args.rrd.endswith(".rrd"):
        raise ValueError(f"--rrd {args.rrd!r}: expected a .rrd file name")
    axes = [Axis.parse(g) for g in args.grid]
    wing = _wing(args)
    t0 = time.perf_counter()
    fm = flutter_map(wing, axes, args.method)
    dt = time.perf_counter() - t0
    rows = fm.rows()
    if args.rrd:
        from .viz.flutter_map import write_rrd  # rerun only when a view is asked for

        write_rrd(fm, args.rrd, f"{os.path.basename(args.config)} by {fm.method}")
    if args.json:
        out = {"method": fm.method, "axes": [a.name for a in axes], "continued": fm.continued,
               "full": fm.full, "seconds": dt, "switches": fm.switches(),
               "points": rows}  # fmt: skip
        print(json.dumps(_clean(out), indent=1))
    if args.csv or not (args.json or args.rrd):
        _write_rows(rows, args.csv or "-")
    if args.csv and args.csv != "-" and not args.json:
        sw = "".join(f"; {_switch_text(s, axes[0].name)}" for s in fm.switches())
        print(
            f"flutter map by {fm.method}: {len(rows)} points in {dt:.3f} s "
            f"({1e3 * dt / len(rows):.2f} ms/point), {fm.continued} continued, "
            f"{fm.full} full solves{sw}"
        )
    return 0


def _switch_text(s: dict, name: str) -> str:
    (a, b), (lo, hi), at = s["kinds"], s["between"], s["at"]
    where = f" (at {at:.5g})" if math.isfinite(at) else ""
    return f"{a} -> {b} between {name} = {lo:g} and {hi:g}{where}"


def _write_rows(rows: list[dict], path: str) -> None:
    out = sys.stdout if path == "-" else open(path, "w", newline="")
    try:
        w = csv.writer(out)
        w.writerow(list(rows[0]))
        for r in rows:
            w.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in r.values()])
    finally:
        if out is not sys.stdout:
            out.close()


def _clean(x):
    """JSON-safe: non-finite floats as null, tuples as lists, recursively."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x if isinstance(x, int) else _num(x)


def _num(v):
    v = float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _write_branches(res, path: str) -> None:
    """V-g / V-ω rows: one per (branch, V)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        if res.branches is not None:
            w.writerow(["branch", "V", "damping_ratio", "omega_ratio", "re_p", "im_p"])
            br = res.branches
            for i in range(br.p.shape[0]):
                for j, V in enumerate(br.V):
                    p = br.p[i, j]
                    row = [i, V, br.damping[i, j], br.omega_ratio[i, j], p.real, p.imag]
                    w.writerow([f"{x:.10g}" if isinstance(x, float) else x for x in row])
        else:  # k method: U-g branches over k
            ex = res.extra
            w.writerow(["branch", "k", "V", "g"])
            for i in range(ex["V"].shape[1]):
                for k, V, g in zip(ex["k"], ex["V"][:, i], ex["g"][:, i], strict=True):
                    w.writerow([i, f"{k:.10g}", f"{V:.10g}", f"{g:.10g}"])


def make_pulse(args):
    from .model.loads import Blast, Gust1Cos, GustSharp

    k = args.pulse
    if k in ("blast", "sonic_boom"):
        r = args.r if args.r is not None else (1.0 if k == "blast" else 2.0)
        return Blast(amplitude=args.amplitude, tau_p=args.tau_p, r=r, tau0=args.tau0)
    if args.r is not None:
        raise ValueError(f"parameter 'r' applies to blast and sonic_boom, not to {k}")
    if k == "gust_1cos":  # with --tau-w < 1 the traveling 1-cosine gust of Fig. 5
        return Gust1Cos(
            amplitude=args.amplitude, tau_p=args.tau_p, tau0=args.tau0, tau_w=args.tau_w
        )
    tau_w = args.tau_w if k == "gust_traveling" else 1.0
    return GustSharp(amplitude=args.amplitude, tau0=args.tau0, tau_w=tau_w)


def cmd_simulate(args) -> int:
    from .model.batch import simulate
    from .model.statespace import build

    wing = _wing(args)
    hist = simulate(build(wing), make_pulse(args), args.tau_end, args.h)
    cols = [hist.tau] + [hist[c] for c in SIM_COLUMNS[1:]]
    out = sys.stdout if args.csv == "-" else open(args.csv, "w", newline="")
    try:
        w = csv.writer(out)
        w.writerow(SIM_COLUMNS)
        for row in zip(*cols, strict=True):
            w.writerow([f"{x:.12g}" for x in row])
    finally:
        if out is not sys.stdout:
            out.close()
    return 0


def cmd_fly(args) -> int:
    import os
    import re

    from .offline import ProgressBar, fly, load_setup

    if os.path.lexists(args.bag):
        raise ValueError(f"--bag {args.bag}: exists already; not overwriting it")
    parent = os.path.dirname(os.path.abspath(args.bag))
    try:  # as the recorder (and ros2 bag record -o): the folders above the bag are made
        os.makedirs(parent, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--bag {args.bag}: no folder {parent} ({e.strerror})") from None
    if not re.fullmatch(r"[A-Za-z0-9._:-]{1,60}", args.id_prefix):
        raise ValueError(f"--id-prefix {args.id_prefix!r}: allowed 1-60 of A-Z a-z 0-9 . _ : -")
    setup = load_setup(args.config, args.schedule)
    if args.turbulence:  # the preset's σ_w and L_w, the config's seed unless given
        import dataclasses

        from .model.turbulence import Turbulence

        seed = setup.turbulence.seed if args.turbulence_seed is None else args.turbulence_seed
        turb = Turbulence.preset(args.turbulence, args.turbulence_kind, seed)
        setup = dataclasses.replace(setup, turbulence=turb)
    monitor = None
    if args.monitor:
        from .offline_monitor import OfflineMonitor

        monitor = OfflineMonitor.for_config(args.config)
    bar = ProgressBar(max(1, round(args.duration * 1e9 / setup.dt_ns)), setup.dt_ns)
    r = fly(setup, args.duration, args.bag, prefix=args.id_prefix, monitor=monitor,
            compression=args.compression, progress=bar)  # fmt: skip
    if bar.on and r.stopped:
        print(file=sys.stderr)
    e = r.events
    print(f"wrote {r.bag}: {r.messages} messages, {r.sim_s:.3f} s of sim time in {r.wall_s:.2f} s "
          f"({r.sim_s / r.wall_s:.0f}x real time); events sent {e['sent']}, accepted "
          f"{e['accepted']}, refused {e['refused']}, skipped {e['skipped']}")  # fmt: skip
    if r.stopped:
        print(f"aeroelastic-ros fly: the flight stopped early: {r.stopped}", file=sys.stderr)
        return 1
    return 0


DELEGATES = {
    "run": (".launcher", "start the nodes as separate processes"),
    "flight-test": (".flight_test", "the main job: a scripted flutter test flight"),
    "replay": (".bag.replay", "republish a recorded MCAP bag"),
    "view": (".viz.view", "rerun views of a recorded MCAP bag"),
    "bag": (".bag.command", "bag tools: 'bag reindex BAG' repairs a bag that did not finish"),
    "cone": (".viz.cone", "the paper's Fig. 13 cone of stability as a rerun recording"),
    "campaign": (".campaign.run", "many offline flights, gust loads or flutter points"),
}


def _delegate(module: str):
    def run(args) -> int:
        import importlib

        return importlib.import_module(module, __package__).main(args.rest)

    return run


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="aeroelastic-ros", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    f = sub.add_parser("flutter", help="flutter point of a wing")
    f.add_argument("config")
    f.add_argument("--method", choices=("statespace", "pk", "k"), default="statespace")
    f.add_argument("--json", action="store_true", help="print the flutter point as JSON")
    f.add_argument("--csv", help="write the tracked V-g / V-omega branches")
    f.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter")
    f.add_argument("--grid", action="append", metavar="NAME=LO:HI:N",
                   help="a flutter map over this parameter (give one or two)")  # fmt: skip
    f.add_argument("--rrd", help="with --grid: write the map as a rerun recording")
    f.set_defaults(func=cmd_flutter)

    s = sub.add_parser("simulate", help="response history to one pulse")
    s.add_argument("config")
    s.add_argument("--pulse", choices=PULSES, required=True)
    s.add_argument("--amplitude", type=float, default=1.0, help="℘_m (blasts) or w0 (gusts)")
    s.add_argument("--tau-p", type=float, default=15.0, help="pulse length τ_p")
    s.add_argument("--tau0", type=float, default=0.0, help="pulse start τ_0")
    s.add_argument("--r", type=float, default=None, help="pulse length factor (Eq. 30)")
    s.add_argument("--tau-w", type=float, default=1.0, help="traveling gust V/(V + V_g)")
    s.add_argument("--tau-end", type=float, required=True)
    s.add_argument("--h", type=float, default=0.05, help="step in τ (result exact for any)")
    s.add_argument("--csv", required=True, help="output file, '-' for stdout")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter")
    s.set_defaults(func=cmd_simulate)

    y = sub.add_parser("fly", help="a flight at batch speed, straight into a bag (no DDS)")
    y.add_argument("config", help="params file: the wing and the simulator's section")
    y.add_argument("--schedule", required=True, help="params file with a pulse_injector section")
    y.add_argument("--duration", type=float, required=True, help="sim seconds after t0")
    y.add_argument("--bag", required=True, help="the bag folder to write (must not exist)")
    y.add_argument("--monitor", action="store_true", help="the flutter monitor's outputs too")
    y.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    y.add_argument("--id-prefix", default="fly-", help="event ids: PREFIX0001, PREFIX0002 ...")
    add_turbulence_options(y, "MIL-F-8785C turbulence of this intensity (else the config's)")
    y.set_defaults(func=cmd_fly)

    for name, (module, hlp) in DELEGATES.items():
        d = sub.add_parser(name, help=hlp, add_help=False)
        d.add_argument("rest", nargs=argparse.REMAINDER)
        d.set_defaults(func=_delegate(module))
    return p


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as nodes/entry.py does, before numpy
    if argv and argv[0] in DELEGATES:  # their own parsers see every argument, --help included
        args = argparse.Namespace(command=argv[0], rest=argv[1:])
        args.func = _delegate(DELEGATES[argv[0]][0])
    else:
        args = parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as e:
        print(f"aeroelastic-ros {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
