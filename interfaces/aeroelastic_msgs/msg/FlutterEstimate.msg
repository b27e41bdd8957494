# One identified cycle of the plunge xi = h/b, published by the flutter monitor on
# wing/flutter_estimate once per cycle (aeroelastic_ros, docs/interfaces.md).
# Signs: damping_ratio < 0 means the oscillation grows (flutter).

# verdict: the phase-space monitor's judgement after this cycle
uint8 VERDICT_UNKNOWN=0
uint8 VERDICT_QUIET=1             # amplitude below the noise floor
uint8 VERDICT_UNDETERMINED=2      # not enough cycles, or two modes beating
uint8 VERDICT_STABLE_FOCUS=3      # decaying oscillation
uint8 VERDICT_LIMIT_CYCLE=4       # limit cycle / centre: amplitude neither grows nor decays
uint8 VERDICT_UNSTABLE_FOCUS=5    # growing oscillation: flutter

# speed_unit: what speed is measured in
uint8 SPEED_UNIT_UNKNOWN=0        # no wing configuration heard yet
uint8 SPEED_UNIT_M_S=1            # freestream speed U_inf in m/s (a dimensional wing)
uint8 SPEED_UNIT_SPEED_PARAMETER=2  # the paper's speed parameter V (-) (a section wing)

# a standard error that the estimator does not provide
float64 SE_UNKNOWN=-1.0

std_msgs/Header header            # stamp: sim time of the sample the cycle ended at; frame_id "phase_space"

float64 damping_ratio             # zeta (-), fitted over the sliding window of cycles; < 0: growing
float64 damping_ratio_se          # its standard error (-); SE_UNKNOWN if not known
float64 frequency                 # omega, damped angular frequency of this cycle (rad/s)
float64 frequency_se              # its standard error (rad/s); SE_UNKNOWN if not known
float64 frequency_mean            # mean damped angular frequency over the sliding window (rad/s); 0 while not known
float64 amplitude                 # amplitude of xi = h/b at the cycle's centre (-)
float64 amplitude_se              # its standard error (-); SE_UNKNOWN if not known
float64 period                    # damped period of this cycle (s)
float64 t_centre                  # sim time the amplitude refers to, centre of the fitted cycle (s)
uint32 window_cycles              # envelope points (cycles) in the sliding window (-)

float64 speed                     # flight speed of the wing configuration, in speed_unit
uint8 speed_unit                  # SPEED_UNIT_*
uint8 verdict                     # VERDICT_*
