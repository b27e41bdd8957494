"""Sim time holds at t0 until the launched consumers can hear it: bags start at t0.

A publisher's first messages reach only the subscriptions it has matched. The simulator
therefore publishes sample 0 and holds (``/clock`` re-sent every 0.1 s) until

* ``wait_for_clock_nodes`` other nodes subscribe to ``/clock`` and are matched, and
* every node named in ``wait_for_nodes`` is on the graph with at least one subscription to this
  node's topics, and every subscription on those topics is matched by this node's publisher,

both unchanged for :data:`SETTLE_S`; at most ``wait_for_clock_timeout_s`` (then it starts
anyway, with a warning naming what was missing).
"""

from __future__ import annotations

import time

__all__ = ["Hold"]

SETTLE_S = 0.5  # the graph must look ready this long: a node's endpoints are discovered one by one


class Hold:
    def __init__(self, node, wait_for_nodes=(), clock_nodes: int = 0):
        self.node = node
        self.names = [n for n in wait_for_nodes if n]
        self.clock_nodes = int(clock_nodes)
        self.holding: str | None = None  # why sim time has not started (diagnostics)
        self.clock_have = 0

    def _publishers(self):
        return [p for p in self.node.publishers if p.topic_name != "/diagnostics"]

    def missing(self) -> list[str]:
        """What is not ready yet (empty: ready)."""
        node, out = self.node, []
        me = (node.get_namespace(), node.get_name())
        clock = node.resolve_topic_name("/clock")  # remapped for a namespaced wing
        subscribers: set[str] = set()
        for pub in self._publishers():
            infos = [i for i in node.get_subscriptions_info_by_topic(pub.topic_name)
                     if (i.node_namespace, i.node_name) != me]  # fmt: skip
            subscribers |= {i.node_name for i in infos}
            if pub.get_subscription_count() < len(infos):
                out.append(f"{pub.topic_name} matched {pub.get_subscription_count()} of "
                           f"{len(infos)} subscriptions")  # fmt: skip
            if pub.topic_name == clock and self.clock_nodes:
                names = {(i.node_namespace, i.node_name) for i in infos}
                self.clock_have = min(len(names), pub.get_subscription_count())
                if self.clock_have < self.clock_nodes:
                    out.append(f"{self.clock_have} of {self.clock_nodes} node(s) on /clock")
        out += [f"node {n} not subscribed yet" for n in self.names if n not in subscribers]
        return out

    def wait(self, halt, tick, timeout_s: float) -> None:
        """Hold until ready (or ``halt`` is set, or ``timeout_s``), calling ``tick()`` every
        0.1 s (the simulator re-sends /clock = t0)."""
        if not self.names and not self.clock_nodes:
            return
        want = ", ".join(self.names) or f"{self.clock_nodes} node(s) on /clock"
        self.holding = f"waiting for {want}"
        end = time.monotonic() + timeout_s
        ready_since, missing = None, ["not checked"]
        while not halt.is_set() and time.monotonic() < end:
            missing = self.missing()
            now = time.monotonic()
            if missing:
                ready_since = None
            elif ready_since is None:
                ready_since = now
            elif now - ready_since >= SETTLE_S:
                break
            tick()
            halt.wait(0.1)
        else:
            if not halt.is_set():
                text = f"sim time starts after {timeout_s:g} s without: {'; '.join(missing)}"
                if self.clock_have < self.clock_nodes:
                    text = (f"sim time starts with {self.clock_have} of {self.clock_nodes} "
                            f"node(s) on /clock after {timeout_s:g} s; missing: "
                            f"{'; '.join(missing)}")  # fmt: skip
                self.node.get_logger().warning(text)
        for _ in range(3):  # the followers' side of the match, and their first /clock at t0
            tick()
            halt.wait(0.1)
        self.holding = None
