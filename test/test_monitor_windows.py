"""Decay windows are cut by sim-time stamps: the same flight gives the same windows, whatever the
order and the chunks in which the monitor is handed its topics' messages (ROS-free core).

The flight is the simulator's own core (SimulationCore) flying a pulse ladder as the flight test
does: a speed change, a reset to rest, a blast, its free decay; on the last step the speed
changes (and the state is reset) 1 s into the 1.5 s decay window, the case in which the old
monitor took the reset's zeros into the window (issue 20) and cut it where the configuration
message happened to be handled. Samples arrive on one ordered topic; configurations, events and
their feedback on others, each delivered a random number of samples late, and the samples are
drained in random chunks.
"""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from aeroelastic_ros.contracts import feedback, make_event
from aeroelastic_ros.core.monitor import MONITOR_SPECS, MonitorCore
from aeroelastic_ros.core.simulation import SimulationCore
from aeroelastic_ros.model.config import load_wing
from aeroelastic_ros.model.sweep import sweep_step

CONFIG = "config/default.yaml"
SPEEDS = (82.3234017391735, 102.9, 116.6)  # 60, 75, 85 % of the computed 137.2 m/s


def flight(cut_last_after_s: float = 1.0):
    """[(kind, payload, index of the first sample published after it)], the phase samples."""
    import os

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    core = SimulationCore(load_wing(os.path.join(root, CONFIG)), dt_ns=1_000_000)
    msgs, samples = [], []

    def run(seconds):
        left = round(seconds * 1000)
        while left > 0:  # advance_many stops before a pending event's sample: advance() it
            stamps, y = core.advance_many(left)
            if stamps.size == 0:
                s, row = core.advance()
                stamps, y = np.array([s]), row[None, :]
            samples.extend(core.telemetry(int(s), r)[1] for s, r in zip(stamps, y, strict=True))
            left -= stamps.size

    msgs.append(("config", core.config(), 0))
    run(0.5)
    for i, U in enumerate(SPEEDS):
        core.set_wing(*core.prepare_wing(speed_m_s=U))
        msgs.append(("config", core.config(), len(samples)))
        run(0.013)  # the director's reset comes a little after the speed
        core.reset()
        msgs.append(("config", core.config(), len(samples)))
        run(0.2)
        ev = make_event(id=f"b{i}", kind="blast", amplitude=0.02, t_start=core.t() + 0.3,
                        tau_p=5.0)  # fmt: skip
        adm = core.submit(ev)
        assert adm.accepted
        msgs.append(("event", ev.to_json(), len(samples)))
        fb = feedback(ev.id, True, "accepted", t_start=adm.t_start, tau_start=adm.tau_start)
        msgs.append(("feedback", fb, len(samples)))
        run(2.2 if i < len(SPEEDS) - 1 else 0.3 + 0.06 + cut_last_after_s)
    core.set_wing(*core.prepare_wing(speed_m_s=130.0))  # inside the last window
    msgs.append(("config", core.config(), len(samples)))
    run(0.004)
    core.reset()
    msgs.append(("config", core.config(), len(samples)))
    run(1.0)
    return msgs, samples


@pytest.fixture(scope="module")
def stream():
    return flight()


def feed(msgs, samples, rng: random.Random | None, drop=frozenset()):
    """The windows a MonitorCore finishes: every message `lag` samples late (0: in order),
    samples drained in chunks of 1-250 (rng None: each message at once, chunks of 100)."""
    core = MonitorCore({k: s.default for k, s in MONITOR_SPECS.items()}, 1.5, 0.5)
    due, last = [], {}
    for kind, payload, at in msgs:  # each topic keeps its own order (as DDS does)
        when = max(at + (rng.randint(0, 300) if rng else 0), last.get(kind, 0))
        last[kind] = when
        due.append((when, len(due), kind, payload))
    due.sort()
    windows, i, j = [], 0, 0
    while i < len(samples) or j < len(due):
        size = rng.randint(1, 250) if rng else 100
        while j < len(due) and due[j][0] <= i:
            _, _, kind, payload = due[j]
            if kind == "config":
                windows += core.on_config(payload)[1]
            elif kind == "event":
                windows += core.on_event(payload)
            else:
                windows += core.on_feedback(payload)
            j += 1
        take = [s for n, s in enumerate(samples[i : i + size], i) if n not in drop]
        windows += core.on_phase(take)[2]
        i += size
        if i >= len(samples) and j < len(due):
            i = max(i, due[j][0])
    return core, windows


def signature(windows):
    return [(w.speed, w.arrays()[0].tobytes(), w.arrays()[1].tobytes()) for w in windows]


def test_windows_are_the_same_whatever_the_arrival_order_and_chunking(stream):
    msgs, samples = stream
    _, ref = feed(msgs, samples, None)
    assert [w.speed for w in ref] == pytest.approx(SPEEDS)
    for w in ref[:-1]:
        t, xi, _ = w.arrays()
        assert t.size == 1500 and w.cut_by is None and w.lost == 0
    last = ref[-1]
    t, xi, _ = last.arrays()
    assert last.cut_by.startswith("configuration")  # the speed change 1 s into the decay
    cut = json.loads(msgs[-2][1])["stamp"]  # the last speed change
    assert t[-1] == pytest.approx(cut, abs=1e-12) and 1.0 < t[-1] - t[0] < 1.05
    assert np.all(xi != 0.0)  # no sample of the reset's rest
    for seed in range(12):
        _, got = feed(msgs, samples, random.Random(seed))
        assert signature(got) == signature(ref), f"seed {seed}"


def test_the_estimates_are_bit_identical_whatever_the_arrival(stream):
    msgs, samples = stream

    def estimates(rng):
        _, windows = feed(msgs, samples, rng)
        points, pred = [], None
        for w in windows:
            t, xi, alpha = w.arrays()
            _, points, pred = sweep_step(points, w.speed, t, xi, alpha, 20)
        return [(m.zeta, m.zeta_se, m.omega) for p in points for m in p.modes], (
            pred.best.V_F, pred.best.lower, pred.best.upper)  # fmt: skip

    ref = estimates(None)
    assert all(math.isfinite(v) for v in ref[1])
    for seed in (101, 202, 303):
        assert estimates(random.Random(seed)) == ref  # bit for bit


def test_a_window_that_lost_samples_is_refused_as_insufficient_data(stream):
    msgs, samples = stream
    core, ref = feed(msgs, samples, None)
    assert all(core.refusal(w) is None for w in ref)
    t0 = ref[1].arrays()[0][0]
    first = round(t0 * 1000)  # the samples are k ms apart from t = 1 ms (index k - 1)
    gap = set(range(first + 400 - 1, first + 412 - 1))  # 12 samples of the second decay lost
    core, got = feed(msgs, samples, random.Random(7), drop=gap)
    assert len(got) == len(ref)
    reasons = [core.refusal(w) for w in got]
    assert reasons[0] is None and reasons[2] is None
    assert reasons[1] == (
        "insufficient data: 12 of 1500 samples lost in the decay window; repeat the test point"
    )
    assert core.counts["refused_steps"] == 1
    lenient = MonitorCore({k: s.default for k, s in MONITOR_SPECS.items()}, 1.5, 0.5, 12)
    assert lenient.refusal(got[1]) is None  # max_lost_samples = 12 accepts it
