"""Bad input: every invalid parameter raises one ValueError naming it, its value and its range.

The cases are data (:func:`spec_cases`, :func:`other_cases`, :func:`file_cases`) so that
``scripts/validation`` can print the same list as a table in docs/model.md.
"""

import math
import os

import pytest

from aeroelastic_ros.model import SPECS, Blast, Gust1Cos, GustSharp, Stepper, build, make_wing
from aeroelastic_ros.model.config import ConfigError, load_wing, parse_set
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.indicial import gust_indicial
from aeroelastic_ros.model.stepping import simulate

SECTION = {
    "mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
    "static_unbalance": 0.125, "elastic_axis": -0.2, "speed": 1.0, "sweep_deg": 15.0,
    "aspect_ratio": 6.0,
}  # fmt: skip
DIMENSIONAL = {
    "semispan_m": 6.096, "chord_m": 1.8288, "elastic_axis_chord": 0.33, "cg_chord": 0.43,
    "mass_per_length": 35.71, "inertia_per_length": 8.64, "bending_stiffness": 9.77e6,
    "torsional_stiffness": 0.987e6,
    "speed_m_s": 120.0, "sweep_deg": 0.0,
}  # fmt: skip
WRONG_TYPES = ["abc", [1.0], True, None, {"v": 1}]


def bad_values(spec):
    """Values outside a spec's allowed set: both ends, non-finite, wrong types."""
    if spec.kind == "choice":
        return ["galerkin", "", 1, True, None]
    if spec.kind == "lift_slope":
        return ["helmholtz", "2 pi", 0, -1.0, 4 * math.pi + 1e-9, math.nan, math.inf, "nan",
                True, None, [6.28]]  # fmt: skip
    out = []
    if spec.lo is not None:
        out.append(spec.lo if spec.lo_open else spec.lo - max(1e-9, abs(spec.lo) * 1e-9))
    if spec.hi is not None:
        out.append(spec.hi if spec.hi_open else spec.hi * (1 + 1e-9) + 1e-9)
    out += [math.nan, math.inf, -math.inf, 10**400]
    if spec.kind == "int":
        out.append(0.5)
    return out + WRONG_TYPES


def spec_cases():
    """(name, value, base values) for every SPECS entry and every bad value."""
    for name, spec in SPECS.items():
        base = SECTION if "section" in spec.forms else DIMENSIONAL
        for value in bad_values(spec):
            yield name, value, base


def _value_texts(value):
    texts = {repr(value)}
    if isinstance(value, str):
        try:
            texts.add(repr(float(value)))
        except ValueError:
            pass
    return texts


@pytest.mark.parametrize(
    "name,value,base", list(spec_cases()), ids=lambda x: repr(x)[:24] if not isinstance(x, dict)
    else ""
)  # fmt: skip
def test_every_spec_refuses_bad_values(name, value, base):
    with pytest.raises(ValueError) as e:
        make_wing({**base, name: value})
    msg = str(e.value)
    assert "\n" not in msg
    assert f"'{name}'" in msg
    assert any(t in msg for t in _value_texts(value)), msg
    assert SPECS[name].range_text() in msg, msg


def test_every_spec_is_exercised_and_good_values_pass():
    """The bases are valid, every spec has bad values; refusing leaves the wing unchanged."""
    w = make_wing(SECTION)
    make_wing(DIMENSIONAL)
    assert {n for n, _, _ in spec_cases()} == set(SPECS)
    before = dict(w.values)
    with pytest.raises(ValueError):
        w.replace(mass_ratio=-1.0)
    with pytest.raises(ValueError):
        w.at_speed(math.nan)
    assert w.values == before and w.mu == 10.0


def _mixed():
    return make_wing({**SECTION, "chord_m": 1.0})


