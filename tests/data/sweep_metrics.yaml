# A small Monte Carlo for tests/integration/test_sweep_metrics.py: 2 draws x 2 cases x 2 controllers of a 4 s
# helix with a mass drop (two stretches of the streaming runner, so every sum is split once);
# the "boxed" case leaves a low box and diverges.
base: paper
set:
  sim.duration: 4.0
cases:
  free: {}
  boxed: {sim.box_max: [50.0, 50.0, 0.3]}
random:
  samples: 2
  seed: 7
  params:
    disturbance.scale: {uniform: [0.5, 2.0]}
    events.mass_drop.time: {uniform: [1.5, 3.5]}
    events.mass_drop.fraction: {uniform: [0.1, 0.4]}
repeat_over:
  controller.name: [gftsm_rbf, gftsm]
