"""The flutter monitor's two outputs as aeroelastic_msgs messages: the one place that maps them.

``wing/flutter_estimate`` is ``aeroelastic_msgs/msg/FlutterEstimate`` and
``wing/flutter_prediction`` is ``aeroelastic_msgs/msg/FlutterPrediction``
(interfaces/aeroelastic_msgs/msg, docs/messages.md). The node (nodes/flutter_monitor.py), the
offline monitor of ``fly --monitor`` and the consumers (flight director, rerun bridge and views)
go through these functions only:

* :func:`estimate_fields` — a :class:`~aeroelastic_ros.model.phase_space.CycleEstimate`
  (ζ = ``zeta``, ω = ``omega_rad_s``, amplitude of ξ = ``amplitude``) to the message's fields,
  or None when one is not finite;
* :func:`prediction_fields` — a :class:`~aeroelastic_ros.model.sweep.SweepPrediction` to the
  message's fields, or None when it is not finite (nothing non-finite goes on a topic);
* :func:`fill` (an rclpy message) and :func:`as_dict` (mcap_ros2's encoder) set them;
* :func:`estimate_values` and :func:`prediction_values` read a received message back, also the
  ``geometry_msgs/Vector3Stamped`` of bags recorded before (x = ζ, y = ω, z = amplitude;
  x = flutter speed, y, z = its 95 % bounds).

ROS-free: the message objects are only touched through their attributes.
"""

from __future__ import annotations

import math

from .model.phase_space import LIMIT_CYCLE, QUIET, STABLE, UNDETERMINED, UNSTABLE

ESTIMATE_TYPE = "aeroelastic_msgs/msg/FlutterEstimate"
PREDICTION_TYPE = "aeroelastic_msgs/msg/FlutterPrediction"
ESTIMATE_FRAME = "phase_space"
PREDICTION_FRAME = "flutter_prediction"

# The constants of the .msg files (test_flutter_messages checks them against the generated ones).
VERDICT = {QUIET: 1, UNDETERMINED: 2, STABLE: 3, LIMIT_CYCLE: 4, UNSTABLE: 5}  # else 0
SPEED_UNIT_UNKNOWN, SPEED_UNIT_M_S, SPEED_UNIT_SPEED_PARAMETER = 0, 1, 2
METHOD = {"zw": 1, "damping": 2}  # else METHOD_NONE = 0
SE_UNKNOWN = -1.0
DAMPING_UNRELIABLE = (
    "extrapolation unreliable: the ZW margin found no zero, and the damping extrapolation "
    "lands 4-20 % high (zeta(q) bends down just before flutter, docs/flutter_from_response.md)"
)


def _se(x: float) -> float:
    return float(x) if math.isfinite(x) and x >= 0.0 else SE_UNKNOWN


def _speed(config) -> tuple[float, int]:
    """(speed, speed unit) of a WingConfig, (0, unknown) without one."""
    speed = config.speed if config is not None else None
    if speed is None:
        return 0.0, SPEED_UNIT_UNKNOWN
    return speed, SPEED_UNIT_M_S if config.dimensional else SPEED_UNIT_SPEED_PARAMETER


def estimate_fields(e, config=None) -> dict | None:
    """FlutterEstimate's fields (no header) of one CycleEstimate, under ``config`` (WingConfig);
    None if a value is not finite (an unknown standard error is SE_UNKNOWN instead)."""
    speed, unit = _speed(config)
    fields = {
        "damping_ratio": float(e.zeta),
        "damping_ratio_se": _se(e.zeta_se),
        "frequency": float(e.omega_rad_s),
        "frequency_se": SE_UNKNOWN,  # the cycle fit gives none
        "frequency_mean": float(e.omega_mean_rad_s) if math.isfinite(e.omega_mean_rad_s) else 0.0,
        "amplitude": float(e.amplitude),
        "amplitude_se": _se(e.amplitude_se),
        "period": float(e.period_s),
        "t_centre": float(e.t_centre),
        "window_cycles": max(0, int(e.points)),
        "speed": float(speed),
        "speed_unit": unit,
        "verdict": VERDICT.get(e.verdict, 0),
    }
    finite = all(math.isfinite(v) for v in fields.values() if isinstance(v, float))
    return fields if finite else None


def prediction_fields(pred, latest_speed: float, config=None) -> dict | None:
    """FlutterPrediction's fields of a SweepPrediction (its ``best``), None if not finite."""
    b = pred.best
    vals = (b.V_F, b.lower, b.upper)
    if not all(math.isfinite(v) for v in vals):
        return None
    _, unit = _speed(config)
    ok = b.method == "zw"
    margin = pred.margin if math.isfinite(pred.margin) else 0.0
    margin_rel = pred.margin_rel if math.isfinite(pred.margin_rel) else 0.0
    return {
        "flutter_speed": float(b.V_F),
        "lower": float(b.lower),
        "upper": float(b.upper),
        "speed_unit": unit,
        "method": METHOD.get(b.method, 0),
        "latest_speed": float(latest_speed),
        "speeds": int(b.n_points),
        "flutter_margin": float(margin),
        "flutter_margin_relative": float(margin_rel),
        "reliable": ok,
        "reason": "" if ok else DAMPING_UNRELIABLE,
    }


def _stamp(ns: int) -> tuple[int, int]:
    return divmod(int(ns), 1_000_000_000)


def fill(msg, fields: dict, stamp_ns: int, frame_id: str):
    """Set an rclpy message's header and fields; returns it."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp(stamp_ns)
    msg.header.frame_id = frame_id
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


def as_dict(fields: dict, stamp_ns: int, frame_id: str) -> dict:
    """The message as mcap_ros2's encoder takes it."""
    sec, nanosec = _stamp(stamp_ns)
    return {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id},
            **fields}  # fmt: skip


def estimate_values(msg) -> tuple[float, float, float]:
    """(ζ, ω rad/s, amplitude of ξ) of a received estimate (typed, or an old Vector3Stamped)."""
    if hasattr(msg, "vector"):
        v = msg.vector
        return float(v.x), float(v.y), float(v.z)
    return float(msg.damping_ratio), float(msg.frequency), float(msg.amplitude)


def prediction_values(msg) -> tuple[float, float, float]:
    """(flutter speed, lower, upper 95 % bound) of a received prediction (or Vector3Stamped)."""
    if hasattr(msg, "vector"):
        v = msg.vector
        return float(v.x), float(v.y), float(v.z)
    return float(msg.flutter_speed), float(msg.lower), float(msg.upper)


__all__ = [
    "ESTIMATE_FRAME",
    "ESTIMATE_TYPE",
    "PREDICTION_FRAME",
    "PREDICTION_TYPE",
    "as_dict",
    "estimate_fields",
    "estimate_values",
    "fill",
    "prediction_fields",
    "prediction_values",
]
