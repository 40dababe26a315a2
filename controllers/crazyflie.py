"""The Crazyflie firmware's own controllers: ``cf_pid``, ``cf_mellinger``, ``cf_brescianini``, ``cf_lee``.

Bitcraze's C code (crazyflie-firmware, GPL-3.0; built on the user's machine by ``quad-mj
firmware build``, never shipped with quad-mj: docs/firmware.md) runs in quad-mj's loop through
its SWIG bindings, one fresh copy of the library per run (:mod:`quad_mj.firmware.bindings`).
Each control tick (the firmware's 1 kHz stabilizer step; ``sim.control_hz`` must be 1000):

* ``state_t`` from quad-mj's exact state: position (m) and velocity (m/s, world), attitude in
  degrees with the pitch negated (the firmware's legacy convention), the attitude quaternion
  (xyzw, body to world). **quad-mj's exact state replaces the firmware's estimator** (its
  complementary filter or Kalman filter): a user who wants the estimator in the loop would run
  ``kalmanCorePredict``/``kalmanCoreUpdate...`` of the same bindings on quad-mj's sensor model
  (``sensors:``) and fill ``state_t`` from ``kalmanCoreExternalizeState`` here instead;
* ``sensorData_t``: gyro = quad-mj's exact body rates in deg/s (again in place of the IMU and
  its filters); the accelerometer (used by the firmware only for logging) reads 1 g on body z;
* ``setpoint_t`` as the firmware's full-state commander fills it from quad-mj's reference:
  position, velocity and acceleration ``modeAbs`` (world), yaw ``modeAbs`` in degrees with its
  rate in deg/s; roll and pitch ``modeDisable``;
* ``tick`` counts 1 kHz steps from 0 (so the firmware's position loops run on ``tick % 10 ==
  0``, at 100 Hz, as on the vehicle);
* the controller's ``control_t`` goes through the firmware's ``powerDistribution`` and
  ``powerDistributionCap`` to four uint16 PWMs (motors M1..M4);
* each PWM becomes its rotor's thrust by the airframe's map (the MJCF custom numeric
  ``quad_mj/pwm_to_thrust``, coefficients a2 a1 a0: ``f = a2 pwm^2 + a1 pwm + a0`` N; or
  ``controller.params.pwm_to_thrust``), clipped to the rotor's range, and quad-mj's protocol
  output is the wrench of those thrusts (``alloc @ f``), which the mixer maps back to the same
  thrusts (its inverse is exact for four rotors inside their limits).

The airframe must be a Crazyflie-layout quad: four rotors M1 front-right, M2 back-right, M3
back-left, M4 front-left, M1 and M3 turning the body clockwise (``models/cf2_rotors``).
Logged attitude reference (``roll_d``, ``pitch_d``, ``yaw_d``): the tilt of the reference's
feed-forward thrust direction ``a_ref + g e3`` and the reference yaw (the firmware's internal
attitude setpoints are not exposed by all four controllers).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from quad_mj.cfgbase import check
from quad_mj.controllers.base import Controller, register
from quad_mj.errors import ConfigError

if TYPE_CHECKING:
    from quad_mj.airframe import Airframe
    from quad_mj.config import ControllerCfg
    from quad_mj.types import RefSample, State

__all__ = ["FirmwareController", "FirmwareParams", "CfPid", "CfMellinger", "CfBrescianini", "CfLee", "pwm_map",
           "FIRMWARE_HZ", "LAYOUT"]

FIRMWARE_HZ = 1000.0
"""The firmware's stabilizer rate, Hz (RATE_MAIN_LOOP): one controller call per tick."""
LAYOUT = np.array([[-1, -1, 1, 1], [-1, 1, 1, -1], [-1, 1, -1, 1]])
"""Signs of (tau_x, tau_y, tau_z) per unit thrust of M1..M4 that the firmware's mixers assume."""
_DEG = 180.0 / math.pi


@dataclasses.dataclass
class FirmwareParams:
    """``controller.params`` of the firmware controllers."""

    pwm_to_thrust: list[float] | None = None
    """Per-rotor thrust of a PWM command, coefficients [a2, a1, a0] of ``a2 pwm^2 + a1 pwm + a0`` N
    (default: the MJCF's custom numeric ``quad_mj/pwm_to_thrust``)."""
    mass: float | None = None
    """The mass cf_mellinger and cf_lee are told (their ``mass`` parameter), kg (default: the
    airframe's nominal mass; the firmware's own default is CF_MASS, 0.029 kg for a Crazyflie 2.1).
    cf_pid works from a hover thrust and cf_brescianini from the compiled-in CF_MASS."""

    def validate(self, path: str) -> None:
        if self.pwm_to_thrust is not None:
            c = self.pwm_to_thrust
            check(len(c) == 3 and all(math.isfinite(v) for v in c), f"{path}.pwm_to_thrust",
                  f"needs 3 finite coefficients [a2, a1, a0], got {c}")
            top = c[0] * 65535.0**2 + c[1] * 65535.0 + c[2]
            check(top > 0, f"{path}.pwm_to_thrust", f"gives no thrust at full PWM ({top:g} N)")
        if self.mass is not None:
            check(math.isfinite(self.mass) and 0 < self.mass <= 10, f"{path}.mass",
                  f"must be in (0, 10] kg, got {self.mass}")


