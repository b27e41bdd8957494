# The main job's wing and nodes (config/default.yaml: the Goland wing at 100 m/s) with a hardening
# cubic pitch stiffness (issue 20): the pitch stiffness of Eqs. 28-29 becomes α/V² (1 + β_α α²),
# β_α = cubic_pitch (1/rad²). The linearisation about rest is the linear wing's, so it flutters at
# the same 137.21 m/s; past it the cubic term bounds the growth and the wing settles into a limit
# cycle (model/lco.py settled_lco). Its flight test:
#   aeroelastic-ros flight-test config/goland_cubic.yaml --ladder lco
# The node sections are default.yaml's.
/**:
  ros__parameters:
    semispan_m: 6.096
    chord_m: 1.8288
    elastic_axis_chord: 0.33
    cg_chord: 0.43
    mass_per_length: 35.71
    inertia_per_length: 8.64
    bending_stiffness: 9.77e+6    # EI, N·m²
    torsional_stiffness: 0.987e+6 # GJ, N·m²
    air_density: 1.225
    speed_m_s: 100.0             # U∞, m/s (below flutter)
    sweep_deg: 0.0
    lift_slope: "2pi"
    camber_tracer: 1
    damping_plunge: 0.0
    damping_pitch: 0.0
    reduction: modal
    station: 1.0
    cubic_plunge: 0.0
    cubic_pitch: 30.0            # β_α, 1/rad²: at α = 0.06 rad the pitch stiffness is 11 % higher
/**/simulator:
  ros__parameters:
    dt: 0.001                     # s, integration and publishing step
    rate_factor: 1.0              # sim seconds per wall second; 0 = free-run as fast as possible
    publish_clock: true
    clock_period_s: 0.1           # /clock every 0.1 s of sim time (a follower pays ~1 ms a /clock)
    amplitude_limit_xi: 2.0       # |ξ| = |h|/b at which integration stops (past flutter)
    amplitude_limit_alpha: 0.5    # |α|, rad
    max_event_lead_s: 3600.0      # events further ahead than this are refused
    max_events_per_s: 20.0        # token-bucket rate limit on incoming events
/**/pulse_injector:
  ros__parameters:
    schedule_kind: ["blast"]       # main job: one blast at 2 s (default: none)
    schedule_t_start: [2.0]
    schedule_amplitude: [0.02]
    schedule_tau_p: [15.0]
    schedule_tau_w: [1.0]
    period_s: 0.0                 # 0: no periodic events
    periodic_kind: "blast"
    periodic_amplitude: 0.02      # main job (default 1.0)
    periodic_tau_p: 15.0
    periodic_tau_w: 1.0
    demand_kind: "blast"
    demand_amplitude: 0.02        # main job (default 1.0)
    demand_tau_p: 15.0
    demand_tau_w: 1.0
    demand_lead_s: 0.25           # on-demand events start this far ahead of the sim clock it heard
    send_ahead_s: 1.0             # scheduled/periodic events are sent this long before they start
/**/flutter_monitor:
  ros__parameters: {}
/**/recorder:
  ros__parameters: {}
/**/rerun_bridge:
  ros__parameters: {}
