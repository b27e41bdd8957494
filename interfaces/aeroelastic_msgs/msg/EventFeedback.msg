# The simulator's verdict on one pulse event: the typed form of aeroelastic_ros/event_feedback@1
# on wing/event_feedback (aeroelastic_ros, docs/interfaces.md).

std_msgs/Header header            # stamp: sim time the verdict was given at

string id                         # the event's id; empty when the event's id could not be read
bool accepted                     # true: the event was scheduled
string reason                     # why it was refused, or what was scheduled
float64 t_start                   # accepted events: applied start on the sim clock (s); else 0
float64 tau_start                 # accepted events: applied start in dimensionless time tau = U t / b (-); else 0
