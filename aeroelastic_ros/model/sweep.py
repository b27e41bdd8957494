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

from .flutter_margin import (
    Prediction,
    damping_extrapolation,
    first_roots_above,
    zw_margin,
    zw_prediction,
)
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


def _batch_roots(x: np.ndarray, Y: np.ndarray, x_min: float, x_max: float) -> np.ndarray:
    """The first zero above x_min of a quadratic fitted to each row of Y (``inf``: none up to
    x_max, "flutter beyond"; nan: a row that cannot be fitted), as
    :func:`~.flutter_margin.zw_prediction` and :func:`~.flutter_margin.damping_extrapolation`
    (degree min(2, n − 1), in x = q ∝ V²) find them one by one."""
    out = np.full(Y.shape[0], np.nan)
    ok = np.isfinite(Y).all(axis=1)
    if ok.any() and x.size >= 3:
        r = first_roots_above(np.polyfit(x, Y[ok].T, min(2, x.size - 1)), x_min, x_max)
        out[ok] = np.where(np.isnan(r), np.inf, r)
    return out


def _se(x: float) -> float:
    return x if math.isfinite(x) else math.inf


class SweepPredictor:
    """Collects one identified speed point per speed step and predicts the flutter speed.

    Parameters
    ----------
    n_boot : int
        Bootstrap replicates of each matrix-pencil fit (0-10000; 0: no standard errors).
    n_draws : int
        Re-predictions with ζ, ω perturbed by their standard errors, for the intervals.
    min_speeds : int
        Speeds before :meth:`predict` answers (3-100).
    V_max_factor : float
        How far beyond the highest speed a zero is looked for (> 1).
    max_samples : int
        Samples of a decay after decimation (see ``matrix_pencil``).
    max_missing : float
        Fraction of lost samples a decay may have before it is refused.
    seed : int
        Seed of the bootstraps and draws.

    Attributes
    ----------
    points : list of SpeedPoint
        The identified speeds, in increasing order.

    Examples
    --------
    Three test points of the embedded Goland wing (free decays after a blast, simulated) at
    80, 100 and 120 m/s; the flutter speed of the model itself is 137.2 m/s:

    >>> from aeroelastic_ros.model import make_wing
    >>> from aeroelastic_ros.model.synthetic import blast_decay
    >>> sweep = SweepPredictor(n_boot=0, n_draws=0)
    >>> for U in (80.0, 100.0, 120.0):
    ...     t, xi, alpha = blast_decay(make_wing({"speed_m_s": U}), duration_s=1.0, dt=4e-3)
    ...     point = sweep.add(U, t, xi, alpha)
    >>> p = sweep.predict()
    >>> p.best.method, round(p.best.V_F, 1), p.n_points
    ('zw', 137.3, 3)
    """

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
        gaps = float(np.sum(np.round(d / step) - 1.0))
        missing = gaps / (t.size + gaps)  # of the samples the stamps say were sent: at most 1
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
        """Identify the free decay at speed V and keep it (a repeated speed replaces the old).

        Parameters
        ----------
        V : float
            The speed of this test point (> 0; any unit, the predictions come back in it).
        t, xi : array_like
            Sample times (s, strictly increasing, >= 64 samples) and plunge ξ of the decay.
        alpha : array_like, optional
            The pitch α at the same times (it sees the torsion mode better).

        Returns
        -------
        SpeedPoint
            The two modes identified (ζ, ω, their standard errors), lower frequency first.

        Raises
        ------
        ValueError
            If the samples are unusable (too few, not increasing, too many lost) or two modes
            are not identified; nothing is stored then.
        """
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
        """Both predictions with 95 % intervals, or None before ``min_speeds`` speeds.

        Returns
        -------
        SweepPrediction or None
            ``zw`` (the Zimmerman-Weissenburger margin extrapolated to F = 0) and ``damping``
            (the flutter mode's ζ(q) extrapolated to 0), each a ``Prediction`` with ``V_F``,
            ``lower``, ``upper`` in the unit of the speeds fed (inf: no zero found); ``best``
            is the ZW one if it found a zero. See the class's Examples.
        """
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
        """Predictions with each identified ζ, ω perturbed by its standard error (all draws
        at once: the same normals, in the same order, as one draw after another)."""
        if self.n_draws == 0:
            return np.empty(0), np.empty(0)
        rng = np.random.default_rng(self.seed + 1000)
        V = tab["V"]
        n, k = V.size, self.n_draws
        noise = rng.standard_normal((k, 4, n))  # per draw: ζ₁, ζ₂, ω₁, ω₂

        def draw(j, mean, se):
            return mean + np.where(np.isfinite(se), se, 0.0) * noise[:, j, :]

        z = [draw(i, tab[f"zeta_{i + 1}"], tab[f"zeta_se_{i + 1}"]) for i in range(2)]
        w = [draw(2 + i, tab[f"omega_{i + 1}"], tab[f"omega_se_{i + 1}"]) for i in range(2)]
        b = [z[i] * w[i] / np.sqrt(np.maximum(1.0 - z[i] ** 2, 1e-12)) for i in range(2)]
        q, Vmax = V**2, self.V_max_factor * V.max()
        F = zw_margin(b[0], w[0], b[1], w[1])  # (k, n)
        zw_out = _batch_roots(q, F / np.max(np.abs(F), axis=1, keepdims=True), q.max(), Vmax**2)
        d_out = _batch_roots(q, z[fm], q.max(), Vmax**2)
        return np.sqrt(zw_out), np.sqrt(d_out)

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


def sweep_step(points, speed: float, t, xi, alpha, n_boot: int, seed: int = 0):
    """One step of a sweep as a pure function (for a worker process): identify the decay, add it
    to a copy of ``points`` and predict. Returns (the new point, all points, prediction or None);
    ValueError if the decay is unusable."""
    sp = SweepPredictor(n_boot=n_boot, seed=seed)
    sp.points = list(points)
    p = sp.identify(speed, t, xi, alpha)
    sp.add_point(p)
    return p, sp.points, sp.predict()


__all__ = [
    "ModeEstimate",
    "SpeedPoint",
    "SweepPrediction",
    "SweepPredictor",
    "sweep_step",
]
