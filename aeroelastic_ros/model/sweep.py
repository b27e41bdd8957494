"""Flutter speed from the response: the flight-flutter-test instrument over a speed sweep.

Per speed step, feed :meth:`SweepPredictor.add` the free decay after a pulse (sim time t in s,
ξ and optionally α samples) and the speed. Each channel is fitted by the matrix pencil
(:func:`~aeroelastic_ros.model.identification.matrix_pencil`, two modes, bootstrap standard
errors); the two modes are ordered by frequency and each is the inverse-variance mean of the
channels that see it (ξ sees the bending mode well, α the torsion mode). Decay rates β = ζ ω_n and
damped frequencies ω are physical (1/s, rad/s), so they are comparable across speeds.

After ``min_speeds`` (3) speeds, :meth:`SweepPredictor.predict` returns

* ``zw``: the Zimmerman-Weissenburger margin F(q) of both modes, fitted as a quadratic in
  dynamic pressure and extrapolated to F = 0 (:func:`flutter_margin.zw_prediction`);
* ``damping``: the flutter mode's ζ(q) extrapolated to ζ = 0
  (:func:`flutter_margin.damping_extrapolation`). The flutter mode is the one whose damping is
  heading to zero: the lower damping extrapolated one step ahead from its last three speeds;
* ``margin``: F at the latest speed ((rad/s)⁴; ``margin_rel`` = F / F at the first speed).

Each prediction carries a 95 % interval: the envelope of the fit's residual bootstrap (in
flutter_margin) and of ``n_draws`` re-predictions with every identified ζ, ω perturbed by its
bootstrap standard error (the identification uncertainty, which the residuals of 3-5 points do
not show). A draw that finds no zero within ``V_max_factor`` x the highest speed counts as
"flutter beyond", so the upper bound may be inf. Speeds are in any unit (V or U∞ in m/s); the
predictions come back in the same unit.

ZW is the instrument that meets the accuracy target (exact F is close to a quadratic in q for
this model); ζ(q) bends down sharply just before flutter (the hump mode), so its extrapolation
from speeds up to 0.9 V_F lands 4-20 % high (docs/flutter_from_response.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .flutter_margin import Prediction, damping_extrapolation, zw_margin, zw_prediction
from .identification import matrix_pencil

FREQ_MATCH = 0.1  # channel estimates of one mode must agree in frequency within this fraction


@dataclass(frozen=True)
class ModeEstimate:
    """One mode at one speed, combined over the channels that identified it."""

    zeta: float  # damping ratio −Re s/|s|
    zeta_se: float
    omega: float  # damped frequency Im s, rad/s
    omega_se: float
    omega_n: float  # |s|, rad/s
    channels: tuple[str, ...]  # the channels whose estimates were combined

    @property
    def beta(self) -> float:
        """Decay rate −Re s = ζ ω_n, 1/s (positive: decaying)."""
        return self.zeta * self.omega_n


@dataclass(frozen=True)
class SpeedPoint:
    """The identified pair of modes at one speed, lower frequency first."""

    V: float
    modes: tuple[ModeEstimate, ModeEstimate]
    n_samples: int
    duration_s: float


@dataclass(frozen=True)
class SweepPrediction:
    """What the sweep says so far (predictions in the unit of the speeds fed)."""

    zw: Prediction
    damping: Prediction
    margin: float  # ZW flutter margin F at the latest speed, (rad/s)⁴
    margin_rel: float  # F / F at the lowest speed
    flutter_mode: int  # 0: lower-frequency mode, 1: higher
    n_points: int

    @property
    def best(self) -> Prediction:
        """The ZW prediction if it found a zero, else the damping extrapolation."""
        return self.zw if self.zw.ok else self.damping


def _finite_array(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    if not np.isfinite(a).all():
        raise ValueError(f"SweepPredictor.add: {name} must be finite")
    return a


def _combine(cands: list) -> ModeEstimate:
    """One mode from its channel estimates, (name, Mode, amplitude / residual rms) triples: those
    agreeing in frequency with the most certain one, weighted by 1/SE² (bootstrap), or by the
    mode's squared amplitude-to-residual ratio where a channel has no SE (n_boot = 0)."""
    ref = min(cands, key=lambda c: (_se(c[1].zeta_se), -c[2]))[1]
    tol = FREQ_MATCH * ref.omega_rad_s
    keep = [c for c in cands if abs(c[1].omega_rad_s - ref.omega_rad_s) <= tol]
    se = np.array([_se(m.zeta_se) for _, m, _ in keep])
    if np.isfinite(se).all() and np.all(se > 0):
        w = 1.0 / se**2
    else:
        w = np.array([rel for _, _, rel in keep]) ** 2
    w = w / w.sum()

    def mean(attr):
        return float(sum(wi * getattr(m, attr) for wi, (_, m, _) in zip(w, keep, strict=True)))

    def comb_se(attr):
        s = np.array([getattr(m, attr) for _, m, _ in keep])
        return float(math.sqrt(np.sum(w**2 * s**2))) if np.isfinite(s).all() else math.nan

    return ModeEstimate(
        zeta=mean("zeta"),
        zeta_se=comb_se("zeta_se"),
        omega=mean("omega_rad_s"),
        omega_se=comb_se("omega_se"),
        omega_n=mean("omega_n_rad_s"),
        channels=tuple(name for name, _, _ in keep),
    )


