"""The V-g / V-ω data of a wing from its parameters (the model's state-space branches)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Diagram:
    """Branches over V: damping ratio ζ and ω/ω_α, shape (n_branches, n_V); V_F and current V."""

    V: np.ndarray
    damping: np.ndarray
    omega: np.ndarray
    V_F: float
    current_V: float
    names: tuple[str, ...]


def speed_grid(V_F: float, current_V: float, n: int = 121) -> np.ndarray:
    """V from near 0 to past both the flutter speed and the current speed."""
    ok = [v is not None and math.isfinite(v) and v > 0 for v in (V_F, current_V)]
    top = 1.4 * V_F if ok[0] else 3.0  # no flutter point: a generic range
    if ok[1]:
        top = max(top, 1.2 * current_V)
    return np.linspace(top / n, top, n)


def branch_names(omega0) -> tuple[str, ...]:
    """'bending' for the branch starting at the lower frequency, 'torsion' for the higher one."""
    omega0 = np.asarray(omega0, dtype=float)
    if omega0.size != 2:
        return tuple(f"branch {i + 1}" for i in range(omega0.size))
    low = int(np.argmin(omega0))
    return tuple("bending" if i == low else "torsion" for i in range(2))


def flutter_diagram(params: dict, V_F: float | None = None, n: int = 121) -> Diagram:
    """Diagram of the wing given by its parameters (YAML names, as in ``/wing/config``).

    ``V_F`` (normal) is computed by the state-space method when not given. Raises ValueError on
    bad parameters (the model's message)."""
    from ..model.flutter import flutter_statespace, statespace_branches
    from ..model.params import make_wing

    wing = make_wing(dict(params))
    if V_F is None or not math.isfinite(V_F):
        V_F = float(flutter_statespace(wing, V_max=max(10.0, 3 * wing.V), n=100).V_F)
    V = speed_grid(V_F, wing.V, n)
    br = statespace_branches(wing, V)
    return Diagram(
        V, br.damping, br.omega_ratio, float(V_F), float(wing.V), branch_names(br.omega_ratio[:, 0])
    )
