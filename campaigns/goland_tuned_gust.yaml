# CS-25.341(a) tuned discrete gust on the Goland wing: the worst gradient H at three speeds.
# U = (U_ds/2)(1 - cos(pi s/H)), 0 <= s <= 2H, U_ds = U_ref F_g (H/107 m)^(1/6); 20 gradients
# from 9 to 107 m at each speed; peak loads of the exact batch response (model.batch.simulate).
campaign: goland-tuned-gust
config: ../config/goland.yaml
compute: loads
settings:
  duration_s: 3.0        # s of response after the gust starts at t = 0
  h: 0.05                # step in tau = U t / b
pulse:
  kind: tuned_gust
  U_ref_m_s: 17.07       # U_ref, m/s EAS (56 ft/s, CS-25.341(a)(5), sea level to 4572 m)
  F_g: 1.0               # flight profile alleviation factor (1: the most severe)
  t_start_s: 0.0
cases:
  product:
    speed_m_s: [80.0, 100.0, 120.0]
    pulse.H_m: {from: 9.0, to: 107.0, n: 20}
