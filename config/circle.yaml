# An asymmetric walker that walks a circle: configuration A, beta0 = 0.05 rad, both legs'
# azimuth turned by dbeta = 2 deg. The core's periodic solution is stable and turns
# counter-clockwise (to the left, towards leg 2) with a radius of about 11.6 m: one lap takes about
# 55 strides (~50 s) - watch it in RViz / Foxglove (fixed frame `world`, topic `markers`).
# Other asymmetries turn more gently, e.g. dk: 400.0 (r ~ 330 m, counter-clockwise) or
# dalpha_deg: 0.3 (r ~ 420 m, clockwise).
/**:
  ros__parameters:
    config: A
    beta0: 0.05
    dk: 0.0
    dalpha_deg: 0.0
    dbeta_deg: 2.0
    dl0: 0.0
    energy: 816.0
    policy: bo
    psi0_deg: 0.0

/**/bslip_simulator:
  ros__parameters:
    leg_placement: external
    lockstep: true
    command_timeout: 1.0
    publish_rate: 500.0
    real_time_factor: 1.0
    publish_clock: true
    max_strides: 0
    start: periodic
