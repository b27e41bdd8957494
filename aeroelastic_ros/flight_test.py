"""The main job: a scripted flutter test flight on the nodes, recorded and viewed.

Starts simulator, pulse injector, flutter monitor, recorder and rerun bridge as processes; then,
like a flight-flutter test, steps the speed towards the computed flutter speed with a pulse at each
step, lets the monitor judge each free decay, and finally goes just past flutter until the monitor
flags growth or the simulator's amplitude limit stops it. Leaves the bag folder ``bags/<run>/``
and ``bags/<run>.rrd`` and prints a summary table (speed, damping estimate, verdict, computed V_F).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass, field
from datetime import UTC, datetime

DEFAULT_FRACTIONS = (0.6, 0.75, 0.85, 0.92, 0.97, 1.03)


@dataclass
class StepResult:
    fraction: float
    U_inf: float
    damping: list = field(default_factory=list)
    frequency: list = field(default_factory=list)
    verdict: str = "undetermined"
    level: int = 0
    stopped: bool = False
    predicted: tuple | None = None
    judged_values: dict = field(default_factory=dict)  # the monitor's status at its verdict

    def zeta(self) -> float | None:
        """The monitor's damping ratio at its verdict, else its last per-cycle estimate."""
        try:
            return float(self.judged_values["damping_ratio"])
        except (KeyError, ValueError):
            return self.damping[-1] if self.damping else None

    def omega(self) -> float | None:
        try:
            return float(self.judged_values["frequency_rad_s"])
        except (KeyError, ValueError):
            return self.frequency[-1] if self.frequency else None


def _parse(argv):
    p = argparse.ArgumentParser(prog="aeroelastic-ros flight-test", description=__doc__)
    p.add_argument("config", nargs="?", default="config/default.yaml")
    p.add_argument("--run", default=None, help="run name (default: flight-<UTC time>)")
    p.add_argument("--bags", default="bags", help="folder for the bag folder and .rrd")
    p.add_argument("--fractions", default=",".join(str(f) for f in DEFAULT_FRACTIONS),
                   help="speed steps as fractions of the computed flutter speed")  # fmt: skip
    p.add_argument("--step-s", type=float, default=2.0, help="sim seconds watched per step")
    p.add_argument("--rate-factor", type=float, default=1.0, help="sim seconds per wall second")
    p.add_argument("--amplitude", type=float, default=0.02, help="blast ℘_m at each step")
    p.add_argument("--tau-p", type=float, default=5.0, help="blast τ_p at each step")
    p.add_argument("--viewer", action="store_true", help="open rerun live (spawn a viewer)")
    p.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: private)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(argv)
    from .model.config import load_wing
    from .model.flutter import flutter

    wing = load_wing(args.config)
    fr = [float(x) for x in args.fractions.split(",") if x.strip()]
    if not fr or any(not (0 < f < 2) for f in fr):
        raise ValueError(f"--fractions {args.fractions!r}: each must lie in (0, 2)")
    res = flutter(wing, "statespace")
    if not res.kind == "flutter":
        raise ValueError(f"{args.config}: no flutter found below V = 20, nothing to fly towards")
    run = args.run or "flight-" + datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    os.makedirs(args.bags, exist_ok=True)
    bag, rrd = os.path.join(args.bags, run), os.path.join(args.bags, run + ".rrd")
    U_F = res.U_F_m_s if wing.form == "dimensional" else res.V_F
    unit = "m/s" if wing.form == "dimensional" else "(V)"
    print(f"[flight-test] {args.config}: computed flutter speed {U_F:.2f} {unit}, "
          f"ω_F = {res.omega_F_rad_s:.1f} rad/s; run {run}", flush=True)  # fmt: skip

    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.domain is not None:
        env["ROS_DOMAIN_ID"] = str(args.domain)
    elif "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 60)
    os.environ.update(env)

    from .launcher import start_nodes

    # node-qualified overrides: a node's own section in the params file beats a plain -p
    bridge = ["mode:=spawn"] if args.viewer else ["mode:=save", f"rrd_path:={os.path.abspath(rrd)}"]
    node_args = {
        "simulator": [f"rate_factor:={float(args.rate_factor)}"],
        "pulse_injector": ["schedule_kind:=['blast']", "schedule_t_start:=[1.0e9]"],
        "recorder": [f"output:={os.path.abspath(bag)}"],
        "rerun_bridge": bridge,
    }
    node_args = {n: [x for a in v for x in ("-p", f"{n}:{a}")] for n, v in node_args.items()}
    nodes = ["simulator", "pulse_injector", "flutter_monitor", "recorder", "rerun_bridge"]
    launch = start_nodes(args.config, nodes, extra_args=node_args, env=env)
    try:
        if launch.skipped or not launch.alive():
            raise RuntimeError("not every node started: " + (", ".join(launch.skipped) or "exit"))
        steps = _fly(args, wing, fr, U_F, launch)
    except RuntimeError as e:
        print(f"[flight-test] error: {e}", file=sys.stderr, flush=True)
        launch.stop()
        return 1
    launch.stop()
    _summary(steps, U_F, unit, res, wing)
    for path in (bag,) + (() if args.viewer else (rrd,)):
        done = os.path.join(path, "metadata.yaml") if path == bag else path  # a finished bag
        ok = os.path.exists(done) and os.path.getsize(done) > 0
        shown = os.path.join(path, "") if path == bag else path
        print(f"[flight-test] {'wrote' if ok else 'MISSING'} {shown}", flush=True)
        if not ok:
            return 1
    return 0


