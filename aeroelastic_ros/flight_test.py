"""The main job: a scripted flutter test flight on the nodes, recorded and viewed.

Starts simulator, pulse injector, flutter monitor, recorder and rerun bridge as processes; then,
like a flight-flutter test, steps the speed towards the computed flutter speed with a blast at
each step, lets the monitor identify each free decay, and finally goes just past flutter until
the monitor flags growth or the simulator's amplitude limit stops it. Leaves the bag folder
``bags/<run>/`` and ``bags/<run>.rrd`` and prints a summary: per step the monitor's least-damped
mode next to the eigenvalue's, the flutter speed it predicts from the subcritical steps, and the
instrument's own health (pacing, samples lost at each consumer). One SIGINT, SIGTERM or SIGHUP
stops every node, closes the bag, prints the summary so far and exits 130, 143 or 129.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from dataclasses import dataclass, field
from datetime import UTC, datetime

from .cli import add_turbulence_options
from .flight_report import instrument_health, summary, summary_document
from .model.verdicts import UNDETERMINED

DEFAULT_FRACTIONS = (0.6, 0.75, 0.85, 0.92, 0.97, 1.03)
LADDERS = {  # --ladder: named speed ladders (fractions of the computed flutter speed)
    "flutter": DEFAULT_FRACTIONS,  # towards flutter, stopping at the first growth
    "lco": (0.75, 0.85, 0.92, 1.03, 1.06),  # a cubic wing: three subcritical, two limit cycles
}
LCO_STEP_S = 10.0  # sim seconds a limit-cycle step may take to settle (--ladder lco's --step-s)
NODES = ("simulator", "pulse_injector", "flutter_monitor", "recorder", "rerun_bridge")


@dataclass
class StepResult:
    fraction: float
    U_inf: float
    verdict: str = UNDETERMINED
    level: int = 0
    stopped: bool = False
    sweep: dict = field(default_factory=dict)  # the monitor's identification at this speed
    repeats: list = field(default_factory=list)  # why the monitor refused each earlier flight
    lco: dict | None = None  # the limit cycle the monitor judged: amplitude of ξ, ω (rad/s)
    model_lco: object = None  # the model's settled limit cycle (model.lco.LCO) at this speed

    @property
    def refused(self) -> str | None:
        """The monitor's reason if it refused this step's (last) decay."""
        return self.sweep.get("reason") if self.sweep.get("result") == "refused" else None

    def mode(self) -> tuple[float | None, float | None]:
        """(ζ, ω rad/s) of the least-damped mode the monitor identified, or Nones."""
        try:
            z = float(self.sweep["least_damped_zeta"])
            w = float(self.sweep["least_damped_omega_rad_s"])
        except (KeyError, ValueError):
            return None, None
        return z, w

    def predicted(self) -> tuple[float, float, float] | None:
        try:
            return tuple(float(self.sweep[k]) for k in
                         ("predicted_V_F", "predicted_lower", "predicted_upper"))  # fmt: skip
        except (KeyError, ValueError):
            return None


class Stopped(Exception):
    """A signal asked the flight to stop."""


def _parse(argv):
    p = argparse.ArgumentParser(prog="aeroelastic-ros flight-test", description=__doc__)
    p.add_argument("config", nargs="?", default="config/default.yaml")
    p.add_argument("--run", default=None, help="run name (default: flight-<UTC time>)")
    p.add_argument("--bags", default="bags", help="folder for the bag and the .rrd")
    p.add_argument("--fractions", default=None,
                   help="speed steps as fractions of the computed flutter speed (default: the "
                        "ladder's)")  # fmt: skip
    p.add_argument("--ladder", choices=sorted(LADDERS), default="flutter",
                   help="flutter: " + ",".join(map(str, LADDERS["flutter"])) + " (stops at "
                        "growth); lco: " + ",".join(map(str, LADDERS["lco"])) + " for a wing "
                        "with cubic stiffness, each step past flutter watched until the "
                        "monitor judges a settled limit cycle")  # fmt: skip
    p.add_argument("--step-s", type=float, default=None,
                   help=f"sim seconds watched per step (default 2; {LCO_STEP_S:g} with "
                        "--ladder lco)")  # fmt: skip
    p.add_argument("--rate-factor", type=float, default=1.0, help="sim seconds per wall second")
    p.add_argument("--amplitude", type=float, default=0.02, help="blast ℘_m at each step")
    p.add_argument("--tau-p", type=float, default=5.0, help="blast τ_p at each step")
    p.add_argument(
        "--max-repeats",
        type=int,
        default=2,
        metavar="N",
        help="times a test point is flown again when the monitor refused its decay "
        "as insufficient data (lost samples, an identification abandoned)",
    )
    p.add_argument("--viewer", action="store_true", help="open rerun live (spawn a viewer)")
    p.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: private)")
    p.add_argument("--summary-json", default=None, metavar="FILE",
                   help="also write the summary as JSON (default bags/<run>.json)")  # fmt: skip
    add_turbulence_options(p, "fly in MIL-F-8785C turbulence of this intensity "
                           "(docs/turbulence.md)")  # fmt: skip
    a = p.parse_args(argv)
    if a.fractions is None:
        a.fractions = ",".join(str(f) for f in LADDERS[a.ladder])
    if a.step_s is None:
        a.step_s = LCO_STEP_S if a.ladder == "lco" else 2.0
    return a


def _turbulence_args(args) -> list[str]:
    """The simulator's parameters for --turbulence (the preset's σ_w and L_w win over the
    config's own)."""
    if args.turbulence is None:
        return []
    out = [f"turbulence:={args.turbulence_kind}", f"turbulence_preset:={args.turbulence}",
           "sigma_w_m_s:=0.0", "scale_length_m:=0.0"]  # fmt: skip
    if args.turbulence_seed is not None:
        out.append(f"turbulence_seed:={int(args.turbulence_seed)}")
    return out


