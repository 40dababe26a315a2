"""The Crazyflie firmware's own controllers: ``cf_pid``, ``cf_mellinger``, ``cf_brescianini``, ``cf_lee``.

Bitcraze's C code (crazyflie-firmware, GPL-3.0; built on the user's machine by ``quad-mj
firmware build``, never shipped with quad-mj: docs/firmware.md) runs in quad-mj's loop, one
fresh copy of the library per run (:mod:`quad_mj.firmware.bindings`).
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

Two paths run the same C code. The registered controllers (:class:`CfPid`, ...) are compiled:
their kernel :func:`cf_tick` keeps the firmware's structs as raw bytes in the workspace (offsets
from a C probe against the tree's headers, :func:`quad_mj.firmware.compiled.struct_layout`) and
calls the functions of the run's own library copy by address from the runner's compiled step, so
they run solo, batched and in sweeps with no Python per tick. :class:`FirmwareController` and its
subclasses (:class:`PythonPid`, ...) fill the same structs through the SWIG bindings: the oracle
the compiled path is tested against, bit for bit (``tests/integration/test_firmware.py``).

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
from quad_mj.controllers.base import CompiledController, Controller, register
from quad_mj.controllers.ccall import call_cap, call_ctrl5, call_ctrl6, call_pd
from quad_mj.errors import ConfigError
from quad_mj.jit import njit
from quad_mj.types import (
    R_AX,
    R_AY,
    R_AZ,
    R_VX,
    R_VY,
    R_VZ,
    R_X,
    R_Y,
    R_YAW,
    R_YAW_RATE,
    R_Z,
    S_P,
    S_PITCH,
    S_Q,
    S_QW,
    S_QX,
    S_QY,
    S_QZ,
    S_R,
    S_ROLL,
    S_T,
    S_VX,
    S_VY,
    S_VZ,
    S_X,
    S_Y,
    S_YAW,
    S_Z,
)
from quad_mj.workspace import Field, Workspace

if TYPE_CHECKING:
    from quad_mj.config import ControllerCfg
    from quad_mj.types import RefSample, State
    from quad_mj.vehicle.airframe import Airframe

__all__ = ["FirmwareController", "FirmwareParams", "CompiledFirmware", "CfPid", "CfMellinger", "CfBrescianini",
           "CfLee", "PythonPid", "PythonMellinger", "PythonBrescianini", "PythonLee", "cf_tick", "pwm_map",
           "FIRMWARE_HZ", "LAYOUT", "CF_WS"]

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


def check_setup(c: Controller, airframe: Airframe, dt: float) -> float:
    """Refuse a control rate other than the firmware's 1 kHz and a non-Crazyflie airframe (one line naming the
    key or the model); the mass Mellinger and Lee are told, kg (``controller.params.mass`` or the airframe's)."""
    if abs(dt * FIRMWARE_HZ - 1.0) > 1e-9:
        raise ConfigError(f"sim.control_hz: {c.name} runs at the firmware's {FIRMWARE_HZ:g} Hz stabilizer rate, "
                          f"got {1.0 / dt:g} Hz (set sim.control_hz=1000)")
    check_layout(airframe, c.name)
    p = c.params
    return float(p.mass) if p is not None and p.mass is not None else airframe.mass


class FirmwareController(Controller):
    """One firmware controller through the bindings (see the module docstring); subclasses name the C call."""

    Params: ClassVar[type | None] = FirmwareParams
    init_fn: ClassVar[str] = ""
    """The firmware's init function (``controllerPidInit``...)."""

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: Any = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        self.mass = check_setup(self, airframe, dt)
        self.a2, self.a1, self.a0 = pwm_map(airframe, self.params)
        self.lo, self.hi = airframe.lo.copy(), airframe.hi.copy()
        self.alloc = airframe.alloc.copy()
        self.g = airframe.gravity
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
        self.call(int(round(state.t * FIRMWARE_HZ)))
        cf.powerDistribution(self.control, self.uncapped)
        self.capped = bool(cf.powerDistributionCap(self.uncapped, self.motors))
        m = self.motors.motors
        pwm, f = self.pwm, self.thrusts
        pwm[0], pwm[1], pwm[2], pwm[3] = m.m1, m.m2, m.m3, m.m4
        for i in range(4):
            u = pwm[i]
            f[i] = min(max(self.a2 * u * u + self.a1 * u + self.a0, self.lo[i]), self.hi[i])
        A = self.alloc  # sums in the kernel's order (bit-identical to cf_tick)
        w = [A[r, 0] * f[0] + A[r, 1] * f[1] + A[r, 2] * f[2] + A[r, 3] * f[3] for r in range(4)]
        self.ut, self.tx, self.ty, self.tz = (float(v) for v in w)
        ax, ay, az = ref.ax, ref.ay, ref.az + self.g
        cy, sy = math.cos(ref.yaw), math.sin(ref.yaw)
        self.yaw_d = ref.yaw
        self.pitch_d = math.atan2(ax * cy + ay * sy, az)
        self.roll_d = math.atan2(ax * sy - ay * cy, math.sqrt((ax * cy + ay * sy) ** 2 + az * az))

    def diagnostics(self) -> dict[str, Any]:
        return {"pwm": self.pwm.tolist(), "rotor_thrust": self.thrusts.tolist(), "capped": self.capped}


class PythonPid(FirmwareController):
    """``controllerPid`` through the bindings (the oracle of :class:`CfPid`): the firmware's cascaded PID
    (position/velocity PID at 100 Hz, attitude and rate PID at 500 Hz; legacy 0..65535 thrust and int16
    torques), its gains and hover thrust the firmware's defaults."""

    name = "cf_pid"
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


class PythonMellinger(_WithSelf):
    """``controllerMellinger`` through the bindings (the oracle of :class:`CfMellinger`)."""

    name = "cf_mellinger"
    init_fn, self_type = "controllerMellingerInit", "controllerMellinger_t"

    def call(self, tick: int) -> None:
        self.cf.controllerMellinger(self.me, self.control, self.setpoint, self.sensors, self.fw_state, tick)


class PythonLee(_WithSelf):
    """``controllerLee`` through the bindings (the oracle of :class:`CfLee`)."""

    name = "cf_lee"
    init_fn, self_type = "controllerLeeInit", "controllerLee_t"

    def call(self, tick: int) -> None:
        self.cf.controllerLee(self.me, self.control, self.setpoint, self.sensors, self.fw_state, tick)


class PythonBrescianini(FirmwareController):
    """``controllerBrescianini`` through the bindings (the oracle of :class:`CfBrescianini`)."""

    name = "cf_brescianini"
    init_fn = "controllerBrescianiniInit"

    def call(self, tick: int) -> None:
        self.cf.controllerBrescianini(self.control, self.setpoint, self.sensors, self.fw_state, tick)


# ---------------------------------------------------------------- the compiled path
STRUCTS = ("state_t", "sensorData_t", "setpoint_t", "control_t", "motors_thrust_uncapped_t", "motors_thrust_pwm_t",
           "self")
"""The firmware structs laid out in the workspace's ``mem``, in this order (``self``: Mellinger's or Lee's)."""
LAY_KEYS = ([("state_t", f) for f in ("attitude.roll", "attitude.pitch", "attitude.yaw", "attitudeQuaternion.x",
                                     "attitudeQuaternion.y", "attitudeQuaternion.z", "attitudeQuaternion.w",
                                     "position.x", "position.y", "position.z", "velocity.x", "velocity.y",
                                     "velocity.z")]
            + [("sensorData_t", f) for f in ("gyro.x", "gyro.y", "gyro.z")]
            + [("setpoint_t", f) for f in ("position.x", "position.y", "position.z", "velocity.x", "velocity.y",
                                          "velocity.z", "acceleration.x", "acceleration.y", "acceleration.z",
                                          "attitude.yaw", "attitudeRate.yaw")]
            + [("motors_thrust_pwm_t", "list")])
"""The fields the kernel writes (then reads the PWM list), byte offsets in ``lay`` in this order."""
MEM_WORDS = 128
"""float64 words of ``mem`` (1 KiB: the seven structs of the firmware build tested take 600 bytes)."""
CF_WS = Workspace("crazyflie", [
    Field("fn", (3,), "address", "the controller, powerDistribution, powerDistributionCap of this run's library"),
    Field("kind", (1,), "-", "0: controller(control, setpoint, sensors, state, tick); 1: with self first"),
    Field("sbase", (7,), "bytes", "offset of each struct of STRUCTS in mem"),
    Field("lay", (len(LAY_KEYS),), "bytes", "offset of each field of LAY_KEYS in mem"),
    Field("map", (3,), "N", "PWM-to-thrust coefficients a2, a1, a0"),
    Field("lo", (4,), "N", "rotor thrust lower limits"), Field("hi", (4,), "N", "rotor thrust upper limits"),
    Field("alloc", (4, 4), "N, N m per N", "the airframe's allocation (wrench = alloc @ thrusts)"),
    Field("g", (1,), "m/s^2", "gravity"),
    Field("mem", (MEM_WORDS,), "bytes", "the firmware's structs (raw C memory)"),
    Field("out", (8,), "N, N m, rad", "outputs (quad_mj.plant.OUT); saturated stays 0, as on the Python path"),
    Field("pwm", (4,), "0..65535", "last PWM per motor M1..M4"), Field("thrust", (4,), "N", "last rotor thrusts"),
    Field("capped", (1,), "0/1", "powerDistributionCap lowered the motors at the last tick"),
])
"""The compiled firmware controllers' workspace."""
(W_FN, W_KIND, W_SBASE, W_LAY, W_MAP, W_LO, W_HI, W_ALLOC, W_G, W_MEM, W_OUT, W_PWM, W_THRUST,
 W_CAPPED) = CF_WS.offsets(*(f.name for f in CF_WS.fields))


@njit
def cf_tick(st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int) -> None:
    """One firmware tick on the structs in ws[wo + W_MEM:] (the module docstring's steps 1-6, no Python)."""
    m0 = wo + W_MEM
    a0 = ws.ctypes.data + 8 * m0
    f32 = ws.view(np.float32)
    u16 = ws.view(np.uint16)
    b4 = 2 * m0
    la = wo + W_LAY
    deg = 180.0 / math.pi
    vals = (st[so + S_ROLL] * deg, -st[so + S_PITCH] * deg, st[so + S_YAW] * deg, st[so + S_QX], st[so + S_QY],
            st[so + S_QZ], st[so + S_QW], st[so + S_X], st[so + S_Y], st[so + S_Z], st[so + S_VX], st[so + S_VY],
            st[so + S_VZ], st[so + S_P] * deg, st[so + S_Q] * deg, st[so + S_R] * deg, ref[ro + R_X], ref[ro + R_Y],
            ref[ro + R_Z], ref[ro + R_VX], ref[ro + R_VY], ref[ro + R_VZ], ref[ro + R_AX], ref[ro + R_AY],
            ref[ro + R_AZ], ref[ro + R_YAW] * deg, ref[ro + R_YAW_RATE] * deg)
    for i in range(27):
        f32[b4 + int(ws[la + i]) // 4] = vals[i]
    sb = wo + W_SBASE
    a_st, a_se, a_sp = a0 + int(ws[sb]), a0 + int(ws[sb + 1]), a0 + int(ws[sb + 2])
    a_ctl, a_unc, a_pwm, a_self = a0 + int(ws[sb + 3]), a0 + int(ws[sb + 4]), a0 + int(ws[sb + 5]), a0 + int(ws[sb + 6])
    tick = np.uint64(int(round(st[so + S_T] * 1000.0)))
    fn = np.uint64(int(ws[wo + W_FN]))
    if ws[wo + W_KIND] == 0.0:
        call_ctrl5(fn, np.uint64(a_ctl), np.uint64(a_sp), np.uint64(a_se), np.uint64(a_st), tick)
    else:
        call_ctrl6(fn, np.uint64(a_self), np.uint64(a_ctl), np.uint64(a_sp), np.uint64(a_se), np.uint64(a_st), tick)
    call_pd(np.uint64(int(ws[wo + W_FN + 1])), np.uint64(a_ctl), np.uint64(a_unc))
    capped = call_cap(np.uint64(int(ws[wo + W_FN + 2])), np.uint64(a_unc), np.uint64(a_pwm))
    ws[wo + W_CAPPED] = 1.0 if capped != 0 else 0.0
    p0 = (8 * m0 + int(ws[la + 27])) // 2  # the PWM list, as uint16
    a2, a1, ac = ws[wo + W_MAP], ws[wo + W_MAP + 1], ws[wo + W_MAP + 2]
    for i in range(4):
        u = float(u16[p0 + i])
        ws[wo + W_PWM + i] = u
        f = min(max(a2 * u * u + a1 * u + ac, ws[wo + W_LO + i]), ws[wo + W_HI + i])
        ws[wo + W_THRUST + i] = f
    o, A, T = wo + W_OUT, wo + W_ALLOC, wo + W_THRUST
    for r in range(4):
        ws[o + r] = (ws[A + 4 * r] * ws[T] + ws[A + 4 * r + 1] * ws[T + 1] + ws[A + 4 * r + 2] * ws[T + 2]
                     + ws[A + 4 * r + 3] * ws[T + 3])
    ax, ay, az = ref[ro + R_AX], ref[ro + R_AY], ref[ro + R_AZ] + ws[wo + W_G]
    cy, sy = math.cos(ref[ro + R_YAW]), math.sin(ref[ro + R_YAW])
    ws[o + 6] = ref[ro + R_YAW]
    ws[o + 5] = math.atan2(ax * cy + ay * sy, az)
    ws[o + 4] = math.atan2(ax * sy - ay * cy, math.sqrt((ax * cy + ay * sy) ** 2 + az * az))
    ws[o + 7] = 0.0


class CompiledFirmware(CompiledController):
    """A firmware controller on the compiled path: :func:`cf_tick` calls the C functions of this run's library
    copy by address on the structs in the workspace, from the runner's compiled step (solo, batched, sweeps).
    The Python path (``python`` below, through the SWIG bindings) is its oracle: the two agree bit for bit
    (``tests/integration/test_firmware.py``)."""

    Params: ClassVar[type | None] = FirmwareParams
    workspace = CF_WS
    kernel = cf_tick
    python: ClassVar[type[FirmwareController]]
    """The Python-path class of the same firmware controller."""
    c_name: ClassVar[str] = ""
    self_type: ClassVar[str] = ""

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: Any = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        self.mass = check_setup(self, airframe, dt)
        from quad_mj.firmware.bindings import bindings_dir
        from quad_mj.firmware.compiled import struct_layout

        self.build = bindings_dir()
        lay = self.c_layout = struct_layout(self.build)
        v = self.v
        v.map[:] = pwm_map(airframe, self.params)
        v.lo[:], v.hi[:] = airframe.lo, airframe.hi
        v.alloc[:] = airframe.alloc
        v.g[0] = airframe.gravity
        v.kind[0] = 1.0 if self.self_type else 0.0
        o = 0
        sizes = [lay[s]["size"] for s in STRUCTS[:-1]] + [lay[self.self_type]["size"] if self.self_type else 0]
        for i, n in enumerate(sizes):
            v.sbase[i] = o
            o += -(-n // 8) * 8
        if o > 8 * MEM_WORDS:
            from quad_mj.firmware.build import FirmwareError  # (here: every run imports this module)

            raise FirmwareError(f"firmware: {self.name}: the firmware's structs take {o} bytes, more than the "
                                f"workspace's {8 * MEM_WORDS}")
        for i, (s, f) in enumerate(LAY_KEYS):
            v.lay[i] = v.sbase[STRUCTS.index(s)] + lay[s][f]
        self.reset()

    def _addr(self, struct: str) -> int:
        """Byte address of ``struct`` (of STRUCTS) in the current workspace."""
        return int(self.ws.ctypes.data + 8 * self.layout.offsets["mem"] + int(self.v.sbase[STRUCTS.index(struct)]))

    def reset(self) -> None:
        """A fresh firmware image (its statics at boot values), the structs zeroed and set up, the controller's init."""
        import ctypes

        from quad_mj.firmware.bindings import fresh
        from quad_mj.firmware.compiled import addresses

        self.cf = fresh(self.build)  # kept alive: the image stays mapped while the addresses are used
        ad = addresses(self.cf._cffirmware.__file__)
        v, lay = self.v, self.c_layout
        v.fn[:] = (ad[self.c_name], ad["powerDistribution"], ad["powerDistributionCap"])
        v.mem[:] = 0.0
        v.out[:] = 0.0
        v.pwm[:] = v.thrust[:] = v.capped[:] = 0.0
        mem = v.mem.view(np.uint8)
        sp = int(v.sbase[2])
        modes = lay["modes"]
        i32 = mem[sp:].view(np.int32)  # every struct starts on 8 bytes (sbase)
        for f, mode in (("mode.x", "modeAbs"), ("mode.y", "modeAbs"), ("mode.z", "modeAbs"), ("mode.yaw", "modeAbs"),
                        ("mode.roll", "modeDisable"), ("mode.pitch", "modeDisable"), ("mode.quat", "modeDisable")):
            i32[lay["setpoint_t"][f] // 4] = modes[mode]
        se = int(v.sbase[1])
        mem[se:].view(np.float32)[lay["sensorData_t"]["acc.z"] // 4] = 1.0
        init = ad[self.c_name + "Init"]
        if self.self_type:
            ctypes.CFUNCTYPE(None, ctypes.c_void_p)(init)(self._addr("self"))
            mem[int(v.sbase[6]):].view(np.float32)[lay[self.self_type]["mass"] // 4] = self.mass
        else:
            ctypes.CFUNCTYPE(None)(init)()

    def diagnostics(self) -> dict[str, Any]:
        return {"pwm": self.v.pwm.tolist(), "rotor_thrust": self.v.thrust.tolist(), "capped": bool(self.v.capped[0])}


@register("cf_pid")
class CfPid(CompiledFirmware):
    """The firmware's cascaded PID (``controllerPid``) on the compiled path (:class:`PythonPid`: its oracle)."""

    python, c_name = PythonPid, "controllerPid"


@register("cf_mellinger")
class CfMellinger(CompiledFirmware):
    """Mellinger & Kumar's controller as the firmware has it (``controllerMellinger``: position loop at 100 Hz
    inside a 500 Hz attitude loop; legacy thrust via ``massThrust``), on the compiled path."""

    python, c_name, self_type = PythonMellinger, "controllerMellinger", "controllerMellinger_t"


@register("cf_lee")
class CfLee(CompiledFirmware):
    """Lee, Leok & McClamroch's geometric controller as the firmware has it (``controllerLee``; force and torque
    in SI through the firmware's force-torque power distribution), on the compiled path."""

    python, c_name, self_type = PythonLee, "controllerLee", "controllerLee_t"


@register("cf_brescianini")
class CfBrescianini(CompiledFirmware):
    """Brescianini, Hehn & D'Andrea's controller with its position loop (``controllerBrescianini``; newtons and
    N m through the force-torque power distribution; mass CF_MASS), on the compiled path."""

    python, c_name = PythonBrescianini, "controllerBrescianini"
