"""The pulse injector without ROS: its parameter table, the validated plan, and when events leave.

The parameters (docs/interfaces.md) describe a **schedule** (five parallel arrays, one event per
index, each at its own sim time), **periodic** events every ``period_s`` of sim time, and an
**on-demand** event (the node's ``~/fire`` service). :func:`check_params` turns a whole parameter
set, as a params file or the node holds it, into a :class:`Plan`, or refuses it with one line
naming the key (and index).

:class:`Dispatcher` says which events leave at a time ``now``: with sim time, scheduled and
periodic events ``send_ahead_s`` before their start (an event whose start has already passed is
skipped, not sent); without, at their time, without ``t_start``. It arms at its first time;
a time earlier than the last one (a restarted simulator) re-arms the whole schedule. The live node
asks it at every ``/clock`` it hears, the offline flight (:mod:`aeroelastic_ros.offline`) at every
``/clock`` the simulator would publish, so that both send the same events with the same ids.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from .. import contracts
from ..contracts import KINDS, LIMITS, Event
from ..model.params import Spec

__all__ = ["ConfigError", "Dispatcher", "Due", "EventSpec", "MIN_PERIOD_S", "Plan",
           "SCHEDULE_KEYS", "SPECS", "check_params", "clock_seconds"]  # fmt: skip

MIN_PERIOD_S = 0.05  # the simulator's default rate limit is 20 events/s
_FIELDS = ("kind", "t_start", "amplitude", "tau_p", "tau_w")
SCHEDULE_KEYS = tuple(f"schedule_{f}" for f in _FIELDS)
_WHAT = {
    "amplitude": "amplitude (℘_m of a blast, w0 of a gust)",
    "tau_p": "τ_p (blast, sonic_boom, gust_1cos)",
    "tau_w": "τ_w (gust_traveling)",
}


def _field(name: str, f: str, kind: str, description: str, default) -> Spec:
    """A parameter holding event field ``f``, with the event contract's limits."""
    lo, hi, lo_open = LIMITS[f]
    unit = "s" if f == "t_start" else "-"
    return Spec(name, kind, description, unit, lo, hi, lo_open, default=default)


def _group(g: str, what: str) -> list[Spec]:
    kind = Spec(f"{g}_kind", "choice", f"kind of {what}", choices=KINDS, default="blast")
    # 0.02: a blast that stays in the linear range of the embedded wing (|alpha| well under the
    # simulator's 0.5 rad limit); 1.0 drove it past its amplitude limit within 12 ms.
    defaults = {"amplitude": 0.02, "tau_p": 15.0, "tau_w": 1.0}
    return [kind] + [_field(f"{g}_{f}", f, "float", f"{_WHAT[f]} of {what}", d)
                     for f, d in defaults.items()]  # fmt: skip


SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("schedule_kind", "str_array", "kind of each scheduled event, one of "
             + ", ".join(KINDS), default=[]),
        _field("schedule_t_start", "t_start", "float_array", "start of each scheduled event, "
               "sim time", []),
        *(_field(f"schedule_{f}", f, "float_array", f"{_WHAT[f]} of each scheduled event", [])
          for f in ("amplitude", "tau_p", "tau_w")),
        Spec("period_s", "float", f"periodic events every period_s of sim time (0: none, else "
             f">= {MIN_PERIOD_S})", "s", 0.0, 86400.0, default=0.0),
        *_group("periodic", "the periodic events"),
        *_group("demand", "the on-demand event (~/fire)"),
        Spec("demand_lead_s", "float", "on-demand events start this far ahead of the sim time "
             "last heard on /clock (keep it above the simulator's clock_period_s)", "s", 0.0,
             3600.0, default=0.25),
        Spec("send_ahead_s", "float", "scheduled and periodic events are sent this long before "
             "their start", "s", 0.0, 3600.0, default=1.0),
    ]
}  # fmt: skip
"""The injector's parameters: the node declares them, a schedule file gives some of them."""


class ConfigError(ValueError):
    """A refused parameter set; the message names the key (and index)."""