def other_cases():
    """(label, input text, call, substrings the message must hold) beyond single values."""
    sec = make_wing(SECTION)
    model = build(sec)
    yield (
        "unknown name",
        "mass_ration=10",
        lambda: make_wing({**SECTION, "mass_ration": 10.0}),
        ["'mass_ration'", "mass_ratio"],
    )
    for key in sorted(SECTION):
        rest = {k: v for k, v in SECTION.items() if k != key}
        yield "missing key", f"section without {key}", (lambda r=rest: make_wing(r)), [f"'{key}'"]
    for key in ("semispan_m", "torsional_stiffness", "speed_m_s"):
        rest = {k: v for k, v in DIMENSIONAL.items() if k != key}
        yield (
            "missing key",
            f"dimensional without {key}",
            (lambda r=rest: make_wing(r)),
            [f"'{key}'"],
        )
    yield "mixed forms", "section values + chord_m", _mixed, ["chord_m", "mass_ratio", "one form"]
    for x, r in ((0.5, 0.5), (-0.6, 0.5)):
        yield (
            "|x_α| ≥ r_α",
            f"static_unbalance={x}, radius_of_gyration={r}",
            (
                lambda x=x, r=r: make_wing(
                    {**SECTION, "static_unbalance": x, "radius_of_gyration": r}
                )
            ),
            ["'static_unbalance'", f"{x:g}", f"r_α = {r:g}"],
        )
    yield (
        "|x_α| ≥ r_α (dimensional)",
        "cg_chord=0.95, inertia_per_length=1.0",
        lambda: make_wing({**DIMENSIONAL, "cg_chord": 0.95, "inertia_per_length": 1.0}),
        ["'static_unbalance'", "r_α"],
    )
    yield (
        "derived μ out of range",
        "air_density=1e-9",
        lambda: make_wing({**DIMENSIONAL, "air_density": 1e-9}),
        ["'mass_ratio (derived)'", "(0, 100000]"],
    )
    yield (
        "derived V out of range",
        "speed_m_s=9999, torsional_stiffness=1",
        lambda: make_wing({**DIMENSIONAL, "speed_m_s": 9999.0, "torsional_stiffness": 1.0}),
        ["'speed (derived)'", "[0.001, 100]"],
    )
    for label, call, must in (
        ("tau_p=0", lambda: Blast(tau_p=0.0), ["'tau_p'", "0.0", "(0, 1e+06]"]),
        ("tau_p=-15", lambda: Blast(tau_p=-15.0), ["'tau_p'", "-15.0", "(0, 1e+06]"]),
        ("r=-1", lambda: Blast(r=-1.0), ["'r'", "-1.0", "(0, 10]"]),
        ("r=0", lambda: Blast(r=0.0), ["'r'", "0.0", "(0, 10]"]),
        ("r='2'", lambda: Blast(r="2"), ["'r'", "'2'", "wrong type"]),
        ("amplitude=nan", lambda: Blast(amplitude=math.nan), ["'amplitude'", "nan"]),
        ("tau0=inf", lambda: Blast(tau0=math.inf), ["'tau0'", "inf"]),
        ("Gust1Cos tau_p=0", lambda: Gust1Cos(tau_p=0.0), ["'tau_p'", "0.0"]),
        ("Gust1Cos tau_w=0", lambda: Gust1Cos(tau_w=0.0), ["'tau_w'", "0.0", "(0, 1]"]),
        ("GustSharp tau_w=1.5", lambda: GustSharp(tau_w=1.5), ["'tau_w'", "1.5", "(0, 1]"]),
        ("GustSharp tau_w=nan", lambda: GustSharp(tau_w=math.nan), ["'tau_w'", "nan"]),
        ("gust_indicial(0)", lambda: gust_indicial(0.0), ["'tau_w'", "0.0", "(0, 1]"]),
        ("Stepper h=0", lambda: Stepper(model, 0.0), ["'h'", "0.0", "(0, inf)"]),
        ("Stepper h=nan", lambda: Stepper(model, math.nan), ["'h'", "nan"]),
        ("simulate tau_end=-1", lambda: simulate(model, Blast(), -1.0, 0.1), ["'tau_end'", "-1"]),
        ("simulate h=0", lambda: simulate(model, Blast(), 10.0, 0.0), ["'h'", "0.0"]),
        ("flutter method", lambda: flutter(sec, "vg"), ["'method'", "'vg'", "statespace"]),
        ("--set without =", lambda: parse_set(["speed"]), ["'speed'", "NAME=VALUE"]),
    ):
        yield "load / run", label, call, must


