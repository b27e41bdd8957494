"""The simulator's intake of ``wing/events``: every event gets a verdict or is counted.

Messages are taken raw from DDS as they come and held in a buffer of the intake's own, one queue
per sender, the sender being the id without its last ``-``-separated part (``inj-6f10cf-0004`` →
``inj-6f10cf``; read from the bytes by a pattern before any parsing, documents without a readable
id share one queue). The queues are served in turn, a few messages at a time, and DDS is drained
again between two such chunks, so the DDS queue (``qos.EVENTS_IN``, keep-last 1000) never fills
while the intake has work: a depth-limited DDS queue drops its oldest samples without a trace
(its message-lost status counts only what the *writers* dropped), while the intake's own buffer
drops from its longest queue, the flooder's, and counts it (``events_dropped``). Then:

* every document is parsed *before* any rate limit; malformed ones have their own budget of
  answers (``malformed_per_s``): beyond it they are counted (``events_malformed_unanswered``), so
  garbage cannot spend the budget of valid events;
* valid events are rate-limited per sender by their *send* time (the DDS source timestamp): one
  sender's flood cannot starve another's events, nor can the delay it causes bunch a slow
  sender's events into a burst; every valid event gets a verdict (accepted, or refused with why)
  up to as many refusals per second as the rate (burst: 5 s of it), beyond that counted
  (``events_rate_limited_unanswered``): a flood's answers would otherwise flood
  ``wing/event_feedback`` and push the other senders' verdicts out of its writer's history;
* beside the per-sender buckets, a global budget of ``GLOBAL_SENDERS`` × the rate (burst: 1 s of
  it) for all senders together, by the intake's own monotonic clock, and a global budget of
  answered refusals (5 s of it): a sender that invents a new id prefix for every event gets a
  fresh per-sender bucket each time, but no choice of ids escapes the global one (such a flood
  can then take the global budget from the others: it is bounded, not fair);
* what the writers dropped is counted from the reader's message-lost status (``events_lost``).

A sender that spoofs another's id prefix shares its queue and its rate: without the writer's
identity (rclpy's message info has no publisher GID) the intake cannot tell them apart.
"""

from __future__ import annotations

import re
import time
from collections import OrderedDict, deque

from rclpy.event_handler import SubscriptionEventCallbacks
from std_msgs.msg import String

from ..contracts import MAX_BYTES
from . import qos
from .base import AeroNode

__all__ = ["EventIntake", "TokenBucket", "sender_of"]

MALFORMED_PER_S = 20.0
ANSWERS = 5.0  # burst of refusals answered for the rate, in seconds of the rate
GLOBAL_SENDERS = 5  # the global budget, in senders at the full per-sender rate
MAX_SENDERS = 256  # rate-limit buckets kept (least recently used dropped)
BUFFERED = 10_000  # messages held at most (~40 MB of the largest documents)
CHUNK = 32  # messages handled between two takes from DDS
PASS_S = 0.05  # executor time per pass at most; the rest waits for the next pass
_ID = re.compile(rb'"id"\s*:\s*"([A-Za-z0-9._:-]{1,64})"')
_ANONYMOUS = b""  # the queue of documents without a readable id


class TokenBucket:
    """``rate`` tokens per second of the given clock, burst of max(1, ``burst`` × rate)."""

    def __init__(self, rate: float, now: float | None = None, burst: float = 1.0):
        self.rate, self.size = rate, max(1.0, burst * rate)
        self.tokens = self.size
        self.last = time.monotonic() if now is None else now

    def take(self, now: float | None = None) -> bool:
        now = time.monotonic() if now is None else now
        elapsed = max(0.0, now - self.last)  # (send times of several writers interleave)
        self.tokens = min(self.size, self.tokens + elapsed * self.rate)
        self.last = max(self.last, now)
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


def sender_of(event_id: str) -> str:
    return event_id.rsplit("-", 1)[0] if "-" in event_id else event_id


def _queue_key(data: bytes) -> bytes:
    m = _ID.search(data, 8, 8 + MAX_BYTES)
    return sender_of(m.group(1).decode()).encode() if m else _ANONYMOUS


