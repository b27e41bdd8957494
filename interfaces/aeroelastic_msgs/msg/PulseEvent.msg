# A pulse event for the simulator: the typed form of the JSON document aeroelastic_ros/event@1
# on wing/events (aeroelastic_ros, docs/interfaces.md "Event schema"; Marzocca, Librescu and
# Chiocchia, Eq. 30 for the blasts).

# kind
uint8 KIND_INVALID=0              # never sent: a default-constructed message is refused
uint8 KIND_BLAST=1                # explosive blast, Eq. 30 with r = 1 (Friedlander pulse)
uint8 KIND_SONIC_BOOM=2           # sonic-boom N-wave, Eq. 30 with r = 2
uint8 KIND_GUST_1COS=3            # 1-cosine gust, w_G = w0 sin^2(pi (tau - tau_0) / tau_p)
uint8 KIND_GUST_SHARP=4           # sharp-edged gust, w_G = w0 H(tau - tau_0)
uint8 KIND_GUST_TRAVELING=5       # traveling (moving) sharp-edged gust with propagation parameter tau_w

std_msgs/Header header            # stamp: send time (sim time when the sender runs on sim time)

string id                         # unique per event, 1-64 characters of [A-Za-z0-9._:-]; a repeated id is refused
uint8 kind                        # KIND_*
bool immediate                    # true: start at the simulator's next integration step (t_start is ignored)
float64 t_start                   # start on the sim clock (s); not in the past nor more than max_event_lead_s ahead
float64 amplitude                 # blasts: peak of the blast load l_b, wp_m (-); gusts: w0 = w_G / U (-); |amplitude| <= 100
float64 tau_p                     # pulse duration in dimensionless time tau = U t / b (-), 0 < tau_p <= 1e4; blast, sonic_boom, gust_1cos only (else 0)
float64 tau_w                     # gust propagation parameter V / (V + V_g) (-), 0 < tau_w <= 1; gust_traveling only (else 0)
