"""Entity paths, display names and colours of everything the views log (one table)."""

from __future__ import annotations

from dataclasses import dataclass

from ..model.verdicts import (
    LIMIT_CYCLE,
    MONITOR_STATUS,  # noqa: F401  (re-exported: the viewers read it here)
    QUIET,
    STABLE,
    UNDETERMINED,
    UNSTABLE,
)

TIMELINE = "sim_time"


@dataclass(frozen=True)
class Series:
    """One scalar time series: entity path, legend name (with unit) and RGB colour."""

    path: str
    name: str
    color: tuple[int, int, int]


SERIES = {
    "xi": Series("response/xi", "ξ = h/b, down + (−)", (31, 119, 180)),
    "alpha": Series("response/alpha_deg", "α, nose up + (deg)", (214, 39, 40)),
    "N": Series("response/load_factor", "N = 1 + ḧ/g (−)", (44, 160, 44)),
    "lift": Series("loads/lift", "lift per span, up + (N/m)", (148, 103, 189)),
    "moment": Series("loads/moment", "moment per span, nose up + (N·m/m)", (140, 86, 75)),
    "zeta": Series("monitor/damping_ratio", "ζ damping ratio (−)", (255, 127, 14)),
    "omega": Series("monitor/frequency", "ω (rad/s)", (23, 190, 207)),
    "amplitude": Series("monitor/amplitude", "cycle amplitude of ξ (−)", (127, 127, 127)),
    "U_F": Series("monitor/flutter_speed/predicted", "U_F predicted (m/s)", (214, 39, 40)),
    "U_F_lo": Series("monitor/flutter_speed/lower", "U_F 95 % lower (m/s)", (255, 152, 150)),
    "U_F_hi": Series("monitor/flutter_speed/upper", "U_F 95 % upper (m/s)", (255, 152, 150)),
}

VERDICT = "monitor/verdict"
MONITOR_LOG = "monitor/log"

# DiagnosticStatus levels, and the colour of each state the verdict lane can show: the monitor's
# verdicts (model/phase_space.py) or, when a status carries none, its level.
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
GREEN, AMBER, RED, GREY = (46, 160, 67), (230, 160, 20), (215, 40, 40), (140, 140, 140)
STATE_COLORS = {
    STABLE: GREEN,
    LIMIT_CYCLE: AMBER,
    UNSTABLE: RED,
    QUIET: (80, 120, 170),
    UNDETERMINED: GREY,
    "OK": GREEN,
    "WARN": AMBER,
    "ERROR": RED,
    "STALE": GREY,
}
NO_VERDICT_COLOR = (110, 110, 110)

PHASE = "phase"  # origin of the 3-D view
PHASE_SPACE = "phase/space"  # Transform3D that scales (ξ, ξ', N) into a unit cube
PHASE_TRAJECTORY = "phase/space/trajectory"
PHASE_AXES = "phase/space/axes"

VG = "flutter/vg"
VW = "flutter/vw"
