"""The event schema (aeroelastic_ros/events.py): examples and property-based tests (hypothesis).

Properties: parse_event never raises anything but EventError, never accepts a non-finite or
out-of-range value, and accepts every valid event that make_event builds (round trip equal).
"""

import json
import math
import re

import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from aeroelastic_ros import contracts as events
from aeroelastic_ros.contracts import KINDS, MAX_BYTES, SCHEMA, Event, EventError, parse_event

MANY = settings(max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SOME = settings(MANY, max_examples=500)  # the costlier generators
ID_RE = re.compile(r"[A-Za-z0-9._:-]{1,64}")
NEEDS_TAU_P = {"blast", "sonic_boom", "gust_1cos"}
FIELDS = ("schema", "id", "kind", "t_start", "amplitude", "tau_p", "tau_w")


def assert_valid(ev):
    """Everything an accepted event must satisfy (docs/interfaces.md)."""
    assert isinstance(ev, Event)
    assert isinstance(ev.id, str) and ID_RE.fullmatch(ev.id), repr(ev.id)
    assert ev.kind in KINDS
    assert type(ev.amplitude) is float and math.isfinite(ev.amplitude)
    assert abs(ev.amplitude) <= 100.0
    if ev.t_start is not None:
        assert type(ev.t_start) is float and 0.0 <= ev.t_start <= 1e9
    if ev.kind in NEEDS_TAU_P:
        assert type(ev.tau_p) is float and 0.0 < ev.tau_p <= 1e4
    else:
        assert ev.tau_p is None
    if ev.kind == "gust_traveling":
        assert type(ev.tau_w) is float and 0.0 < ev.tau_w <= 1.0
    else:
        assert ev.tau_w is None
    assert parse_event(ev.to_json()) == ev  # what it accepted it can send again


def parse_or_refuse(text):
    """parse_event's only outcomes: a valid event, or EventError with a one-line reason."""
    try:
        ev = parse_event(text)
    except EventError as e:
        assert str(e) and "\n" not in str(e)
        return None
    assert_valid(ev)
    return ev


# --- strategies ----------------------------------------------------------------------------

ids = st.text(alphabet="abcXYZ0189._:-", min_size=1, max_size=64)
amplitudes = st.floats(-100.0, 100.0, allow_nan=False) | st.integers(-100, 100)
t_starts = st.none() | st.floats(0.0, 1e9, allow_nan=False) | st.integers(0, 10**9)
tau_ps = st.floats(0.0, 1e4, exclude_min=True, allow_nan=False) | st.integers(1, 10**4)
tau_ws = st.floats(0.0, 1.0, exclude_min=True, allow_nan=False) | st.just(1)


@st.composite
def valid_fields(draw):
    kind = draw(st.sampled_from(KINDS))
    f = {"id": draw(ids), "kind": kind, "amplitude": draw(amplitudes)}
    t = draw(t_starts)
    if t is not None:
        f["t_start"] = t
    if kind in NEEDS_TAU_P:
        f["tau_p"] = draw(tau_ps)
    if kind == "gust_traveling":
        f["tau_w"] = draw(tau_ws)
    return f


json_scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
)
json_values = st.recursive(
    json_scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
bad_numbers = st.sampled_from(
    [
        "NaN",
        "-NaN",
        "Infinity",
        "-Infinity",
        "1e400",
        "-1e400",
        "1" + "0" * 400,
        '"1.0"',
        '"NaN"',
        '"inf"',
        "true",
        "false",
        "null",
        "[]",
        "{}",
        "[1.0]",
    ]
)


# --- properties ----------------------------------------------------------------------------


@SOME
@given(valid_fields())
def test_every_valid_event_round_trips(fields):
    ev = events.make_event(**fields)
    assert_valid(ev)
    assert parse_event(ev.to_json()) == ev
    assert parse_event(ev.to_json().encode()) == ev
    assert ev == Event(**fields)  # nothing was altered on the way (ints compare equal)
    assert json.loads(ev.to_json())["schema"] == SCHEMA


@MANY
@given(st.text(max_size=300))
def test_any_text_is_an_event_or_an_event_error(text):
    parse_or_refuse(text)


@MANY
@given(st.binary(max_size=300))
@example(b"\xff")
@example(b'{"schema": "aeroelastic_ros/event@1", "id": "\xc3\x28"}')
def test_any_bytes_are_an_event_or_an_event_error(data):
    parse_or_refuse(data)


@SOME
@given(json_values)
def test_any_json_value_is_an_event_or_an_event_error(value):
    parse_or_refuse(json.dumps(value))  # NaN/Infinity floats become their literals here


@settings(MANY, max_examples=800)
@given(valid_fields(), st.sampled_from(FIELDS + ("extra", "Amplitude", "")), json_values)
@example({"id": "a", "kind": "gust_sharp", "amplitude": 1.0}, "id", "a\n")
def test_a_valid_event_with_one_field_replaced(fields, key, value):
    d = {"schema": SCHEMA, **fields, key: value}
    ev = parse_or_refuse(json.dumps(d))
    if ev is not None:  # only a replacement that is itself valid may pass
        assert key in FIELDS and (key != "schema" or value == SCHEMA)


@SOME
@given(valid_fields(), st.sets(st.sampled_from(FIELDS), min_size=1))
def test_a_valid_event_with_fields_removed(fields, removed):
    d = {"schema": SCHEMA, **fields}
    for k in removed:
        d.pop(k, None)
    optional = {"t_start"} | (set(FIELDS) - set(fields) - {"schema"})
    assert (parse_or_refuse(json.dumps(d)) is not None) == (removed <= optional)


@settings(MANY, max_examples=1000)
@given(valid_fields(), st.sampled_from(("amplitude", "t_start", "tau_p", "tau_w")), bad_numbers)
def test_non_finite_and_wrongly_typed_numbers_are_refused(fields, key, literal):
    d = {"schema": SCHEMA, **fields}
    d[key] = "@@"
    text = json.dumps(d).replace('"@@"', literal)
    assert parse_or_refuse(text) is None


@SOME
@given(
    valid_fields(),
    st.sampled_from(("amplitude", "t_start", "tau_p", "tau_w")),
    st.floats(allow_nan=False, allow_infinity=False) | st.integers(-(10**30), 10**30),
)
def test_numbers_are_accepted_exactly_inside_their_ranges(fields, key, x):
    limits = {
        "amplitude": (-100, 100, False),
        "t_start": (0, 1e9, False),
        "tau_p": (0, 1e4, True),
        "tau_w": (0, 1, True),
    }
    lo, hi, lo_open = limits[key]
    if key == "tau_p":
        applies = fields["kind"] in NEEDS_TAU_P
    elif key == "tau_w":
        applies = fields["kind"] == "gust_traveling"
    else:
        applies = True
    assume(applies)
    d = {"schema": SCHEMA, **fields, key: x}
    inside = lo <= x <= hi and not (lo_open and x == lo)
    ev = parse_or_refuse(json.dumps(d))
    assert (ev is not None) == inside, (key, x)


@settings(max_examples=200, deadline=None)
@given(valid_fields(), st.integers(1, 50_000))
def test_payload_size_limit(fields, extra):
    text = events.make_event(**fields).to_json()
    padded = text[:-1] + " " * (MAX_BYTES - len(text)) + "}"
    assert len(padded) == MAX_BYTES and parse_event(padded) == parse_event(text)
    too_big = text[:-1] + " " * (MAX_BYTES - len(text) + extra) + "}"
    with pytest.raises(EventError, match="larger than"):
        parse_event(too_big)


# --- examples ------------------------------------------------------------------------------


def test_the_documented_example_is_accepted():
    ev = parse_event(
        '{"schema": "aeroelastic_ros/event@1", "id": "inj-3f2a9c-0007", "kind": "blast",'
        ' "t_start": 12.5, "amplitude": 1.0, "tau_p": 15.0}'
    )
    assert ev == Event(id="inj-3f2a9c-0007", kind="blast", amplitude=1.0, t_start=12.5, tau_p=15.0)


@pytest.mark.parametrize(
    "doc, reason",
    [
        ({"id": "a", "kind": "blast", "amplitude": 1, "tau_p": 1}, "schema"),
        (
            {"schema": "aeroelastic_ros/event@2", "id": "a", "kind": "gust_sharp", "amplitude": 1},
            "schema",
        ),
        ({"schema": SCHEMA, "id": "", "kind": "gust_sharp", "amplitude": 1}, "id"),
        ({"schema": SCHEMA, "id": "a b", "kind": "gust_sharp", "amplitude": 1}, "id"),
        ({"schema": SCHEMA, "id": "x" * 65, "kind": "gust_sharp", "amplitude": 1}, "id"),
        ({"schema": SCHEMA, "id": 7, "kind": "gust_sharp", "amplitude": 1}, "id"),
        ({"schema": SCHEMA, "id": "a", "kind": "tornado", "amplitude": 1}, "kind"),
        ({"schema": SCHEMA, "id": "a", "kind": "gust_sharp"}, "amplitude"),
        ({"schema": SCHEMA, "id": "a", "kind": "gust_sharp", "amplitude": True}, "amplitude"),
        ({"schema": SCHEMA, "id": "a", "kind": "blast", "amplitude": 1}, "tau_p"),
        ({"schema": SCHEMA, "id": "a", "kind": "blast", "amplitude": 1, "tau_p": 0}, "tau_p"),
        ({"schema": SCHEMA, "id": "a", "kind": "gust_sharp", "amplitude": 1, "tau_p": 1}, "tau_p"),
        ({"schema": SCHEMA, "id": "a", "kind": "gust_traveling", "amplitude": 1}, "tau_w"),
        (
            {"schema": SCHEMA, "id": "a", "kind": "gust_traveling", "amplitude": 1, "tau_w": 1.5},
            "tau_w",
        ),
        (
            {"schema": SCHEMA, "id": "a", "kind": "gust_sharp", "amplitude": 1, "t_start": -1},
            "t_start",
        ),
        (
            {"schema": SCHEMA, "id": "a", "kind": "gust_sharp", "amplitude": 1, "t_start": None},
            "t_start",
        ),
        (
            {"schema": SCHEMA, "id": "a", "kind": "gust_sharp", "amplitude": 1, "x": 1},
            "unknown field 'x'",
        ),
    ],
)
def test_refusals_name_the_field(doc, reason):
    with pytest.raises(EventError) as e:
        parse_event(json.dumps(doc))
    assert reason in str(e.value)


def test_the_id_is_reported_when_readable():
    with pytest.raises(EventError) as e:
        parse_event(json.dumps({"schema": SCHEMA, "id": "ev-1", "kind": "x", "amplitude": 1}))
    assert e.value.event_id == "ev-1"


def test_deep_nesting_is_refused_not_a_recursion_error():
    nested = "[" * 2000 + "]" * 2000
    assert parse_or_refuse(nested) is None
    assert parse_or_refuse(f'{{"schema": "{SCHEMA}", "id": "a", "amplitude": {nested}}}') is None


# --- regressions found by the properties above (fixed in events.py, ab0a02c) ---------------


def test_bytes_that_are_not_utf8_are_refused_with_event_error():
    """parse_event(b'\\xff') raises UnicodeDecodeError, not EventError."""
    with pytest.raises(EventError):
        parse_event(b"\xff")


def test_a_huge_integer_is_refused_with_event_error():
    """float(10**400) raises OverflowError inside _number; it escapes parse_event."""
    big = "1" + "0" * 400
    doc = f'{{"schema": "{SCHEMA}", "id": "a", "kind": "gust_sharp", "amplitude": {big}}}'
    with pytest.raises(EventError):
        parse_event(doc)


def test_an_id_with_a_trailing_newline_is_refused():
    """`$` in the id pattern matches before a final newline: "a\\n" is accepted as an id."""
    with pytest.raises(EventError):
        parse_event(
            json.dumps({"schema": SCHEMA, "id": "a\n", "kind": "gust_sharp", "amplitude": 1})
        )


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_make_event_refuses_non_finite_with_event_error(bad):
    """make_event(amplitude=nan) raises json's plain ValueError before the check runs."""
    with pytest.raises(EventError):
        events.make_event(id="a", kind="gust_sharp", amplitude=bad)
