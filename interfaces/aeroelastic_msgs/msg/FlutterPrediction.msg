# The flutter speed predicted from the response over a speed sweep, published by the flutter
# monitor on wing/flutter_prediction (latched) from the third identified speed on
# (aeroelastic_ros, docs/interfaces.md and docs/flutter_from_response.md).

# method: how flutter_speed was found
uint8 METHOD_NONE=0               # not known
uint8 METHOD_ZIMMERMAN_WEISSENBURGER=1  # ZW flutter margin F(q), quadratic in dynamic pressure, to F = 0
uint8 METHOD_DAMPING_EXTRAPOLATION=2    # damping ratio of the flutter mode extrapolated to zeta = 0

# speed_unit: what every speed below is measured in
uint8 SPEED_UNIT_UNKNOWN=0
uint8 SPEED_UNIT_M_S=1            # freestream speed U_inf in m/s (a dimensional wing)
uint8 SPEED_UNIT_SPEED_PARAMETER=2  # the paper's speed parameter V (-) (a section wing)

std_msgs/Header header            # stamp: sim time of the last sample of the latest speed step; frame_id "flutter_prediction"

float64 flutter_speed             # predicted flutter speed, in speed_unit
float64 lower                     # lower bound of its 95 % interval, in speed_unit
float64 upper                     # upper bound of its 95 % interval, in speed_unit (a prediction whose interval is unbounded is not published)
uint8 speed_unit                  # SPEED_UNIT_*
uint8 method                      # METHOD_*
float64 latest_speed              # the speed of the latest identified step, in speed_unit
uint32 speeds                     # number of speed steps the prediction uses (-)
float64 flutter_margin            # Zimmerman-Weissenburger margin F at the latest speed ((rad/s)^4)
float64 flutter_margin_relative   # F / F at the first speed (-)
bool reliable                     # false when the prediction should not be trusted (reason says why)
string reason                     # empty when reliable, else e.g. "extrapolation unreliable: ..."
