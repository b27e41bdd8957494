# The vertical gust (or turbulence) velocity the wing flies through, at the reference strip
# (aeroelastic_ros; docs/model.md: w_G upward positive). One message per integration sample.

std_msgs/Header header            # stamp: sim time of the sample; frame_id "wing_ea"

float64 w_g                       # vertical gust velocity at the reference strip, upward positive (m/s)
float64 w_g_over_u                # the model's gust input w_G / U, U the velocity normal to the leading edge (-)
float64 station                   # the reference strip's spanwise position eta = y / l, root 0, tip 1 (-)
