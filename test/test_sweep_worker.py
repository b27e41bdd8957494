"""The sweep worker's watchdog: an identification past ``timeout_s`` is abandoned, the worker
process restarted, and the next decay identified (one bad window costs one test point).

The slow identification is a genuine one, not a hook: 2000 bootstrap replicates of a two-channel
decay take about 5 s of CPU here (the node's ``sweep_bootstrap`` allows up to 2000), against a
watchdog of 2 s of CPU; the next decay, without bootstrap, takes about 10 ms.
"""

from __future__ import annotations

import os
import threading
import time

import pytest

from aeroelastic_ros.core.sweep_tracker import DecayWindow
from aeroelastic_ros.core.sweep_worker import IdentificationTimeout, SweepWorker
from aeroelastic_ros.model import make_wing
from aeroelastic_ros.model.synthetic import blast_decay


def window(speed: float) -> DecayWindow:
    t, xi, alpha = blast_decay(make_wing({"speed_m_s": speed}), duration_s=1.5, dt=1e-3)
    w = DecayWindow(speed, float(t[0]), 1.5, dt_ns=1_000_000)
    ns = (t * 1e9).round().astype("int64")
    w.add_batch(ns, alpha, alpha=True)
    w.add_batch(ns, xi)
    return w


def test_a_slow_identification_is_abandoned_and_the_next_decay_identified():
    results, errors, seen = [], [], threading.Event()

    def on_result(w, t, alpha, point, pred):
        results.append((w.speed, point))
        seen.set()

    def on_error(w, e):
        errors.append((w.speed, e))
        seen.set()

    worker = SweepWorker(0, on_result, on_error, timeout_s=2.0)
    try:
        assert worker.wait_ready(120.0), "the worker did not start"
        old_pid = worker._pool._pool[0].pid
        slow, fast = window(100.0), window(110.0)
        assert slow.arrays()[2] is not None  # both channels: twice the bootstrap
        t0 = time.monotonic()
        worker.submit(slow, n_boot=2000)
        worker.submit(fast, n_boot=0)
        end = time.monotonic() + 180.0
        while len(results) + len(errors) < 2 and time.monotonic() < end:
            seen.wait(1.0)
            seen.clear()
        assert [s for s, _ in errors] == [100.0], errors
        assert isinstance(errors[0][1], IdentificationTimeout)
        assert "abandoned after 2 s of CPU (worker restarted)" in str(errors[0][1])
        assert [s for s, _ in results] == [110.0]  # identified by the new worker
        assert results[0][1].modes[0].zeta > 0
        assert worker.counts == {"abandoned_identifications": 1, "worker_restarts": 1}
        assert worker._pool._pool[0].pid != old_pid
        with pytest.raises(ProcessLookupError):
            for _ in range(100):  # the abandoned process is gone (reaped by terminate)
                os.kill(old_pid, 0)
                time.sleep(0.05)
        assert time.monotonic() - t0 < 170.0
        assert worker.pending == 0
    finally:
        worker.close()


def test_the_timeout_must_be_positive():
    with pytest.raises(ValueError, match="timeout_s"):
        SweepWorker(0, print, print, timeout_s=0.0)
