# Where each built-in controller holds over motor time constant x thrust-to-weight (docs/airframes.md,
# "The motor map"): the Skydio X2 (models/x2) with its thrust limits scaled (T/W 1.5, 2, 3, 4) and
# first-order motors of 0-80 ms, the paper scenario, the default config (with the actuator rule).
# A coarse grid: 5 x 4 x 4 controllers = 80 runs.
# Run:  quad-mj sweep configs/sweeps/motor_map.yaml --out runs/motor_map --batch 10
#       python scripts/motor_map.py runs/motor_map
base: paper

set:
  model.path: x2

grid:
  plant.motor_tau: [0.0, 0.02, 0.04, 0.06, 0.08]        # s
  model.thrust_scale: [0.375, 0.5, 0.75, 1.0]           # T/W 1.5, 2, 3, 4

repeat_over:
  controller.name: [gftsm_rbf, gftsm, pid, se3]