@dataclass(frozen=True)
class EventSpec:
    """One event to send, without id; ``t_start`` is the scheduled time or None."""

    kind: str
    amplitude: float
    tau_p: float
    tau_w: float
    t_start: float | None = None

    def fields(self, event_id: str, t_start: float | None) -> dict:
        """The :func:`~aeroelastic_ros.contracts.make_event` arguments of this event."""
        d = {"id": event_id, "kind": self.kind, "amplitude": self.amplitude}
        if t_start is not None:
            d["t_start"] = t_start
        if self.kind in ("blast", "sonic_boom", "gust_1cos"):
            d["tau_p"] = self.tau_p
        if self.kind == "gust_traveling":
            d["tau_w"] = self.tau_w
        return d


@dataclass(frozen=True)
class Plan:
    """The validated parameter set."""

    schedule: tuple[EventSpec, ...]
    period_s: float
    periodic: EventSpec
    demand: EventSpec
    demand_lead_s: float
    send_ahead_s: float


def _check(spec: Spec, value, strict_types: bool):
    """One parameter in canonical type; arrays element by element, ``name[i]`` in the reason."""
    if spec.kind not in ("str_array", "float_array"):
        return spec.check(value)
    if value is None:  # an empty YAML list
        return []
    if not isinstance(value, list | tuple):
        raise ValueError(f"parameter '{spec.name}' = {value!r} is invalid: expected a list")
    one = (replace(spec, kind="choice", choices=KINDS) if spec.kind == "str_array"
           else replace(spec, kind="float"))  # fmt: skip
    out = []
    for i, v in enumerate(value):
        item = replace(one, name=f"{spec.name}[{i}]")
        if strict_types and spec.kind == "float_array" and type(v) is int:
            raise ValueError(f"parameter '{item.name}' = {v!r} is invalid (an integer in a list "
                             f"of floats: write {v}.0): allowed {item.range_text()}")  # fmt: skip
        out.append(item.check(v))
    return out


def _event(spec: EventSpec, key: str) -> EventSpec:
    """``spec``, checked by the event contract itself (the final word)."""
    try:
        contracts.make_event(**spec.fields("check", spec.t_start))
    except (contracts.EventError, ValueError, TypeError) as e:
        raise ConfigError(f"{key}: {e}") from None
    return spec


def check_params(p: Mapping, strict_types: bool = False) -> Plan:
    """Validate a parameter set (name -> value; a missing name takes its default).

    ``strict_types``: refuse integers in the float arrays, as ROS does for values read from a
    params file (rcl types a YAML ``[1]`` as an integer array, which a double-array parameter
    does not take). Raises :class:`ConfigError` naming the first offending key.
    """
    v = {}
    for name, spec in SPECS.items():
        try:
            v[name] = _check(spec, p.get(name, spec.default), strict_types)
        except ValueError as e:
            raise ConfigError(str(e).splitlines()[0]) from None
    n = len(v["schedule_kind"])
    for k in SCHEDULE_KEYS[1:]:
        if len(v[k]) != n:
            raise ConfigError(
                f"schedule arrays differ in length: schedule_kind has {n}, {k} has {len(v[k])}"
            )
    rows = zip(*(v[k] for k in SCHEDULE_KEYS), strict=True)
    schedule = tuple(
        _event(EventSpec(kind, amp, tau_p, tau_w, t), f"schedule[{i}]")
        for i, (kind, t, amp, tau_p, tau_w) in enumerate(rows)
    )
    period = v["period_s"]
    if 0.0 < period < MIN_PERIOD_S:
        raise ConfigError(f"period_s = {period!r}: must be 0 (off) or in [{MIN_PERIOD_S}, 86400]")
    group = {
        g: _event(EventSpec(*(v[f"{g}_{f}"] for f in ("kind", "amplitude", "tau_p", "tau_w"))), g)
        for g in ("periodic", "demand")
    }
    return Plan(schedule, period, group["periodic"], group["demand"], v["demand_lead_s"],
                v["send_ahead_s"])  # fmt: skip


def clock_seconds(sec: int, nanosec: int) -> float:
    """A ``/clock`` stamp as the float seconds the dispatcher compares (live and offline)."""
    return sec + nanosec * 1e-9


@dataclass
class Due:
    """What :meth:`Dispatcher.at` found at one time."""

    events: list[Event] = field(default_factory=list)  # to send now, in this order
    skipped: list[EventSpec] = field(default_factory=list)  # start already past: not sent
    jumped_back: float | None = None  # the previous time, if the clock went back (re-armed)


