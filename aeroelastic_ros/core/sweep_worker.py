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

Watchdog: an identification that has used ``timeout_s`` of the worker's CPU (read from
/proc/<pid>/stat; a hang in LAPACK burns CPU), or has run ``WALL_FACTOR`` times that in wall time
(a worker stuck without CPU), since it was handed to the warm worker is abandoned: the worker
process is terminated and a new one started, the step reported through ``on_error`` with an
:class:`IdentificationTimeout`, and the next queued decay goes on. So one bad window costs one
test point, never the sweep; ``counts`` says how often it happened. CPU, not wall time, so that a
machine merely busy (a load of 20-70 on two cores stretched a 0.75 s identification past 30 s of
wall time here) does not abandon sound work.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from multiprocessing import resource_tracker

from ..model.sweep import sweep_step

__all__ = ["WALL_FACTOR", "IdentificationTimeout", "SweepWorker"]

WALL_FACTOR = 10.0  # wall time allowed, in multiples of the CPU timeout
_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _cpu_s(pid: int | None) -> float | None:
    """User + system CPU seconds of process ``pid`` (None if unreadable)."""
    if pid is None:
        return None
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK  # utime, stime (fields 14, 15)
    except (OSError, IndexError, ValueError):
        return None


def _warm() -> None:
    """Run in the worker at start: unpickling this imports this module, hence the model, and
    scipy.linalg (the pencil's SVD imports it where it runs, 0.2-0.4 s of CPU)."""
    from scipy import linalg  # noqa: F401


class IdentificationTimeout(RuntimeError):
    """An identification abandoned by the watchdog (the message says after how long)."""


class SweepWorker:
    """``submit(window)`` → ``on_result(window, t, alpha, point, prediction)`` or
    ``on_error(window, exception)``, called on the pool's result thread (or the watchdog's)."""

    def __init__(self, n_boot: int, on_result: Callable, on_error: Callable,
                 timeout_s: float = 30.0):  # fmt: skip
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"SweepWorker: timeout_s = {timeout_s!r} must be > 0")
        self.n_boot, self.on_result, self.on_error = n_boot, on_result, on_error
        self.timeout_s = float(timeout_s)
        self._lock = threading.Lock()
        self._queue: deque = deque()  # (sweep generation, window, n_boot)
        self._busy = False
        self._gen = 0
        self._job = 0  # id of the identification in the worker (0: none)
        self._window = None  # its window
        self._started: tuple[float, float | None] = (0.0, None)  # (monotonic, worker CPU s)
        self._closed = False
        self.points: list = []
        self.prediction = None
        self.counts = {"abandoned_identifications": 0, "worker_restarts": 0}
        self._ready = threading.Event()
        self._pool = self._start_pool()
        self._watchdog = threading.Thread(target=self._watch, name="sweep watchdog", daemon=True)
        self._watchdog.start()

    def _pid(self) -> int | None:
        try:
            return self._pool._pool[0].pid  # the pool's one worker process
        except (AttributeError, IndexError):
            return None

    def _watch(self) -> None:
        """The watchdog's loop: abandon the job past its CPU (or wall) allowance."""
        poll = min(0.25, self.timeout_s / 4)
        while True:
            time.sleep(poll)
            with self._lock:
                if self._closed:
                    return
                job, (t0, cpu0) = (self._job if self._busy else 0), self._started
                pid = self._pid()
            if not job:
                continue
            cpu = _cpu_s(pid)
            used = cpu - cpu0 if cpu is not None and cpu0 is not None else None
            wall = time.monotonic() - t0
            if used is not None and used > self.timeout_s:
                self._expire(job, f"{self.timeout_s:g} s of CPU")
            elif wall > WALL_FACTOR * self.timeout_s:
                self._expire(job, f"{wall:.3g} s")

    def _start_pool(self):
        """A new one-process pool, warming up (decays wait for it: the watchdog times work)."""
        resource_tracker.ensure_running()  # (it ends with SIG_UNBLOCK of SIGINT)
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # the child's mask
        try:
            pool = multiprocessing.get_context("spawn").Pool(1)
            self._ready.clear()
            pool.apply_async(_warm, callback=lambda _, p=pool: self._warmed(p),
                             error_callback=lambda _, p=pool: self._warmed(p))  # fmt: skip
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return pool

    def _warmed(self, pool) -> None:
        with self._lock:
            if pool is not self._pool:
                return
            self._ready.set()
            if not self._busy:
                self._next_locked()

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Whether the worker has finished its start-up (imports) within ``timeout`` s."""
        return self._ready.wait(timeout)

    def submit(self, window, n_boot: int | None = None) -> None:
        """Identify ``window`` after those queued (``n_boot``: this one's bootstrap)."""
        with self._lock:
            self._queue.append((self._gen, window, self.n_boot if n_boot is None else n_boot))
            if not self._busy:
                self._next_locked()

    def new_sweep(self) -> None:
        """Forget the points so far and the queued decays (another wing)."""
        with self._lock:
            self._gen += 1
            self.points, self.prediction = [], None

    @property
    def pending(self) -> int:
        """Decays queued or in the worker."""
        with self._lock:
            return len(self._queue) + (1 if self._busy else 0)

    def _next_locked(self) -> None:
        self._busy = False
        if self._closed or not self._ready.is_set():
            return  # (the warm-up's callback calls again)
        while self._queue:
            gen, w, n_boot = self._queue.popleft()
            if gen != self._gen:
                continue  # from a sweep that has since been abandoned
            t, xi, alpha = w.arrays()
            args = (list(self.points), w.speed, t, xi, alpha, n_boot)
            self._job += 1
            job = self._job
            try:
                self._pool.apply_async(
                    sweep_step, args,
                    callback=lambda r, j=job, g=gen, w=w, t=t, a=alpha: self._done(
                        r, None, j, g, w, t, a),
                    error_callback=lambda e, j=job, g=gen, w=w, t=t, a=alpha: self._done(
                        None, e, j, g, w, t, a),
                )  # fmt: skip
            except ValueError:  # the pool is closed: stopping
                break
            self._busy = True
            self._window = w
            self._started = (time.monotonic(), _cpu_s(self._pid()))
            return

    def _take_job(self, job: int) -> bool:
        """Whether ``job`` is the one running (then it is no longer): under the lock."""
        if job != self._job or not self._busy:
            return False  # abandoned by the watchdog, or already taken
        self._job = 0
        return True

    def _expire(self, job: int, what: str) -> None:
        """The watchdog: abandon ``job``, restart the worker, go on with the queue."""
        with self._lock:
            if self._closed or not self._take_job(job):
                return
            window = self._window
            old = self._pool
            self.counts["abandoned_identifications"] += 1
            self.counts["worker_restarts"] += 1
            self._pool = self._start_pool()
            self._busy = False
        old.terminate()
        try:
            self.on_error(
                window,
                IdentificationTimeout(f"identification abandoned after {what} (worker restarted)"),
            )
        except Exception:  # noqa: S110  never kill the watchdog's thread
            pass
        # the next decay goes when the new worker is warm (_warmed)

    def _done(self, result, error, job, gen, window, t, alpha) -> None:
        with self._lock:
            if not self._take_job(job):
                return  # abandoned: its step was already reported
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
        with self._lock:
            self._closed = True
            pool = self._pool
        pool.terminate()
