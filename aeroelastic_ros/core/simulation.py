"""The simulator without ROS: the sample clock, the stepper, its events and the amplitude limit.

Sample k is at sim time ``t0 + k·dt`` (whole ns); :meth:`SimulationCore.advance` integrates one
sample and returns it, so the live node (which paces it against the wall clock and publishes) and
the offline flight (which writes a bag) produce the same samples from the same events. The
amplitude limit stops the integration at the first sample with |ξ| or |α| at or beyond its limit;
that sample is not returned (no published sample exceeds a limit), nor is a non-finite one.

Continuous turbulence (:mod:`..model.turbulence`, docs/turbulence.md) is the simulator's own
input: sample k of a seeded :class:`~..model.turbulence.GustGenerator` is w_g(t_k), and the step
from t_k to t_{k+1} takes the gust input w_G = w_g/U linear between the two (first-order hold,
:meth:`~..model.stepping.Stepper.gust_forcing`) into the Küssner states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..contracts import config_document
from ..model.params import Spec, Wing
from ..model.scheduler import Admission, EventScheduler
from ..model.statespace import OUTPUTS, build
from ..model.stepping import Stepper
from ..model.turbulence import KINDS, SCALE_LENGTH_M, SEVERITIES, Turbulence
from .telemetry import TelemetryCDR

__all__ = ["Limits", "NODE_DYNAMIC", "NODE_SPECS", "SimulationCore", "TELEMETRY_OUTPUTS",
           "TURBULENCE_KEYS", "turbulence_of"]  # fmt: skip

NODE_SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("dt", "float", "integration and publishing step (whole ns)", "s", 1e-5, 0.1,
             default=0.001),
        Spec("rate_factor", "float", "sim seconds per wall second; 0 = free-run", "-", 0, 1000,
             default=1.0),
        Spec("publish_clock", "bool", "publish sim time on /clock", "-", default=True),
        Spec("clock_period_s", "float", "sim-time period of /clock (0: every sample)", "s", 0,
             10, default=0.1),
        Spec("amplitude_limit_xi", "float", "|ξ| = |h|/b at which integration stops", "-", 0,
             1e3, True, default=2.0),
        Spec("amplitude_limit_alpha", "float", "|α| at which integration stops", "rad", 0, 10,
             True, default=0.5),
        Spec("max_event_lead_s", "float", "events starting further ahead are refused", "s", 0,
             1e9, default=3600.0),
        Spec("max_events_per_s", "float", "rate limit on incoming events, per sender", "1/s",
             0, 1e6, True, default=20.0),
        Spec("t0", "float", "sim time of the first sample", "s", 0, 1e9, default=0.0),
        Spec("realtime_priority", "int", "SCHED_FIFO priority of the paced thread (0: normal "
             "scheduling; refused by the OS: normal, with a warning)", "-", 0, 99, default=20),
        Spec("wait_for_nodes", "str_array", "hold sim time at t0 until these nodes are on the "
             "graph with every subscription to this node's topics matched", "-", default=[]),
        Spec("wait_for_clock_nodes", "int", "hold sim time at t0 until this many other nodes "
             "subscribe to /clock (0: start at once)", "-", 0, 1000, default=0),
        Spec("wait_for_clock_timeout_s", "float", "longest wall-time hold (either wait); then "
             "sim time starts anyway, with a warning", "s", 0, 3600, default=10.0),
        Spec("marker_period_s", "float", "wall-time period of wing/section_markers, the "
             "section drawn for Foxglove and RViz (0: none)", "s", 0, 10, default=1 / 30),
        Spec("turbulence", "choice", "continuous vertical turbulence entering through the Küssner "
             "states: 'none', 'dryden' or 'von_karman' (Campbell's filter)", choices=KINDS,
             default="none"),
        Spec("turbulence_preset", "choice", "MIL-F-8785C intensity at 3750 ft when sigma_w_m_s "
             "is 0: light 2.26, moderate 3.23, severe 7.01 m/s", choices=SEVERITIES,
             default="moderate"),
        Spec("sigma_w_m_s", "float", "turbulence intensity σ_w (0: the preset's)", "m/s", 0, 100,
             default=0.0),
        Spec("scale_length_m", "float", "turbulence scale length L_w, MIL-F-8785C form (0: the "
             "specification's, 533.4 m Dryden, 762 m von Kármán)", "m", 0, 1e5, default=0.0),
        Spec("turbulence_seed", "int", "seed of the turbulence (the same seed, the same gusts)",
             "-", 0, 2**31 - 1, default=0),
    ]
}  # fmt: skip
"""The simulator node's own parameters (the wing's are :data:`~.model.params.SPECS`)."""
TURBULENCE_KEYS = ("turbulence", "turbulence_preset", "sigma_w_m_s", "scale_length_m",
                   "turbulence_seed")  # fmt: skip
NODE_DYNAMIC = ("rate_factor", "clock_period_s", "amplitude_limit_xi", "amplitude_limit_alpha",
                "max_event_lead_s", "max_events_per_s", *TURBULENCE_KEYS)  # fmt: skip


def turbulence_of(values: dict) -> Turbulence:
    """The :class:`Turbulence` of the simulator's parameters (defaults for those not given)."""
    p = {k: values.get(k, NODE_SPECS[k].default) for k in TURBULENCE_KEYS}
    kind = p["turbulence"]
    if kind == "none":
        return Turbulence(seed=int(p["turbulence_seed"]))
    sigma = float(p["sigma_w_m_s"]) or Turbulence.preset(p["turbulence_preset"], kind).sigma_w_m_s
    L = float(p["scale_length_m"]) or SCALE_LENGTH_M[kind]
    return Turbulence(kind, sigma, L, int(p["turbulence_seed"]))


