# A genuinely terminal position loop: configs/paper.yaml with beta_1 = 0.02 (the paper prints 1.4,
# the default uses 0), delta_1 = 0 and no boundary layer, so s = e' + alpha e + beta sig(e)^{3/7}
# on x, y, z. beta_1 = 1.4 is unstable in hover from round-off; 0.2 keeps a small limit cycle;
# 0.05 tracks the paper scenario but failed 3 of the 100 Monte Carlo draws; 0.02 failed none
# (README errata). Run: quad-mj compare paper_terminal --out runs/terminal
#      quad-mj sweep configs/sweeps/monte_carlo_terminal.yaml --out runs/mc_terminal --batch 8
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
    beta: 0.02
    q: 3.0
    r: 7.0
    lam: 10.0
    delta: 0.0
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
    - 1.2
    - 2.6
    sigma: 2.0
    input_scale:
    - 1.0
    - 1.0
    w_max: 20.0
    leakage: 0.0
    eta_scale: 1.0
  gftsm:
    k_position: 0.06
    k_attitude: 0.3
    eps: 0.01
    attitude_feedforward: false
  params: {}
