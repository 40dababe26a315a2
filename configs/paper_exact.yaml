# The paper's printed values where quad-mj's default (paper.yaml) changes them:
# beta_1 = 1.4 on the position loop, the printed RBF centres (with the repeated pair) and sigma = 0.2,
# and delta = 2 on both loops. Run it to see what they give: `quad-mj compare paper_exact --out runs/exact`.
# The README's errata table reports the measured result.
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
  seed: 0
model:
  path: paper_quad
  body: null
plant:
  gyroscopic: true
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
    beta: 1.4
    q: 3.0
    r: 7.0
    lam: 10.0
    delta: 2.0
    eta: 10.5
    linear_zone: 0.0
  attitude:
    alpha: 8.2
    beta: 2.5
    q: 3.5
    r: 7.5
    lam: 20.0
    delta: 2.0
    eta: 14.5
    linear_zone: 0.0
  limits:
    max_tilt_deg: 35.0
    min_vertical_accel: 0.2
    max_thrust_frac: 0.9
  attitude_filter:
    omega: 100.0
    zeta: 1.0
  rbf:
    centers:
    - -2.6
    - -1.2
    - 0.0
    - -1.2
    - -2.6
    sigma: 0.2
    input_scale:
    - 1.0
    - 1.0
    w_max: 20.0
    leakage: 0.0
  gftsm:
    k_position: 0.1
    k_attitude: 0.3
    eps: 0.01
    attitude_feedforward: true
  params: {}
