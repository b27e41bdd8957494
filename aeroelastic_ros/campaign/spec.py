"""The campaign file: read, check, and resolve every case parameter against the project's tables.

A case parameter is named as the rest of the project names it, and checked by the same
:class:`~aeroelastic_ros.model.params.Spec` that refuses it elsewhere:

* a bare name is a wing parameter (:data:`~aeroelastic_ros.model.params.SPECS`: ``speed_m_s``,
  ``mass_per_length``, ``sweep_deg`` ... and whatever the table gains later);
* ``simulator.NAME`` a simulator parameter of an offline flight (``dt``, ``t0``, ...);
* ``monitor.NAME`` a flutter-monitor parameter (``decay_window_s``, ``sweep_bootstrap``, ...);
* ``pulse.NAME`` a field of the case's pulse (:data:`PULSE_SPECS`, incl. the tuned gust's
  ``H_m``, ``U_ref_m_s`` and ``F_g`` of CS-25.341(a));
* ``seed``: the case's seed (default: from the case's content, :mod:`.cases`).

A value ``"@seed"`` stands for the case's seed (e.g. a turbulence seed of the wing). Anything
wrong is one :class:`SpecError` line naming the file and the key.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field, replace

from ..contracts import KINDS, LIMITS
from ..model.params import SPECS as WING_SPECS
from ..model.params import Spec

__all__ = ["Campaign", "PULSE_SPECS", "SpecError", "load", "param_spec"]

COMPUTES = ("flight", "loads", "flutter")
TUNED = "tuned_gust"


class SpecError(ValueError):
    """A refused campaign file; the message names the file and the key."""


def _limit(f: str, unit: str, desc: str) -> Spec:
    lo, hi, lo_open = LIMITS[f]
    return Spec(f, "float", desc, unit, lo, hi, lo_open)


PULSE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("kind", "choice", "pulse kind", choices=(*KINDS, TUNED), default=TUNED),
        _limit("amplitude", "-", "℘_m of a blast, w0 = w/U of a gust"),
        _limit("tau_p", "-", "pulse length τ_p"),
        _limit("tau_w", "-", "traveling gust V/(V + V_g)"),
        Spec("t_start_s", "float", "pulse start (flight: sim time; loads: after τ = 0)", "s",
             0.0, 1e9, default=0.0),
        Spec("H_m", "float", "tuned gust: gradient distance H (CS-25.341(a): 9 to 107 m)", "m",
             9.0, 107.0, default=107.0),
        Spec("U_ref_m_s", "float", "tuned gust: reference gust velocity U_ref (EAS)", "m/s",
             0.0, 100.0, True, default=17.07),
        Spec("F_g", "float", "tuned gust: flight profile alleviation factor F_g", "-", 0.0,
             1.0, True, default=1.0),
    ]
}  # fmt: skip
"""The pulse of a case (``pulse.NAME``): an event of the injector's kinds, or the tuned gust
U = (U_ds/2)(1 − cos(π s/H)), 0 ≤ s ≤ 2H, U_ds = U_ref F_g (H/107 m)^(1/6)."""

SEED = Spec("seed", "int", "the case's seed", "-", 0, 2**63 - 1, default=None)


def _tables():
    from ..core.monitor import MONITOR_SPECS
    from ..core.monitor import NODE_SPECS as MON_NODE
    from ..core.simulation import NODE_SPECS as SIM_NODE
    from ..offline import _SIM_KEYS

    return {
        "simulator": {k: SIM_NODE[k] for k in _SIM_KEYS},
        "monitor": {**MONITOR_SPECS, **MON_NODE},
        "pulse": PULSE_SPECS,
    }


def param_spec(name: str) -> Spec:
    """The Spec that checks case parameter ``name``, or ValueError saying what names exist."""
    if name == "seed":
        return SEED
    group, dot, key = name.partition(".")
    if not dot:
        if name in WING_SPECS:
            return WING_SPECS[name]
        raise ValueError(f"unknown parameter '{name}' (a wing parameter, 'seed', or "
                         "simulator.NAME, monitor.NAME, pulse.NAME)")  # fmt: skip
    tables = _tables()
    if group not in tables:
        raise ValueError(f"unknown parameter group '{group}' in '{name}' "
                         f"(allowed: {', '.join(tables)})")  # fmt: skip
    if key not in tables[group]:
        raise ValueError(f"unknown parameter '{name}' (allowed {group}.: "
                         f"{', '.join(sorted(tables[group]))})")  # fmt: skip
    return tables[group][key]


def check_value(name: str, value):
    """``value`` of parameter ``name`` in canonical type; ``"@seed"`` for an integer stays."""
    spec = param_spec(name)
    if value == "@seed":
        if spec.kind != "int" or name == "seed":
            raise ValueError(f"'{name}': '@seed' stands only for an integer parameter")
        return value
    return spec.check(value)


@dataclass(frozen=True)
class Campaign:
    """A checked campaign file. ``base``: the config file's sections (wing values under
    ``"wing"``), sent to the workers so that they read no file."""

    name: str
    path: str
    compute: str
    config: str
    base: dict
    config_digest: str
    settings: dict
    pulse: dict
    product: dict = field(default_factory=dict)
    cases: list = field(default_factory=list)
    monte_carlo: dict | None = None
    output: str = ""
    bags: bool = False

    def with_output(self, out: str) -> Campaign:
        return replace(self, output=out)


TOP = ("campaign", "config", "compute", "settings", "pulse", "cases", "output", "bags")
SETTINGS = {  # name: (kind, lo, hi, default, computes it applies to)
    "duration_s": ("float", 0.0, 1e6, 2.0, ("flight", "loads")),
    "h": ("float", 0.0, 10.0, 0.05, ("loads",)),
    "monitor": ("bool", None, None, True, ("flight",)),
    "compression": (("zstd", "lz4", "none"), None, None, "zstd", ("flight",)),
    "method": (("statespace", "pk"), None, None, "statespace", ("flutter",)),
}


def _err(path: str, key: str, why: str) -> SpecError:
    return SpecError(f"{path}: key '{key}': {why}")


def _grid(path: str, key: str, v) -> list:
    """A list of values, or {from, to, n} (n values, linspace), or {count: N} (0 ... N-1)."""
    if isinstance(v, list):
        if not v:
            raise _err(path, key, "an empty list of values")
        return v
    if isinstance(v, dict) and set(v) == {"count"}:
        n = v["count"]
        if type(n) is not int or not 1 <= n <= 10_000_000:
            raise _err(path, key, f"count = {n!r}: need an integer in [1, 1e7]")
        return list(range(n))
    if isinstance(v, dict) and set(v) == {"from", "to", "n"}:
        lo, hi, n = v["from"], v["to"], v["n"]
        if type(n) is not int or not 1 <= n <= 10_000_000:
            raise _err(path, key, f"n = {n!r}: need an integer in [1, 1e7]")
        if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                   for x in (lo, hi)):  # fmt: skip
            raise _err(path, key, "from and to must be finite numbers")
        if n == 1:
            return [float(lo)]
        return [float(lo + (hi - lo) * i / (n - 1)) for i in range(n)]
    raise _err(path, key, "expected a list of values, {from, to, n} or {count: N}")


def _one(path: str, key: str, name: str, value):
    try:
        return check_value(name, value)
    except ValueError as e:
        raise _err(path, key, str(e)) from None


def _params(path: str, key: str, d) -> dict:
    if not isinstance(d, dict):
        raise _err(path, key, "expected a mapping of parameter names to values")
    return {str(n): _one(path, f"{key}.{n}", str(n), v) for n, v in d.items()}


def _scatter(path: str, key: str, d) -> dict:
    """{name: {normal: [mean, sd]} | {uniform: [lo, hi]}}."""
    if not isinstance(d, dict) or not d:
        raise _err(path, key, "expected {name: {normal: [mean, sd]} or {uniform: [lo, hi]}}")
    out = {}
    for name, law in d.items():
        k = f"{key}.{name}"
        try:
            spec = param_spec(str(name))
        except ValueError as e:
            raise _err(path, k, str(e)) from None
        if spec.kind != "float":
            raise _err(path, k, f"'{name}' is not a real parameter; scatter needs one")
        if not (isinstance(law, dict) and len(law) == 1 and set(law) <= {"normal", "uniform"}):
            raise _err(path, k, "expected {normal: [mean, sd]} or {uniform: [lo, hi]}")
        (dist, ab), = law.items()  # fmt: skip
        if not (isinstance(ab, list) and len(ab) == 2 and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in ab)):  # fmt: skip
            raise _err(path, f"{k}.{dist}", "expected two finite numbers")
        a, b = float(ab[0]), float(ab[1])
        if (dist == "normal" and b < 0) or (dist == "uniform" and b < a):
            raise _err(path, f"{k}.{dist}", "need sd >= 0 (normal) or lo <= hi (uniform)")
        out[str(name)] = (dist, a, b)
    return out


def _config(path: str, spec_dir: str, cfg) -> tuple[str, dict, str]:
    from ..model.config import read_sections, read_text

    if not isinstance(cfg, str) or not cfg:
        raise _err(path, "config", "expected the path of a params file (relative to the spec)")
    full = os.path.normpath(os.path.join(spec_dir, cfg))
    try:
        sections, _ = read_sections(full)
        text = read_text(full)
    except (ValueError, OSError) as e:
        raise _err(path, "config", str(e).splitlines()[0]) from None

    def sec(node):
        return {**sections.get("/**/" + node, {}), **sections.get(node, {}),
                **sections.get("/" + node, {})}  # fmt: skip

    base = {"wing": dict(sections.get("/**", {})), "simulator": sec("simulator"),
            "pulse_injector": sec("pulse_injector"), "monitor": sec("flutter_monitor")}  # fmt: skip
    for k in base["wing"]:
        if k not in WING_SPECS:
            raise _err(path, "config", f"{full}: unknown wing parameter '{k}' in '/**'")
    return full, base, hashlib.sha256(text.encode()).hexdigest()


def load(path: str) -> Campaign:
    """Read and check the campaign file ``path``."""
    from ..model.config import ConfigError, load_yaml  # 9.77e6 a float, as in params files

    try:
        doc = load_yaml(path)  # the params files' reader: regular file, size cap, no aliases
    except ConfigError as e:
        raise SpecError(str(e)) from None
    if not isinstance(doc, dict):
        raise SpecError(f"{path}: expected a mapping with keys {', '.join(TOP)}")
    for k in doc:
        if k not in TOP:
            raise _err(path, str(k), f"unknown key (allowed: {', '.join(TOP)})")
    for k in ("campaign", "config", "compute"):
        if k not in doc:
            raise _err(path, k, "missing")
    name = doc["campaign"]
    if not (isinstance(name, str) and name and all(c.isalnum() or c in "._-" for c in name)):
        raise _err(path, "campaign", f"{name!r}: a name of letters, digits, '.', '_', '-'")
    compute = doc["compute"]
    if compute not in COMPUTES:
        raise _err(path, "compute", f"{compute!r}: allowed {', '.join(COMPUTES)}")
    spec_dir = os.path.dirname(os.path.abspath(path))
    config, base, digest = _config(path, spec_dir, doc["config"])

    given = doc.get("settings") or {}
    if not isinstance(given, dict):
        raise _err(path, "settings", "expected a mapping")
    settings = {}
    for k in given:
        if k not in SETTINGS:
            raise _err(path, f"settings.{k}", f"unknown (allowed: {', '.join(SETTINGS)})")
        if compute not in SETTINGS[k][4]:
            raise _err(path, f"settings.{k}", f"applies to compute {'/'.join(SETTINGS[k][4])}")
    for k, (kind, lo, hi, default, applies) in SETTINGS.items():
        if compute not in applies:
            continue
        v = given.get(k, default)
        if kind == "float":
            ok = isinstance(v, int | float) and not isinstance(v, bool) and lo < v <= hi
            if not ok:
                raise _err(path, f"settings.{k}", f"{v!r}: allowed ({lo:g}, {hi:g}]")
            v = float(v)
        elif kind == "bool":
            if not isinstance(v, bool):
                raise _err(path, f"settings.{k}", f"{v!r}: allowed true, false")
        elif v not in kind:
            raise _err(path, f"settings.{k}", f"{v!r}: allowed {', '.join(kind)}")
        settings[k] = v

    pulse = {}
    if compute != "flutter":
        raw = doc.get("pulse")
        if not isinstance(raw, dict):
            raise _err(path, "pulse", "expected a mapping (kind, and its fields)")
        for k, v in raw.items():
            vals = v if k == "t_start_s" and isinstance(v, list) else [v]  # a list: a schedule
            if not vals:
                raise _err(path, f"pulse.{k}", "an empty list")
            checked = [_one(path, f"pulse.{k}", f"pulse.{k}", x) for x in vals]
            pulse[str(k)] = checked if vals is v else checked[0]
    elif "pulse" in doc:
        raise _err(path, "pulse", "compute flutter takes no pulse")

    cases = doc.get("cases")
    if not isinstance(cases, dict) or not cases:
        raise _err(path, "cases", "expected a mapping with product, list and/or monte_carlo")
    for k in cases:
        if k not in ("product", "list", "monte_carlo"):
            raise _err(path, f"cases.{k}", "unknown (allowed: product, list, monte_carlo)")
    product = {}
    for k, v in (cases.get("product") or {}).items():
        vals = _grid(path, f"cases.product.{k}", v)
        product[str(k)] = [_one(path, f"cases.product.{k}", str(k), x) for x in vals]
    listed = []
    raw_list = cases.get("list") or []
    if not isinstance(raw_list, list):
        raise _err(path, "cases.list", "expected a list of mappings")
    for i, item in enumerate(raw_list):
        listed.append(_params(path, f"cases.list[{i}]", item))
    mc = None
    if "monte_carlo" in cases:
        raw = cases["monte_carlo"]
        if not isinstance(raw, dict) or set(raw) - {"n", "seed", "scatter"} or "n" not in raw:
            raise _err(path, "cases.monte_carlo", "expected {n: N, seed: S, scatter: {...}}")
        n, s = raw["n"], raw.get("seed", 0)
        if type(n) is not int or not 1 <= n <= 10_000_000:
            raise _err(path, "cases.monte_carlo.n", f"{n!r}: need an integer in [1, 1e7]")
        if type(s) is not int or not 0 <= s < 2**63:
            raise _err(path, "cases.monte_carlo.seed", f"{s!r}: need an integer >= 0")
        scatter = _scatter(path, "cases.monte_carlo.scatter", raw.get("scatter"))
        mc = {"n": n, "seed": s, "scatter": scatter}
    if mc and set(mc["scatter"]) & (set(product) | {k for c in listed for k in c}):
        raise _err(path, "cases.monte_carlo.scatter", "a scattered parameter is also gridded")
    bags = doc.get("bags", False)
    if not isinstance(bags, bool) or (bags and compute != "flight"):
        raise _err(path, "bags", "true or false (bags are written by compute flight only)")
    out = doc.get("output", f"{name}.out")
    if not isinstance(out, str) or not out:
        raise _err(path, "output", "expected a folder path (relative to the spec)")
    out = os.path.normpath(os.path.join(spec_dir, out))
    return Campaign(name, os.path.abspath(path), compute, config, base, digest, settings, pulse,
                    product, listed, mc, out, bags)  # fmt: skip