def _se(x: float) -> float:
    return x if math.isfinite(x) else math.inf


class SweepPredictor:
    """Collects one identified speed point per speed step and predicts the flutter speed."""

    def __init__(
        self,
        *,
        n_boot: int = 200,
        n_draws: int = 400,
        min_speeds: int = 3,
        V_max_factor: float = 3.0,
        max_samples: int = 240,
        max_missing: float = 0.01,
        seed: int = 0,
    ):
        if not (isinstance(n_boot, int) and 0 <= n_boot <= 10_000):
            raise ValueError(f"SweepPredictor: n_boot = {n_boot!r} is invalid: allowed [0, 10000]")
        if not (isinstance(n_draws, int) and 0 <= n_draws <= 100_000):
            raise ValueError(f"SweepPredictor: n_draws = {n_draws!r} is invalid: allowed [0, 1e5]")
        if not (isinstance(min_speeds, int) and 3 <= min_speeds <= 100):
            raise ValueError(
                f"SweepPredictor: min_speeds = {min_speeds!r} is invalid: allowed [3, 100]"
            )
        if not (math.isfinite(V_max_factor) and V_max_factor > 1.0):
            raise ValueError(
                f"SweepPredictor: V_max_factor = {V_max_factor!r} is invalid: allowed > 1"
            )
        self.n_boot, self.n_draws, self.min_speeds = n_boot, n_draws, min_speeds
        self.V_max_factor, self.max_samples, self.seed = float(V_max_factor), max_samples, seed
        self.max_missing = float(max_missing)  # fraction of lost samples a decay may have
        self.points: list[SpeedPoint] = []

    def reset(self) -> None:
        self.points = []

    # ---------------------------------------------------------------- input
    def identify(self, V: float, t, xi, alpha=None) -> SpeedPoint:
        """The speed point of one free decay, without storing it (ValueError if unusable)."""
        if isinstance(V, bool) or not isinstance(V, int | float | np.floating | np.integer):
            raise ValueError(f"SweepPredictor.add: speed {V!r} is not a number")
        V = float(V)
        if not (math.isfinite(V) and V > 0):
            raise ValueError(f"SweepPredictor.add: speed {V!r} is invalid: allowed (0, inf)")
        t = _finite_array("t", t)
        chans = {"xi": _finite_array("xi", xi)}
        if alpha is not None:
            chans["alpha"] = _finite_array("alpha", alpha)
        for name, x in chans.items():
            if x.shape != t.shape:
                raise ValueError(f"SweepPredictor.add: t has {t.size} samples but {name} {x.size}")
        if t.size < 64:
            raise ValueError(f"SweepPredictor.add: need at least 64 samples, got {t.size}")
        d = np.diff(t)
        if not np.all(d > 0):
            raise ValueError("SweepPredictor.add: t must be strictly increasing")
        step = float(np.median(d))
        missing = float(np.sum(np.round(d / step) - 1.0)) / (t.size + 1.0)
        if missing > self.max_missing:
            raise ValueError(
                f"SweepPredictor.add: {100 * missing:.1f} % of the samples missing "
                f"(allowed {100 * self.max_missing:g} %): repeat the test point"
            )
        found: list[list] = [[], []]
        notes = []
        for k, (name, x) in enumerate(chans.items()):
            try:
                r = matrix_pencil(
                    t,
                    x,
                    n_modes=2,
                    n_boot=self.n_boot,
                    max_samples=self.max_samples,
                    seed=self.seed + k,
                )
            except ValueError as e:
                notes.append(f"{name}: {e}")
                continue
            modes = sorted(r.modes, key=lambda m: m.omega_rad_s)
            if len(modes) < 2:
                notes.append(f"{name}: {len(modes)} oscillatory mode(s)")
                continue
            rel = [m.amplitude / max(r.residual_rms, 1e-300) for m in modes]
            for i in range(2):
                found[i].append((name, modes[i], rel[i]))
        if not found[0]:
            why = "; ".join(notes) or "no channel"
            raise ValueError(f"SweepPredictor.add: two modes not identified at V = {V:g} ({why})")
        modes = (_combine(found[0]), _combine(found[1]))
        return SpeedPoint(V=V, modes=modes, n_samples=int(t.size), duration_s=float(t[-1] - t[0]))

    def add(self, V: float, t, xi, alpha=None) -> SpeedPoint:
        """Identify the free decay at speed V and keep it (a repeated speed replaces the old)."""
        p = self.identify(V, t, xi, alpha)
        self.add_point(p)
        return p

    def add_point(self, p: SpeedPoint) -> None:
        self.points = [q for q in self.points if not math.isclose(q.V, p.V, rel_tol=1e-9)]
        self.points.append(p)
        self.points.sort(key=lambda q: q.V)

    # ---------------------------------------------------------------- arrays
    def table(self) -> dict[str, np.ndarray]:
        """Per-speed arrays: V and, per mode i = 1, 2, zeta_i, zeta_se_i, omega_i, omega_se_i,
        omega_n_i, beta_i."""
        out = {"V": np.array([p.V for p in self.points])}
        for i in range(2):
            ms = [p.modes[i] for p in self.points]
            out[f"zeta_{i + 1}"] = np.array([m.zeta for m in ms])
            out[f"zeta_se_{i + 1}"] = np.array([m.zeta_se for m in ms])
            out[f"omega_{i + 1}"] = np.array([m.omega for m in ms])
            out[f"omega_se_{i + 1}"] = np.array([m.omega_se for m in ms])
            out[f"omega_n_{i + 1}"] = np.array([m.omega_n for m in ms])
            out[f"beta_{i + 1}"] = np.array([m.beta for m in ms])
        return out

    def flutter_mode(self) -> int | None:
        """Index of the mode heading to zero damping (None before two speeds)."""
        if len(self.points) < 2:
            return None
        tab = self.table()
        V = tab["V"][-3:]
        nxt = V[-1] + (V[-1] - V[-2])
        ahead = []
        for i in (1, 2):
            z = tab[f"zeta_{i}"][-3:]
            c = np.polyfit(V, z, 1)
            ahead.append(float(np.polyval(c, nxt)))
        return int(np.argmin(ahead))

    def margins(self) -> np.ndarray:
        """The ZW flutter margin F ((rad/s)⁴) at every speed, lowest speed first."""
        tab = self.table()
        return zw_margin(*(tab[k] for k in ("beta_1", "omega_1", "beta_2", "omega_2")))

    # ---------------------------------------------------------------- prediction
    def predict(self) -> SweepPrediction | None:
        """Both predictions with 95 % intervals, or None before ``min_speeds`` speeds."""
        if len(self.points) < self.min_speeds:
            return None
        tab = self.table()
        V = tab["V"]
        fm = self.flutter_mode()
        args = dict(V_max_factor=self.V_max_factor, seed=self.seed)
        b = [tab[f"beta_{i}"] for i in (1, 2)]
        w = [tab[f"omega_{i}"] for i in (1, 2)]
        zw = zw_prediction(V, b[0], w[0], b[1], w[1], **args)
        dmp = damping_extrapolation(V, tab[f"zeta_{fm + 1}"], **args)
        zw_d, dmp_d = self._draws(tab, fm)
        zw = self._widen(zw, zw_d)
        dmp = self._widen(dmp, dmp_d)
        F = self.margins()
        return SweepPrediction(
            zw=zw,
            damping=dmp,
            margin=float(F[-1]),
            margin_rel=float(F[-1] / F[0]) if F[0] != 0 else math.nan,
            flutter_mode=fm,
            n_points=int(V.size),
        )

    def _draws(self, tab, fm: int) -> tuple[np.ndarray, np.ndarray]:
        """Predictions with each identified ζ, ω perturbed by its standard error."""
        if self.n_draws == 0:
            return np.empty(0), np.empty(0)
        rng = np.random.default_rng(self.seed + 1000)
        V = tab["V"]
        n = V.size

        def draw(mean, se):
            se = np.where(np.isfinite(se), se, 0.0)
            return mean + se * rng.standard_normal(n)

        inf = math.inf
        zw_out, d_out = np.full(self.n_draws, inf), np.full(self.n_draws, inf)
        for k in range(self.n_draws):
            z = [draw(tab[f"zeta_{i}"], tab[f"zeta_se_{i}"]) for i in (1, 2)]
            w = [draw(tab[f"omega_{i}"], tab[f"omega_se_{i}"]) for i in (1, 2)]
            b = [z[i] * w[i] / np.sqrt(np.maximum(1.0 - z[i] ** 2, 1e-12)) for i in range(2)]
            try:
                p = zw_prediction(
                    V, b[0], w[0], b[1], w[1], V_max_factor=self.V_max_factor, n_boot=0
                )
                if p.ok:
                    zw_out[k] = p.V_F
                p = damping_extrapolation(V, z[fm], V_max_factor=self.V_max_factor, n_boot=0)
                if p.ok:
                    d_out[k] = p.V_F
            except (ValueError, np.linalg.LinAlgError):
                zw_out[k] = d_out[k] = math.nan
        return zw_out, d_out

    @staticmethod
    def _widen(p: Prediction, draws: np.ndarray) -> Prediction:
        """The envelope of the fit's interval and the draws' 95 % percentile interval."""
        los = [x for x in (p.lower, p.V_F) if not math.isnan(x)]
        his = [x for x in (p.upper, p.V_F) if not math.isnan(x)]
        d = draws[~np.isnan(draws)]
        if d.size >= 10:  # inf draws (no zero found) push the upper bound to inf
            dlo, dhi = np.quantile(d, [0.025, 0.975], method="inverted_cdf")
            los.append(float(dlo))
            his.append(float(dhi))
        lo = min(los) if los else math.nan
        hi = max(his) if his else math.nan
        return Prediction(p.V_F, lo, hi, p.method, p.n_points)


