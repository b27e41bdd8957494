"""The JSON documents on the wire (docs/interfaces.md), one owner for each: schema, build, parse.

* ``aeroelastic_ros/event@1`` on ``wing/events``: :class:`Event`, built with :func:`make_event`,
  accepted only through :func:`parse_event`;
* ``aeroelastic_ros/event_feedback@1`` on ``wing/event_feedback``: :func:`feedback` builds it,
  :func:`parse_feedback` reads it;
* ``aeroelastic_ros/config@1`` on ``wing/config`` (latched): :func:`config_document` builds it,
  :func:`parse_config` reads it into a :class:`WingConfig`.

Every producer and consumer (nodes, flight director, rerun views) goes through these functions.
JSON is parsed with :func:`json.loads` only (no eval, no pickle); NaN/Infinity literals are
refused; a document that is not valid UTF-8 or is too large is refused with a one-line reason.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass

SCHEMA = "aeroelastic_ros/event@1"
EVENT_SCHEMA = SCHEMA
FEEDBACK_SCHEMA = "aeroelastic_ros/event_feedback@1"
CONFIG_SCHEMA = "aeroelastic_ros/config@1"
KINDS = ("blast", "sonic_boom", "gust_1cos", "gust_sharp", "gust_traveling")
MAX_BYTES = 4096  # of the UTF-8 encoding, not characters
_ID = re.compile(r"^[A-Za-z0-9._:-]{1,64}$")
LIMITS: dict[str, tuple[float, float, bool]] = {
    "t_start": (0.0, 1e9, False),
    "amplitude": (-100.0, 100.0, False),
    "tau_p": (0.0, 1e4, True),
    "tau_w": (0.0, 1.0, True),
}
"""The numeric fields of an event: (low, high, low end open); the high end is closed."""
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


def _number(d: dict, key: str, eid) -> float:
    lo, hi, lo_open = LIMITS[key]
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


def _load(text: str | bytes, max_bytes: int, error: type[ValueError], what: str):
    """json.loads of a document of at most ``max_bytes`` UTF-8 bytes, or ``error(reason)``."""
    if isinstance(text, str):
        try:
            data = text.encode("utf-8")
        except UnicodeEncodeError as e:  # lone surrogates: not text that came off the wire
            raise error(f"not UTF-8: {e.reason} at character {e.start}") from None
    else:
        data = bytes(text)
    if len(data) > max_bytes:
        raise error(f"{what} is {len(data)} bytes, larger than {max_bytes}")
    try:
        text = data.decode("utf-8", errors="strict")
    except UnicodeDecodeError as e:
        raise error(f"not UTF-8: {e.reason} at byte {e.start}") from None
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except (ValueError, RecursionError) as e:
        raise error(f"not valid JSON: {e}") from None


def parse_event(text: str | bytes) -> Event:
    """Validate one event document; raises :class:`EventError` with the reason."""
    d = _load(text, MAX_BYTES, EventError, "event")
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
    amp = _number(d, "amplitude", eid)
    t_start = _number(d, "t_start", eid) if "t_start" in d else None
    tau_p = tau_w = None
    if kind in _NEEDS_TAU_P:
        if "tau_p" not in d:
            raise EventError(f"missing field 'tau_p' (required for {kind})", eid)
        tau_p = _number(d, "tau_p", eid)
    elif "tau_p" in d:
        raise EventError(f"field 'tau_p' does not apply to {kind}", eid)
    if kind == "gust_traveling":
        if "tau_w" not in d:
            raise EventError("missing field 'tau_w' (required for gust_traveling)", eid)
        tau_w = _number(d, "tau_w", eid)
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


@dataclass(frozen=True)
class Feedback:
    """One verdict of the simulator on one event."""

    id: str | None
    accepted: bool
    reason: str
    t_start: float | None = None  # sim s, accepted events
    tau_start: float | None = None


def parse_feedback(text: str | bytes) -> Feedback:
    """Read one ``event_feedback@1`` document; ValueError with the reason if it is not one."""
    d = _load(text, 64 * MAX_BYTES, ValueError, "feedback")
    if not isinstance(d, dict) or d.get("schema") != FEEDBACK_SCHEMA:
        raise ValueError(f"not a {FEEDBACK_SCHEMA} document")
    eid = d.get("id")

    def num(key):
        v = d.get(key)
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        return float(v) if ok else None

    return Feedback(
        id=eid if isinstance(eid, str) else None,
        accepted=d.get("accepted") is True,
        reason=str(d.get("reason", "")),
        t_start=num("t_start"),
        tau_start=num("tau_start"),
    )


# ---- the wing configuration -----------------------------------------------------------------
DERIVED = ("b_m", "omega_alpha_rad_s", "U_m_s", "U_inf_m_s", "V", "V_F", "U_F_m_s",
           "omega_F_rad_s", "dt_s")  # fmt: skip
"""The ``derived`` values of a config document, None where unknown (no NaN on the wire)."""


@dataclass(frozen=True)
class WingConfig:
    """A parsed ``config@1`` document: every wing parameter, the derived values, its sim stamp."""

    params: dict
    derived: dict
    stamp: float

    @property
    def key(self) -> tuple[str, float]:
        """Identifies the configuration: a new one starts at every change or reset."""
        return json.dumps(self.params, sort_keys=True), self.stamp

    @property
    def dimensional(self) -> bool:
        return "speed_m_s" in self.params

    def positive(self, name: str) -> float | None:
        """A derived value if it is a finite positive number, else None."""
        v = self.derived.get(name)
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        return float(v) if ok else None

    @property
    def period_guess(self) -> float | None:
        """2π/ω_F (or 2π/ω_α): the period a monitor assumes before it has measured one, s."""
        w = self.positive("omega_F_rad_s") or self.positive("omega_alpha_rad_s")
        return 2.0 * math.pi / w if w else None

    @property
    def speed(self) -> float | None:
        """U∞ in m/s for a dimensional wing, V for a section (the sweep's speed unit)."""
        return self.positive("U_inf_m_s" if self.dimensional else "V")

    @property
    def dt_ns(self) -> int | None:
        """The simulator's sample step in ns (None from an older simulator)."""
        dt = self.positive("dt_s")
        return round(dt * 1e9) if dt else None


def _finite_or_none(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def config_document(wing, stamp: float, flutter=None, dt: float | None = None) -> str:
    """The ``config@1`` JSON of a :class:`~aeroelastic_ros.model.params.Wing` at sim time
    ``stamp`` (s), with the flutter point of ``flutter`` (a FlutterResult or None)."""
    fr = flutter
    derived = {
        "b_m": wing.b,
        "omega_alpha_rad_s": wing.omega_alpha,
        "U_m_s": wing.U,
        "U_inf_m_s": wing.U_inf,
        "V": wing.V,
        "V_F": _finite_or_none(fr.V_F) if fr else None,
        "U_F_m_s": _finite_or_none(fr.U_F_m_s) if fr else None,
        "omega_F_rad_s": _finite_or_none(fr.omega_F_rad_s) if fr else None,
        "dt_s": dt,
    }
    derived = {k: _finite_or_none(v) for k, v in derived.items()}
    doc = {"schema": CONFIG_SCHEMA, "params": wing.values, "derived": derived, "stamp": stamp}
    return json.dumps(doc, allow_nan=False)


def parse_config(text: str | bytes) -> WingConfig:
    """Read one ``config@1`` document; ValueError with a one-line reason if it is not one."""
    d = _load(text, 64 * MAX_BYTES, ValueError, "config")
    if not isinstance(d, dict) or d.get("schema") != CONFIG_SCHEMA:
        raise ValueError(f"not a {CONFIG_SCHEMA} document")
    stamp = d.get("stamp")
    if isinstance(stamp, bool) or not isinstance(stamp, int | float) or not math.isfinite(stamp):
        raise ValueError("config stamp missing or not a finite number")
    params, derived = d.get("params"), d.get("derived")
    if not isinstance(params, dict):
        raise ValueError("config params missing or not an object")
    return WingConfig(params, derived if isinstance(derived, dict) else {}, float(stamp))


__all__ = [
    "CONFIG_SCHEMA",
    "DERIVED",
    "EVENT_SCHEMA",
    "FEEDBACK_SCHEMA",
    "KINDS",
    "LIMITS",
    "MAX_BYTES",
    "Event",
    "EventError",
    "Feedback",
    "WingConfig",
    "config_document",
    "feedback",
    "make_event",
    "parse_config",
    "parse_event",
    "parse_feedback",
]
