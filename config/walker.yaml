# The default walker: configuration A, beta0 = 0.05 rad, symmetric legs, BO leg placement.
# Three nodes from this one file (bslip-bringup, or each executable with
# --ros-args --params-file config/walker.yaml): the simulator places no leg itself
# (leg_placement: external): at every takeoff it sends a swing request (leg{N}/swing) and
# waits for the controller's placement stamped with it (lockstep, docs/placement.md), so the
# run reproduces the offline stride map exactly.
#
# `/**:` (every node) holds the shared walker; it must come first (a later block wins).
# Angles in degrees here, radians in the core; beta0 in rad (as in the paper).
/**:
  ros__parameters:
    config: A            # A | B | C (docs/model.md reference configurations)
    beta0: 0.05          # rad, antisymmetric leg azimuth
    dk: 0.0              # N/m, k_1,2 = k0 +- dk/2
    dalpha_deg: 0.0      # deg, alpha_1,2 = alpha0 +- dalpha/2
    dbeta_deg: 0.0       # deg, both legs turned by dbeta/2
    dl0: 0.0             # m, l0_1,2 = 1 +- dl0/2
    energy: 816.0        # J
    # Per-leg overrides (k1, k2, l01, l02, alpha1_deg, alpha2_deg, beta1_deg, beta2_deg):
    # omit them (or .nan) to derive them from config + differences; see config/wo.yaml.
    policy: bo           # bo | wo: the controller's (and the analyzer's) leg placement
    psi0_deg: 0.0        # WO world heading

/**/bslip_simulator:
  ros__parameters:
    leg_placement: external   # bo | wo (in-process) | external (leg1/placement, leg2/placement)
    lockstep: true
    command_timeout: 1.0      # s (wall) before "no placement for leg N" is reported
    publish_rate: 500.0       # Hz of model time
    real_time_factor: 1.0     # 0 = as fast as possible (sim time on /clock)
    publish_clock: true
    max_strides: 0            # 0 = walk until stopped
    start: periodic           # the core's periodic solution of this walker