class DecayWindow:
    """The samples of one free decay, gathered from a stream: ξ and α matched by stamp (ns).

    Samples before ``t_from`` (the end of the pulse) are ignored; the window is complete once a
    sample at or after ``t_from + duration_s`` arrived. Memory is bounded by ``max_samples``.
    """

    def __init__(self, speed: float, t_from: float, duration_s: float, max_samples: int = 20000):
        if not (math.isfinite(t_from) and math.isfinite(duration_s) and duration_s > 0):
            raise ValueError("DecayWindow: t_from and duration_s must be finite, duration_s > 0")
        self.speed, self.t_from, self.duration_s = float(speed), float(t_from), float(duration_s)
        self.max_samples = int(max_samples)
        self._xi: dict[int, float] = {}
        self._alpha: dict[int, float] = {}
        self.t_last = -math.inf

    @property
    def t_end(self) -> float:
        return self.t_from + self.duration_s

    @property
    def complete(self) -> bool:
        return self.t_last >= self.t_end

    def _put(self, store: dict, t_ns: int, value: float) -> None:
        t = t_ns * 1e-9
        if t < self.t_from or t > self.t_end or not math.isfinite(value):
            self.t_last = max(self.t_last, t)
            return
        if len(store) < self.max_samples:
            store[int(t_ns)] = float(value)
        self.t_last = max(self.t_last, t)

    def add_xi(self, t_ns: int, xi: float) -> None:
        self._put(self._xi, t_ns, xi)

    def add_alpha(self, t_ns: int, alpha: float) -> None:
        self._put(self._alpha, t_ns, alpha)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(t s, ξ, α or None): α only when it was received for (nearly) every ξ stamp."""
        keys = sorted(self._xi)
        t = np.array(keys, dtype=float) * 1e-9
        xi = np.array([self._xi[k] for k in keys])
        both = [k for k in keys if k in self._alpha]
        if keys and len(both) >= 0.95 * len(keys):
            t = np.array(both, dtype=float) * 1e-9
            return (
                t,
                np.array([self._xi[k] for k in both]),
                np.array([self._alpha[k] for k in both]),
            )
        return t, xi, None


PULSE_LENGTH = {"blast": 1.0, "sonic_boom": 2.0, "gust_1cos": 1.0}  # in τ_p (Eq. 30: r)
SPEED_KEYS = ("speed", "speed_m_s")


@dataclass(frozen=True)
class SweepConfig:
    """What the sweep needs of one ``/wing/config`` document."""

    speed: float  # U∞ (m/s) for a dimensional wing, V for a section: predictions come back so
    unit: str  # "m/s" or "V"
    tau_per_s: float  # U/b, 1/s: converts pulse lengths τ_p to seconds
    key: str  # every parameter but the speed: when it changes, a new sweep starts


def sweep_config(doc) -> SweepConfig | None:
    """The sweep's view of a config document, or None if it lacks the derived values."""
    import json

    if not isinstance(doc, dict):
        return None
    params, derived = doc.get("params"), doc.get("derived")
    if not isinstance(params, dict) or not isinstance(derived, dict):
        return None

    def num(name):
        v = derived.get(name)
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        return float(v) if ok else None

    dim = "speed_m_s" in params
    speed = num("U_inf_m_s") if dim else num("V")
    U, b = num("U_m_s"), num("b_m")
    if speed is None or U is None or b is None:
        return None
    rest = {k: v for k, v in params.items() if k not in SPEED_KEYS}
    return SweepConfig(speed, "m/s" if dim else "V", U / b, json.dumps(rest, sort_keys=True))


