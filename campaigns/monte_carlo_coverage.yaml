# Monte Carlo coverage-style study of the flutter monitor: seeded flights of the default wing
# with its mass, stiffness and speed scattered; in each, three blasts of a scattered amplitude,
# the monitor's identification of the least-damped mode, and the error against the exact
# eigenvalue of the same wing (zeta_error, omega_error_rad_s; their histograms in the plots).
campaign: monte-carlo-coverage
config: ../config/default.yaml
compute: flight
settings:
  duration_s: 20.0
  monitor: true
  compression: zstd
pulse:
  kind: blast
  amplitude: 0.02
  tau_p: 15.0
  t_start_s: [2.0, 8.0, 14.0]
cases:
  product:
    monitor.sweep_bootstrap: [20]
  monte_carlo:
    n: 100
    seed: 2026
    scatter:
      mass_per_length: {normal: [35.71, 1.0]}    # kg/m
      torsional_stiffness: {normal: [0.987e+6, 0.03e+6]}          # N·m²
      speed_m_s: {uniform: [60.0, 110.0]}
      pulse.amplitude: {uniform: [0.005, 0.03]}