class EventIntake:
    """Takes wing/events for ``handler([raw message])`` (called on the executor, one message at
    a time; :meth:`admit` judges the event by that message's send time)."""

    def __init__(self, node: AeroNode, handler, rate: float):
        self.node, self.handler = node, handler
        self.rate = float(rate)
        self._buckets: OrderedDict[str, tuple[TokenBucket, TokenBucket]] = OrderedDict()
        self._malformed = TokenBucket(MALFORMED_PER_S)
        self._clear_buffer()
        self._sent_s = 0.0  # send time of the message being handled
        self._now_s = time.monotonic()  # and when the intake handled it
        self._reset_global(self._now_s)
        self.tally = dict.fromkeys(("received", "malformed", "malformed_unanswered",  # counters
                                    "rate_limited", "rate_limited_unanswered", "dropped", "lost",
                                    "dds_queue_full"), 0)  # fmt: skip
        self.sub = node.create_subscription(
            String, qos.EVENTS_TOPIC, self._on_message, qos.EVENTS_IN, raw=True,
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost),
        )  # fmt: skip
        self._resume = node.create_timer(0.01, self._serve, clock=node.steady)
        self._resume.cancel()

    # ---- DDS to the buffer ----------------------------------------------------------------
    def _on_message(self, first: bytes, info: dict) -> None:
        self._hold([(first, info)])
        self._serve()

    def _take(self) -> None:
        got = AeroNode.take(self.sub, BUFFERED, info=True)
        if len(got) >= qos.EVENTS_IN.depth:  # it may have dropped some: not countable there
            self.tally["dds_queue_full"] += 1
        self._hold(got)

    def _hold(self, got) -> None:
        self.tally["received"] += len(got)
        for data, info in got:
            if len(data) > MAX_BYTES + 16:  # refused for its size at once, never held
                self._handle(data, info)
                continue
            key = _queue_key(data)
            q = self._queues.get(key)
            if q is None:
                q = self._queues[key] = deque()
            q.append((data, info))
            self._resized(key, len(q), +1)
            self._held += 1
            if self._held > BUFFERED:  # the longest queue gives way: the flooder's
                self._pop(next(iter(self._by_len[self._longest])))
                self.tally["dropped"] += 1

    def _clear_buffer(self) -> None:
        self._queues: OrderedDict[bytes, deque] = OrderedDict()  # served in turn
        self._by_len: dict[int, dict[bytes, None]] = {}  # queue length → its senders, in order
        self._longest = 0
        self._held = 0

    def _resized(self, key: bytes, n: int, by: int) -> None:
        """Keep the length index (O(1) per message: a flood of 10,000 one-message senders made
        a search for the longest queue O(senders) per message)."""
        old = self._by_len.get(n - by)
        if old is not None:
            del old[key]
            if not old:
                del self._by_len[n - by]
                if self._longest == n - by:
                    self._longest = n if by < 0 else self._longest
        if n:
            self._by_len.setdefault(n, {})[key] = None
        self._longest = max(self._longest, n)

    def _pop(self, key: bytes):
        """The oldest message of ``key``'s queue; an emptied queue leaves the buffer."""
        q = self._queues[key]
        item = q.popleft()
        self._resized(key, len(q), -1)
        self._held -= 1
        if not q:
            del self._queues[key]
        return item

    # ---- the buffer to the handler --------------------------------------------------------
    def _serve(self) -> None:
        end = time.monotonic() + PASS_S
        while self._held and time.monotonic() < end:
            for _ in range(CHUNK):
                if not self._held:
                    break
                key = next(iter(self._queues))
                self._queues.move_to_end(key)  # one message per sender in turn
                data, info = self._pop(key)
                self._handle(data, info)
            self._take()
        if self._held:
            self._resume.reset()
        else:
            self._resume.cancel()

    def _handle(self, data: bytes, info: dict) -> None:
        self._sent_s = info["source_timestamp"] * 1e-9
        self._now_s = time.monotonic()
        self.handler([data])

    def _on_lost(self, info) -> None:
        self.tally["lost"] += int(info.total_count_change)

    # ---- verdicts -------------------------------------------------------------------------
    def answer_malformed(self) -> bool:
        """Whether a malformed event still gets its refusal sent (else it is only counted)."""
        self.tally["malformed"] += 1
        if self._malformed.take():
            return True
        self.tally["malformed_unanswered"] += 1
        return False

    def _reset_global(self, now: float) -> None:
        rate = GLOBAL_SENDERS * self.rate
        self._global = (TokenBucket(rate, now), TokenBucket(rate, now, burst=ANSWERS))

    def set_rate(self, rate: float) -> None:
        self.rate = float(rate)
        self._buckets.clear()
        self._reset_global(self._now_s)

    def admit(self, event_id: str) -> bool:
        """A token of the event's sender at its send time (False: refuse it for the rate)."""
        key = sender_of(event_id)
        buckets = self._buckets.pop(key, None) or (
            TokenBucket(self.rate, self._sent_s),  # admissions: a burst of 1 s of the rate
            TokenBucket(self.rate, self._sent_s, burst=5.0),  # refusals answered: 5 s of it
        )
        self._buckets[key] = buckets
        if len(self._buckets) > MAX_SENDERS:
            self._buckets.popitem(last=False)
        if buckets[0].take(self._sent_s) and self._global[0].take(self._now_s):
            return True
        self.tally["rate_limited"] += 1
        return False

    def answer_rate_limited(self, event_id: str) -> bool:
        """After a False :meth:`admit`: whether its refusal is sent (else only counted)."""
        buckets = self._buckets.get(sender_of(event_id))
        if (buckets is None or buckets[1].take(self._sent_s)) and self._global[1].take(self._now_s):
            return True
        self.tally["rate_limited_unanswered"] += 1
        return False

    def rate_reason(self) -> str:
        return (
            f"rate limit: more than {self.rate:g} events/s from one sender or "
            f"{GLOBAL_SENDERS * self.rate:g} from all"
        )

    def counts(self) -> dict[str, int]:
        return {f"events_{k}": v for k, v in {**self.tally, "buffered": self._held}.items()}
