"""The flutter point of each wing structure, solved once, off the real-time thread.

The flutter point (V_F, U_F, ω_F) depends on the wing's structure and sweep, not on its current
speed, so a speed step needs no new solve. :class:`FlutterPoints` caches the results by the
parameters without the speed, and solves unknown ones on a worker thread (about 150 ms of
state-space root tracking that would otherwise hold the GIL in the executor).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from ..model.flutter import FlutterResult, flutter

__all__ = ["FlutterPoints", "structure_key"]

SPEED_KEYS = ("speed", "speed_m_s")


def structure_key(wing) -> tuple:
    """The wing's parameters without its speed."""
    return tuple(sorted((k, v) for k, v in wing.values.items() if k not in SPEED_KEYS))


class FlutterPoints:
    """Cached flutter points; :meth:`request` calls ``ready(wing, result)`` (at once if cached,
    else from the worker). ``result`` is None where the solver failed (``on_error`` is told)."""

    def __init__(self, ready: Callable, on_error: Callable[[str], None] = print):
        self.ready, self.on_error = ready, on_error
        self._cache: dict[tuple, FlutterResult | None] = {}
        self._todo = None
        self._wake = threading.Condition()
        self._halt = False
        self.thread = threading.Thread(target=self._work, name="flutter", daemon=True)

    def solve(self, wing) -> FlutterResult | None:
        """The flutter point now (cached)."""
        key = structure_key(wing)
        if key not in self._cache:
            try:
                self._cache[key] = flutter(wing, "statespace")
            except Exception as e:  # a solver failure must not take the node down
                self.on_error(f"flutter solver failed: {e}")
                self._cache[key] = None
        return self._cache[key]

    def request(self, wing) -> None:
        key = structure_key(wing)
        if key in self._cache:
            return self.ready(wing, self._cache[key])
        with self._wake:
            self._todo = wing  # only the latest request matters
            self._wake.notify()

    def start(self) -> None:
        self.thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        with self._wake:
            self._halt = True
            self._wake.notify()
        if self.thread.is_alive():
            self.thread.join(timeout)

    def _work(self) -> None:
        while True:
            with self._wake:
                while self._todo is None and not self._halt:
                    self._wake.wait()
                if self._halt:
                    return
                wing, self._todo = self._todo, None
            self.ready(wing, self.solve(wing))
