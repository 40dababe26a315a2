<!--
  A Crazyflie 2.0 (Bitcraze, 27 g) with its four rotors as site motors, so the firmware's own
  power distribution and the published PWM-to-thrust map drive it rotor by rotor (the bundled
  cf2 is a net wrench). README.md has the table of every number and where it comes from.

  Frames: MuJoCo world, z up (ENU); body frame x forward, y left, z up (the firmware's).
  Motor numbering as the firmware's power distribution (power_distribution_quadrotor.c):
  M1 front-right (+x, -y), M2 back-right, M3 back-left, M4 front-left, each at ARM_LENGTH
  = 0.046 m from the centre (platform_defaults_cf2.h), 0.046 / sqrt(2) = 0.0325269 m in x and y.
  Actuator i is motor Mi, so the firmware's PWM list maps onto ctrl in order.

  Command: the rotor's thrust, N, 0 .. f(65535) = 0.159715 N with Foerster 2015's map
  f(pwm) = 2.130295e-11 pwm^2 + 1.032633e-6 pwm + 5.484560e-4 (custom numeric
  quad_mj/pwm_to_thrust, coefficients a2 a1 a0; the firmware controllers read it).
  Yaw reaction torque per newton: Foerster 2015's torque fit, 0.005964552 m (its offset
  1.563383e-5 N m is dropped: MuJoCo's gear is linear). M1 and M3 turn the body clockwise
  (gear[5] = -k), M2 and M4 counter-clockwise (+k): the signs the firmware's mixers assume.
  Motors: ideal here, as in the other bundled airframes; the published first-order time constant,
  0.072 s (RotorPy crazyflie_params tau_m), is what plant.motor_tau=0.072 adds (README.md).
-->
<mujoco model="cf2_rotors">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <!-- Physics step 1 ms, as the paper's model (the run config sets it anyway). -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>

  <custom>
    <!-- rotor drag k_r, s/m (quad_mj.drag): Forster 2015 via RotorPy, k_d / (k_eta Omega_hover), as cf2 -->
    <numeric name="quad_mj/rotor_drag" data="0.02627"/>
    <!-- per-rotor thrust (N) of a PWM command 0..65535: a2 pwm^2 + a1 pwm + a0 (Foerster 2015) -->
    <numeric name="quad_mj/pwm_to_thrust" data="2.130295e-11 1.032633e-6 5.484560e-4"/>
  </custom>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" mass="0" density="0"/>
    </default>
    <default class="rotor">
      <general ctrlrange="0 0.15971474"/>
    </default>
  </default>

  <asset>
    <material name="pcb" rgba="0.109 0.184 0.0 1"/>
    <material name="plastic" rgba="0.631 0.659 0.678 1"/>
    <material name="motor" rgba="0.898 0.898 0.898 1"/>
    <material name="prop_ccw" rgba="0.2 0.55 0.95 0.5"/>
    <material name="prop_cw" rgba="0.95 0.45 0.15 0.5"/>
    <material name="nose" rgba="0.9 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="cf2_rotors" pos="0 0 0">
      <freejoint name="root"/>
      <!-- gym-pybullet-drones cf2x.urdf (Landry 2015, Foerster 2015): 0.027 kg, 1.4e-5 1.4e-5 2.17e-5 kg m^2 -->
      <inertial pos="0 0 0" mass="0.027" diaginertia="1.4e-5 1.4e-5 2.17e-5"/>
      <!-- visual only: the X frame, motors and 45 mm props -->
      <geom name="pcb" fluidshape="ellipsoid" class="visual" type="box" size="0.016 0.016 0.0008" material="pcb"/>
      <geom name="battery" fluidshape="ellipsoid" class="visual" type="box" pos="0 0 0.006" size="0.015 0.009 0.004" material="plastic"/>
      <geom name="nose" class="visual" type="sphere" pos="0.016 0 0.002" size="0.002" material="nose"/>
      <geom name="arm1" class="visual" type="capsule" fromto="0 0 0 0.0325269 -0.0325269 0" size="0.0015" material="plastic"/>
      <geom name="arm2" class="visual" type="capsule" fromto="0 0 0 -0.0325269 -0.0325269 0" size="0.0015" material="plastic"/>
      <geom name="arm3" class="visual" type="capsule" fromto="0 0 0 -0.0325269 0.0325269 0" size="0.0015" material="plastic"/>
      <geom name="arm4" class="visual" type="capsule" fromto="0 0 0 0.0325269 0.0325269 0" size="0.0015" material="plastic"/>
      <geom name="motor1" class="visual" type="cylinder" pos="0.0325269 -0.0325269 0.004" size="0.0035 0.005" material="motor"/>
      <geom name="motor2" class="visual" type="cylinder" pos="-0.0325269 -0.0325269 0.004" size="0.0035 0.005" material="motor"/>
      <geom name="motor3" class="visual" type="cylinder" pos="-0.0325269 0.0325269 0.004" size="0.0035 0.005" material="motor"/>
      <geom name="motor4" class="visual" type="cylinder" pos="0.0325269 0.0325269 0.004" size="0.0035 0.005" material="motor"/>
      <geom name="prop1" class="visual" type="cylinder" pos="0.0325269 -0.0325269 0.010" size="0.0225 0.0005" material="prop_cw"/>
      <geom name="prop2" class="visual" type="cylinder" pos="-0.0325269 -0.0325269 0.010" size="0.0225 0.0005" material="prop_ccw"/>
      <geom name="prop3" class="visual" type="cylinder" pos="-0.0325269 0.0325269 0.010" size="0.0225 0.0005" material="prop_cw"/>
      <geom name="prop4" class="visual" type="cylinder" pos="0.0325269 0.0325269 0.010" size="0.0225 0.0005" material="prop_ccw"/>
      <!-- rotor sites in the rotor plane at the centre's height (the firmware's mixer ignores the offset) -->
      <site name="rotor1" pos="0.0325269 -0.0325269 0" size="0.002"/>
      <site name="rotor2" pos="-0.0325269 -0.0325269 0" size="0.002"/>
      <site name="rotor3" pos="-0.0325269 0.0325269 0" size="0.002"/>
      <site name="rotor4" pos="0.0325269 0.0325269 0" size="0.002"/>
    </body>
  </worldbody>

  <actuator>
    <general name="motor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.005964552"/>
    <general name="motor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.005964552"/>
    <general name="motor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.005964552"/>
    <general name="motor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.005964552"/>
  </actuator>

  <keyframe>
    <!-- hover at 1 m: each rotor m g / 4 = 0.027 * 9.81 / 4 = 0.0662175 N (PWM 36344) -->
    <key name="hover" qpos="0 0 1 1 0 0 0" ctrl="0.0662175 0.0662175 0.0662175 0.0662175"/>
  </keyframe>
</mujoco>