def pwm_map(airframe: Airframe, params: FirmwareParams | None, key: str = "controller.params.pwm_to_thrust") -> \
        tuple[float, float, float]:
    """(a2, a1, a0) of the PWM-to-thrust map: ``params.pwm_to_thrust``, else the airframe MJCF's
    custom numeric ``quad_mj/pwm_to_thrust``.

    Raises:
      ConfigError: neither gives one (names both places).
    """
    if params is not None and params.pwm_to_thrust is not None:
        a2, a1, a0 = (float(v) for v in params.pwm_to_thrust)
        return a2, a1, a0
    import mujoco

    data = None
    try:
        m = mujoco.MjModel.from_xml_path(airframe.source)
        data = m.numeric("quad_mj/pwm_to_thrust").data
    except (KeyError, ValueError, OSError):
        pass
    if data is None or len(data) != 3:
        raise ConfigError(f"{key}: airframe '{airframe.source}' has no custom numeric 'quad_mj/pwm_to_thrust' "
                          "(3 values a2 a1 a0); set the key or fly models/cf2_rotors")
    return float(data[0]), float(data[1]), float(data[2])


def check_layout(airframe: Airframe, name: str) -> None:
    """Refuse an airframe that is not four rotors in the firmware's M1..M4 layout (one line naming the model)."""
    ok = airframe.nu == 4 and airframe.style == "rotors"
    if ok:
        signs = np.sign(np.where(np.abs(airframe.alloc[1:]) > 1e-12, airframe.alloc[1:], 0.0))
        ok = bool(np.array_equal(signs, LAYOUT))
    if not ok:
        raise ConfigError(f"controller.name: {name} drives the Crazyflie's four rotors (M1 front-right, M2 back-right, "
                          f"M3 back-left, M4 front-left, M1 and M3 turning the body clockwise); airframe "
                          f"'{airframe.source}' is not laid out so (fly models/cf2_rotors)")


class FirmwareController(Controller):
    """One firmware controller through the bindings (see the module docstring); subclasses name the C call."""

    Params: ClassVar[type | None] = FirmwareParams
    init_fn: ClassVar[str] = ""
    """The firmware's init function (``controllerPidInit``...)."""

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: Any = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        if abs(dt * FIRMWARE_HZ - 1.0) > 1e-9:
            raise ConfigError(f"sim.control_hz: {self.name} runs at the firmware's {FIRMWARE_HZ:g} Hz stabilizer rate, "
                              f"got {1.0 / dt:g} Hz (set sim.control_hz=1000)")
        check_layout(airframe, self.name)
        self.a2, self.a1, self.a0 = pwm_map(airframe, self.params)
        self.lo, self.hi = airframe.lo.copy(), airframe.hi.copy()
        self.alloc = airframe.alloc.copy()
        self.g = airframe.gravity
        self.mass = self.params.mass if self.params is not None and self.params.mass is not None else airframe.mass
        self.pwm = np.zeros(4)
        """Last PWM per motor M1..M4 (0..65535)."""
        self.thrusts = np.zeros(4)
        """Last rotor thrusts, N."""
        self.capped = False
        """Whether powerDistributionCap had to lower the motors at the last tick."""
        self.cf: Any = None
        self.reset()

    def reset(self) -> None:
        """A fresh firmware image (its statics at boot values), the controller initialised, new structs."""
        from quad_mj.firmware.bindings import fresh

        cf = self.cf = fresh()
        self.control, self.setpoint = cf.control_t(), cf.setpoint_t()
        self.sensors, self.fw_state = cf.sensorData_t(), cf.state_t()
        self.uncapped, self.motors = cf.motors_thrust_uncapped_t(), cf.motors_thrust_pwm_t()
        for s in (self.control, self.setpoint, self.sensors, self.fw_state, self.uncapped, self.motors):
            s.thisown = False  # the firmware's structs have no SWIG destructor: never freed (a few hundred bytes)
        sp = self.setpoint
        sp.mode.x = sp.mode.y = sp.mode.z = cf.modeAbs
        sp.mode.yaw = cf.modeAbs
        sp.mode.roll = sp.mode.pitch = cf.modeDisable
        sp.mode.quat = cf.modeDisable
        self.sensors.acc.z = 1.0
        self.init_controller()
        self.pwm[:] = 0.0
        self.thrusts[:] = 0.0

    def init_controller(self) -> None:
        """Call the firmware's init for this controller (subclasses with a ``self`` struct override)."""
        getattr(self.cf, self.init_fn)()

    def call(self, tick: int) -> None:
        """The firmware controller's call for ``tick`` (subclasses)."""
        raise NotImplementedError

    def fill(self, state: State, ref: RefSample) -> None:
        """quad-mj's state and reference into the firmware's structs, in its units (module docstring)."""
        st, se, sp = self.fw_state, self.sensors, self.setpoint
        st.position.x, st.position.y, st.position.z = state.x, state.y, state.z
        st.velocity.x, st.velocity.y, st.velocity.z = state.vx, state.vy, state.vz
        st.attitude.roll = state.roll * _DEG
        st.attitude.pitch = -state.pitch * _DEG  # legacy: the firmware's pitch is nose up
        st.attitude.yaw = state.yaw * _DEG
        q = st.attitudeQuaternion
        q.x, q.y, q.z, q.w = state.qx, state.qy, state.qz, state.qw
        g = se.gyro
        g.x, g.y, g.z = state.p * _DEG, state.q * _DEG, state.r * _DEG
        sp.position.x, sp.position.y, sp.position.z = ref.x, ref.y, ref.z
        sp.velocity.x, sp.velocity.y, sp.velocity.z = ref.vx, ref.vy, ref.vz
        sp.acceleration.x, sp.acceleration.y, sp.acceleration.z = ref.ax, ref.ay, ref.az
        sp.attitude.yaw = ref.yaw * _DEG
        sp.attitudeRate.yaw = ref.yaw_rate * _DEG

    def update(self, t: float, state: State, ref: RefSample) -> None:
        self.fill(state, ref)
        cf = self.cf
        self.call(int(round(t * FIRMWARE_HZ)))
        cf.powerDistribution(self.control, self.uncapped)
        self.capped = bool(cf.powerDistributionCap(self.uncapped, self.motors))
        m = self.motors.motors
        pwm, f = self.pwm, self.thrusts
        pwm[0], pwm[1], pwm[2], pwm[3] = m.m1, m.m2, m.m3, m.m4
        for i in range(4):
            u = pwm[i]
            f[i] = min(max(self.a2 * u * u + self.a1 * u + self.a0, self.lo[i]), self.hi[i])
        A = self.alloc
        self.ut = float(A[0] @ f)
        self.tx, self.ty, self.tz = float(A[1] @ f), float(A[2] @ f), float(A[3] @ f)
        ax, ay, az = ref.ax, ref.ay, ref.az + self.g
        cy, sy = math.cos(ref.yaw), math.sin(ref.yaw)
        self.yaw_d = ref.yaw
        self.pitch_d = math.atan2(ax * cy + ay * sy, az)
        self.roll_d = math.atan2(ax * sy - ay * cy, math.hypot(ax * cy + ay * sy, az))

    def diagnostics(self) -> dict[str, Any]:
        return {"pwm": self.pwm.tolist(), "rotor_thrust": self.thrusts.tolist(), "capped": self.capped}


