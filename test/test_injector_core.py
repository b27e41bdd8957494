"""core.injector without DDS: when the Dispatcher sends which event, and the plan's type rules.

The same sequences as test_pulse_injector's DDS tests, at the times the node would see them (one
call per /clock), so a change of the timing logic shows here first, in milliseconds.
"""

import pytest

from aeroelastic_ros import contracts
from aeroelastic_ros.core.injector import (
    SCHEDULE_KEYS,
    SPECS,
    ConfigError,
    Dispatcher,
    EventSpec,
    check_params,
    clock_seconds,
)

ROWS = [
    ("blast", 0.5, 1.0, 15.0, 1.0),
    ("sonic_boom", 5.0, -2.0, 10.0, 1.0),
    ("gust_1cos", 6.0, 0.5, 20.0, 1.0),
    ("gust_sharp", 7.0, 0.25, 1.0, 1.0),
    ("gust_traveling", 8.0, 0.1, 1.0, 0.5),
    ("blast", 9.0, 1.0, 15.0, 1.0),
]


def plan(rows=(), **over):
    cols = list(zip(*rows, strict=True)) if rows else [[] for _ in SCHEDULE_KEYS]
    p = {k: list(c) for k, c in zip(SCHEDULE_KEYS, cols, strict=True)}
    p.update(over)
    return check_params(p)


def test_schedule_leaves_send_ahead_before_its_start_each_event_once():
    d = Dispatcher(plan(ROWS, send_ahead_s=1.0), "inj-abc123-")
    sent = []
    for now, n_total in [(0.0, 1), (3.9, 1), (4.0, 2), (5.0, 3), (6.0, 4), (7.0, 5), (7.0, 5)]:
        due = d.at(now)
        assert not due.skipped and due.jumped_back is None
        sent += due.events
        assert len(sent) == n_total, now
        assert all(e.t_start - 1.0 <= now for e in due.events)
    assert [(e.kind, e.t_start, e.amplitude) for e in sent] == [r[:3] for r in ROWS[:5]]
    assert [e.tau_p for e in sent] == [15.0, 10.0, 20.0, None, None]
    assert [e.tau_w for e in sent] == [None] * 4 + [0.5]
    assert [e.id for e in sent] == [f"inj-abc123-{i:04d}" for i in range(1, 6)]
    assert d.pending == 1 and d.next_time() == 8.0  # the last, due at 9 - 1
    # The clock jumps past the last one's start: skipped, counted, not sent.
    due = d.at(9.5)
    assert due.events == [] and [s.t_start for s in due.skipped] == [9.0]
    assert (d.sent, d.skipped, d.pending) == (5, 1, 0)
    # It jumps back (a restarted simulator): the schedule is re-armed, with fresh ids.
    due = d.at(0.0)
    assert due.jumped_back == 9.5
    assert [(e.t_start, e.id) for e in due.events] == [(0.5, "inj-abc123-0006")]
    assert d.pending == 5


def test_nothing_before_the_first_time_and_arming_at_a_late_first_time():
    d = Dispatcher(plan(ROWS[:2], send_ahead_s=0.0), "x-")
    assert d.last is None and d.next_time() is None  # not armed: no time seen yet
    due = d.at(2.0)  # the first time is already past the first start
    assert [s.t_start for s in due.skipped] == [0.5] and due.events == []
    assert d.next_time() == 5.0 and d.at(5.0).events[0].t_start == 5.0


def test_periodic_events_at_multiples_of_the_period():
    d = Dispatcher(plan(period_s=0.5, send_ahead_s=0.25, periodic_kind="gust_sharp",
                        periodic_amplitude=0.2), "p-")  # fmt: skip
    got = []
    for k in range(19):  # 0 .. 2.25 s in exact binary steps, as the DDS test's clock
        now = k * 0.125
        got += d.at(now).events
        assert [e.t_start for e in got] == [0.5 * n for n in range(1, 10) if 0.5 * n - 0.25 <= now]
    assert {(e.kind, e.amplitude, e.tau_p) for e in got} == {("gust_sharp", 0.2, None)}
    # A new period re-arms from the last time seen (2.25): the first after it.
    d.set_plan(plan(period_s=2.0, send_ahead_s=0.25))
    assert d.next_time() == 4.0 - 0.25
    assert [e.t_start for e in d.at(3.75).events] == [4.0]
    d.set_plan(plan(period_s=0.0, send_ahead_s=0.25))
    assert d.next_time() is None and d.at(100.0).events == []


