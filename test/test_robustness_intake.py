"""The simulator's event intake without DDS (issue 19, reliability round 3, item 1).

A flood of valid events, each from a new id prefix, bypassed the per-sender rate limit and then
crashed the simulator: the buffer's eviction emptied a one-message queue but left it among the
queues, and the next serve popped from the empty deque. These tests drive the intake's own
buffer and verdicts, with the simulator's handler replaced by a list, and no node.
"""

from __future__ import annotations

from collections import OrderedDict

from aeroelastic_ros.nodes import event_intake
from aeroelastic_ros.nodes.event_intake import BUFFERED, GLOBAL_SENDERS, EventIntake, TokenBucket

RATE = 20.0
ATTACKS = [  # docs/robustness.md (test_robustness_table.py): attack, count tried, before, now
    (f"valid events, each from a new id prefix: {BUFFERED + 1} one-message senders into the "
     "intake's buffer, then served", 1,
     "IndexError: pop from an empty deque at nodes/event_intake.py:140, exit 1 (2 of 2 over DDS)",
     "the evicted sender's emptied queue leaves the buffer; all 10,000 held served; held = sum "
     "of the queues (a length index finds the longest queue in O(1))", "test_robustness_intake"),
    ("10,000 events in 10 s, every one a new sender, four id shapes", 4,
     "7,210 accepted in about 40 s (the per-sender limit bypassed)",
     f"accepted ≤ {GLOBAL_SENDERS} × max_events_per_s per second + its 1 s burst (the global "
     "budget beside the per-sender one); their refusals answered within a global budget too",
     "test_robustness_intake"),
]  # fmt: skip


def _intake(rate: float = RATE) -> EventIntake:
    """An intake without its node: the buffer, the buckets, a handler that records."""
    it = object.__new__(EventIntake)
    it.rate = rate
    it._buckets = OrderedDict()
    it._clear_buffer()
    it._malformed = TokenBucket(event_intake.MALFORMED_PER_S)
    it._sent_s = it._now_s = 0.0
    it._reset_global(0.0)
    it.tally = dict.fromkeys(("received", "malformed", "malformed_unanswered", "rate_limited",
                              "rate_limited_unanswered", "dropped", "lost", "dds_queue_full"),
                             0)  # fmt: skip
    it.handled = []
    it.handler = it.handled.extend
    it._take = lambda: None
    it._resume = type("Timer", (), {"reset": lambda s: None, "cancel": lambda s: None})()
    return it


def _event(i: int) -> bytes:
    return (b'{"schema":"aeroelastic_ros/event@1","id":"s%d-1","kind":"blast","amplitude":0.01,'
            b'"tau_p":15}' % i)  # fmt: skip


def test_the_issues_reproducer_one_message_per_sender_past_the_buffer():
    """BUFFERED + 1 one-message senders: the eviction empties a queue; serving must not crash."""
    it = _intake()
    it._hold([(_event(i), {"source_timestamp": 0}) for i in range(BUFFERED + 1)])
    assert it._held == BUFFERED and it.tally["dropped"] == 1
    assert all(it._queues.values()), "an emptied queue was left among the queues"
    while it._held:
        it._serve()
    assert len(it.handled) == BUFFERED and not it._queues


def test_evictions_from_many_small_queues_keep_the_count_exact():
    """Senders of one and two messages mixed, three times the buffer: held = sum of queues."""
    it = _intake()
    got = []
    for i in range(3 * BUFFERED):
        got.append((_event(i // 2 if i % 3 else i + 10**6), {"source_timestamp": 0}))
    it._hold(got)
    assert it._held == BUFFERED == sum(map(len, it._queues.values()))
    assert it._longest == max(map(len, it._queues.values()))
    index = {n: set(keys) for n, keys in it._by_len.items()}
    assert index == {n: {k for k, q in it._queues.items() if len(q) == n} for n in index}
    assert sum(map(len, index.values())) == len(it._queues)
    assert it.tally["received"] == 3 * BUFFERED and it.tally["dropped"] == 2 * BUFFERED
    assert all(it._queues.values())
    while it._held:
        it._serve()
    assert len(it.handled) == BUFFERED


def _admitted(it: EventIntake, ids, seconds: float) -> int:
    """Admit ``ids`` spread evenly over ``seconds`` of send and receive time."""
    n = 0
    for k, eid in enumerate(ids):
        it._sent_s = it._now_s = 1000.0 + seconds * k / len(ids)
        n += it.admit(eid)
    return n


def test_no_choice_of_ids_escapes_the_global_budget():
    """10,000 events in 10 s, every one a new sender (and new prefixes of several shapes): the
    accepted count is bounded by the global budget, GLOBAL_SENDERS × rate, plus its burst."""
    budget = GLOBAL_SENDERS * RATE
    for shape in ("s{k}-1", "{k}", "a-{k}-x", "p{k}.q-{k}"):
        it = _intake()
        n = _admitted(it, [shape.format(k=k) for k in range(10_000)], 10.0)
        assert n <= budget * 10.0 + budget + 1, (shape, n)
        assert n >= budget * 10.0 * 0.9, (shape, n)  # the budget itself is given out
        assert it.tally["rate_limited"] == 10_000 - n


def test_one_sender_under_its_rate_is_not_spent_by_the_global_budget():
    """A single sender's flood is held by its own bucket and leaves the global budget alone."""
    it = _intake()
    n = _admitted(it, [f"flood-{k}" for k in range(10_000)], 10.0)
    assert n <= RATE * 10.0 + RATE + 1
    other = _admitted(it, [f"calm-{k}" for k in range(10)], 1.0)
    assert other == 10


def test_refusals_of_a_many_sender_flood_are_answered_within_a_global_budget():
    """The answers to refusals (wing/event_feedback) are bounded for all senders together too."""
    it = _intake()
    answered = 0
    for k in range(10_000):
        it._sent_s = it._now_s = 1000.0 + k / 1000.0
        if not it.admit(f"s{k}-1"):
            answered += it.answer_rate_limited(f"s{k}-1")
    assert answered <= GLOBAL_SENDERS * RATE * (10.0 + event_intake.ANSWERS) + 1, answered
    assert it.tally["rate_limited_unanswered"] > 0


def test_a_rate_change_resets_the_global_budget():
    it = _intake()
    it.set_rate(5.0)
    n = _admitted(it, [f"s{k}-1" for k in range(10_000)], 10.0)
    assert n <= GLOBAL_SENDERS * 5.0 * 11.0 + 1
