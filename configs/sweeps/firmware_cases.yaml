# The Crazyflie firmware's controllers against quad-mj's on the per-rotor Crazyflie (docs/firmware.md):
# the paper scenario (20 s helix, disturbances d1..d6, 30 % mass drop at 7 s) on models/cf2_rotors under
# effects of the realistic plant one at a time (the cases of robustness.yaml that apply to a 27 g vehicle,
# with its published 72 ms motors), eight controllers: 11 cases x 8 controllers = 88 runs.
# Needs the firmware's bindings (quad-mj firmware build). Run:
#   quad-mj sweep configs/sweeps/firmware_cases.yaml --out runs/firmware_cases --workers 2
base: paper

set:
  model.path: cf2_rotors

cases:
  ideal: {}                                       # ideal motors, exact state
  motor_tau_72ms: {plant.motor_tau: 0.072}        # the Crazyflie's published motor time constant
  motor_tau_20ms: {plant.motor_tau: 0.02}
  wind_3ms_moderate_dryden:
    {plant.motor_tau: 0.072, wind.speed: 3.0, wind.turbulence: moderate, drag.body: true, drag.rotor: true}
  gust_8ms:
    {plant.motor_tau: 0.072, wind.gusts: [{time: 10.0, duration: 1.0, amplitude: 8.0, direction_deg: 0.0}],
     drag.body: true, drag.rotor: true}
  noise_mocap: {plant.motor_tau: 0.072, sensors.preset: mocap}
  noise_onboard: {plant.motor_tau: 0.072, sensors.preset: onboard}
  delay_5ms: {plant.motor_tau: 0.072, sensors.delay_ticks: 5}
  nominal_mass_inertia_minus30:
    {plant.motor_tau: 0.072, controller.nominal.mass_scale: 0.7, controller.nominal.inertia_scale: 0.7}
  nominal_mass_inertia_plus30:
    {plant.motor_tau: 0.072, controller.nominal.mass_scale: 1.3, controller.nominal.inertia_scale: 1.3}
  all_mild:
    {plant.motor_tau: 0.072, wind.speed: 3.0, wind.turbulence: moderate,
     wind.gusts: [{time: 10.0, duration: 1.0, amplitude: 8.0, direction_deg: 0.0}],
     drag.body: true, drag.rotor: true, sensors.preset: mocap, sensors.delay_ticks: 2,
     controller.nominal.mass_scale: 0.7, controller.nominal.inertia_scale: 0.7}

repeat_over:
  controller.name: [gftsm_rbf, gftsm, pid, se3, cf_pid, cf_mellinger, cf_brescianini, cf_lee]