def _remember(store: dict, key, value, limit: int) -> None:
    """store[key] = value, forgetting the oldest entry beyond ``limit``."""
    store.pop(key, None)
    if len(store) >= limit:
        store.pop(next(iter(store)))
    store[key] = value


class SweepTracker:
    """Stream bookkeeping of the sweep (ROS-free; the monitor node feeds it).

    Pulses are learnt from the events (kind, τ_p by id) and their acceptance (t_start), which may
    arrive in either order (two topics); the free
    decay starts when the pulse ends and lasts ``decay_s``; a configuration change closes the open
    window (kept if it already holds ``min_decay_s``). Methods return a finished
    :class:`DecayWindow` when there is one to identify.
    """

    def __init__(self, decay_s: float = 1.5, min_decay_s: float = 0.5, max_events: int = 256):
        if not (0 < min_decay_s <= decay_s < math.inf):
            raise ValueError("SweepTracker: need 0 < min_decay_s <= decay_s < inf")
        self.decay_s, self.min_decay_s, self.max_events = decay_s, min_decay_s, max_events
        self.config: SweepConfig | None = None
        self.window: DecayWindow | None = None
        self.pulses: dict[str, tuple[str, float]] = {}  # id -> (kind, τ_p)
        self.accepted: dict[str, float] = {}  # id -> t_start, acceptances ahead of their event
        self.counts = {"windows": 0, "short_windows": 0, "pulses_unknown": 0, "new_sweeps": 0}

    def _close(self) -> DecayWindow | None:
        w, self.window = self.window, None
        if w is None:
            return None
        t, _, _ = w.arrays()
        if t.size >= 64 and t[-1] - t[0] >= self.min_decay_s:
            self.counts["windows"] += 1
            return w
        self.counts["short_windows"] += 1
        return None

    def on_config(self, doc) -> tuple[DecayWindow | None, bool]:
        """(the window this change closed, whether a new sweep starts: forget the old points)."""
        done = self._close()
        cfg = sweep_config(doc)
        new = cfg is None or self.config is None or cfg.key != self.config.key
        if new:
            self.counts["new_sweeps"] += 1
        self.config = cfg
        return done, new

    def on_event(self, kind: str, event_id: str, tau_p: float | None) -> DecayWindow | None:
        """A pulse seen on /wing/events (its acceptance may have come first: then it opens its
        window now)."""
        if kind not in PULSE_LENGTH or tau_p is None:
            return None
        _remember(self.pulses, event_id, (kind, float(tau_p)), self.max_events)
        early = self.accepted.pop(event_id, None)
        return self._open(event_id, early) if early is not None else None

    def on_feedback(self, event_id, accepted, t_start) -> DecayWindow | None:
        """An accepted pulse opens a window at its end (closing the one open before)."""
        if not accepted or not isinstance(event_id, str) or not isinstance(t_start, int | float):
            return None
        if event_id not in self.pulses:  # not (yet) seen: the event may still be on its way
            self.counts["pulses_unknown"] += 1
            _remember(self.accepted, event_id, float(t_start), self.max_events)
            return None
        return self._open(event_id, float(t_start))

    def _open(self, event_id: str, t_start: float) -> DecayWindow | None:
        if self.config is None:
            return None
        kind, tau_p = self.pulses[event_id]
        done = self._close()
        end = t_start + PULSE_LENGTH[kind] * tau_p / self.config.tau_per_s
        self.window = DecayWindow(self.config.speed, end, self.decay_s)
        return done

    @property
    def collecting(self) -> bool:
        return self.window is not None

    def on_xi(self, t_ns: int, xi: float) -> DecayWindow | None:
        if self.window is None:
            return None
        self.window.add_xi(t_ns, xi)
        return self._close() if self.window.complete else None

    def on_alpha(self, t_ns: int, alpha: float) -> None:
        if self.window is not None:
            self.window.add_alpha(t_ns, alpha)


