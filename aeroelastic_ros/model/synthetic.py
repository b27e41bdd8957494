"""Simulated flight-test points: the free decay after a blast, and measurement noise.

Used by the sweep's tests, the flight-test documentation and ``aeroelastic-ros sweep`` to make
the data a flight flutter test would record, from the model itself (Eq. 30 blast, r = 1).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["blast_decay", "with_noise"]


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
