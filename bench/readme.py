"""The README's numbers of the main job, from the results of ``bench.system`` (not by hand).

Rewrites the blocks between ``<!-- BEGIN <name> ...-->`` and ``<!-- END <name> -->`` wherever
they are in README.md, docs/realtime.md and bench/README.md:

* ``flight-test``: the summary table of the last quiet run, as ``scripts/main`` prints it;
* ``flight-runs``: every run's predicted flutter speed, the worst step errors, pacing and losses,
  quiet and beside two CPU hogs;
* ``system``: CPU of the main job by process, against the bare rclpy node of the same run.

    python -m bench.readme [--quiet bench/results/system.json] [--hogs .../system_hogs.json]
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = (ROOT / "README.md", ROOT / "docs" / "realtime.md", ROOT / "bench" / "README.md")


def _f(x, spec):
    return format(x, spec) if isinstance(x, int | float) else "—"


def flight_table(run: dict) -> str:
    """The summary table as flight-test prints it (from its JSON summary)."""
    s = run["summary"]
    unit = s["unit"]
    lines = [f"{'step':>4}  {'speed ' + unit:>12}  {'% V_F':>6}  {'ζ monitor':>10}  {'ζ eigen':>8}"
             f"  {'ω monitor':>10}  {'ω eigen':>8}  verdict"]  # fmt: skip
    for i, r in enumerate(s["steps"], 1):
        lines.append(
            f"{i:>4}  {r['speed']:>12.2f}  {100 * r['fraction']:>6.1f}  "
            f"{_f(r['zeta_monitor'], '+.4f'):>10}  {r['zeta_eigen']:>+8.4f}  "
            f"{_f(r['omega_monitor'], '.2f'):>10}  {r['omega_eigen']:>8.2f}  {r['verdict']}"
            f"{' + amplitude limit' if r['stopped'] else ''}"
        )
    p = s["prediction"]
    if p:
        off = 100 * (p[0] / s["computed_flutter_speed"] - 1)
        lines.append(
            f"predicted flutter speed from the subcritical steps (monitor): {p[0]:.2f} {unit} "
            f"[{p[1]:.2f}, {p[2]:.2f}], {off:+.2f} % from the computed one"
        )
    lines.append(f"computed flutter speed (state space): {s['computed_flutter_speed']:.2f} {unit}"
                 f", k_F = {s['k_F']:.3f}")  # fmt: skip
    return "```\n" + "\n".join(lines) + "\n```"


def _errors(run: dict) -> tuple[float, float]:
    """Worst |Δζ| and |Δω|/ω over the steps from 75 % V_F up, below flutter."""
    rows = [r for r in run["summary"]["steps"] if 0.75 <= r["fraction"] < 1.0]
    dz = [abs(r["zeta_monitor"] - r["zeta_eigen"]) for r in rows if r["zeta_monitor"] is not None]
    dw = [abs(r["omega_monitor"] / r["omega_eigen"] - 1) for r in rows
          if r["omega_monitor"] is not None]  # fmt: skip
    missing = len(rows) - len(dz)
    return (max(dz) if dz and not missing else float("nan"),
            max(dw) if dw and not missing else float("nan"))  # fmt: skip


def runs_table(quiet: list, hogs: list) -> str:
    rows = ["| run | hogs | predicted U_F (m/s) | off | worst Δζ (≥ 75 %) | worst Δω/ω | resyncs "
            "| lateness p99 / max (ms) | lost: monitor / recorder / bridge |",
            "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for i, r in enumerate(quiet + hogs, 1):
        s = r["summary"]
        h = s.get("health") or {}
        sim = h.get("simulator") or {}
        p = s["prediction"]
        dz, dw = _errors(r)
        lost = " / ".join(str((h.get(n) or {}).get("lost", "?"))
                          for n in ("flutter_monitor", "recorder", "rerun_bridge"))  # fmt: skip
        pred = f"{p[0]:.2f}" if p else "none"
        off = f"{100 * (p[0] / s['computed_flutter_speed'] - 1):+.2f} %" if p else "—"
        rows.append(f"| {i} | {r['hogs']} | {pred} | {off} | {dz:.1e} | {dw:.1e} | "
                    f"{sim.get('resyncs', '?')} | {sim.get('lateness_p99_ms', '?')} / "
                    f"{sim.get('lateness_max_ms', '?')} | {lost} |")  # fmt: skip
    return "\n".join(rows)


def system_table(quiet: list) -> str:
    names = sorted({n for r in quiet for n in r["cpu_flight"]},
                   key=lambda n: -sum(r["cpu_flight"].get(n, 0) for r in quiet))  # fmt: skip

    def mean(key, name=None):
        vals = [(r[key].get(name, 0.0) if name else r[key]) for r in quiet]
        return sum(vals) / len(vals)

    rows = ["| process | CPU in the flight (share of one core) | whole run |", "|---|---|---|"]
    for n in names:
        rows.append(f"| {n} | {mean('cpu_flight', n):.3f} | {mean('cpu_run', n):.3f} |")
    rows.append(f"| **whole main job** | **{mean('cpu_flight_total'):.3f}** | "
                f"**{mean('cpu_run_total'):.3f}** |")  # fmt: skip
    rows.append(f"| bare rclpy node (baseline, same runs) | {mean('cpu_flight_bare_node'):.4f} | "
                f"{mean('cpu_run_bare_node'):.4f} |")  # fmt: skip
    return "\n".join(rows) + f"\n\n(mean of {len(quiet)} runs)"


def replace_blocks(blocks: dict[str, str]) -> None:
    """Every block, in every file of :data:`DOCS` that has it (SystemExit if none has one)."""
    found = set()
    for path in DOCS:
        text = path.read_text()
        for name, body in blocks.items():
            pat = re.compile(rf"(<!-- BEGIN {name} [^>]*-->\n).*?(\n<!-- END {name} -->)", re.S)
            if pat.search(text):
                found.add(name)
                text = pat.sub(lambda m, b=body: m.group(1) + b + m.group(2), text)
        path.write_text(text)
    if set(blocks) - found:
        raise SystemExit(f"no block {sorted(set(blocks) - found)} in {[str(p) for p in DOCS]}")


def blocks(quiet_path: Path, hogs_path: Path) -> dict[str, str]:
    """Every block's text from the results files of ``bench.system``."""
    quiet = json.loads(Path(quiet_path).read_text())["runs"]
    hogs = json.loads(Path(hogs_path).read_text())["runs"] if Path(hogs_path).exists() else []
    return {
        "flight-test": flight_table(quiet[-1]),
        "flight-runs": runs_table(quiet, hogs),
        "system": system_table(quiet),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench.readme")
    ap.add_argument("--quiet", default=str(ROOT / "bench/results/system.json"))
    ap.add_argument("--hogs", default=str(ROOT / "bench/results/system_hogs.json"))
    a = ap.parse_args(argv)
    replace_blocks(blocks(Path(a.quiet), Path(a.hogs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
