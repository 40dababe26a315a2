# The paper's simulation study (Ma, Han, Ding 2023, Section 3), as quad-mj runs it by default.
# Every number of the paper is here with where it comes from; "errata" points to the README's
# errata table (which follows ../shared/design/errata.md) where a value was resolved or changed.

sim:
  duration: 20.0            # s (errata: the paper gives none)
  physics_hz: 1000.0        # 1 ms physics step (errata)
  control_hz: 1000.0        # controller at the physics rate
  log_every: 1              # log every control tick
  integrator: euler         # MuJoCo's semi-implicit Euler; rk4 also works (tests check both)
  initial_position: [0.0, 0.0, 0.0]   # m; the paper: initial state [0, 0, 0] m
  initial_yaw: 0.0                    # rad; the paper: [0, 0, 0] rad
  # no world box (sim.box_min, sim.box_max): a run diverges when it is farther than verdict.diverge_error from the reference
  seed: 0

model:
  path: paper_quad          # models/paper_quad: Table 1's mass, inertia, l; Section 2.1's allocation
  body: null

plant:
  gyroscopic: true          # rotor gyroscopic torque from Table 1's I_r = 0.0028, Omega_r = 1

trajectory:                 # errata: the paper gives no reference; the project's helix
  kind: helix
  helix:
    radius: 1.0             # x_d = sin(0.5 t)
    omega: 0.5              # rad/s
    center: [0.0, 1.0, 0.0] # y_d = 1 - cos(0.5 t)
    climb_rate: 0.1         # z_d = 0.1 t, m/s
    yaw_amplitude: 0.5      # psi_d = 0.5 sin(0.5 t), rad
    yaw_omega: 0.5          # rad/s

disturbance:                # Section 3: d1 = d2 = d3 = 0.2 sin(4t), d4 = d5 = d6 = 0.06 cos(4t)
  enabled: true
  scale: 1.0
  amplitude: [0.2, 0.2, 0.2, 0.06, 0.06, 0.06]   # rad/s^2 (d1..d3), m/s^2 (d4..d6)
  omega: [4.0, 4.0, 4.0, 4.0, 4.0, 4.0]          # rad/s
  phase: [0.0, 0.0, 0.0, 1.5707963267948966, 1.5707963267948966, 1.5707963267948966]  # cos = sin(. + pi/2)

events:
  mass_drop:                # Section 3: "seven seconds after ... the weight was suddenly reduced by 30 %"
    enabled: true
    time: 7.0               # s
    fraction: 0.3
    scale_inertia: false    # a payload at the CoM: inertia unchanged

controller:
  name: gftsm_rbf           # the paper's controller; `gftsm` is the baseline
  module: null
  position:                 # x, y, z: the paper's set 1 (errata: the slower set on the outer loop)
    alpha: 4.5              # alpha_1
    beta: 0.0               # the paper's beta_1 = 1.4 makes the cascade limit-cycle (README, errata); 0 here
    q: 3.0                  # q_1
    r: 7.0                  # r_1
    lam: 10.0               # lambda_1
    delta: 0.0              # not in the paper (errata); 0: any delta > 0 limit-cycles the outer loop too
    eta: 10.5               # eta_1
    linear_zone: 0.0
  attitude:                 # roll, pitch, yaw: the paper's set 2 (the faster set on the inner loop)
    alpha: 8.2              # alpha_2
    beta: 2.5               # beta_2
    q: 3.5                  # q_2
    r: 7.5                  # r_2
    lam: 20.0               # lambda_2 (acceleration units, errata)
    delta: 2.0              # not in the paper (errata): project choice
    eta: 14.5               # eta_2
    linear_zone: 0.0
  limits:                   # errata: real vehicles need tilt and thrust limits
    max_tilt_deg: 35.0
    min_vertical_accel: 0.2 # U6 + g >= 0.2 g
    max_thrust_frac: 0.9    # U_t <= 0.9 * max collective thrust
  attitude_filter:          # derivatives of phi_d, theta_d (the paper gives none)
    omega: 100.0            # rad/s
    zeta: 1.0
  rbf:
    centers: [-2.6, -1.2, 0.0, 1.2, 2.6]   # n = 5; the paper prints [-2.6, -1.2, 0, -1.2, -2.6] (errata)
    sigma: 2.0              # the paper's sigma = 0.2 barely overlaps (errata); 2.0 here
    input_scale: [1.0, 1.0] # network input (s, x_kd)
    w_max: 20.0             # weight projection radius
    leakage: 0.0
    eta_scale: 1.0          # multiplies eta_1, eta_2 (the sensitivity sweep varies it)
  gftsm:                    # the baseline's robust term (errata: the paper's ref. [19] is not reproduced)
    k_position: 0.06        # = |d4..d6|, the paper's bound (0.1: configs/paper_baseline_margin.yaml, README)
    k_attitude: 0.3         # >= |d1..d3| = 0.2 rad/s^2
    eps: 0.01               # bound of the singular term's |e|
    attitude_feedforward: false  # phi_d'', theta_d'' in u_eq: off, see controllers/gftsm.py
  params: {}

verdict:                    # when a flight is tracked, lost or diverged (not in the paper; docs/verdicts.md)
  max_error: 0.5            # m: |pos - pos_ref| above this for `hold` seconds is lost
  hold: 1.0                 # s
  max_saturation: 0.9       # an actuator at a limit in > 90 % of a `hold`-long window is lost
  start_after: 0.0          # s: judged from t = 0 (the paper starts on the reference)
  diverge_error: 50.0       # m from the reference: the run stops as diverged
