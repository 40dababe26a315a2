# What decides GFTSM-RBF's result: the RBF network's settings on the paper scenario and under
# twice the paper's disturbances. 6 widths x 3 centre sets x 5 adaptation rates x 3 projection
# radii x 2 disturbance scales = 540 runs of the 20 s helix with the 30 % mass drop at 7 s.
# Run:  quad-mj sweep configs/sweeps/rbf_sensitivity.yaml --out runs/rbf_sens --batch 8
#       python scripts/rbf_sensitivity_plot.py runs/rbf_sens --out docs/rbf_sensitivity.png
# README (errata table) and docs/rbf_sensitivity.md: the result and the decision on sigma.
base: paper

set:
  controller.name: gftsm_rbf

grid:
  controller.rbf.sigma: [0.2, 0.5, 1.0, 2.0, 4.0, 8.0]     # the paper: 0.2; default 2.0
  controller.rbf.centers:                                  # unit j at (c_j, c_j); default: 5
    - [-2.6, 0.0, 2.6]
    - [-2.6, -1.2, 0.0, 1.2, 2.6]
    - [-2.6, -1.95, -1.3, -0.65, 0.0, 0.65, 1.3, 1.95, 2.6]
  controller.rbf.eta_scale: [0.1, 0.316, 1.0, 3.16, 10.0]  # x (eta_1, eta_2) = x (10.5, 14.5)
  controller.rbf.w_max: [5.0, 20.0, 80.0]                  # projection radius; default 20

repeat_over:
  disturbance.scale: [1.0, 2.0]                            # the paper's d1..d6, and twice them
