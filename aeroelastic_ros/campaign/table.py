"""The journal, the results table and the summary of a campaign's output folder.

* ``journal.jsonl``: one JSON line per finished case (its hash, index, parameters, outputs,
  error, CPU and wall time), appended and flushed as each case ends. A rerun reads it and skips
  every case whose hash it holds; a line cut short by a kill is ignored (that case runs again).
* ``results.csv``: one row per finished case in case order, every input and output with its
  unit in the header (``name [unit]``), floats as their shortest round-trip text (``repr``),
  written whole to a temporary file and renamed, so it is never half a table. It depends only
  on the cases' results, not on the order they finished in, nor on their timings (those are in
  the journal and the summary).
* ``summary.json``: counts, times, the worst cases and the envelopes (:func:`summarize`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections import defaultdict

from .runners import OUTPUTS
from .spec import param_spec

__all__ = ["Journal", "summarize", "write_table"]


class Journal:
    """The finished cases of an output folder, by hash; :meth:`add` appends one."""

    def __init__(self, folder: str):
        os.makedirs(folder, exist_ok=True)
        self.path = os.path.join(folder, "journal.jsonl")
        self.done: dict[str, dict] = {}
        if os.path.exists(self.path):
            with open(self.path, "rb") as f:
                data = f.read()
            good = 0
            for line in data.splitlines(keepends=True):
                try:
                    rec = json.loads(line)
                except ValueError:
                    break  # a torn last line: the rest is not trusted
                if not line.endswith(b"\n"):
                    break
                self.done[rec["hash"]] = rec
                good += len(line)
            if good != len(data):  # cut the torn tail, so that appends start on a new line
                with open(self.path, "r+b") as f:
                    f.truncate(good)
        self._f = open(self.path, "a", encoding="utf-8")

    def add(self, rec: dict) -> None:
        self._f.write(json.dumps(rec, separators=(",", ":")) + "\n")
        self._f.flush()
        self.done[rec["hash"]] = rec

    def close(self) -> None:
        self._f.close()


def _text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _unit(name: str) -> str:
    if name in ("sample", "seed"):
        return "-"
    return param_spec(name).unit


def columns(compute: str, param_names: list[str]) -> list[str]:
    """The table's header: case, hash, the inputs, the outputs, error; each ``name [unit]``."""
    inputs = [f"{n} [{_unit(n)}]" for n in param_names]
    return (["case [-]", "hash [-]"] + inputs + [f"{n} [{u}]" for n, u in OUTPUTS[compute]]
            + ["error [-]"])  # fmt: skip


def write_table(path: str, compute: str, cases: list, journal: Journal) -> int:
    """Write ``results.csv`` for the finished ones of ``cases`` (in order); the row count."""
    names: dict[str, None] = {}
    for c in cases:
        names.update(dict.fromkeys(c.params))
    names = list(names)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns(compute, names))
    n = 0
    for c in cases:
        rec = journal.done.get(c.hash)
        if rec is None:
            continue
        out = rec["outputs"]
        w.writerow([c.index, c.hash] + [_text(c.params.get(k, "")) for k in names]
                   + [_text(out.get(k, math.nan)) for k, _ in OUTPUTS[compute]]
                   + [rec["error"]])  # fmt: skip
        n += 1
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(buf.getvalue())
    os.replace(tmp, path)
    return n


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _stats(xs: list[float]) -> dict:
    import numpy as np

    a = np.asarray([x for x in xs if _finite(x)], float)
    if a.size == 0:
        return {"n": 0}
    q = np.percentile(a, [5, 50, 95])
    return {"n": int(a.size), "mean": float(a.mean()), "sd": float(a.std(ddof=1)) if a.size > 1
            else 0.0, "min": float(a.min()), "max": float(a.max()), "p5": float(q[0]),
            "p50": float(q[1]), "p95": float(q[2]), "abs_max": float(np.abs(a).max())}  # fmt: skip


