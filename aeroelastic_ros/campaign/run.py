"""``aeroelastic-ros campaign SPEC.yaml``: expand, skip what the journal holds, run the rest on an
executor, write the table, the summary and the plots.

At most ``4 × workers`` cases are in flight at once (a 1e5-case campaign does not sit in the
executor's queue). Each finished case goes to the journal at once; Ctrl-C cancels what has not
started, writes the table of what has finished, and exits 130; the next run does the rest.
"""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, wait

from . import cases as cases_mod
from . import spec as spec_mod
from .executors import check_scheduler, open_executor
from .runners import run_case
from .table import Journal, summarize, write_table

__all__ = ["run"]


def _progress(total: int, initial: int, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="case", desc="campaign", smoothing=0.1,
                disable=quiet or not sys.stderr.isatty(), file=sys.stderr)  # fmt: skip


def run(spec_path: str, scheduler: str = "processes", workers: int | None = None,
        out: str | None = None, retry_errors: bool = False, plots: bool = True,
        quiet: bool = False) -> int:  # fmt: skip
    """Run a campaign; 0 when every case finished without error, 1 if some raised, 130 on
    Ctrl-C. Bad input raises ValueError (one line)."""
    check_scheduler(scheduler)
    if workers is not None and not 1 <= workers <= 4096:
        raise ValueError(f"--workers {workers}: allowed 1 to 4096")
    c = spec_mod.load(spec_path)
    if out:
        c = c.with_output(os.path.abspath(out))
    all_cases = list(cases_mod.expand(c))
    journal = Journal(c.output)
    bags = os.path.join(c.output, "bags") if c.bags else None
    if bags:
        os.makedirs(bags, exist_ok=True)
    job = {"compute": c.compute, "settings": c.settings, "pulse": c.pulse, "base": c.base,
           "bags": bags}  # fmt: skip
    todo = [k for k in all_cases if k.hash not in journal.done
            or (retry_errors and journal.done[k.hash]["error"])]  # fmt: skip
    seen: set[str] = set()
    todo = [k for k in todo if not (k.hash in seen or seen.add(k.hash))]  # identical cases once
    table = os.path.join(c.output, "results.csv")
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr))
    t0, cpu, wall, ran, interrupted = time.perf_counter(), 0.0, 0.0, 0, False
    main_cpu = time.process_time()
    text = "nothing to run"
    try:
        if todo:
            with open_executor(scheduler, workers) as (ex, n, text):
                say(f"campaign {c.name}: {len(all_cases)} cases, {len(all_cases) - len(todo)} "
                    f"done before, {len(todo)} to run on {text}")  # fmt: skip
                bar = _progress(len(all_cases), len(all_cases) - len(todo), quiet)
                pending, it = {}, iter(todo)
                t0, main_cpu = time.perf_counter(), time.process_time()
                try:
                    while True:
                        while len(pending) < 4 * n:
                            k = next(it, None)
                            if k is None:
                                break
                            pending[ex.submit(run_case, job, k.params, k.hash)] = k
                        if not pending:
                            break
                        done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                        for f in done:
                            k = pending.pop(f)
                            try:
                                r = f.result()
                            except Exception as e:  # noqa: BLE001 - the executor lost it
                                r = {"outputs": {}, "error": f"executor: {type(e).__name__}: "
                                     f"{str(e).splitlines()[0] if str(e) else ''}",
                                     "cpu_s": 0.0, "wall_s": 0.0}  # fmt: skip
                            journal.add({"hash": k.hash, "index": k.index, "params": k.params,
                                         **r})  # fmt: skip
                            cpu, wall, ran = cpu + r["cpu_s"], wall + r["wall_s"], ran + 1
                            bar.update(1)
                except KeyboardInterrupt:
                    interrupted = True
                    for f in pending:
                        f.cancel()
                finally:
                    bar.close()
    except KeyboardInterrupt:
        interrupted = True
    elapsed, main_cpu = time.perf_counter() - t0, time.process_time() - main_cpu
    journal.close()
    rows = write_table(table, c.compute, all_cases, journal)
    s = summarize(c.compute, all_cases, journal)
    s["campaign"], s["spec"], s["results"] = c.name, c.path, table
    s["run"] = {"executor": text, "cases_run": ran, "wall_s": elapsed, "case_cpu_s": cpu,
                "case_wall_s": wall, "main_cpu_s": main_cpu,
                "interrupted": interrupted}  # fmt: skip
    with open(os.path.join(c.output, "summary.json"), "w") as f:
        json.dump(s, f, indent=1)
    if interrupted:
        say(f"campaign {c.name}: interrupted; {rows} of {len(all_cases)} cases in {table} "
            "(run again to finish)")  # fmt: skip
        return 130
    if plots and rows:
        from .plots import draw

        made = draw(c, all_cases, journal, c.output)
        s["plots"] = made
        with open(os.path.join(c.output, "summary.json"), "w") as f:
            json.dump(s, f, indent=1)
    if not quiet:
        print(text_summary(s))
    return 1 if s["errors"] else 0