_I = {name: OUTPUTS.index(name) for name in OUTPUTS}
TELEMETRY_OUTPUTS = tuple(
    _I[n] for n in ("h", "alpha", "h_dot", "alpha_rate", "xi", "xi_dot", "N", "lift", "moment")
)
"""The outputs one telemetry sample carries, in the argument order of :meth:`TelemetryCDR.pack`."""


@dataclass
class Limits:
    """Where integration stops: |ξ| = |h|/b and |α| (rad)."""

    xi: float = 2.0
    alpha: float = 0.5


@dataclass
class Counts:
    accepted: int = 0
    refused: int = 0
    resets: int = 0


class SimulationCore:
    """One wing integrated sample by sample, with events applied exactly at their start.

    Parameters
    ----------
    wing : Wing
        The configuration (:func:`~aeroelastic_ros.model.params.make_wing`).
    dt_ns : int
        Sample step, ns.
    t0_ns : int
        Sim time of sample 0, ns.
    limits : Limits
        The amplitude limit.
    max_lead_s : float
        Events starting further ahead are refused.

    Examples
    --------
    >>> from aeroelastic_ros.model.config import load_wing
    >>> core = SimulationCore(load_wing("config/goland.yaml"), dt_ns=1_000_000)
    >>> ns, y = core.advance()
    >>> ns
    1000000
    """

    def __init__(self, wing: Wing, dt_ns: int, t0_ns: int = 0, limits: Limits | None = None,
                 max_lead_s: float = 3600.0, turbulence: Turbulence | None = None):  # fmt: skip
        self.wing = wing
        self.dt_ns, self.t0_ns = int(dt_ns), int(t0_ns)
        self.limits = limits or Limits()
        self.stepper = Stepper(build(wing), self.h(wing))
        self.scheduler = EventScheduler(self.stepper, max_lead_s)
        self.k = 0  # index of the last sample integrated and returned
        self.generation = 0  # changes of U (the τ ↔ t mapping)
        self._anchor = (self.t(), 0.0)  # (t_a, τ_a) of the current speed
        self.stopped: str | None = None
        self.counts = Counts()
        self.recomputed: list[tuple[str, float, float]] = []  # (id, t_start, τ_start) to report
        self.cdr = TelemetryCDR()
        self.turbulence, self.gust, self.w_g = Turbulence(), None, 0.0
        self.w_block = np.zeros(0)  # w_g at the samples advance_many returned last
        if turbulence is not None:
            self.set_turbulence(turbulence)

    # ---- time ---------------------------------------------------------------------------
    def h(self, wing: Wing) -> float:
        """τ-step of the physical step dt: h = U dt / b."""
        return wing.U * (self.dt_ns / 1e9) / wing.b

    def stamp_ns(self, k: int | None = None) -> int:
        return self.t0_ns + (self.k if k is None else k) * self.dt_ns

    def t(self, k: int | None = None) -> float:
        """Sim time of sample k (default the current one), s."""
        return self.stamp_ns(k) / 1e9

    @property
    def tau_per_s(self) -> float:
        return self.wing.U / self.wing.b

    def tau_of(self, t: float) -> float:
        """τ at sim time t under the current speed: τ_a + (t − t_a) U/b."""
        t_a, tau_a = self._anchor
        return tau_a + (t - t_a) * self.tau_per_s

    # ---- turbulence ---------------------------------------------------------------------
    def set_turbulence(self, turb: Turbulence) -> None:
        """Turbulence from the current sample on: a change of intensity keeps the field (the
        generator's state); a change of kind, scale length or seed starts a new field at this
        sample (in its stationary state); 'none' is still air."""
        old, self.turbulence = self.turbulence, turb
        if turb.kind == "none":
            self.gust, self.w_g = None, 0.0
            return
        same = (old.kind, old.scale_length_m, old.seed) == (turb.kind, turb.scale_length_m,
                                                            turb.seed)  # fmt: skip
        if self.gust is not None and same:
            self.gust.set_sigma(turb.sigma_w_m_s)
            return
        self.gust = turb.generator(self.dt_ns / 1e9, self.wing.U_inf, start=self.k)
        self.w_g = self.gust.next()  # w_g at the current sample

    @property
    def gust_on(self) -> bool:
        """Whether the samples carry a gust velocity (turbulence not 'none')."""
        return self.gust is not None

    # ---- samples ------------------------------------------------------------------------
    def outputs(self) -> np.ndarray:
        if self.gust is None:
            return self.stepper.outputs()
        st = self.stepper
        return st.model.outputs(st.x, st.input() + np.array([0.0, self.w_g / self.wing.U]))

    def advance(self) -> tuple[int, np.ndarray] | None:
        """Integrate sample k + 1; its (stamp ns, outputs), or None once stopped (the reason is
        in :attr:`stopped`)."""
        if self.stopped:
            return None
        k1 = self.k + 1
        t_next = self.t(k1)
        sch, g = self.scheduler, self.generation
        if len(sch):
            self._applied(sch.apply_due(t_next, True, self.tau_of, g))
        if self.gust is None:
            x = self.stepper.advance()
        else:  # w_G = w_g/U linear over the step, from w_g(t_k) to w_g(t_{k+1})
            w1, U = self.gust.next(), self.wing.U
            x = self.stepper.advance(extra=self.stepper.gust_forcing(self.w_g / U, w1 / U))
            self.w_g = w1
        if len(sch):
            self._applied(sch.apply_due(t_next, False, self.tau_of, g))
        y = self.outputs()
        if not math.isfinite(float(y @ y + x @ x)):  # NaN, inf (or beyond 1e154)
            self.stopped = f"non-finite state at t = {t_next:.6f} s (sample not published)"
            return None
        xi, al = abs(y[_I["xi"]]), abs(y[_I["alpha"]])
        if xi >= self.limits.xi or al >= self.limits.alpha:
            self.stopped = (
                f"amplitude limit at t = {t_next:.6f} s: |xi| = {xi:.4g} (limit "
                f"{self.limits.xi:g}), |alpha| = {al:.4g} rad (limit {self.limits.alpha:g}); "
                "that sample is not published; call /simulator/reset"
            )
            return None
        self.k = k1
        return self.stamp_ns(k1), y

    def advance_many(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Up to ``n`` samples at once: (stamps ns (m,), outputs (m, n_out)), bit for bit what
        ``m`` calls of :meth:`advance` return (:meth:`Stepper.run`), for an offline flight.

        It stops before the first sample at which a pending event starts (``m`` may then be 0:
        take that sample with :meth:`advance`). A block that reaches the amplitude limit or a
        non-finite state is done again by :meth:`advance`, sample by sample, which stops where
        the live simulator would.
        """
        k = self.k
        self.w_block = np.zeros(0)
        if self.stopped or n <= 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, len(OUTPUTS)))
        stamps = self.t0_ns + np.arange(k + 1, k + n + 1, dtype=np.int64) * self.dt_ns
        t_event = self.scheduler.next_start()
        if t_event is not None:  # advance() applies an event at the first t(k) >= t_start
            n = int(np.count_nonzero(stamps / 1e9 < t_event))
            stamps = stamps[:n]
        if n == 0:
            return stamps, np.zeros((0, len(OUTPUTS)))
        saved = self.stepper.save()
        if self.gust is None:
            X, Y = self.stepper.run(n)
        else:  # advance()'s gust forcing, step by step (element by element: the same numbers)
            g_saved, w_saved, U = self.gust.save(), self.w_g, self.wing.U
            W = np.empty(n + 1)
            W[0], W[1:] = self.w_g, self.gust.samples(n)
            u = W / U
            ux = np.zeros((n, 2))
            ux[:, 1] = u[1:]
            X, Y = self.stepper.run(n, self.stepper.gust_forcing(u[:-1], u[1:]), ux)
            self.w_g, self.w_block = float(W[-1]), W[1:]
        big = 1e150  # below this, y·y + x·x is finite for every sample (advance()'s test)
        ok = (np.abs(X) < big).all() and (np.abs(Y) < big).all()
        ok = ok and bool((np.abs(Y[:, _I["xi"]]) < self.limits.xi).all())
        ok = ok and bool((np.abs(Y[:, _I["alpha"]]) < self.limits.alpha).all())
        if ok:
            self.k = k + n
            return stamps, Y
        self.stepper.restore(saved)
        Y = np.zeros((0, len(OUTPUTS)))
        if self.gust is not None:
            self.gust.restore(g_saved)
            self.w_g, ws = w_saved, []
            done = []
            for _ in range(n):
                s = self.advance()
                if s is None:  # stops: None
                    break
                done.append(s)
                ws.append(self.w_g)
            self.w_block = np.array(ws)
        else:
            done = [s for s in (self.advance() for _ in range(n)) if s is not None]  # stops: None
        return stamps[: len(done)], np.array([y for _, y in done]) if done else Y

    def _applied(self, recomputed) -> None:
        self.recomputed += recomputed

    @property
    def applied(self) -> int:
        return self.scheduler.applied

    @property
    def pending(self) -> int:
        return len(self.scheduler)

    def telemetry(self, stamp_ns: int, y: np.ndarray) -> tuple[bytes, bytes, bytes, bytes]:
        """The four telemetry messages of a sample as CDR bytes."""
        v = y.tolist()
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        return self.cdr.pack(sec, nsec, *(v[i] for i in TELEMETRY_OUTPUTS))

    def gust_message(self, stamp_ns: int) -> bytes:
        """``wing/gust`` of the current sample: w_g (m/s, up) as CDR bytes."""
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        return self.cdr.pack_gust(sec, nsec, self.w_g)

    # ---- events, changes, reset ---------------------------------------------------------
    def submit(self, ev) -> Admission:
        """Admit one parsed event (:class:`~aeroelastic_ros.contracts.Event`) at sim time now."""
        if self.stopped:
            verdict = Admission(False, "simulator stopped (amplitude limit); reset first")
        else:
            verdict = self.scheduler.admit(ev, self.t(), self.tau_of, self.generation)
        if verdict.accepted:
            self.counts.accepted += 1
        else:
            self.counts.refused += 1
        return verdict

    def prepare_wing(self, **changes):
        """(wing, model, discretisation) of a change (the matrix exponential is formed here, so
        that a real-time caller does it outside its lock); ValueError if a value is bad."""
        wing = self.wing.replace(**changes)
        model = build(wing, self.stepper.model.tau_w)
        return wing, model, Stepper.prepare(model, self.h(wing))

    def set_wing(self, wing: Wing, model=None, disc=None) -> None:
        """Switch to ``wing`` at the next sample (displacements and physical rates continuous)."""
        if model is None or model.tau_w != self.stepper.model.tau_w:  # a gust came meanwhile
            model, disc = build(wing, self.stepper.model.tau_w), None
        self.stepper.set_model(model, self.h(wing), disc)
        self._anchor = (self.t(), self.stepper.tau)
        self.wing = wing
        if self.gust is not None:  # the same frozen field, flown at the new speed
            self.gust.set_speed(wing.U_inf)
        self.generation += 1

    def reset(self) -> tuple[list[str], str | None]:
        """State back to rest, pending events dropped, a stop cleared; (dropped ids, the stop)."""
        self.stepper.reset()
        dropped = self.scheduler.clear()
        was, self.stopped = self.stopped, None
        self.counts.resets += 1
        return dropped, was

    def diagnostic_values(self) -> dict:
        """The counters of the simulator's ``/diagnostics`` status (strings and ints)."""
        c, w = self.counts, self.wing
        return {
            "sim_time_s": f"{self.t():.9f}",
            "samples": self.k + 1,
            "events_accepted": c.accepted,
            "events_applied": self.applied,
            "events_refused": c.refused,
            "events_pending": self.pending,
            "resets": c.resets,
            "dt_s": f"{self.dt_ns / 1e9:g}",
            "V": f"{w.V:.9g}",
            "U_m_s": f"{w.U:.9g}",
        }

    def config(self, flutter=None) -> str:
        """The ``wing/config`` document of the current configuration at sim time now."""
        return config_document(self.wing, self.t(), flutter, self.dt_ns / 1e9)