def sweep_step(points, speed: float, t, xi, alpha, n_boot: int, seed: int = 0):
    """One step of a sweep as a pure function (for a worker process): identify the decay, add it
    to a copy of ``points`` and predict. Returns (the new point, all points, prediction or None);
    ValueError if the decay is unusable."""
    sp = SweepPredictor(n_boot=n_boot, seed=seed)
    sp.points = list(points)
    p = sp.identify(speed, t, xi, alpha)
    sp.add_point(p)
    return p, sp.points, sp.predict()


def worker_init() -> None:
    """Worker-process initializer: Ctrl-C is the parent's to handle."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def blast_decay(
    wing, *, duration_s: float = 1.5, dt: float = 1e-3, amplitude: float = 0.02, tau_p: float = 5.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t s, ξ, α) of the free decay after a triangular blast (Eq. 30, r = 1) at the wing's speed,
    sampled every ``dt`` s from the end of the pulse: a simulated flight-test point."""
    from .loads import Blast
    from .statespace import build
    from .stepping import simulate

    per_s = wing.U / wing.b  # τ per second
    hist = simulate(
        build(wing), Blast(amplitude=amplitude, tau_p=tau_p), tau_p + duration_s * per_s, dt * per_s
    )
    k0 = int(np.searchsorted(hist.tau, tau_p * (1 + 1e-12)))
    return hist.t[k0:], hist["xi"][k0:], hist["alpha"][k0:]


