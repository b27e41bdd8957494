"""Sensor noise: what the monitor sees is what a sensor would measure (issue 20, item 2).

Each channel (``xi``, ``alpha``, or any other name, e.g. an acceleration) may carry additive white
Gaussian noise of a standard deviation stated in the channel's own unit (ξ dimensionless, α rad,
an acceleration m/s²). The noise is *counter based*: the value added to sample k of a channel is a
pure function of (seed, channel name, k), never of how the samples are chunked or of which other
channels are read, so a live run and an offline run of the same flight see the same noise, and
the same flight with every standard deviation 0 is the ground truth exactly.

Generator: SplitMix64 (Steele, Lea & Flood, OOPSLA 2014) applied to the key
``seed ⊕ crc32(channel)·φ64 + 2k (+1)`` gives two independent 53-bit uniforms per sample, and
the Box-Muller transform turns them into one standard normal (the cosine branch only, so that
sample k never shares randomness with sample k + 1).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping

import numpy as np

__all__ = ["SensorNoise", "counter_normal"]

_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_C1 = np.uint64(0xBF58476D1CE4E5B9)
_C2 = np.uint64(0x94D049BB133111EB)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser of each uint64 (wrapping arithmetic)."""
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _C1
        z = (z ^ (z >> np.uint64(27))) * _C2
        return z ^ (z >> np.uint64(31))


def _channel_key(seed: int, channel: str) -> np.uint64:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"sensor noise: seed {seed!r} is invalid: allowed an integer >= 0")
    with np.errstate(over="ignore"):
        s = _splitmix64(np.array([int(seed) & 0xFFFFFFFFFFFFFFFF], dtype=np.uint64))[0]
        c = np.uint64(zlib.crc32(channel.encode()))
        return _splitmix64(np.array([s ^ (c * _GOLDEN)], dtype=np.uint64))[0]


def counter_normal(seed: int, channel: str, k) -> np.ndarray:
    """Standard normal deviates for sample indices ``k`` (int array, >= 0) of one channel."""
    k = np.asarray(k, dtype=np.int64)
    if k.size and int(k.min()) < 0:
        raise ValueError("sensor noise: sample indices must be >= 0")
    key = _channel_key(seed, channel)
    kk = k.astype(np.uint64) * np.uint64(2)
    with np.errstate(over="ignore"):
        a = _splitmix64(key + kk)
        b = _splitmix64(key + kk + np.uint64(1))
    # 53-bit uniforms: u1 in (0, 1] (log finite), u2 in [0, 1)
    u1 = ((a >> np.uint64(11)).astype(np.float64) + 1.0) * (1.0 / 9007199254740992.0)
    u2 = (b >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * math.pi * u2)


class SensorNoise:
    """Additive white noise per channel, seeded and counter based.

    Parameters
    ----------
    sd : mapping of channel name to standard deviation
        In the channel's unit, each finite and >= 0 (0 or absent: that channel is exact).
    seed : int
        >= 0; the same seed gives the same noise for the same sample indices.

    Examples
    --------
    >>> n = SensorNoise({"xi": 1e-3}, seed=7)
    >>> x = np.zeros(6)
    >>> whole = n.apply("xi", x, k0=0)
    >>> parts = np.concatenate([n.apply("xi", x[:2], k0=0), n.apply("xi", x[2:], k0=2)])
    >>> bool(np.array_equal(whole, parts)), bool(np.array_equal(n.apply("alpha", x), x))
    (True, True)
    """

    def __init__(self, sd: Mapping[str, float] | None = None, seed: int = 0):
        sd = dict(sd or {})
        for name, v in sd.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"sensor noise: channel name {name!r} is invalid")
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
                raise ValueError(f"sensor noise: sd of {name} = {v!r} is not a number")
            if not (math.isfinite(float(v)) and float(v) >= 0.0):
                raise ValueError(f"sensor noise: sd of {name} = {v!r} is invalid: allowed [0, inf)")
        _channel_key(seed, "")  # validates the seed
        self.sd = {k: float(v) for k, v in sd.items()}
        self.seed = int(seed)

    def noise(self, channel: str, n: int, k0: int = 0) -> np.ndarray:
        """The noise of samples k0 … k0 + n − 1 of ``channel`` (zeros if its sd is 0)."""
        s = self.sd.get(channel, 0.0)
        if s == 0.0:
            return np.zeros(int(n))
        return s * counter_normal(self.seed, channel, np.arange(k0, k0 + int(n)))

    def apply(self, channel: str, x, k0: int = 0) -> np.ndarray:
        """``x`` (samples k0, k0 + 1, … of ``channel``) as the sensor measures it (a new array)."""
        x = np.asarray(x, dtype=float)
        return x + self.noise(channel, x.size, k0).reshape(x.shape)
