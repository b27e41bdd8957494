"""An offline flight: the live simulator and pulse injector without DDS, straight into a bag.

``aeroelastic-ros fly CONFIG --schedule FILE --duration S --bag DIR`` integrates the wing of
CONFIG with its ``simulator`` section (dt, t0, clock_period_s, publish_clock, the amplitude
limit, max_event_lead_s) and sends the events of the ``pulse_injector`` section of CONFIG and
then FILE, as ``pulse_injector --ros-args --params-file CONFIG --params-file FILE`` reads them
(the injector's own parameters: a schedule or a period of blasts, sonic booms, 1-cosine, sharp
and traveling gusts). The bag holds what a live run with the recorder holds, byte for byte:

* the four telemetry topics of every sample, from :class:`~.core.simulation.SimulationCore`
  (its :meth:`~.core.simulation.SimulationCore.advance_many`: the same floating-point
  operations as the live per-sample path) packed by :class:`~.core.telemetry.TelemetryCDR`;
* ``/clock`` at the simulator's ``clock_period_s`` (sample 0, then every ⌈period/dt⌉ samples),
  ``wing/config`` at t0 with the flutter point, ``wing/events`` as the live injector sends
  them (the same :class:`~.core.injector.Dispatcher`, asked at each ``/clock``: an event
  leaves at the first ``/clock`` at or after ``t_start − send_ahead_s``) and
  ``wing/event_feedback`` as :meth:`~.core.simulation.SimulationCore.submit` answers;
* the channels' offered QoS as the recorder writes it for the live publishers
  (:data:`~.nodes.qos.TOPIC_QOS` as DDS discovery reports it), the recorder's schemas and
  type hashes; log and publish times are the sample's sim time.

The simulator's wall-clock parts (the rate limit on events, its ``/diagnostics``) are not
simulated. ``--monitor`` adds the flutter monitor's outputs (:mod:`.offline_monitor`).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from . import topics
from .bag.bulk import BulkWriter
from .contracts import feedback
from .core.injector import SPECS as INJECTOR_SPECS
from .core.injector import Dispatcher, Plan, check_params, clock_seconds
from .core.simulation import (
    NODE_SPECS,
    TELEMETRY_OUTPUTS,
    TURBULENCE_KEYS,
    Limits,
    SimulationCore,
    turbulence_of,
)
from .core.telemetry import ENCAPSULATION, cdr_string
from .model.config import ConfigError, load_wing, param_lines, read_sections
from .model.params import Wing
from .model.turbulence import Turbulence

__all__ = ["FlightSetup", "FlightResult", "fly", "load_setup"]

BLOCK = 4096  # samples integrated and written at once
TYPES = {
    topics.JOINT_STATES: "sensor_msgs/msg/JointState",
    topics.PHASE: "geometry_msgs/msg/PointStamped",
    topics.LOAD_FACTOR: "geometry_msgs/msg/Vector3Stamped",
    topics.AERO_LOAD: "geometry_msgs/msg/WrenchStamped",
    topics.CLOCK: "rosgraph_msgs/msg/Clock",
    topics.CONFIG: "std_msgs/msg/String",
    topics.EVENTS: "std_msgs/msg/String",
    topics.FEEDBACK: "std_msgs/msg/String",
    topics.GUST: "geometry_msgs/msg/Vector3Stamped",  # with turbulence only
}
_SIM_KEYS = ("dt", "t0", "clock_period_s", "publish_clock", "amplitude_limit_xi",
             "amplitude_limit_alpha", "max_event_lead_s", *TURBULENCE_KEYS)  # fmt: skip
_CLOCK = np.dtype([("enc", "V4"), ("sec", "<i4"), ("nsec", "<u4")])


def _clock(out: np.ndarray, stamps: np.ndarray) -> None:
    """rosgraph_msgs/Clock payloads of ``stamps`` (ns), written into ``out``."""
    out["enc"], (out["sec"], out["nsec"]) = ENCAPSULATION, np.divmod(stamps, 10**9)


@dataclass(frozen=True)
class FlightSetup:
    """What a flight needs: the wing, the simulator's settings and the injector's plan."""

    wing: Wing
    dt_ns: int
    t0_ns: int
    clock_period_ns: int
    publish_clock: bool
    limits: Limits
    max_lead_s: float
    plan: Plan
    turbulence: Turbulence = Turbulence()


@dataclass
class FlightResult:
    bag: str
    samples: int
    messages: int
    sim_s: float
    wall_s: float
    events: dict
    stopped: str | None


def _section(path: str, node: str) -> tuple[dict, dict]:
    """The parameters of ``node`` in a params file (its section and ``/**``), with lines."""
    from .nodes.keys import check_node_sections  # ROS-free: the nodes' own refusals

    check_node_sections(path)
    sections, _ = read_sections(path)
    names = _names(node)  # as rcl: '/**', then '/**/<node>', then the node's own name
    lines, values = {}, {}
    for name in ("/**", *names):
        lines.update(param_lines(path).get("/" + name.lstrip("/"), {}))
        values.update(sections.get(name, {}))
    return values, lines


def _names(node: str) -> tuple[str, ...]:
    """The section names that reach ``node`` (not '/**'), as config/default.yaml writes them."""
    return (f"/**/{node}", node, f"/{node}")


def _where(path: str, lines: dict, message: str, names) -> str:
    key = max((n for n in names if f"'{n}" in message), key=len, default=None)
    return f"{path}:{lines[key]}: {message}" if key in lines else f"{path}: {message}"


def load_setup(config: str, schedule: str) -> FlightSetup:
    """The flight of ``config`` (wing, ``simulator``) and ``schedule`` (``pulse_injector``);
    ConfigError naming the file, line and key of the first bad value."""
    wing = load_wing(config)
    values, lines = _section(config, "simulator")
    sim = {}
    for name in _SIM_KEYS:
        spec, v = NODE_SPECS[name], values.get(name, NODE_SPECS[name].default)
        try:
            sim[name] = spec.check(v)
        except ValueError as e:
            raise ConfigError(_where(config, lines, str(e), [name])) from None
    if not set(_names("pulse_injector")) & set(read_sections(schedule)[0]):
        raise ConfigError(f"{schedule}: no 'pulse_injector:' (or '/**/pulse_injector:') section "
                          "(the injector's schedule)")  # fmt: skip
    given, where = {}, {}
    for path in dict.fromkeys((config, schedule)):  # as --params-file CONFIG --params-file FILE
        values, lines = _section(path, "pulse_injector")
        for k, v in values.items():
            if k in INJECTOR_SPECS:
                given[k], where[k] = v, (path, lines.get(k))
    try:
        plan = check_params(given, strict_types=True)
    except ValueError as e:
        key = max((n for n in where if f"'{n}" in str(e)), key=len, default=None)
        path, line = where.get(key, (schedule, None))
        raise ConfigError(f"{path}:{line}: {e}" if line else f"{path}: {e}") from None
    return FlightSetup(
        wing, round(sim["dt"] * 1e9), round(sim["t0"] * 1e9), round(sim["clock_period_s"] * 1e9),
        sim["publish_clock"], Limits(sim["amplitude_limit_xi"], sim["amplitude_limit_alpha"]),
        sim["max_event_lead_s"], plan, turbulence_of(sim),
    )  # fmt: skip


class _Flight:
    """One flight into one bag: the simulation, the dispatcher and the writer together."""

    def __init__(self, setup: FlightSetup, bag: str, prefix: str, compression: str, monitor):
        from .bag.qos import as_discovered
        from .nodes.qos import TOPIC_QOS  # the live publishers' profiles (rclpy's types, no DDS)

        s = self.setup = setup
        self.core = SimulationCore(s.wing, s.dt_ns, s.t0_ns, s.limits, s.max_lead_s,
                                   s.turbulence)  # fmt: skip
        self.disp = Dispatcher(s.plan, prefix)
        self.out = BulkWriter(bag, compression)
        types = {**TYPES, **(monitor.TYPES if monitor else {})}
        if not s.publish_clock:
            types.pop(topics.CLOCK)
        if not self.core.gust_on:
            types.pop(topics.GUST)
        self.ch = {
            t: self.out.add_channel(t if t.startswith("/") else "/" + t, type_name,
                                    [as_discovered(TOPIC_QOS[t])])
            for t, type_name in types.items()
        }  # fmt: skip
        self.monitor = monitor
        if monitor:
            monitor.attach(self.out, self.ch, s.dt_ns)
        d, per = s.dt_ns, s.clock_period_ns
        self.clock_every = max(1, -(-per // d)) if s.publish_clock else None
        self.answers = {"sent": 0, "accepted": 0, "refused": 0, "skipped": 0}

    def _string(self, topic: str, ns: int, text: str) -> None:
        self.out.add(self.ch[topic], ns, cdr_string(text))
        if self.monitor:
            self.monitor.on_string(topic, ns, text)

    def samples(self, stamps: np.ndarray, y: np.ndarray, first_k: int, w_g=None) -> None:
        """Write a block of samples (k = first_k ...), their gust velocities ``w_g`` (with
        turbulence) and the /clock among them."""
        cdr, v = self.core.cdr, y[:, list(TELEMETRY_OUTPUTS)]
        rows = self.out.add_rows([self.ch[t] for t in topics.TELEMETRY], stamps, cdr.dtypes,
                                 lambda views: cdr.rows(stamps, v, out=views))  # fmt: skip
        if w_g is not None:
            self.out.add_rows([self.ch[topics.GUST]], stamps, [cdr.dtypes[2]],
                              lambda views: cdr.gust_rows(stamps, w_g, out=views[0]))  # fmt: skip
        if self.monitor:
            self.monitor.on_phase(stamps, np.ascontiguousarray(rows[1]))
        if self.clock_every:
            k = first_k + np.arange(stamps.size)
            at = stamps[k % self.clock_every == 0]
            self.out.add_rows(
                [self.ch[topics.CLOCK]], at, [_CLOCK], lambda views: _clock(views[0], at)
            )

    def dispatch(self, ns: int) -> None:
        """What the live injector does on hearing ``/clock`` = ns, and the simulator's answer."""
        due = self.disp.at(clock_seconds(*divmod(ns, 10**9)))
        self.answers["skipped"] += len(due.skipped)
        for ev in due.events:
            self._string(topics.EVENTS, ns, ev.to_json())
            v = self.core.submit(ev)
            extra = {"t_start": v.t_start, "tau_start": v.tau_start} if v.accepted else {}
            self._string(topics.FEEDBACK, ns, feedback(ev.id, v.accepted, v.reason, **extra))
            self.answers["sent"] += 1
            self.answers["accepted" if v.accepted else "refused"] += 1

    def next_dispatch(self, k: int, limit: int) -> int | None:
        """The first /clock sample in (k, limit] at which the dispatcher sends something."""
        t, m = self.disp.next_time(), self.clock_every
        if t is None or m is None:
            return None
        ks = np.arange((k // m + 1) * m, limit + 1, m, dtype=np.int64)
        sec, nsec = np.divmod(self.core.t0_ns + ks * self.core.dt_ns, 10**9)
        due = np.flatnonzero(sec + nsec * 1e-9 >= t)  # clock_seconds, element by element
        return int(ks[due[0]]) if due.size else None

    def run(self, end_k: int, progress) -> None:
        core, s = self.core, self.setup
        from .core.flutter_points import FlutterPoints

        result = FlutterPoints(lambda *_: None, lambda e: print(e, file=sys.stderr)).solve(s.wing)
        t0 = core.stamp_ns()
        self._string(topics.CONFIG, t0, core.config(result))
        gust = core.gust_on
        self.samples(np.array([t0]), core.outputs()[None], 0, [core.w_g] if gust else None)
        if self.clock_every:
            self.dispatch(t0)
        while core.k < end_k and not core.stopped:
            k = core.k
            limit = min(end_k, k + BLOCK)
            kc = self.next_dispatch(k, limit)
            stamps, y = core.advance_many((kc or limit) - k)
            w = core.w_block if gust else None
            if stamps.size == 0:  # an event starts at the next sample (or it stops there)
                one = core.advance()
                if one is None:
                    break
                stamps, y, w = np.array([one[0]]), one[1][None], [core.w_g] if gust else None
            self.samples(stamps, y, k + 1, w)
            if core.k == kc:
                self.dispatch(int(stamps[-1]))
            progress(core.k)
        if self.monitor:
            self.monitor.finish()


def fly(setup: FlightSetup, duration_s: float, bag: str, *, prefix: str = "fly-",
        monitor=None, compression: str = "zstd", progress=None) -> FlightResult:  # fmt: skip
    """Fly ``duration_s`` of sim time after t0 into the bag ``bag`` (a new folder, or a path
    ending in ``.mcap``); event ids are ``prefix`` + a counter. ``monitor``: an
    :class:`~.offline_monitor.OfflineMonitor` for its outputs too. The bag is finished even if
    the flight is interrupted."""
    if not (math.isfinite(duration_s) and 0 < duration_s <= 1e7):
        raise ValueError(f"duration = {duration_s!r} s is invalid: allowed (0, 1e7]")
    end_k = max(1, round(duration_s * 1e9 / setup.dt_ns))
    wall = time.perf_counter()
    f = _Flight(setup, bag, prefix, compression, monitor)
    try:
        f.run(end_k, progress or (lambda k: None))
    finally:
        path = f.out.close()
    c = f.core
    return FlightResult(path, c.k + 1, f.out.messages, (c.stamp_ns() - c.t0_ns) / 1e9,
                        time.perf_counter() - wall, f.answers, c.stopped)  # fmt: skip


class ProgressBar:
    """``fly: [#####     ] 52 %  312.0 / 600.0 s`` on a terminal's stderr, ten times a second."""

    def __init__(self, end_k: int, dt_ns: int, stream=None):
        stream = stream or sys.stderr  # the stderr of now, not of the import (tests swap it)
        self.end_k, self.dt, self.stream, self.last = end_k, dt_ns / 1e9, stream, 0.0
        self.on = stream.isatty()

    def __call__(self, k: int) -> None:
        now = time.monotonic()
        if not self.on or (now - self.last < 0.1 and k < self.end_k):
            return
        self.last, f = now, min(1.0, k / self.end_k)
        bar = "#" * round(30 * f)
        self.stream.write(f"\rfly: [{bar:<30}] {100 * f:3.0f} %  {k * self.dt:.1f} / "
                          f"{self.end_k * self.dt:.1f} s")  # fmt: skip
        if k >= self.end_k:
            self.stream.write("\n")
        self.stream.flush()