def with_noise(x, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """x plus white noise of rms = rms(x) / 10^(snr_db/20) (the project's SNR convention)."""
    x = np.asarray(x, dtype=float)
    return x + rng.normal(0.0, math.sqrt(float(np.mean(x * x))) / 10 ** (snr_db / 20), x.size)


def main(argv=None) -> int:
    """``python -m aeroelastic_ros.model.sweep CONFIG [--fractions ..] [--snr DB] [--seed N]``:
    the sweep on simulated blast responses, per-speed table and both predictions."""
    import argparse

    from .config import load_wing
    from .flutter import flutter, statespace_branches

    p = argparse.ArgumentParser(prog="sweep", description=main.__doc__.split(":")[0])
    p.add_argument("config")
    p.add_argument("--fractions", default="0.5,0.6,0.7,0.8,0.9")
    p.add_argument("--snr", type=float, default=None, help="measurement noise, dB (default none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=1.5, help="free decay per speed, s")
    a = p.parse_args(argv)
    wing = load_wing(a.config)
    res = flutter(wing)
    fr = [float(x) for x in a.fractions.split(",")]
    dim = wing.form == "dimensional"
    unit = "m/s" if dim else "(V)"
    scale = wing.speed_for(1.0) if dim else 1.0
    rng = np.random.default_rng(a.seed)
    sp = SweepPredictor(seed=a.seed)
    Vs = np.array(fr) * res.V_F
    br = statespace_branches(wing, np.linspace(0.2 * res.V_F, Vs[-1], 400))
    print(f"{a.config}: V_F = {res.V_F:.5g}, flutter speed {res.V_F * scale:.5g} {unit}")
    print("  speed   zeta_1 (eig)        omega_1   zeta_2 (eig)        omega_2  [rad/s]")
    for V in Vs:
        t, xi, al = blast_decay(wing.at_speed(V), duration_s=a.duration)
        if a.snr is not None:
            xi, al = with_noise(xi, a.snr, rng), with_noise(al, a.snr, rng)
        pt = sp.add(V * scale, t, xi, al)
        j = int(np.argmin(np.abs(br.V - V)))
        eig = sorted(br.p[:, j], key=lambda q: abs(q.imag))
        cells = []
        for m, q in zip(pt.modes, eig, strict=True):
            cells.append(f"{m.zeta:+.4f}±{m.zeta_se:.4f} ({-q.real / abs(q):+.4f}) {m.omega:8.3f}")
        print(f"  {V * scale:7.4g}  " + "   ".join(cells))
    pr = sp.predict()
    if pr is None:
        print("fewer than 3 speeds: no prediction")
        return 0
    for q in (pr.zw, pr.damping):
        print(
            f"  {q.method:8s}: {q.V_F:.5g} [{q.lower:.5g}, {q.upper:.5g}] {unit} "
            f"= {q.V_F / (res.V_F * scale):.4f} x the eigenvalue flutter speed"
        )
    print(f"  flutter margin F = {pr.margin:.4g} (rad/s)^4, {pr.margin_rel:.3f} of the first")
    return 0


__all__ = [
    "PULSE_LENGTH",
    "DecayWindow",
    "SweepConfig",
    "SweepTracker",
    "sweep_config",
    "sweep_step",
    "worker_init",
    "ModeEstimate",
    "SpeedPoint",
    "SweepPrediction",
    "SweepPredictor",
    "blast_decay",
    "with_noise",
]

if __name__ == "__main__":
    raise SystemExit(main())
