"""The simulator's intake of ``wing/events``: every event gets a verdict or is counted.

Messages are taken raw and in bulk (one executor pass per batch, not per message), parsed
*before* any rate limit, and then:

* malformed documents have their own budget of answers (``malformed_per_s``): beyond it they are
  counted (``events_malformed_unanswered``), so garbage cannot spend the budget of valid events;
* valid events are rate-limited per sender, the sender being the id without its last
  ``-``-separated part (``inj-6f10cf-0004`` → ``inj-6f10cf``): one sender's flood cannot starve
  another's events; every valid event gets a verdict (accepted, or refused with the reason);
* samples the DDS queue lost before they were taken are counted from the reader's
  message-lost status (``events_lost``).
"""

from __future__ import annotations

import time
from collections import OrderedDict

from rclpy.event_handler import SubscriptionEventCallbacks
from std_msgs.msg import String

from . import qos
from .base import AeroNode

__all__ = ["EventIntake", "TokenBucket"]

MALFORMED_PER_S = 20.0
MAX_SENDERS = 256
BATCH = 10_000  # messages taken per executor pass at most


class TokenBucket:
    """``rate`` tokens per (wall) second, burst of max(1, rate)."""

    def __init__(self, rate: float):
        self.rate, self.tokens, self.last = rate, max(1.0, rate), time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(max(1.0, self.rate), self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


def sender_of(event_id: str) -> str:
    return event_id.rsplit("-", 1)[0] if "-" in event_id else event_id


class EventIntake:
    """Takes wing/events for ``handler(list of raw messages)`` (called on the executor)."""

    def __init__(self, node: AeroNode, handler, rate: float):
        self.node, self.handler = node, handler
        self.rate = float(rate)
        self._buckets: OrderedDict[str, TokenBucket] = OrderedDict()
        self._malformed = TokenBucket(MALFORMED_PER_S)
        self.n = {"received": 0, "malformed": 0, "malformed_unanswered": 0, "rate_limited": 0,
                  "lost": 0}  # fmt: skip
        self.sub = node.create_subscription(
            String, qos.EVENTS_TOPIC, self._on_message, qos.EVENTS_IN, raw=True,
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost),
        )  # fmt: skip

    def _on_message(self, first: bytes) -> None:
        batch = [first, *AeroNode.take(self.sub, BATCH - 1)]
        self.n["received"] += len(batch)
        self.handler(batch)

    def _on_lost(self, info) -> None:
        self.n["lost"] += int(info.total_count_change)

    def answer_malformed(self) -> bool:
        """Whether a malformed event still gets its refusal sent (else it is only counted)."""
        self.n["malformed"] += 1
        if self._malformed.take():
            return True
        self.n["malformed_unanswered"] += 1
        return False

    def set_rate(self, rate: float) -> None:
        self.rate = float(rate)
        self._buckets.clear()

    def admit(self, event_id: str) -> bool:
        """A token of the event's sender (False: refuse it for the rate limit)."""
        key = sender_of(event_id)
        bucket = self._buckets.pop(key, None) or TokenBucket(self.rate)
        self._buckets[key] = bucket
        if len(self._buckets) > MAX_SENDERS:
            self._buckets.popitem(last=False)
        if bucket.take():
            return True
        self.n["rate_limited"] += 1
        return False

    def rate_reason(self) -> str:
        return f"rate limit: more than {self.rate:g} events/s from one sender"

    def counts(self) -> dict[str, int]:
        return {f"events_{k}": v for k, v in self.n.items()}
