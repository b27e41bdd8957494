"""The sweep's identifications in a worker process, one decay at a time, in sweep order.

A matrix-pencil identification with its bootstrap takes about a second of CPU; in a thread it
would hold the GIL against the monitor's 1 kHz intake. Each step needs the points of the steps
before it, so decays go to the worker one at a time; a new sweep (another wing) abandons the
queued ones. The worker is spawned with SIGINT blocked (the mask is inherited across fork and
exec, so even a Ctrl-C to the process group during its start-up prints nothing): its parent stops
it. Blocked in the spawning thread, not ignored: an ignored SIGINT is lost to the whole monitor
while the pool starts (20-80 ms here), and the node would then not stop; a blocked one is taken by
another thread. multiprocessing's resource tracker unblocks SIGINT after starting itself, so it is
started first.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
from collections import deque
from collections.abc import Callable
from multiprocessing import resource_tracker

from ..model.sweep import sweep_step

__all__ = ["SweepWorker"]


def _warm() -> None:
    """Run in the worker at start: unpickling this imports this module, hence the model, and
    scipy.linalg (the pencil's SVD imports it where it runs, 0.2-0.4 s of CPU)."""
    from scipy import linalg  # noqa: F401


class SweepWorker:
    """``submit(window)`` → ``on_result(window, t, alpha, point, prediction)`` or
    ``on_error(window, exception)``, called on the pool's result thread."""

    def __init__(self, n_boot: int, on_result: Callable, on_error: Callable):
        self.n_boot, self.on_result, self.on_error = n_boot, on_result, on_error
        self._lock = threading.Lock()
        self._queue: deque = deque()  # (sweep generation, window)
        self._busy = False
        self._gen = 0
        self.points: list = []
        self.prediction = None
        resource_tracker.ensure_running()  # (it ends with SIG_UNBLOCK of SIGINT)
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # the child's mask
        try:
            self._pool = multiprocessing.get_context("spawn").Pool(1)
            self._pool.apply_async(_warm)  # its imports (numpy, scipy, the model) ahead of need
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def submit(self, window) -> None:
        with self._lock:
            self._queue.append((self._gen, window))
            if not self._busy:
                self._next_locked()

    def new_sweep(self) -> None:
        """Forget the points so far and the queued decays (another wing)."""
        with self._lock:
            self._gen += 1
            self.points, self.prediction = [], None

    def _next_locked(self) -> None:
        while self._queue:
            gen, w = self._queue.popleft()
            if gen != self._gen:
                continue  # from a sweep that has since been abandoned
            t, xi, alpha = w.arrays()
            args = (list(self.points), w.speed, t, xi, alpha, self.n_boot)
            try:
                self._pool.apply_async(
                    sweep_step, args,
                    callback=lambda r, g=gen, w=w, t=t, a=alpha: self._done(r, None, g, w, t, a),
                    error_callback=lambda e, g=gen, w=w, t=t, a=alpha: self._done(
                        None, e, g, w, t, a),
                )  # fmt: skip
            except ValueError:  # the pool is closed: stopping
                break
            self._busy = True
            return
        self._busy = False

    def _done(self, result, error, gen, window, t, alpha) -> None:
        try:
            if error is not None:  # a bad decay costs this step, never the node
                self.on_error(window, error)
            else:
                point, points, pred = result
                with self._lock:
                    current = gen == self._gen
                    if current:
                        self.points, self.prediction = points, pred
                if current:
                    self.on_result(window, t, alpha, point, pred)
        except Exception as e:  # never kill the pool's result thread
            self.on_error(window, e)
        finally:
            with self._lock:
                self._next_locked()

    def close(self) -> None:
        """Stop the worker (an identification in progress is not worth waiting for)."""
        self._pool.terminate()
