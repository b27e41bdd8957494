"""The flutter monitor's verdicts and status names: every comparison imports them from here.

ROS-free and dependency-free, so the director, the report, the viz and the tests can name a
verdict without importing the classifier (:mod:`phase_space`, which defines what each means).
"""

QUIET = "quiet"
UNDETERMINED = "undetermined"
STABLE = "stable focus"
LIMIT_CYCLE = "limit cycle / centre"
UNSTABLE = "unstable focus"
VERDICTS = (QUIET, UNDETERMINED, STABLE, LIMIT_CYCLE, UNSTABLE)
"""Every verdict the phase-space monitor can give."""
JUDGED = (STABLE, LIMIT_CYCLE, UNSTABLE)
"""The decisive ones: a test point is judged once the monitor has said one of these."""

MONITOR_STATUS = "flutter_monitor: phase space"
"""The /diagnostics status name (task) carrying the verdict, its ζ, ω and LCO amplitude."""
SWEEP_STATUS = "flutter_monitor: sweep"
"""The /diagnostics status name of the speed-sweep identification."""
SIMULATOR_STATUS = "simulator: integration"
"""The simulator's /diagnostics status name (its pacing, its amplitude limit)."""

__all__ = [
    "JUDGED", "LIMIT_CYCLE", "MONITOR_STATUS", "QUIET", "SIMULATOR_STATUS", "STABLE",
    "SWEEP_STATUS", "UNDETERMINED", "UNSTABLE", "VERDICTS",
]  # fmt: skip
