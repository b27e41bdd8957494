"""Pulse events in sim time: admission, and hand-over to a :class:`~.stepping.Stepper` at start.

An event (``aeroelastic_ros/event@1``, :mod:`aeroelastic_ros.contracts`) starts at sim time
``t_start`` (s); its load starts at τ_start = τ_a + (t_start − t_a) U/b (τ = U t / b), where
(t_a, τ_a) is the anchor of the current speed (the last change of U). τ_start thus depends on
t_start alone, not on when the event was accepted (a live run and an offline flight of the same
schedule give the same bits), and it is recomputed at application if U changed in between.
The admission rules (docs/interfaces.md): a start in the past or more than ``max_lead_s``
ahead is refused, an id is used once, and only one gust indicial function (one τ_w) may be
active or pending at a time (the model carries one set of Küssner states). Rate limits and
stopped simulators are the caller's business; this module holds no wall-clock state.
"""

from __future__ import annotations

import heapq
from collections import OrderedDict
from typing import NamedTuple

from .loads import Blast, Gust1Cos, GustSharp, Load
from .stepping import Stepper

__all__ = ["Admission", "EventScheduler", "to_load"]


def to_load(ev, tau_start: float) -> Load:
    """The model load (Eq. 30 pulses, 1-cosine, sharp-edged or traveling gust) of an event."""
    if ev.kind == "blast":
        return Blast(amplitude=ev.amplitude, tau_p=ev.tau_p, r=1.0, tau0=tau_start)
    if ev.kind == "sonic_boom":
        return Blast(amplitude=ev.amplitude, tau_p=ev.tau_p, r=2.0, tau0=tau_start)
    if ev.kind == "gust_1cos":
        return Gust1Cos(amplitude=ev.amplitude, tau_p=ev.tau_p, tau0=tau_start)
    if ev.kind == "gust_sharp":
        return GustSharp(amplitude=ev.amplitude, tau0=tau_start)
    return GustSharp(amplitude=ev.amplitude, tau0=tau_start, tau_w=ev.tau_w)


def _tau_w(ev) -> float | None:
    if not ev.kind.startswith("gust"):
        return None
    return ev.tau_w if ev.kind == "gust_traveling" else 1.0


class Admission(NamedTuple):
    """The verdict on one event: accepted with its start, or refused with the reason."""

    accepted: bool
    reason: str
    t_start: float | None = None
    tau_start: float | None = None


class EventScheduler:
    """Pending events of one :class:`Stepper`, applied exactly at their start.

    Parameters
    ----------
    stepper : Stepper
        The integration the loads go into.
    max_lead_s : float
        Events starting further ahead of sim time are refused.
    remember_ids : int
        How many recent ids are remembered to refuse duplicates (bounded memory).
    """

    def __init__(self, stepper: Stepper, max_lead_s: float = 3600.0, remember_ids: int = 65536):
        self.stepper = stepper
        self.max_lead_s = float(max_lead_s)
        self._pending: list = []  # heap of (t_start, seq, event, tau_start, generation)
        self._seq = 0
        self._ids: OrderedDict[str, None] = OrderedDict()
        self._remember = int(remember_ids)
        self.applied = 0  # events handed to the stepper

    def __len__(self) -> int:
        return len(self._pending)

    def _gust_tau_ws(self) -> set:
        active = {ld.tau_w for ld in self.stepper.loads.loads if ld.tau_w is not None}
        return active | {_tau_w(e) for _, _, e, _, _ in self._pending if _tau_w(e) is not None}

    def admit(self, ev, t_now: float, tau_of, generation: int = 0) -> Admission:
        """Accept ``ev`` (start ``ev.t_start``, or now if None) or say why not.

        ``t_now`` is the sim time of the stepper's current τ; ``tau_of(t)`` maps sim time to τ
        at the current speed.
        """
        if ev.id in self._ids:
            return Admission(False, f"duplicate id '{ev.id}'")
        t_start = t_now if ev.t_start is None else ev.t_start
        if t_start < t_now:
            return Admission(
                False, f"t_start = {t_start:.9g} s is in the past (sim time {t_now:.9g} s)"
            )
        if t_start - t_now > self.max_lead_s:
            return Admission(
                False,
                f"t_start = {t_start:.9g} s is more than max_event_lead_s = "
                f"{self.max_lead_s:g} s ahead of sim time {t_now:.9g} s",
            )
        tw = _tau_w(ev)
        if tw is not None:
            others = self._gust_tau_ws() - {tw}
            if others:
                return Admission(
                    False,
                    f"gust with tau_w = {tw:g} while a gust with tau_w = {min(others):g} is "
                    "active or pending; reset first",
                )
        tau_start = tau_of(t_start)
        heapq.heappush(self._pending, (t_start, self._seq, ev, tau_start, generation))
        self._seq += 1
        self._ids[ev.id] = None
        if len(self._ids) > self._remember:
            self._ids.popitem(last=False)
        return Admission(True, "accepted", t_start, tau_start)

    def apply_due(
        self, t_next: float, strict: bool, tau_of, generation: int = 0
    ) -> list[tuple[str, float, float]]:
        """Move the events starting before ``t_next`` (or at it, unless ``strict``) into the
        stepper. Returns (id, t_start, τ_start) of those whose τ_start was recomputed because
        U changed since their acceptance (``generation`` differs)."""
        recomputed = []
        p = self._pending
        while p and (p[0][0] < t_next or (not strict and p[0][0] <= t_next)):
            t_start, _, ev, tau_start, gen = heapq.heappop(p)
            if gen != generation:
                tau_start = tau_of(t_start)
                recomputed.append((ev.id, t_start, tau_start))
            self.stepper.add_load(to_load(ev, tau_start))  # τ_w clashes refused on admission
            self.applied += 1
        return recomputed

    def next_start(self) -> float | None:
        """Sim time of the earliest pending event, or None."""
        return self._pending[0][0] if self._pending else None

    def clear(self) -> list[str]:
        """Drop every pending event; returns their ids."""
        dropped = [e.id for _, _, e, _, _ in sorted(self._pending)]
        self._pending.clear()
        return dropped