def summarize(compute: str, cases: list, journal: Journal) -> dict:
    """Counts, the worst cases, the envelopes (min/max of every numeric output) and, for a
    search over the tuned gust's H (``pulse.H_m``), the worst H of every other combination."""
    rows = [(c, journal.done[c.hash]) for c in cases if c.hash in journal.done]
    ok = [(c, r) for c, r in rows if not r["error"]]
    errors = [{"case": c.index, "params": c.params, "error": r["error"]}
              for c, r in rows if r["error"]]  # fmt: skip
    units = dict(OUTPUTS[compute])
    env = {}
    for name, unit in OUTPUTS[compute]:
        vals = [r["outputs"].get(name) for _, r in ok]
        vals = [v for v in vals if _finite(v)]
        if vals:
            env[name] = {"min": min(vals), "max": max(vals), "unit": unit}
    s = {"compute": compute, "cases": len(cases), "finished": len(rows), "errors": len(errors),
         "error_cases": errors[:20], "envelope": env}  # fmt: skip

    def worst(key, sign=1.0):
        best = max(ok, key=lambda cr: sign * cr[1]["outputs"].get(key, -math.inf)
                   if _finite(cr[1]["outputs"].get(key)) else -math.inf, default=None)  # fmt: skip
        if best is None or not _finite(best[1]["outputs"].get(key)):
            return None
        c, r = best
        return {
            "case": c.index,
            "params": c.params,
            key: r["outputs"][key],
            "unit": units.get(key, "-"),
        }

    if compute in ("loads", "flight"):
        s["worst"] = {k: worst(k, sg) for k, sg in (("dN_abs_max", 1), ("N_max", 1),
                      ("N_min", -1), ("lift_max", 1), ("lift_min", -1), ("moment_max", 1),
                      ("moment_min", -1))}  # fmt: skip
        if any("pulse.H_m" in c.params for c, _ in ok):
            groups = defaultdict(list)
            for c, r in ok:
                other = tuple((k, v) for k, v in c.params.items()
                              if k not in ("pulse.H_m", "seed"))  # fmt: skip
                groups[other].append((c, r))
            s["tuned_gust_search"] = []
            for other, members in groups.items():
                c, r = max(members, key=lambda cr: cr[1]["outputs"]["dN_abs_max"])
                o = r["outputs"]

                def arg(f, members=members):
                    c, r = max(members, key=lambda cr: f(cr[1]["outputs"]))
                    return c.params["pulse.H_m"], f(r["outputs"])

                H_lift, lift = arg(lambda o: max(o["lift_max"], -o["lift_min"]))
                H_moment, moment = arg(lambda o: max(o["moment_max"], -o["moment_min"]))

                s["tuned_gust_search"].append({
                    **dict(other), "worst_H_m": c.params["pulse.H_m"], "case": c.index,
                    "gradients": len(members), "U_ds_m_s": o["U_ds_m_s"],
                    "worst_H_lift_m": H_lift, "lift_abs_max": lift,
                    "worst_H_moment_m": H_moment, "moment_abs_max": moment,
                    **{k: o[k] for k in ("dN_abs_max", "N_max", "N_min", "lift_max",
                                         "lift_min", "moment_max", "moment_min")},
                })  # fmt: skip
    if compute == "flight":
        s["identification_error"] = {
            k: _stats([r["outputs"].get(k) for _, r in ok])
            for k in ("zeta_error", "omega_error_rad_s")
        }
        verdicts = defaultdict(int)
        for _, r in ok:
            verdicts[r["outputs"].get("verdict", "")] += 1
        s["verdicts"] = dict(verdicts)
    if compute == "flutter":
        s["worst"] = {"U_F_m_s": worst("U_F_m_s", -1), "V_F": worst("V_F", -1),
                      "U_F_over_U": worst("U_F_over_U", -1)}  # fmt: skip
        kinds = defaultdict(int)
        for _, r in ok:
            kinds[r["outputs"].get("kind", "")] += 1
        s["kinds"] = dict(kinds)
    cpu = [r["cpu_s"] for _, r in rows]
    s["cpu_s"] = {"total": sum(cpu), "per_case": sum(cpu) / len(cpu) if cpu else math.nan}
    return _clean(s)


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
