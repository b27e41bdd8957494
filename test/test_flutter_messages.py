"""aeroelastic_ros.flutter_messages: the monitor's cycle estimates and sweep predictions as
aeroelastic_msgs messages, the constants equal to the generated ones, and the values read back
from the typed messages and from the Vector3Stamped of older bags."""

import math

import pytest
from aeroelastic_msgs.msg import FlutterEstimate, FlutterPrediction
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message

from aeroelastic_ros import flutter_messages as fm
from aeroelastic_ros.contracts import WingConfig
from aeroelastic_ros.model import phase_space as ps
from aeroelastic_ros.model.flutter_margin import Prediction
from aeroelastic_ros.model.phase_space import CycleEstimate
from aeroelastic_ros.model.sweep import SweepPrediction

DIMENSIONAL = WingConfig({"speed_m_s": 100.0}, {"U_inf_m_s": 100.0, "V": 1.2}, 0.0)
SECTION = WingConfig({"speed": 1.2}, {"V": 1.2}, 0.0)


def cycle(**kw) -> CycleEstimate:
    d = dict(t=12.5, t_centre=12.4, section="max", period_s=0.15, omega_rad_s=41.9,
             amplitude=0.02, amplitude_se=1e-5, offset=0.0, xi_dot_amplitude=0.1,
             n_amplitude=0.3, zeta=-0.012, zeta_se=0.003, omega_mean_rad_s=41.8, points=6,
             cycles=9, verdict=ps.UNSTABLE)  # fmt: skip
    d.update(kw)
    return CycleEstimate(**d)


def test_constants_are_the_generated_messages():
    verdicts = {ps.QUIET: "QUIET", ps.UNDETERMINED: "UNDETERMINED", ps.STABLE: "STABLE_FOCUS",
                ps.LIMIT_CYCLE: "LIMIT_CYCLE", ps.UNSTABLE: "UNSTABLE_FOCUS"}  # fmt: skip
    assert set(verdicts) == set(fm.VERDICT)
    for verdict, name in verdicts.items():
        assert fm.VERDICT[verdict] == getattr(FlutterEstimate, f"VERDICT_{name}")
    for cls in (FlutterEstimate, FlutterPrediction):
        assert cls.SPEED_UNIT_UNKNOWN == fm.SPEED_UNIT_UNKNOWN
        assert cls.SPEED_UNIT_M_S == fm.SPEED_UNIT_M_S
        assert cls.SPEED_UNIT_SPEED_PARAMETER == fm.SPEED_UNIT_SPEED_PARAMETER
    assert FlutterEstimate.SE_UNKNOWN == fm.SE_UNKNOWN
    assert fm.METHOD == {"zw": FlutterPrediction.METHOD_ZIMMERMAN_WEISSENBURGER,
                         "damping": FlutterPrediction.METHOD_DAMPING_EXTRAPOLATION}  # fmt: skip
    assert fm.ESTIMATE_TYPE == "aeroelastic_msgs/msg/FlutterEstimate"
    assert fm.PREDICTION_TYPE == "aeroelastic_msgs/msg/FlutterPrediction"


def test_estimate_maps_zeta_omega_amplitude_and_round_trips_cdr():
    f = fm.estimate_fields(cycle(), DIMENSIONAL)
    m = fm.fill(FlutterEstimate(), f, 12_500_000_001, fm.ESTIMATE_FRAME)
    back = deserialize_message(serialize_message(m), FlutterEstimate)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 500_000_001)
    assert back.header.frame_id == "phase_space"
    assert fm.estimate_values(back) == (-0.012, 41.9, 0.02)  # ζ, ω (rad/s), amplitude of ξ
    assert (back.damping_ratio_se, back.amplitude_se, back.frequency_se) == (0.003, 1e-5, -1.0)
    assert (back.speed, back.speed_unit) == (100.0, FlutterEstimate.SPEED_UNIT_M_S)
    assert back.verdict == FlutterEstimate.VERDICT_UNSTABLE_FOCUS
    assert (back.period, back.t_centre, back.window_cycles) == (0.15, 12.4, 6)
    section = fm.estimate_fields(cycle(zeta_se=math.nan, verdict="?"), SECTION)
    assert section["damping_ratio_se"] == fm.SE_UNKNOWN and section["verdict"] == 0
    assert (section["speed"], section["speed_unit"]) == (1.2, fm.SPEED_UNIT_SPEED_PARAMETER)
    assert fm.estimate_fields(cycle(), None)["speed_unit"] == fm.SPEED_UNIT_UNKNOWN
    assert all(math.isfinite(v) for v in section.values() if isinstance(v, float))
    assert fm.estimate_fields(cycle(amplitude=math.nan), DIMENSIONAL) is None
    assert fm.estimate_fields(cycle(omega_mean_rad_s=math.nan), None)["frequency_mean"] == 0.0


def prediction(zw: Prediction, damping: Prediction) -> SweepPrediction:
    return SweepPrediction(zw=zw, damping=damping, margin=1e6, margin_rel=0.3, flutter_mode=1,
                           n_points=zw.n_points)  # fmt: skip


def test_prediction_fields_reliability_and_no_non_finite_value():
    zw = Prediction(131.0, 128.0, 134.5, "zw", 4)
    damping = Prediction(140.0, 135.0, 150.0, "damping", 4)
    f = fm.prediction_fields(prediction(zw, damping), 110.0, DIMENSIONAL)
    m = fm.fill(FlutterPrediction(), f, 5 * 10**9, fm.PREDICTION_FRAME)
    assert fm.prediction_values(m) == (131.0, 128.0, 134.5)
    assert m.method == m.METHOD_ZIMMERMAN_WEISSENBURGER and m.reliable and m.reason == ""
    assert (m.latest_speed, m.speeds, m.speed_unit) == (110.0, 4, m.SPEED_UNIT_M_S)
    assert (m.flutter_margin, m.flutter_margin_relative) == (1e6, 0.3)
    no_zero = Prediction(math.nan, math.nan, math.nan, "zw", 4)
    f = fm.prediction_fields(prediction(no_zero, damping), 110.0, SECTION)
    assert f["method"] == FlutterPrediction.METHOD_DAMPING_EXTRAPOLATION
    assert f["flutter_speed"] == 140.0 and not f["reliable"]
    assert f["reason"].startswith("extrapolation unreliable")
    beyond = Prediction(131.0, 128.0, math.inf, "zw", 4)
    assert fm.prediction_fields(prediction(beyond, damping), 110.0, SECTION) is None


@pytest.mark.parametrize("topic", ["estimate", "prediction"])
def test_values_of_older_bags_vector3stamped(topic):
    v = Vector3Stamped()
    v.vector.x, v.vector.y, v.vector.z = 1.0, 2.0, 3.0
    read = fm.estimate_values if topic == "estimate" else fm.prediction_values
    assert read(v) == (1.0, 2.0, 3.0)