class Dispatcher:
    """When the events of a :class:`Plan` leave; ids are ``prefix`` + a 4-digit counter.

    Parameters
    ----------
    plan : Plan
        What to send.
    prefix : str
        The ids' prefix (the node draws a random one, ``inj-<6 hex>-``).
    sim_time : bool
        Times are sim times (events carry ``t_start`` and leave ``send_ahead_s`` early) or wall
        seconds since the start (events leave at their time, without ``t_start``).

    Examples
    --------
    >>> plan = check_params({"schedule_kind": ["blast"], "schedule_t_start": [2.0],
    ...     "schedule_amplitude": [0.02], "schedule_tau_p": [15.0], "schedule_tau_w": [1.0]})
    >>> d = Dispatcher(plan, "fly-")
    >>> d.at(0.5).events
    []
    >>> [(e.id, e.t_start) for e in d.at(1.0).events]
    [('fly-0001', 2.0)]
    """

    def __init__(self, plan: Plan, prefix: str, sim_time: bool = True):
        self.plan, self.prefix, self.sim_time = plan, prefix, sim_time
        self.counter = 0
        self.sent = 0
        self.skipped = 0
        self.last: float | None = None  # the last time seen
        self.restart()

    def restart(self) -> None:
        """Forget what was sent; the next :meth:`at` arms again (ids keep counting)."""
        self._armed = False
        self._pending: list[EventSpec] = []
        self._done: set[EventSpec] = set()
        self._n_periodic: int | None = None  # index of the next periodic event

    def switch(self, sim_time: bool) -> None:
        """Change between sim and wall time: a new time line, armed at its first time."""
        self.sim_time, self.last = sim_time, None
        self.restart()

    @property
    def ahead(self) -> float:
        return self.plan.send_ahead_s if self.sim_time else 0.0

    @property
    def pending(self) -> int:
        return len(self._pending)

    def _arm_schedule(self) -> None:
        todo = (s for s in self.plan.schedule if s not in self._done)
        self._pending = sorted(todo, key=lambda s: s.t_start)

    def _arm_periodic(self, now: float) -> None:
        per = self.plan.period_s
        self._n_periodic = math.floor(now / per) + 1 if per > 0 else None

    def make(self, spec: EventSpec, t_start: float | None) -> Event:
        """The next event of ``spec`` (a fresh id); EventError if the contract refuses it."""
        self.counter += 1
        return contracts.make_event(**spec.fields(f"{self.prefix}{self.counter:04d}", t_start))

    def at(self, now: float) -> Due:
        """The events that leave at time ``now`` (s), each once."""
        due = Due()
        if self.last is not None and now < self.last - 1e-9:
            due.jumped_back = self.last
            self.restart()
        self.last = now
        if not self._armed:
            self._armed = True
            self._arm_schedule()
            self._arm_periodic(now)
        ahead, sim = self.ahead, self.sim_time
        while self._pending and self._pending[0].t_start - ahead <= now:
            spec = self._pending.pop(0)
            self._done.add(spec)
            if sim and spec.t_start < now:
                due.skipped.append(spec)
            else:
                due.events.append(self.make(spec, spec.t_start if sim else None))
        per = self.plan.period_s
        while self._n_periodic is not None and per * self._n_periodic - ahead <= now:
            t = per * self._n_periodic
            self._n_periodic += 1
            if sim and t < now:
                due.skipped.append(replace(self.plan.periodic, t_start=t))
            else:
                due.events.append(self.make(self.plan.periodic, t if sim else None))
        self.sent += len(due.events)
        self.skipped += len(due.skipped)
        return due

    def next_time(self) -> float | None:
        """The earliest time at which :meth:`at` would send something (None: nothing planned)."""
        times = [self._pending[0].t_start] if self._pending else []
        if self._n_periodic is not None:
            times.append(self.plan.period_s * self._n_periodic)
        return min(times) - self.ahead if times else None

    def fire(self, now: float) -> Event:
        """The on-demand event at ``now``: it starts ``demand_lead_s`` later (sim time) or at
        the simulator's next step (no ``t_start``)."""
        t = now + self.plan.demand_lead_s if self.sim_time else None
        ev = self.make(self.plan.demand, t)
        self.sent += 1
        return ev

    def set_plan(self, plan: Plan) -> None:
        """Take a changed plan: a changed schedule or period re-arms from the last time seen."""
        old, self.plan = self.plan, plan
        if not self._armed:
            return
        if old.schedule != plan.schedule:
            self._arm_schedule()
        if old.period_s != plan.period_s:
            self._arm_periodic(self.last)