def _fly(args, wing, fractions, U_F, launch):
    from .flight_director import Director

    director = Director(wing, alive=launch.alive)
    steps = []
    try:
        director.wait_ready(timeout=60.0)
        for i, f in enumerate(fractions):
            speed = f * U_F
            st = StepResult(fraction=f, U_inf=speed)
            print(f"[flight-test] step {i + 1}/{len(fractions)}: speed {speed:.2f} "
                  f"({100 * f:.0f} % of flutter), blast", flush=True)  # fmt: skip
            director.set_speed(speed)
            director.fire_blast(args.amplitude, args.tau_p)
            director.watch(st, args.step_s, stop_on_error=f > 1.0)
            steps.append(st)
            print(f"[flight-test]   → {st.verdict}, ζ ≈ {_fmt(st.zeta())}"
                  f"{'  (amplitude limit)' if st.stopped else ''}", flush=True)  # fmt: skip
            if st.stopped or st.level >= 2:
                break
    finally:
        director.close()
    return steps


def _fmt(x, spec="+.4f"):
    return format(x, spec) if x is not None else "—"


def least_damped(wing, V: float) -> tuple[float, float]:
    """ζ and ω (rad/s) of the least-damped oscillatory eigenvalue of A at speed parameter V."""
    import numpy as np

    from .model.statespace import build

    lam = np.linalg.eigvals(build(wing.at_speed(V)).A)
    lam = lam[lam.imag > 1e-9]
    i = int(np.argmax(lam.real))
    return float(-lam[i].real / abs(lam[i])), float(lam[i].imag * V * wing.omega_alpha)


def _summary(steps, U_F, unit, res, wing) -> None:
    print()
    print(f"{'step':>4}  {'speed ' + unit:>12}  {'% V_F':>6}  {'ζ monitor':>10}  {'ζ eigen':>8}  "
          f"{'ω monitor':>10}  {'ω eigen':>8}  verdict")  # fmt: skip
    for i, st in enumerate(steps):
        z_e, w_e = least_damped(wing, st.fraction * res.V_F)
        w_m = _fmt(st.omega(), ".2f")
        print(f"{i + 1:>4}  {st.U_inf:>12.2f}  {100 * st.fraction:>6.1f}  {_fmt(st.zeta()):>10}  "
              f"{z_e:>+8.4f}  {w_m:>10}  {w_e:>8.2f}  "
              f"{st.verdict}{' + amplitude limit' if st.stopped else ''}")  # fmt: skip
    print("(ζ: damping ratio, negative = growing; ω in rad/s; eigen = the least-damped root of A)")
    below = [st.predicted for st in steps if st.fraction < 1.0 and st.predicted is not None]
    if below and all(map(math.isfinite, below[-1])):
        p, lo, hi = below[-1]
        off = 100 * (p / U_F - 1)
        print(f"predicted flutter speed from the subcritical steps (monitor): {p:.2f} {unit} "
              f"[{lo:.2f}, {hi:.2f}], {off:+.2f} % from the computed one")  # fmt: skip
    else:
        print(
            "predicted flutter speed from the subcritical steps: none published (fewer than 3 "
            "identified steps)"
        )
    print(f"computed flutter speed (state space): {U_F:.2f} {unit}, k_F = {res.k_F:.3f}")
    print()
    sys.stdout.flush()


if __name__ == "__main__":
    sys.exit(main())