def _signals(stop: threading.Event) -> dict:
    """SIGINT, SIGTERM and SIGHUP set ``stop`` (remembering which); returns the old handlers."""
    got = {}

    def handler(signum, frame):
        got.setdefault("signal", signum)
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    stop.got = got
    return old


def main(argv=None) -> int:
    args = _parse(argv)
    from .model.config import load_wing
    from .model.flutter import flutter
    from .nodes.keys import check_node_sections

    wing = load_wing(args.config)
    check_node_sections(args.config)  # what a node would refuse, before any starts
    fr = [float(x) for x in args.fractions.split(",") if x.strip()]
    if not fr or any(not (0 < f < 2) for f in fr):
        raise ValueError(f"--fractions {args.fractions!r}: each must lie in (0, 2)")
    if not 0 <= args.max_repeats <= 10:
        raise ValueError(f"--max-repeats {args.max_repeats}: allowed 0-10")
    res = flutter(wing, "statespace")
    if not res.kind == "flutter":
        raise ValueError(f"{args.config}: no flutter found below V = 20, nothing to fly towards")
    if args.ladder == "lco" and not wing.nonlinear:
        raise ValueError(f"--ladder lco: {args.config} has no cubic stiffness (cubic_pitch, "
                         "cubic_plunge): a linear wing has no limit cycle")  # fmt: skip
    run = args.run or "flight-" + datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    os.makedirs(args.bags, exist_ok=True)
    bag, rrd = os.path.join(args.bags, run), os.path.join(args.bags, run + ".rrd")
    U_F = res.U_F_m_s if wing.form == "dimensional" else res.V_F
    unit = "m/s" if wing.form == "dimensional" else "(V)"
    print(f"[flight-test] {args.config}: computed flutter speed {U_F:.2f} {unit}, "
          f"ω_F = {res.omega_F_rad_s:.1f} rad/s; run {run}", flush=True)  # fmt: skip

    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from .launcher import child_env, foreign_wing, start_nodes

    chosen = args.domain is not None or "ROS_DOMAIN_ID" in env
    if args.domain is not None:
        env["ROS_DOMAIN_ID"] = str(args.domain)
    for k in range(1 if chosen else 10):  # a private domain that no other wing publishes on
        if not chosen:
            env["ROS_DOMAIN_ID"] = str(150 + (os.getpid() + k) % 60)
        busy = foreign_wing(child_env(env))
        if not busy:
            break
    if busy:
        print(f"[flight-test] error: ROS domain {env['ROS_DOMAIN_ID']} already has a publisher "
              f"on {', '.join(busy)}: another wing's messages would mix with this flight's; "
              "stop it or choose another domain (--domain)",
              file=sys.stderr, flush=True)  # fmt: skip
        return 2
    os.environ.update(env)

    # node-qualified overrides: a node's own section in the params file beats a plain -p
    bridge = ["mode:=spawn"] if args.viewer else ["mode:=save", f"rrd_path:={os.path.abspath(rrd)}"]
    node_args = {
        "simulator": [f"rate_factor:={float(args.rate_factor)}", *_turbulence_args(args)],
        # on demand only; its start well past the injector's view of sim time, which is as old
        # as the last /clock (0.1 s of sim time apart)
        "pulse_injector": [
            "schedule_kind:=['blast']",
            "schedule_t_start:=[1.0e9]",
            "demand_lead_s:=0.3",
        ],
        "recorder": [f"output:={os.path.abspath(bag)}"],
        "rerun_bridge": bridge,
    }
    node_args = {n: [x for a in v for x in ("-p", f"{n}:{a}")] for n, v in node_args.items()}
    stop = threading.Event()
    old = _signals(stop)
    steps, health, rc = [], None, 0
    try:
        launch = start_nodes(args.config, NODES, extra_args=node_args, env=env, cancel=stop)
        try:
            if stop.is_set():
                raise Stopped
            if launch.skipped or not launch.alive():
                raise RuntimeError("not every node started: " + (", ".join(launch.skipped)
                                                                or "exit"))  # fmt: skip
            director = _fly(args, wing, fr, U_F, launch, stop, steps)
            health = instrument_health(director)
            director.close()
        except Stopped:
            rc = 128 + stop.got.get("signal", signal.SIGINT)
            print(f"[flight-test] stopped by {signal.Signals(rc - 128).name}", flush=True)
        except RuntimeError as e:
            print(f"[flight-test] error: {e}", file=sys.stderr, flush=True)
            rc = 1
        launch.stop()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    _model_lcos(steps, wing, res, args)
    summary(steps, U_F, unit, res, wing, health)
    doc = summary_document(steps, U_F, unit, res, wing, health)
    doc.update(run=run, rc=rc, bag=bag, rrd=None if args.viewer else rrd)
    with open(args.summary_json or os.path.join(args.bags, run + ".json"), "w") as f:
        json.dump(doc, f, indent=1)
    for path in (bag,) + (() if args.viewer else (rrd,)):
        done = os.path.join(path, "metadata.yaml") if path == bag else path  # a finished bag
        ok = os.path.exists(done) and os.path.getsize(done) > 0
        shown = os.path.join(path, "") if path == bag else path
        print(f"[flight-test] {'wrote' if ok else 'MISSING'} {shown}", flush=True)
        if not ok and rc == 0:
            rc = 1
    return rc


