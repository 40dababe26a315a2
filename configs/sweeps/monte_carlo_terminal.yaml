# The Monte Carlo study of monte_carlo.yaml (the same 100 draws: same seed, same keys) on the
# genuinely terminal position loop of configs/paper_terminal.yaml (beta_1 = 0.02), GFTSM-RBF only.
# Run:  quad-mj sweep configs/sweeps/monte_carlo_terminal.yaml --out runs/mc_terminal --batch 8
# README (errata table) compares it with the default's GFTSM-RBF column.
base: paper_terminal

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

set:
  controller.name: gftsm_rbf
