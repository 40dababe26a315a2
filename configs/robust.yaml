# GFTSM-RBF for real plants: configs/paper.yaml with the robust option set on (docs/robustness.md,
# "GFTSM-RBF for real plants"; the same values as the controller gftsm_rbf_robust, so
# `quad-mj compare --controllers gftsm_rbf,gftsm_rbf_robust` flies both on one scenario). Each option
# is one key, off in the paper configs; this set switches on
#   controller.attitude.linear_zone: 0.108, controller.attitude.boundary_layer: 0.0133   boundary
#     layers of the terminal terms (the widths the actuator rule derives under a lag)
#   controller.rbf.e_modification: 0.1   e-modification (leakage) in the adaptive law
#   controller.actuators.phase_margin_deg: 40   the actuator rule's margin
#   controller.limits.hold_collective: always   the mixer holds the collective when roll/pitch torque
#     saturates the rotors (noise, gusts), instead of moving it behind the altitude loop's back
#   controller.limits.authority_tilt: false   the tilt limit is max_tilt_deg (35), not lowered from the
#     nominal mass and inertia (a mis-estimated model lowered it to 14-20 deg on some draws)
# and leaves off (measured, docs/robustness.md: they cost more than they give on the Monte Carlo)
#   controller.rbf.leakage (sigma-modification), controller.{attitude,position}.derivative_filter,
#   controller.actuators.lag_compensation
# Run: quad-mj run robust    (or: quad-mj run --controller gftsm_rbf_robust)
sim:
  duration: 20.0
  physics_hz: 1000.0
  control_hz: 1000.0
  log_every: 1
  integrator: euler
  initial_position:
  - 0.0
  - 0.0
  - 0.0
  initial_yaw: 0.0
  box_min:
  - -50.0
  - -50.0
  - -50.0
  box_max:
  - 50.0
  - 50.0
  - 50.0
  seed: 0
model:
  path: paper_quad
  body: null
  thrust_scale: 1.0
  inertia_scale: 1.0
  force: false
plant:
  gyroscopic: true
  motor_tau: 0.0
  motor_dyntype: filterexact
  com_offset:
  - 0.0
  - 0.0
  - 0.0
trajectory:
  kind: helix
  helix:
    radius: 1.0
    omega: 0.5
    center:
    - 0.0
    - 1.0
    - 0.0
    climb_rate: 0.1
    yaw_amplitude: 0.5
    yaw_omega: 0.5
  hover:
    position:
    - 0.0
    - 0.0
    - 1.0
    yaw: 0.0
  step:
    start:
    - 0.0
    - 0.0
    - 0.0
    end:
    - 1.0
    - 1.0
    - 1.0
    time: 1.0
    duration: 0.0
    yaw: 0.0
  circle:
    radius: 1.0
    omega: 0.5
    center:
    - 0.0
    - 0.0
    - 1.0
    yaw_mode: fixed
    yaw: 0.0
  figure8:
    amplitude:
    - 1.0
    - 0.5
    omega: 0.5
    center:
    - 0.0
    - 0.0
    - 1.0
    yaw: 0.0
  waypoints:
    points:
    - - 0.0
      - 0.0
      - 0.0
    - - 1.0
      - 0.0
      - 1.0
    - - 1.0
      - 1.0
      - 1.0
    - - 0.0
      - 1.0
      - 1.0
    segment_time: 2.0
    times: null
    method: min_jerk
disturbance:
  enabled: true
  scale: 1.0
  amplitude:
  - 0.2
  - 0.2
  - 0.2
  - 0.06
  - 0.06
  - 0.06
  omega:
  - 4.0
  - 4.0
  - 4.0
  - 4.0
  - 4.0
  - 4.0
  phase:
  - 0.0
  - 0.0
  - 0.0
  - 1.5707963267948966
  - 1.5707963267948966
  - 1.5707963267948966
events:
  mass_drop:
    enabled: true
    time: 7.0
    fraction: 0.3
    scale_inertia: false
controller:
  name: gftsm_rbf
  module: null
  position:
    alpha: 4.5
    beta: 0.0
    q: 3.0
    r: 7.0
    lam: 10.0
    delta: 0.0
    eta: 10.5
    linear_zone: 0.0
    boundary_layer: 0.0
    derivative_filter: 0.0
  attitude:
    alpha: 8.2
    beta: 2.5
    q: 3.5
    r: 7.5
    lam: 20.0
    delta: 2.0
    eta: 14.5
    linear_zone: 0.108
    boundary_layer: 0.0133
    derivative_filter: 0.0
  limits:
    max_tilt_deg: 35.0
    min_vertical_accel: 0.2
    max_thrust_frac: 0.9
    authority_tilt: false
    hold_collective: always
  attitude_filter:
    omega: 100.0
    zeta: 1.0
  rbf:
    centers:
    - -2.6
    - -1.2
    - 0.0
    - 1.2
    - 2.6
    sigma: 2.0
    input_scale:
    - 1.0
    - 1.0
    w_max: 20.0
    leakage: 0.0
    e_modification: 0.1
    eta_scale: 1.0
  gftsm:
    k_position: 0.06
    k_attitude: 0.3
    eps: 0.01
    attitude_feedforward: false
  params: {}
  nominal:
    mass_scale: 1.0
    inertia_scale: 1.0
  actuators:
    rule: true
    phase_margin_deg: 40.0
    delay: null
    lag_compensation: false
    lead_ratio: 0.25
wind:
  speed: 0.0
  direction_deg: 0.0
  turbulence: none
  altitude: 3.048
  min_airspeed: 1.0
  gusts: []
drag:
  body: false
  rotor: false
  rotor_coef: null
  density: 1.225
  viscosity: 1.789e-05
sensors:
  preset: none
  pos_std: 0.0
  vel_std: 0.0
  att_std: 0.0
  gyro_noise_density: 0.0
  gyro_bias_walk: 0.0
  gyro_bias_std: 0.0
  delay_ticks: 0
