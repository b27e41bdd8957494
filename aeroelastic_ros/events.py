"""Pulse events on the wire: schema ``aeroelastic_ros/event@1`` (docs/interfaces.md), as data.

Both sides use this module: the injector builds events with :func:`make_event` and the simulator
accepts them only through :func:`parse_event`, which refuses anything malformed with one-line
reasons. JSON is parsed with :func:`json.loads` only (no eval, no pickle); NaN/Infinity literals
are refused.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass

SCHEMA = "aeroelastic_ros/event@1"
FEEDBACK_SCHEMA = "aeroelastic_ros/event_feedback@1"
KINDS = ("blast", "sonic_boom", "gust_1cos", "gust_sharp", "gust_traveling")
MAX_BYTES = 4096
_ID = re.compile(r"^[A-Za-z0-9._:-]{1,64}$")
_NEEDS_TAU_P = {"blast", "sonic_boom", "gust_1cos"}
_FIELDS = {"schema", "id", "kind", "t_start", "amplitude", "tau_p", "tau_w"}


class EventError(ValueError):
    """A refused event; ``event_id`` is the id when it could be read."""

    def __init__(self, reason: str, event_id: str | None = None):
        super().__init__(reason)
        self.event_id = event_id


@dataclass(frozen=True)
class Event:
    id: str
    kind: str
    amplitude: float
    t_start: float | None = None
    tau_p: float | None = None
    tau_w: float | None = None

    def to_json(self) -> str:
        d = {"schema": SCHEMA, **{k: v for k, v in asdict(self).items() if v is not None}}
        return json.dumps(d, allow_nan=False)


def _number(d: dict, key: str, lo: float, hi: float, lo_open: bool, eid) -> float:
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise EventError(f"field '{key}' = {v!r} is not a number", eid)
    try:
        x = float(v)
    except OverflowError:
        raise EventError(f"field '{key}' is too large", eid) from None
    if not math.isfinite(x) or x > hi or x < lo or (lo_open and x == lo):
        raise EventError(
            f"field '{key}' = {v!r} out of range {'(' if lo_open else '['}{lo:g}, {hi:g}]", eid
        )
    return x


def _refuse_constant(name: str):
    raise ValueError(f"non-finite literal {name}")


def parse_event(text: str | bytes) -> Event:
    """Validate one event document; raises :class:`EventError` with the reason."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8", errors="strict")
        except UnicodeDecodeError as e:
            raise EventError(f"not UTF-8: {e.reason} at byte {e.start}") from None
    if len(text) > MAX_BYTES:
        raise EventError(f"event is {len(text)} bytes, larger than {MAX_BYTES}")
    try:
        d = json.loads(text, parse_constant=_refuse_constant)
    except (ValueError, RecursionError) as e:
        raise EventError(f"not valid JSON: {e}") from None
    if not isinstance(d, dict):
        raise EventError("event must be a JSON object")
    eid = d.get("id") if isinstance(d.get("id"), str) and _ID.fullmatch(d["id"]) else None
    if d.get("schema") != SCHEMA:
        raise EventError(f"field 'schema' = {d.get('schema')!r}, expected {SCHEMA!r}", eid)
    unknown = sorted(set(d) - _FIELDS)
    if unknown:
        raise EventError(f"unknown field '{unknown[0]}'", eid)
    if eid is None:
        raise EventError(f"field 'id' = {d.get('id')!r} must match {_ID.pattern}")
    kind = d.get("kind")
    if kind not in KINDS:
        raise EventError(f"field 'kind' = {kind!r}, expected one of {', '.join(KINDS)}", eid)
    if "amplitude" not in d:
        raise EventError("missing field 'amplitude'", eid)
    amp = _number(d, "amplitude", -100.0, 100.0, False, eid)
    t_start = _number(d, "t_start", 0.0, 1e9, False, eid) if "t_start" in d else None
    tau_p = tau_w = None
    if kind in _NEEDS_TAU_P:
        if "tau_p" not in d:
            raise EventError(f"missing field 'tau_p' (required for {kind})", eid)
        tau_p = _number(d, "tau_p", 0.0, 1e4, True, eid)
    elif "tau_p" in d:
        raise EventError(f"field 'tau_p' does not apply to {kind}", eid)
    if kind == "gust_traveling":
        if "tau_w" not in d:
            raise EventError("missing field 'tau_w' (required for gust_traveling)", eid)
        tau_w = _number(d, "tau_w", 0.0, 1.0, True, eid)
    elif "tau_w" in d:
        raise EventError(f"field 'tau_w' does not apply to {kind}", eid)
    return Event(id=eid, kind=kind, amplitude=amp, t_start=t_start, tau_p=tau_p, tau_w=tau_w)


def make_event(**fields) -> Event:
    """Build an event and check it by the same rules the simulator applies."""
    ev = Event(**fields)
    try:
        text = ev.to_json()
    except (ValueError, TypeError) as e:  # NaN/inf (allow_nan=False) or a non-JSON value
        raise EventError(f"event cannot be encoded: {e}", fields.get("id")) from None
    return parse_event(text)


def feedback(event_id, accepted: bool, reason: str, **extra) -> str:
    """The simulator's verdict on one event (schema ``aeroelastic_ros/event_feedback@1``)."""
    d = {"schema": FEEDBACK_SCHEMA, "id": event_id, "accepted": accepted, "reason": reason}
    d.update(extra)
    return json.dumps(d, allow_nan=False)


def to_load(ev: Event, tau_start: float):
    """The model load of an accepted event starting at τ_start."""
    from .model.loads import Blast, Gust1Cos, GustSharp

    if ev.kind == "blast":
        return Blast(amplitude=ev.amplitude, tau_p=ev.tau_p, r=1.0, tau0=tau_start)
    if ev.kind == "sonic_boom":
        return Blast(amplitude=ev.amplitude, tau_p=ev.tau_p, r=2.0, tau0=tau_start)
    if ev.kind == "gust_1cos":
        return Gust1Cos(amplitude=ev.amplitude, tau_p=ev.tau_p, tau0=tau_start)
    if ev.kind == "gust_sharp":
        return GustSharp(amplitude=ev.amplitude, tau0=tau_start)
    return GustSharp(amplitude=ev.amplitude, tau0=tau_start, tau_w=ev.tau_w)
