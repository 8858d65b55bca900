# World-oriented (WO) leg placement on the straight A(0.05) gait: the paper's point that the
# same gait that is stable under BO is unstable under WO.
#
# The BO gait is carried over to WO with the core's BO -> WO transfer
# (bslip_ros.model.wo_transfer, docs/model.md "Stability"): the start state is the BO periodic
# x_c, rotated to the heading below, and each leg's WO azimuth is beta_i - psi_i (psi_i the
# velocity heading at that leg's touchdown). Both policies then give the same footholds -
# for a while: the WO map has an eigenvalue of about 6.8, so the rounding of these numbers
# (1e-12) grows until the walker visibly drifts off its line after ~10 strides and falls
# (reported on `diagnostics` with reason and time) after ~15.
# The numbers are printed by:
#   .venv/bin/python -c "import math; from bslip_ros.model import *; \
#     s = find_periodic(reference_walker('A', 0.05)); t = wo_transfer(s); \
#     print(list(s.xc), [math.degrees(b) for b in t.params.beta], math.degrees(t.theta))"
/**:
  ros__parameters:
    config: A
    beta0: 0.05
    dk: 0.0
    dalpha_deg: 0.0
    dbeta_deg: 0.0
    dl0: 0.0
    energy: 816.0
    beta1_deg: 3.743819574807    # explicit per-leg overrides: the WO azimuths
    beta2_deg: -3.743819574806
    policy: wo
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
    start: xc                   # the BO periodic x_c of A(0.05), not a WO fixed point
    start_xc: [0.9335804264972, 0.4379955670846, 1.2584236738260, 0.9465733138227, 0.1096904590235]
    start_heading_deg: -0.879030599151
