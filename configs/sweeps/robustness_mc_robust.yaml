# The realistic Monte Carlo (robustness_mc.yaml: the same 200 draws, seed 12) flown by GFTSM-RBF with the
# actuator rule (the default) and by gftsm_rbf_robust (configs/robust.yaml), paired:
# 200 draws x 2 controllers = 400 runs (docs/robustness.md, "GFTSM-RBF for real plants").
# Run:  quad-mj sweep configs/sweeps/robustness_mc_robust.yaml --out runs/robustness_mc_robust --workers 2 --batch 8
# Body and rotor drag are on in every run (the air acts only through them); sim.seed draws the
# turbulence and noise realizations.
base: paper

set:
  drag.body: true
  drag.rotor: true

random:
  samples: 200
  seed: 12
  params:
    plant.motor_tau: {uniform: [0.0, 0.05]}                # s, ideal to 50 ms
    wind.speed: {uniform: [0.0, 6.0]}                      # m/s
    wind.direction_deg: {uniform: [0.0, 360.0]}
    wind.turbulence: {choice: [none, light, moderate]}
    wind.gusts[0].amplitude: {uniform: [0.0, 8.0]}         # m/s, one 1-cosine gust
    wind.gusts[0].time: {uniform: [2.0, 18.0]}             # s
    wind.gusts[0].duration: {uniform: [0.5, 2.0]}          # s
    wind.gusts[0].direction_deg: {uniform: [0.0, 360.0]}
    sensors.preset: {choice: [none, mocap, onboard]}
    sensors.delay_ticks: {integers: [0, 5]}                # control ticks (1 kHz: ms)
    controller.nominal.mass_scale: {uniform: [0.7, 1.3]}
    controller.nominal.inertia_scale: {uniform: [0.7, 1.3]}
    sim.seed: {integers: [0, 1000000]}

repeat_over:
  controller.name: [gftsm_rbf, gftsm_rbf_robust]
