# The Goland wing (Goland 1945; Patil, Hodges & Cesnik 2001): uniform cantilever, modal Galerkin,
# plain strip theory (C = 2π), as in the paper's validation (exact 494.1 km/h = 137.2 m/s, 70.7 rad/s).
/**:
  ros__parameters:
    semispan_m: 6.096            # l, m
    chord_m: 1.8288              # c = 2b, m
    elastic_axis_chord: 0.33     # from the leading edge
    cg_chord: 0.43               # from the leading edge
    mass_per_length: 35.71       # kg/m
    inertia_per_length: 8.64     # kg·m, about the elastic axis
    bending_stiffness: 9.77e6    # EI, N·m²
    torsional_stiffness: 0.987e6 # GJ, N·m²
    air_density: 1.225           # kg/m³
    speed_m_s: 120.0             # U∞, m/s (below flutter)
    sweep_deg: 0.0
    lift_slope: "2pi"
    camber_tracer: 1
    damping_plunge: 0.0
    damping_pitch: 0.0
    reduction: modal
    station: 1.0