def text_summary(s: dict) -> str:
    r = s["run"]
    lines = [f"campaign {s['campaign']}: {s['finished']} of {s['cases']} cases in "
             f"{s['results']}, {s['errors']} raised; ran {r['cases_run']} on {r['executor']} in "
             f"{r['wall_s']:.2f} s ({r['case_cpu_s']:.2f} s CPU in the cases)"]  # fmt: skip
    for g in s.get("tuned_gust_search", []):
        other = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in g.items() if k not in _SEARCH_KEYS)  # fmt: skip
        lines.append(f"  {other}: worst |ΔN| = {g['dN_abs_max']:.4g} at H = "
                     f"{g['worst_H_m']:.4g} m (U_ds {g['U_ds_m_s']:.4g} m/s EAS; N "
                     f"{g['N_min']:.4g} to {g['N_max']:.4g}); worst |lift| = "
                     f"{g['lift_abs_max']:.5g} N/m at H = {g['worst_H_lift_m']:.4g} m; worst "
                     f"|moment| = {g['moment_abs_max']:.5g} N·m/m at H = "
                     f"{g['worst_H_moment_m']:.4g} m")  # fmt: skip
    for key, w in (s.get("worst") or {}).items():
        if w and "tuned_gust_search" not in s:
            lines.append(f"  worst {key} = {w[key]:.6g} {w['unit']} at case {w['case']}")
    ie = s.get("identification_error", {}).get("zeta_error", {})
    if ie.get("n"):
        lines.append(f"  ζ error (identified − exact) over {ie['n']}: mean {ie['mean']:.3g}, "
                     f"sd {ie['sd']:.3g}, |max| {ie['abs_max']:.3g}")  # fmt: skip
    if s.get("kinds"):
        lines.append("  kinds: " + ", ".join(f"{k} {v}" for k, v in s["kinds"].items()))
    for e in s.get("error_cases", [])[:3]:
        lines.append(f"  case {e['case']} raised: {e['error']}")
    return "\n".join(lines)


_SEARCH_KEYS = ("worst_H_m", "worst_H_lift_m", "worst_H_moment_m", "lift_abs_max",
                "moment_abs_max", "case", "gradients",
                "U_ds_m_s", "dN_abs_max", "N_max", "N_min", "lift_max", "lift_min",
                "moment_max", "moment_min", "sample")  # fmt: skip


def main(argv=None) -> int:
    """The ``campaign`` subcommand's own parser (cli.py delegates to it)."""
    from ..cli import _Parser

    p = _Parser(prog="aeroelastic-ros campaign", description="run a campaign of offline cases")
    p.add_argument("spec", help="the campaign file (YAML; docs/campaigns.md)")
    p.add_argument("--scheduler", default="processes",
                   help="processes (default), serial, dask-local, or tcp://HOST:PORT")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, help="processes/Dask workers (cores)")
    p.add_argument("--out", help="the output folder (default: the spec's 'output')")
    p.add_argument("--retry-errors", action="store_true", help="run cases that raised again")
    p.add_argument("--no-plots", action="store_true", help="no PNG and .rrd plots")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    a = p.parse_args(argv)
    try:
        return run(a.spec, a.scheduler, a.workers, a.out, a.retry_errors, not a.no_plots,
                   a.quiet)  # fmt: skip
    except (ValueError, OSError) as e:
        print(f"aeroelastic-ros campaign: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