FILES = {
    "broken YAML": "/**:\n  ros__parameters:\n    speed: [1.0\n",
    "empty file": "",
    "only a comment": "# the wing goes here\n",
    "NUL character": "/**:\n  ros__parameters:\n    speed: 1.0\x00\n",
    "no /** section": "simulator:\n  ros__parameters:\n    rate_hz: 100\n",
    "not a mapping": "- 1\n- 2\n",
    "section without ros__parameters": "/**:\n  speed: 1.0\n",
    "unknown key": "/**:\n  ros__parameters:\n    mass_ratio: 10.0\n    colour: red\n",
    "bad value": "/**:\n  ros__parameters:\n"
    + "".join(f"    {k}: {v}\n" for k, v in SECTION.items() if k != "speed")
    + "    speed: -1.0\n",
    "missing key": "/**:\n  ros__parameters:\n"
    + "".join(f"    {k}: {v}\n" for k, v in SECTION.items() if k != "mass_ratio"),
    "mixed section / dimensional": "/**:\n  ros__parameters:\n"
    + "".join(f"    {k}: {v}\n" for k, v in SECTION.items())
    + "    chord_m: 1.0\n",
    "huge integer": "/**:\n  ros__parameters:\n"
    + "".join(f"    {k}: {v}\n" for k, v in SECTION.items() if k != "mass_ratio")
    + "    mass_ratio: 1"
    + "0" * 400
    + "\n",
}
BINARY = {
    "a latin-1 byte": "# wing of the caf\xe9\n/**:\n  ros__parameters:\n    speed: 1.0\n".encode(
        "latin-1"
    ),
    "a latin-1 value": b"/**:\n  ros__parameters:\n    reduction: mod\xe9l\n",
    "binary": bytes(range(255, -1, -1)) * 8,
}
FILE_MUST = {
    "a latin-1 byte": [":1:", "not UTF-8", "0xe9", "column 18"],
    "a latin-1 value": [":3:", "not UTF-8", "0xe9", "column 19"],
    "binary": [":1:", "not UTF-8", "0xff", "column 1"],
    "empty file": ["empty params file"],
    "only a comment": ["empty params file"],
    "NUL character": [":3:", "#x0000", "not allowed"],
    "broken YAML": [":4:", "broken YAML"],  # the parser marks the stream end
    "no /** section": ["/**"],
    "not a mapping": [":1:", "mapping"],
    "section without ros__parameters": [":1:", "ros__parameters"],
    "unknown key": [":4:", "'colour'"],
    "bad value": [":10:", "'speed'", "-1.0", "[0.001, 100]"],
    "missing key": ["'mass_ratio'", "missing"],
    "mixed section / dimensional": ["chord_m", "one form"],
    "huge integer": [":10:", "'mass_ratio'", "not finite"],
    "no such file": ["cannot read"],
}


def file_cases(directory):
    """(label, file text, call, substrings) for config files written under ``directory``."""
    for label, text in FILES.items():
        path = os.path.join(directory, label.replace(" ", "_").replace("/", "") + ".yaml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        yield label, text, (lambda p=path: load_wing(p)), [path, *FILE_MUST[label]]
    for label, data in BINARY.items():  # not text: refused in one line naming file and line
        path = os.path.join(directory, label.replace(" ", "_") + ".yaml")
        with open(path, "wb") as f:
            f.write(data)
        yield label, repr(data[:24]), (lambda p=path: load_wing(p)), [path, *FILE_MUST[label]]
    folder = os.path.join(directory, "a_folder.yaml")
    os.makedirs(folder, exist_ok=True)
    yield "a directory", folder, lambda: load_wing(folder), [folder, "is a directory"]
    missing = os.path.join(directory, "absent.yaml")
    yield "no such file", missing, lambda: load_wing(missing), [missing, *FILE_MUST["no such file"]]


@pytest.mark.parametrize("case", list(other_cases()), ids=lambda c: f"{c[0]}:{c[1]}"[:60])
def test_other_bad_input(case):
    _, _, call, must = case
    with pytest.raises(ValueError) as e:
        call()
    msg = str(e.value)
    assert "\n" not in msg
    for part in must:
        assert part in msg, (part, msg)


def test_bad_config_files(tmp_path):
    for label, _, call, must in file_cases(str(tmp_path)):
        with pytest.raises(ConfigError) as e:
            call()
        msg = str(e.value)
        assert "\n" not in msg, label
        for part in must:
            assert part in msg, (label, part, msg)
