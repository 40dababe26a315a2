# Monte Carlo of docs/firmware.md: robustness_mc.yaml's draws of the realistic plant on the per-rotor
# Crazyflie (models/cf2_rotors), the motor time constant drawn around the published 72 ms, the eight
# controllers on the same draws (paired): 30 draws x 8 controllers = 240 runs.
# Needs the firmware's bindings (quad-mj firmware build). Run:
#   quad-mj sweep configs/sweeps/firmware_mc.yaml --out runs/firmware_mc --workers 2
base: paper

set:
  model.path: cf2_rotors
  drag.body: true
  drag.rotor: true

random:
  samples: 30
  seed: 12
  params:
    plant.motor_tau: {uniform: [0.005, 0.1]}               # s, around the published 0.072 s
    wind.speed: {uniform: [0.0, 3.0]}                      # m/s (a 27 g vehicle)
    wind.direction_deg: {uniform: [0.0, 360.0]}
    wind.turbulence: {choice: [none, light, moderate]}
    wind.gusts[0].amplitude: {uniform: [0.0, 4.0]}         # m/s, one 1-cosine gust
    wind.gusts[0].time: {uniform: [2.0, 18.0]}             # s
    wind.gusts[0].duration: {uniform: [0.5, 2.0]}          # s
    wind.gusts[0].direction_deg: {uniform: [0.0, 360.0]}
    sensors.preset: {choice: [none, mocap, onboard]}
    sensors.delay_ticks: {integers: [0, 5]}                # control ticks (1 kHz: ms)
    controller.nominal.mass_scale: {uniform: [0.7, 1.3]}
    controller.nominal.inertia_scale: {uniform: [0.7, 1.3]}
    sim.seed: {integers: [0, 1000000]}

repeat_over:
  controller.name: [gftsm_rbf, gftsm, pid, se3, cf_pid, cf_mellinger, cf_brescianini, cf_lee]
