# Authority study: the Skydio X2 (models/x2) with its thrust limits and its inertia scaled,
# so that thrust-to-weight spans 1.5-5 and roll/pitch authority at hover 20-400 rad/s^2,
# on the paper's scenario (helix, d1..d6, 30 % mass drop at 7 s), both controllers, the
# default config (no per-airframe setting). The map: docs/airframes.md.
# Run:  quad-mj sweep configs/sweeps/authority.yaml --out runs/authority --batch 8
#       python scripts/authority_map.py runs/authority
base: paper

set:
  model.path: x2

grid:
  model.thrust_scale: [0.375, 0.5, 0.625, 0.75, 1.0, 1.25]        # T/W 1.5, 2, 2.5, 3, 4, 5
  model.inertia_scale: [0.16, 0.32, 0.64, 1.0, 1.6, 2.0, 3.2]    # authority ~400 ... 20 rad/s^2

repeat_over:
  controller.name: [gftsm_rbf, gftsm]