def _model_lcos(steps, wing, res, args) -> None:
    """The model's settled limit cycle (batch integration of the same wing after the same
    blast) at each step past flutter of a wing with cubic stiffness."""
    if not wing.nonlinear:
        return
    from .model.lco import settled_lco

    for st in steps:
        if st.fraction > 1.0:
            st.model_lco = settled_lco(wing.at_speed(st.fraction * res.V_F),
                                       amplitude=args.amplitude, tau_p=args.tau_p)  # fmt: skip


def _fly(args, wing, fractions, U_F, launch, stop, steps: list):
    """Fly the ladder, appending to ``steps`` as it goes; returns the (open) director."""
    from .flight_director import Director

    def alive():
        if stop.is_set():
            raise Stopped
        return launch.alive()

    director = Director(wing, alive=alive)
    try:
        director.wait_ready(timeout=60.0)
        for i, f in enumerate(fractions):
            speed = f * U_F
            st = StepResult(fraction=f, U_inf=speed)
            steps.append(st)
            lco = wing.nonlinear and f > 1.0  # growth may end in a limit cycle: watched through
            for attempt in range(args.max_repeats + 1):
                again = f" (again: {st.repeats[-1]})" if attempt else ""
                print(f"[flight-test] step {i + 1}/{len(fractions)}: speed {speed:.2f} "
                      f"({100 * f:.0f} % of flutter), blast{again}", flush=True)  # fmt: skip
                seq = director.step_seq(speed)
                st.verdict, st.level, st.stopped = UNDETERMINED, 0, False
                director.set_speed(speed)
                t_fire = director.fire_blast(args.amplitude, args.tau_p)
                director.watch(st, t_fire, args.step_s, stop_on_error=f > 1.0, lco=lco)
                said = (f"  (amplitude ξ {st.lco['amplitude']:.5g} at {st.lco['omega_rad_s']:.4g} "
                        "rad/s)" if st.lco else "")  # fmt: skip
                print(f"[flight-test]   → {st.verdict}{said}"
                      f"{'  (amplitude limit)' if st.stopped else ''}", flush=True)  # fmt: skip
                if f >= 1.0:
                    break  # judged by its verdict; identified (or not) at the end
                # a subcritical step's identification before the next step: a decay the
                # monitor refused as insufficient data is flown again
                st.sweep = director.step_result(speed, timeout=60.0, newer_than=seq) or {}
                if (st.refused is None or st.sweep.get("repeat") != "yes"
                        or attempt == args.max_repeats):  # fmt: skip
                    break
                st.repeats.append(st.refused)
                print(f"[flight-test]   monitor refused the decay: {st.refused}", flush=True)
            if st.stopped or st.level >= 2:
                break
        for st in steps:  # above flutter: a decay cut short by the amplitude limit (the
            # simulator stops within the 1.5 s window) is never identified: not waited for long.
            # A cubic wing past flutter has no linear free decay to identify: its step is the
            # limit cycle
            if st.sweep or (wing.nonlinear and st.fraction > 1.0):
                continue
            wait = 2.0 if st.stopped else 15.0
            grace = 2.0 if st.fraction > 1.0 else None
            st.sweep = director.step_result(st.U_inf, timeout=wait, stop_grace=grace) or {}
    except BaseException:
        director.close()
        raise
    return director


if __name__ == "__main__":
    sys.exit(main())
