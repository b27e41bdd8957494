"""Property-based tests (hypothesis) of the parameter validation: ``Spec.check`` over every
SPECS entry and every simulator node parameter, ``make_wing`` over whole parameter sets, and the
injector's ``check_params``. Thousands of inputs; every outcome is a value in canonical type or
one ``ValueError`` line naming the parameter, never another exception, never a non-finite wing.

The event schema has its own properties in test/test_events.py (not repeated here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from aeroelastic_ros.model.params import MIN_LIFT_SLOPE, SPECS, Spec, make_wing
from aeroelastic_ros.nodes import ros_params
from aeroelastic_ros.nodes.simulator import NODE_SPECS

MANY = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
WHOLE = settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ALL_SPECS = {**SPECS, **{f"simulator.{k}": v for k, v in NODE_SPECS.items()}}
NUMERIC = {k: s for k, s in ALL_SPECS.items() if s.kind in ("float", "int")}

anything = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.integers(-(10**400), 10**400)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.binary(max_size=8)
    | st.sampled_from([np.float64(1.0), np.int64(1), np.bool_(True), np.float32(np.nan)]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=6,
)


def assert_refusal(spec: Spec, err: ValueError):
    msg = str(err)
    assert "\n" not in msg and f"'{spec.name}'" in msg, msg
    if spec.kind in ("float", "int", "choice", "lift_slope"):
        assert spec.range_text() in msg, msg


def inside(spec: Spec):
    """Values a numeric spec accepts (ends included unless open)."""
    lo = -1e300 if spec.lo is None else spec.lo
    hi = 1e300 if spec.hi is None else spec.hi
    if spec.kind == "int":
        return st.integers(int(math.ceil(lo)), int(math.floor(hi)))
    return st.floats(lo, hi, exclude_min=spec.lo_open, exclude_max=spec.hi_open, allow_nan=False)


def outside(spec: Spec):
    """Finite floats a numeric spec refuses."""
    parts = []
    if spec.lo is not None:
        parts.append(st.floats(max_value=spec.lo, exclude_max=not spec.lo_open, allow_nan=False,
                               allow_infinity=False))  # fmt: skip
    if spec.hi is not None:
        parts.append(st.floats(min_value=spec.hi, exclude_min=not spec.hi_open, allow_nan=False,
                               allow_infinity=False))  # fmt: skip
    return st.one_of(parts)


@pytest.mark.parametrize("key", sorted(NUMERIC))
@MANY
@given(data=st.data())
def test_numeric_specs_accept_exactly_their_range(key, data):
    spec = NUMERIC[key]
    x = data.draw(inside(spec), label="inside")
    got = spec.check(x)
    assert type(got) is (int if spec.kind == "int" else float)
    assert got == x
    assert spec.check(np.float64(x) if spec.kind == "float" else np.int64(x)) == got  # numpy
    if spec.lo is None and spec.hi is None:
        return
    y = data.draw(outside(spec), label="outside")
    with pytest.raises(ValueError) as e:
        spec.check(y)
    assert_refusal(spec, e.value)


@pytest.mark.parametrize("key", sorted(NUMERIC))
@MANY
@given(value=st.sampled_from([math.nan, math.inf, -math.inf, 10**400, -(10**400)]))
def test_numeric_specs_refuse_non_finite_and_huge(key, value):
    spec = NUMERIC[key]
    with pytest.raises(ValueError) as e:
        spec.check(value)
    assert_refusal(spec, e.value)


@pytest.mark.parametrize("key", sorted(ALL_SPECS))
@MANY
@given(value=anything)
def test_any_value_is_canonical_or_one_line_refusal(key, value):
    """Whatever arrives (text, bytes, lists, numpy, huge ints): a value or one ValueError."""
    spec = ALL_SPECS[key]
    try:
        got = ros_params.check(spec, value)
    except ValueError as e:
        assert_refusal(spec, e)
        return
    if spec.kind == "float":
        assert type(got) is float and math.isfinite(got)
        assert not isinstance(value, bool | str | bytes | np.bool_)
    elif spec.kind == "int":
        assert type(got) is int and not isinstance(value, bool | np.bool_)
    elif spec.kind == "choice":
        assert got in spec.choices
    elif spec.kind == "lift_slope":
        assert got in ("2pi", "helmbold") or (type(got) is float and 0 < got <= 4 * math.pi)
    elif spec.kind == "bool":
        assert got is value and isinstance(value, bool)
    assert ros_params.check(spec, got) == got  # canonical values are fixed points


@MANY
@given(word=st.text(max_size=12))
def test_lift_slope_words(word):
    spec = SPECS["lift_slope"]
    try:
        got = spec.check(word)
    except ValueError as e:
        assert_refusal(spec, e)
        return
    if word.lower() in ("2pi", "helmbold"):
        assert got == word.lower()
    else:
        assert got == float(word) and 0 < got <= 4 * math.pi


# ---- whole wings --------------------------------------------------------------------------
SECTION_KEYS = sorted(n for n, s in SPECS.items() if "section" in s.forms)
DIM_KEYS = sorted(n for n, s in SPECS.items() if "dimensional" in s.forms)
BASE = {
    "section": {
        "mass_ratio": 10.0, "frequency_ratio": 0.5, "radius_of_gyration": 0.5,
        "static_unbalance": 0.125, "elastic_axis": -0.2, "speed": 1.0, "sweep_deg": 15.0,
        "aspect_ratio": 6.0,
    },
    "dimensional": {
        "semispan_m": 6.096, "chord_m": 1.8288, "elastic_axis_chord": 0.33, "cg_chord": 0.43,
        "mass_per_length": 35.71, "inertia_per_length": 8.64, "bending_stiffness": 9.77e6,
        "torsional_stiffness": 0.987e6,
        "speed_m_s": 120.0, "sweep_deg": 0.0,
    },
}  # fmt: skip


# make_wing defects found by these properties (test_wing_derivation_defects below): values of
# open-at-zero parameters under ~1e-300 divide by zero or underflow the derived wing. The whole-
# wing properties keep inputs above TINY so that they keep guarding everything else; lift TINY
# to 0 once those are fixed.
TINY = 1e-50


def valid_value(spec: Spec):
    if spec.kind == "float" and spec.lo == 0 and spec.lo_open:
        hi = 1 - 1e-15 if spec.name == "elastic_axis_chord" else spec.hi
        lo = 1e-15 if spec.name == "elastic_axis_chord" else TINY
        return st.floats(lo, hi, exclude_max=spec.hi_open)
    if spec.kind == "choice":
        return st.sampled_from(spec.choices)
    if spec.kind == "lift_slope":
        return st.sampled_from(["2pi", "helmbold", "HELMBOLD"]) | st.floats(
            MIN_LIFT_SLOPE, 4 * math.pi
        )
    return inside(spec)


@st.composite
def wing_inputs(draw, form: str, bad: bool):
    keys = SECTION_KEYS if form == "section" else DIM_KEYS
    values = dict(BASE[form])
    for k in draw(st.lists(st.sampled_from(keys), unique=True, max_size=len(keys))):
        if bad and draw(st.booleans()):
            value = draw(anything)
            spec = SPECS[k]
            tiny = spec.kind == "float" and spec.lo == 0 and _is_tiny(value)
            values[k] = value if not tiny else TINY  # see TINY
        else:
            values[k] = draw(valid_value(SPECS[k]))
    for k in draw(st.lists(st.sampled_from(sorted(BASE[form])), unique=True, max_size=2)):
        if bad:
            values.pop(k, None)  # a missing required key
    if bad and draw(st.booleans()):
        values[draw(st.sampled_from([*SPECS, "mass_ration", "", "speed "]))] = draw(anything)
    return values


def _is_tiny(value) -> bool:
    try:
        return 0 < float(value) < TINY
    except (TypeError, ValueError, OverflowError):
        return False


def check_wing(w):
    derived = [w.mu, w.omega_bar, w.r_alpha, w.x_alpha, w.a, w.V, w.sweep, w.AR, w.eps, w.C]
    derived += [w.zeta_h, w.zeta_alpha, w.station, w.b, w.omega_alpha, w.rho, w.U, w.U_inf]
    assert all(math.isfinite(x) for x in derived), w
    assert w.mu > 0 and w.omega_bar > 0 and w.V > 0 and w.AR > 0 and w.b > 0 and w.C > 0
    assert w.r_alpha**2 > w.x_alpha**2  # positive definite mass matrix
    assert abs(w.sweep) < math.pi / 2 and -1 < w.a < 1
    again = make_wing(w.values)
    assert again == w and again.values == w.values  # validated values reproduce the wing


@pytest.mark.parametrize("form", ["section", "dimensional"])
@WHOLE
@given(data=st.data())
def test_make_wing_valid_values_give_a_finite_wing_or_one_reason(form, data):
    values = data.draw(wing_inputs(form, bad=False))
    try:
        w = make_wing(values)
    except ValueError as e:  # only the coupled checks may refuse values each in range
        msg = str(e)
        assert "\n" not in msg
        assert "static_unbalance" in msg or "(derived)" in msg, msg
        return
    check_wing(w)
    assert w.form == form


@pytest.mark.parametrize("form", ["section", "dimensional"])
@WHOLE
@given(data=st.data())
def test_make_wing_any_input_gives_a_wing_or_one_value_error(form, data):
    values = data.draw(wing_inputs(form, bad=True))
    try:
        w = make_wing(values)
    except ValueError as e:
        msg = str(e)
        starts = (
            "parameter '",
            "unknown parameter '",
            "missing parameter '",
            "missing parameters '",
            "parameters mix",
        )
        assert "\n" not in msg and msg.startswith(starts), msg
        return
    check_wing(w)


@WHOLE
@given(data=st.data())
def test_wing_replace_refusal_leaves_the_wing_unchanged(data):
    w = make_wing(BASE["section"])
    before = (w, dict(w.values))
    key = data.draw(st.sampled_from(SECTION_KEYS))
    value = data.draw(anything)
    try:
        w2 = w.replace(**{key: value})
    except ValueError:
        pass
    else:
        check_wing(w2)
    assert (w, w.values) == before


# ---- the injector's parameter set ---------------------------------------------------------
def _injector_params(draw):
    from aeroelastic_ros.core.injector import SCHEDULE_KEYS, SPECS

    scalars = {k: s.default for k, s in SPECS.items() if k not in SCHEDULE_KEYS}
    p = dict(scalars)
    n = draw(st.integers(0, 3))
    p["schedule_kind"] = draw(st.lists(st.text(max_size=8) | st.sampled_from(["blast", "gust_sharp"]), min_size=n, max_size=n))  # noqa: E501  # fmt: skip
    for k in ("schedule_t_start", "schedule_amplitude", "schedule_tau_p", "schedule_tau_w"):
        m = n if draw(st.integers(0, 5)) else draw(st.integers(0, 4))
        p[k] = draw(st.lists(st.floats(allow_nan=True), min_size=m, max_size=m))
    for k in draw(st.lists(st.sampled_from(sorted(scalars)), unique=True, max_size=4)):
        default = scalars[k]
        if isinstance(default, str):
            p[k] = draw(st.text(max_size=10) | st.sampled_from(["blast", "gust_traveling"]))
        else:
            p[k] = draw(st.floats(allow_nan=True, allow_infinity=True))
    return p


@WHOLE
@given(data=st.data())
def test_injector_parameter_sets_give_a_plan_or_one_config_error(data):
    from aeroelastic_ros import contracts as events
    from aeroelastic_ros.core.injector import ConfigError, check_params

    p = _injector_params(data.draw)
    try:
        plan = check_params(p)
    except ConfigError as e:
        assert "\n" not in str(e) and str(e)
        return
    for spec in (*plan.schedule, plan.periodic, plan.demand):  # every planned event is valid
        events.make_event(**spec.fields("prop-1", spec.t_start))
    assume(plan.period_s == 0 or plan.period_s >= 0.05)
    assert math.isfinite(plan.demand_lead_s) and math.isfinite(plan.send_ahead_s)


# ---- defects the properties above found, fixed in params.py: tiny inputs, derived ranges ---
DIM = BASE["dimensional"]
SEC = BASE["section"]


@pytest.mark.parametrize(
    "key", ["chord_m", "semispan_m", "torsional_stiffness", "inertia_per_length", "air_density"]
)
def test_tiny_dimensional_values_are_refused_with_value_error(key):
    values = {**DIM, key: 5e-324}
    if key == "air_density":
        values.update(bending_stiffness=1.0, torsional_stiffness=1.0, chord_m=0.5)
    if key == "inertia_per_length":
        values.update(semispan_m=0.5)  # I_alpha * l**2 underflows to 0
    with pytest.raises(ValueError, match=f"'{key}'"):
        make_wing(values)


@pytest.mark.parametrize(
    "key,value,derived",
    [
        ("elastic_axis_chord", 5e-324, "elastic_axis"),
        ("bending_stiffness", 5e-324, "frequency_ratio"),
    ],
)
def test_derived_wing_stays_inside_the_section_ranges(key, value, derived):
    with pytest.raises(ValueError, match=derived):
        make_wing({**DIM, key: value})


def test_tiny_aspect_ratio_is_refused():
    with pytest.raises(ValueError, match="aspect_ratio"):
        make_wing({**SEC, "aspect_ratio": 5e-324})
