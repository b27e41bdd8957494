# The paper's Sec. IV.A baseline section (Marzocca, Librescu & Chiocchia): V = 1, μ = 10,
# ω̄ = 0.5, r_α = 0.5, x_α = 0.125, ζ = 0, a = −0.2, Λ = 15°. The paper does not state AR; 6 is
# our assumption (Eq. 31 lift slope). semichord_m and omega_alpha_rad_s only scale N and SI outputs.
/**:
  ros__parameters:
    mass_ratio: 10.0
    frequency_ratio: 0.5
    radius_of_gyration: 0.5
    static_unbalance: 0.125
    elastic_axis: -0.2
    speed: 1.0
    sweep_deg: 15.0
    aspect_ratio: 6.0
    lift_slope: "helmbold"
    camber_tracer: 1
    damping_plunge: 0.0
    damping_pitch: 0.0
    reduction: section
    station: 1.0
    semichord_m: 1.0
    omega_alpha_rad_s: 50.0