def test_periodic_events_already_past_are_skipped_not_flooded():
    d = Dispatcher(plan(period_s=1.0, send_ahead_s=0.5), "p-")
    d.at(0.0)
    due = d.at(10.2)  # a jump forward: 1 .. 10 are past, 11 is due (11 - 0.5 > 10.2: not yet)
    assert due.events == [] and [s.t_start for s in due.skipped] == [float(n) for n in range(1, 11)]
    assert [e.t_start for e in d.at(10.5).events] == [11.0]


def test_a_changed_schedule_is_armed_without_resending_what_left():
    d = Dispatcher(plan(ROWS[:1]), "s-")
    assert len(d.at(0.0).events) == 1
    d.set_plan(plan([ROWS[0], ("sonic_boom", 3.0, 2.0, 12.0, 1.0)]))
    assert d.at(1.0).events == [] and d.pending == 1
    assert [(e.kind, e.t_start) for e in d.at(2.0).events] == [("sonic_boom", 3.0)]


def test_wall_time_events_leave_at_their_time_without_t_start():
    d = Dispatcher(plan([("gust_sharp", 1.0, 0.5, 1.0, 1.0)], send_ahead_s=1.0), "w-", False)
    assert d.at(0.0).events == [] and d.next_time() == 1.0  # send_ahead_s is for sim time
    (ev,) = d.at(1.0).events
    assert (ev.kind, ev.amplitude, ev.t_start) == ("gust_sharp", 0.5, None)
    demand = d.fire(1.2)
    assert demand.t_start is None and demand.kind == "blast" and demand.id == "w-0002"


def test_on_demand_event_starts_demand_lead_s_after_now():
    d = Dispatcher(plan(demand_kind="gust_traveling", demand_tau_w=0.3, demand_lead_s=0.05), "d-")
    ev = d.fire(2.25)
    assert (ev.kind, ev.tau_w, ev.t_start) == ("gust_traveling", 0.3, 2.25 + 0.05)
    assert contracts.parse_event(ev.to_json()) == ev and d.sent == 1


def test_switching_time_lines_rearms():
    d = Dispatcher(plan(ROWS[:1]), "t-")
    assert len(d.at(0.0).events) == 1
    d.switch(False)
    assert d.last is None and d.pending == 0  # armed again at the next time
    (ev,) = d.at(0.5).events
    assert ev.t_start is None and ev.id == "t-0002"


def test_clock_seconds_is_the_float_the_node_compares():
    assert clock_seconds(1, 500_000_000) == 1.5
    assert clock_seconds(0, 10_000_000) == 0.01


def test_strict_types_refuse_integers_in_float_arrays_as_rcl_does():
    rows = {"schedule_kind": ["blast"], "schedule_t_start": [1], "schedule_amplitude": [1.0],
            "schedule_tau_p": [1.0], "schedule_tau_w": [1.0]}  # fmt: skip
    assert check_params(rows).schedule == (EventSpec("blast", 1.0, 1.0, 1.0, 1.0),)
    with pytest.raises(ConfigError, match=r"schedule_t_start\[0\]' = 1 is invalid .*write 1\.0"):
        check_params(rows, strict_types=True)
    assert check_params(dict(rows, schedule_t_start=[1.0]), strict_types=True).schedule


def test_missing_names_take_the_table_defaults():
    p = check_params({})
    assert p.schedule == () and p.period_s == SPECS["period_s"].default
    # the safe embedded default, config/default.yaml's 0.02 (1.0 hit the amplitude limit)
    assert p.send_ahead_s == 1.0 and p.demand == EventSpec("blast", 0.02, 15.0, 1.0)
