# The CI recipe's sweep (docs/ci.md): the paper scenario, shortened to 4 s with the mass drop
# at 2 s, flown by GFTSM-RBF and GFTSM over two disturbance scales. 4 runs, a few seconds warm.
base: paper
set:
  sim.duration: 4.0
  events.mass_drop.time: 2.0
grid:
  disturbance.scale: [1.0, 2.0]
repeat_over:
  controller.name: [gftsm_rbf, gftsm]
checks:
  - rmse_z < 10 cm                                            # every run
  - {check: "max rmse_z < 3 cm", where: {controller.name: gftsm_rbf}}
  - {check: "100% z_recovery_time <= 2 s", where: {controller.name: gftsm_rbf}}