@register("cf_pid")
class CfPid(FirmwareController):
    """The firmware's cascaded PID (``controllerPid``: position/velocity PID at 100 Hz, attitude and rate PID at
    500 Hz; legacy 0..65535 thrust and int16 torques). Its gains and hover thrust are the firmware's defaults."""

    init_fn = "controllerPidInit"

    def call(self, tick: int) -> None:
        self.cf.controllerPid(self.control, self.setpoint, self.sensors, self.fw_state, tick)


class _WithSelf(FirmwareController):
    """A firmware controller with a ``self`` struct (Mellinger, Lee): the mass set from the config."""

    self_type: ClassVar[str] = ""

    def init_controller(self) -> None:
        self.me = getattr(self.cf, self.self_type)()
        self.me.thisown = False
        getattr(self.cf, self.init_fn)(self.me)
        self.me.mass = self.mass


@register("cf_mellinger")
class CfMellinger(_WithSelf):
    """Mellinger & Kumar's minimum-snap-tracking controller as the firmware has it (``controllerMellinger``,
    position loop at 100 Hz inside a 500 Hz attitude loop; legacy thrust via ``massThrust``)."""

    init_fn, self_type = "controllerMellingerInit", "controllerMellinger_t"

    def call(self, tick: int) -> None:
        self.cf.controllerMellinger(self.me, self.control, self.setpoint, self.sensors, self.fw_state, tick)


@register("cf_lee")
class CfLee(_WithSelf):
    """Lee, Leok & McClamroch's geometric SE(3) controller as the firmware has it (``controllerLee``; force and
    torque in SI through the firmware's force-torque power distribution)."""

    init_fn, self_type = "controllerLeeInit", "controllerLee_t"

    def call(self, tick: int) -> None:
        self.cf.controllerLee(self.me, self.control, self.setpoint, self.sensors, self.fw_state, tick)


@register("cf_brescianini")
class CfBrescianini(FirmwareController):
    """Brescianini, Hehn & D'Andrea's nonlinear quadrocopter attitude control with its position loop
    (``controllerBrescianini``; newtons and N m through the force-torque power distribution; mass CF_MASS)."""

    init_fn = "controllerBrescianiniInit"

    def call(self, tick: int) -> None:
        self.cf.controllerBrescianini(self.control, self.setpoint, self.sensors, self.fw_state, tick)
