# Monte Carlo study: GFTSM-RBF vs GFTSM over random disturbances and mass drops.
# 100 random draws x 2 controllers = 200 runs of the paper's 20 s helix scenario.
# Run:  quad-mj sweep configs/sweeps/monte_carlo.yaml --out /tmp/mc --plot
# Both controllers see the same draws (repeat_over), so every draw is a paired comparison.
base: paper

random:
  samples: 100
  seed: 2023
  params:
    disturbance.phase:            # p_k of d_k = scale * a_k sin(w_k t + p_k), one per channel d1..d6
      uniform_vector: {size: 6, range: [0.0, 6.283185307179586]}   # [0, 2 pi)
    disturbance.scale:            # 0.5x to 2x the paper's amplitudes
      uniform: [0.5, 2.0]
    events.mass_drop.fraction:    # lose 10-40 % of the mass (the paper: 30 %)
      uniform: [0.1, 0.4]
    events.mass_drop.time:        # s (the paper: 7 s)
      uniform: [3.0, 15.0]

repeat_over:
  controller.name: [gftsm_rbf, gftsm]
