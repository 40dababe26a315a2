"""crazyflow's Mellinger (PyPI ``crazyflow``, a JAX/array-API re-implementation of the firmware's
``controller_mellinger.c``) against the firmware's own C code (``controllerMellinger`` through the built
bindings, as ``cf_mellinger`` calls it), on the same states, stepped the same way (docs/firmware.md).

crazyflow runs in a child process: it refuses to import once scipy is imported without
``SCIPY_ARRAY_API=1`` (quad-mj imports scipy), and that flag would change scipy for the rest of the
session. So the skip checks that crazyflow is installed (``importlib.util.find_spec``) instead of
importing it (``pytest.importorskip`` would).

Both sides get the same float32-rounded inputs (the firmware's struct precision). Each of the 50 cases
is 5 calls at the firmware's 500 Hz attitude rate (ticks 0, 2, ..., 8) from a freshly initialised
controller, so the integrals and the previous body rate of the D term are exercised too. crazyflow is
run as its own pipeline chains it (``control_state2attitude`` then ``control_attitude2force_torque``:
the setpoint's body rates forwarded to ``_attitude2force_torque``) with the firmware's gains and the
airframe's mass; its force and torques are mapped back to per-motor PWM with its own constants
(``pwm = f / thrust_max * pwm_max``, mixer rows of ``mixing_matrix``, arm ``L``, ``thrust2torque``).
"""

from __future__ import annotations

import importlib.util
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_mj.firmware import build as fb

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]  # crazyflow runs in a child process (the fixture)


def _tree() -> Path | None:
    try:
        return fb.find_source()
    except fb.FirmwareError:
        return None


if importlib.util.find_spec("crazyflow") is None:
    pytest.skip("crazyflow is not installed (pip install crazyflow: its Mellinger is the reference here)",
                allow_module_level=True)
if _tree() is None:
    pytest.skip("no Crazyflie firmware tree ($QUAD_MJ_CF_FIRMWARE, ../shared/vendor/crazyflie-firmware)",
                allow_module_level=True)
if shutil.which("swig") is None:
    pytest.skip("swig is not installed", allow_module_level=True)

MASS = 0.027
"""kg: cf2_rotors' mass, what cf_mellinger tells the firmware (crazyflow's and the firmware's default: 0.029)."""
DRONE = "cf2x_L250"
"""crazyflow's parameter set of the Crazyflie 2.x with the stock motors and propellers."""
N, K = 50, 5
FW_HZ = 500
DEG = 180.0 / math.pi
MIN_PWM = 7000.0
"""crazyflow's pwm_min: it clips each motor to [7000, 65535]; the comparison stays inside that range."""

CRAZYFLOW = r'''
import json, sys
import numpy as np
import crazyflow  # noqa: F401  (first: it sets SCIPY_ARRAY_API before scipy loads)
from crazyflow.control.core import load_fn_params
from crazyflow.control.mellinger import attitude2force_torque, state2attitude
from crazyflow.control.mellinger.control import _attitude2force_torque

job = json.load(open(sys.argv[1]))
f64 = lambda d: {k: np.asarray(v, dtype=np.float64) for k, v in d.items()}
ps0, pa = f64(load_fn_params(state2attitude, job["drone"])), f64(load_fn_params(attitude2force_torque, job["drone"]))
out = {"params": {"state2attitude": {k: v.tolist() for k, v in ps0.items()},
                  "attitude2force_torque": {k: v.tolist() for k, v in pa.items()}}}
arrays = {}
for name, path in job["inputs"].items():
    s = np.load(path)
    for variant, over in job["variants"].items():
        ps = {**ps0, **f64(over)}
        n, k = s["pos"].shape[:2]
        rpyt, ft, ft_pub = np.zeros((n, k, 4)), np.zeros((n, k, 4)), np.zeros((n, k, 4))
        ie = ire = ire_pub = pw = None
        for j in range(k):
            q, w, cmd = s["quat"][:, j], s["ang_vel"][:, j], s["cmd"][:, j]
            a, ie = state2attitude(s["pos"][:, j], q, s["vel"][:, j], cmd, ie, job["hz"], **ps)
            wd = cmd[:, 13:16]
            f, t, ire = _attitude2force_torque(q, w, a[:, :3], wd, a[:, 3], pw, wd, ire, job["hz"], **pa)
            fp, tp, ire_pub = attitude2force_torque(q, w, a, pw, ire_pub, job["hz"], **pa)
            pw = w
            rpyt[:, j], ft[:, j, 0], ft[:, j, 1:], ft_pub[:, j, 0], ft_pub[:, j, 1:] = a, f[:, 0], t, fp[:, 0], tp
        for key, v in (("rpyt", rpyt), ("ft", ft), ("ft_pub", ft_pub), ("i_error", ie), ("i_error_m", ire)):
            arrays[f"{name}/{variant}/{key}"] = v
np.savez(job["out"], **arrays)
print(json.dumps(out))
'''


def _quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """xyzw quaternion (body to world) of ZYX Euler angles (rad), shape (..., 4)."""
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
                     cr * cp * cy + sr * sp * sy], axis=-1)


def _states(seed: int = 23) -> dict[str, np.ndarray]:
    """N cases of K calls near hover or on a helix: position within 1 m of (0, 0, 1), velocity to 0.3 m/s,
    tilt to 0.03 rad, any yaw, body rates to 0.03 rad/s drifting 1 mrad/s per call; setpoints 0.05 m and
    0.05 m/s off, accelerations to 0.3 m/s^2, yaw 0.03 rad off the vehicle's, yaw rate to 0.5 rad/s (zero in
    every second case). Small because the firmware's gains are stiff: at 0.05 rad, 0.05 rad/s, 0.1 m, 0.1 m/s and
    0.5 m/s^2 (yaw 0.05 rad off) 15 of 50 cases drove a motor out of [7000, 65535] (saturation: last test).
    Rounded to float32 (the firmware's structs). Shapes (N, K, .)."""
    rng = np.random.default_rng(seed)
    j = np.arange(K)[None, :, None] / FW_HZ
    p0, v0 = rng.uniform(-1, 1, (N, 1, 3)) + [0, 0, 1], rng.uniform(-0.3, 0.3, (N, 1, 3))
    e0 = np.concatenate([rng.uniform(-0.03, 0.03, (N, 1, 2)), rng.uniform(-np.pi, np.pi, (N, 1, 1))], axis=-1)
    w0 = rng.uniform(-0.03, 0.03, (N, 1, 3))
    sp, spv, spa = (p0 + rng.uniform(-0.05, 0.05, (N, 1, 3)), v0 + rng.uniform(-0.05, 0.05, (N, 1, 3)),
                    rng.uniform(-0.3, 0.3, (N, 1, 3)))
    yaw_sp = e0[..., 2] + rng.uniform(-0.03, 0.03, (N, 1))
    yaw_rate = rng.uniform(-0.5, 0.5, (N, 1)) * (np.arange(N)[:, None] % 2)
    rpy = e0 + w0 * j
    cmd = np.zeros((N, K, 16))
    cmd[..., 0:3], cmd[..., 3:6], cmd[..., 6:9] = sp, spv, spa
    cmd[..., 9:13] = _quat(0 * yaw_sp, 0 * yaw_sp, yaw_sp)
    cmd[..., 15] = yaw_rate
    s = {"pos": p0 + v0 * j, "vel": v0 + 0 * j, "rpy": rpy, "quat": _quat(rpy[..., 0], rpy[..., 1], rpy[..., 2]),
         "ang_vel": w0 + 1e-3 * np.arange(K)[None, :, None], "cmd": cmd,
         "yaw_sp": np.repeat(yaw_sp, K, axis=1), "yaw_rate": np.repeat(yaw_rate, K, axis=1)}
    return {k: v.astype(np.float32).astype(np.float64) for k, v in s.items()}


def _saturating() -> dict[str, np.ndarray]:
    """One hover case tilted 0.3 rad in roll and pitch and 0.3 rad off in yaw: roll and pitch saturate
    (32000) and the mixer asks for one motor above 65535 and two below crazyflow's 7000."""
    one = {k: v[:1, :1].copy() for k, v in _states().items()}
    one["pos"][:] = one["cmd"][..., 0:3] = [0.0, 0.0, 1.0]
    one["vel"][:] = one["cmd"][..., 3:9] = one["ang_vel"][:] = 0.0
    one["rpy"][:] = [0.3, 0.3, 0.3]
    one["quat"][:] = _quat(np.float64(0.3), np.float64(0.3), np.float64(0.3))
    one["cmd"][..., 9:13], one["cmd"][..., 15] = [0.0, 0.0, 0.0, 1.0], 0.0
    one["yaw_sp"][:] = one["yaw_rate"][:] = 0.0
    return one


def _firmware(s: dict[str, np.ndarray]) -> dict[str, np.ndarray | dict[str, float]]:
    """``controllerMellinger`` (a fresh library copy, ``controllerMellingerInit`` per case, the mass set as
    cf_mellinger sets it) on the states, as cf_mellinger fills its structs: control (thrust, roll, pitch,
    yaw), the legacy power distribution's uncapped motors and the capped PWM, per call; the integrals and
    the desired z axis after the last call; the firmware's default gains."""
    from quad_mj.firmware.bindings import fresh

    cf = fresh()
    me = cf.controllerMellinger_t()
    ctl, st, se, sp = cf.control_t(), cf.state_t(), cf.sensorData_t(), cf.setpoint_t()
    sp.mode.x = sp.mode.y = sp.mode.z = sp.mode.yaw = cf.modeAbs
    se.acc.z = 1.0
    unc, pwm = cf.motors_thrust_uncapped_t(), cf.motors_thrust_pwm_t()
    n, k = s["pos"].shape[:2]
    control, motors, capped = np.zeros((n, k, 4)), np.zeros((n, k, 4)), np.zeros((n, k, 4))
    i_error, i_error_m, z_des = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    gains: dict[str, float] = {}
    for i in range(n):
        cf.controllerMellingerInit(me)
        gains = {f: float(getattr(me, f)) for f in ("mass", "massThrust", "kp_xy", "kd_xy", "ki_xy", "i_range_xy",
                                                      "kp_z", "kd_z", "ki_z", "i_range_z", "kR_xy", "kw_xy",
                                                      "ki_m_xy", "i_range_m_xy", "kR_z", "kw_z", "ki_m_z",
                                                      "i_range_m_z", "kd_omega_rp")}
        me.mass = MASS
        for j in range(k):
            st.position.x, st.position.y, st.position.z = s["pos"][i, j]
            st.velocity.x, st.velocity.y, st.velocity.z = s["vel"][i, j]
            r, p, y = s["rpy"][i, j] * DEG
            st.attitude.roll, st.attitude.pitch, st.attitude.yaw = r, -p, y
            q = st.attitudeQuaternion
            q.x, q.y, q.z, q.w = s["quat"][i, j]
            se.gyro.x, se.gyro.y, se.gyro.z = s["ang_vel"][i, j] * DEG
            c = s["cmd"][i, j]
            sp.position.x, sp.position.y, sp.position.z = c[0:3]
            sp.velocity.x, sp.velocity.y, sp.velocity.z = c[3:6]
            sp.acceleration.x, sp.acceleration.y, sp.acceleration.z = c[6:9]
            sp.attitude.yaw, sp.attitudeRate.yaw = s["yaw_sp"][i, j] * DEG, s["yaw_rate"][i, j] * DEG
            cf.controllerMellinger(me, ctl, sp, se, st, 2 * j)  # ticks 0, 2, ...: every call runs (500 Hz)
            cf.powerDistribution(ctl, unc)
            cf.powerDistributionCap(unc, pwm)
            control[i, j] = ctl.thrust, ctl.roll, ctl.pitch, ctl.yaw
            u, m = unc.motors, pwm.motors
            motors[i, j] = u.m1, u.m2, u.m3, u.m4
            capped[i, j] = m.m1, m.m2, m.m3, m.m4
        i_error[i] = me.i_error_x, me.i_error_y, me.i_error_z
        i_error_m[i] = me.i_error_m_x, me.i_error_m_y, me.i_error_m_z
        z_des[i] = me.z_axis_desired.x, me.z_axis_desired.y, me.z_axis_desired.z
    return {"control": control, "motors": motors, "pwm": capped, "i_error": i_error, "i_error_m": i_error_m,
            "z_des": z_des, "gains": gains}


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    """Both sides on the random states and on the saturating case; crazyflow with the firmware's gains and
    cf2_rotors' mass (``fw``) and with its own gains and that mass (``own``)."""
    d = tmp_path_factory.mktemp("crazyflow")
    inputs = {"random": _states(), "saturating": _saturating()}
    for name, s in inputs.items():
        np.savez(d / f"{name}.npz", **s)
    fw = {name: _firmware(s) for name, s in inputs.items()}
    g = fw["random"]["gains"]
    job = {"drone": DRONE, "hz": FW_HZ, "out": str(d / "out.npz"),
           "inputs": {name: str(d / f"{name}.npz") for name in inputs},
           "variants": {"fw": {"mass": MASS, "kd": [g["kd_xy"], g["kd_xy"], g["kd_z"]]}, "own": {"mass": MASS}}}
    (d / "job.json").write_text(json.dumps(job))
    r = subprocess.run([sys.executable, "-c", CRAZYFLOW, str(d / "job.json")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    with np.load(d / "out.npz") as z:
        cfl = {k: z[k] for k in z.files}
    return {"inputs": inputs, "fw": fw, "cf": cfl, "params": out["params"]}


def _pwm(ft: np.ndarray, pa: dict) -> np.ndarray:
    """crazyflow's (force N, torque N m) back to its per-motor PWM (..., 4), with its own constants."""
    mix = np.asarray(pa["mixing_matrix"])
    a = np.vstack([np.ones(4), mix * np.array([pa["L"], pa["L"], pa["thrust2torque"]])[:, None]])
    f = np.linalg.solve(a, ft.reshape(-1, 4).T).T.reshape(ft.shape)
    return f / pa["thrust_max"] * pa["pwm_max"]


def _legacy(pwm: np.ndarray, pa: dict) -> np.ndarray:
    """Per-motor PWM (..., 4) to the legacy control (thrust, roll, pitch, yaw) of the firmware's mixer
    (m = thrust + mix.T @ (roll / 2, pitch / 2, yaw) in crazyflow's standard body frame; the firmware's
    pitch and yaw commands are the negatives: its legacy frame)."""
    mix = np.asarray(pa["mixing_matrix"])
    roll, pitch, yaw = (2 * pwm @ mix[0] / 4, 2 * pwm @ mix[1] / 4, pwm @ mix[2] / 4)
    return np.stack([pwm.mean(-1), roll, -pitch, -yaw], axis=-1)


def _si(pwm: np.ndarray, pa: dict) -> np.ndarray:
    """Per-motor PWM to (force N, torque N m) as crazyflow maps it (linear PWM to thrust, its mixer)."""
    f = pwm / pa["pwm_max"] * pa["thrust_max"]
    mix = np.asarray(pa["mixing_matrix"])
    return np.concatenate([f.sum(-1, keepdims=True),
                           (f @ mix.T) * np.array([pa["L"], pa["L"], pa["thrust2torque"]])], axis=-1)


def test_crazyflows_gains_are_the_firmwares_defaults_except_kd_z(runs):
    """crazyflow's params.toml (cf2x_L250) against the vendored tree's controller_mellinger.c defaults:
    all equal except the z velocity gain (firmware kd_z = 0.4, crazyflow kd[2] = 0.5)."""
    g, ps, pa = runs["fw"]["random"]["gains"], runs["params"]["state2attitude"], runs["params"]["attitude2force_torque"]

    def xyz(xy: str, z: str) -> list[float]:
        return [g[xy], g[xy], g[z]]

    pairs = {"mass (CF_MASS)": (g["mass"], ps["mass"]), "massThrust": (g["massThrust"], ps["mass_thrust"]),
             "kp": (xyz("kp_xy", "kp_z"), ps["kp"]), "ki": (xyz("ki_xy", "ki_z"), ps["ki"]),
             "kd xy": (g["kd_xy"], ps["kd"][:2]), "i_range": (xyz("i_range_xy", "i_range_z"), ps["int_err_max"]),
             "kR": (xyz("kR_xy", "kR_z"), pa["kR"]), "kw": (xyz("kw_xy", "kw_z"), pa["kw"]),
             "ki_m": (xyz("ki_m_xy", "ki_m_z"), pa["ki_m"]),
             "kd_omega": ([g["kd_omega_rp"], g["kd_omega_rp"], 0.0], pa["kd_omega"]),
             "i_range_m": (xyz("i_range_m_xy", "i_range_m_z"), pa["int_err_max"]),
             "torque clamp": ([32000.0] * 3, pa["torque_pwm_max"]), "gravity": (9.81, -ps["gravity_vec"][2])}
    for name, (a, b) in pairs.items():
        np.testing.assert_allclose(a, b, rtol=1e-7, err_msg=name)  # the firmware's floats are float32
    assert g["kd_z"] == pytest.approx(0.4) and ps["kd"][2] == pytest.approx(0.5), "update docs/firmware.md"
    # thrust_max * 4 = 0.48 N makes crazyflow's thrust N -> PWM -> N round trip the firmware's massThrust PWM
    assert ps["thrust_max"] == pa["thrust_max"] and ps["pwm_max"] == pa["pwm_max"] == 65535.0


def test_crazyflow_matches_the_firmware_on_the_same_states(runs):
    """With the firmware's gains, on 50 x 5 calls all inside the motors' range (checked; torque commands
    to 22000 of 32000). Measured (bounds asserted): the legacy thrust to 2.8e-7 relative (1e-6; float32);
    each int16 torque command within 1.002 of crazyflow's real value (1.01; the firmware truncates toward
    zero, and equals trunc() of crazyflow's in 99.6 % of calls, one off at an integer boundary otherwise);
    each uncapped motor within 3.1 PWM (4; two more truncations in the mixer); in SI through crazyflow's
    own linear PWM map: force within 7.3e-6 N (1.5e-5 N), roll/pitch torque 2.4e-7 N m (4e-7), yaw torque
    5.4e-8 N m (1e-7); the position and attitude integrals and the desired thrust axis to 1e-6."""
    fw, cf, pa = runs["fw"]["random"], runs["cf"], runs["params"]["attitude2force_torque"]
    assert np.all((fw["motors"] >= MIN_PWM) & (fw["motors"] <= 65535)), "a case left the motors' range"
    assert np.array_equal(fw["motors"], fw["pwm"])  # nothing capped
    pwm = _pwm(cf["random/fw/ft"], pa)
    leg = _legacy(pwm, pa)
    ctl = fw["control"]
    rel = np.abs(ctl[..., 0] - leg[..., 0]) / leg[..., 0]
    assert rel.max() < 1e-6, rel.max()
    dt = np.abs(ctl[..., 1:] - leg[..., 1:])
    assert dt.max() < 1.01, dt.max()
    assert np.all(np.abs(ctl[..., 1:]) <= np.abs(leg[..., 1:]) + 0.01)  # truncation toward zero
    assert np.abs(ctl[..., 1:]).max() > 1000  # the torques are not trivially zero
    dm = np.abs(fw["motors"] - pwm)
    assert dm.max() < 4.0, dm.max()
    si_fw, si_cf = _si(fw["motors"], pa), cf["random/fw/ft"]
    assert np.abs(si_fw[..., 0] - si_cf[..., 0]).max() < 1.5e-5  # N, of 0.19-0.33 N
    assert np.abs(si_fw[..., 1:3] - si_cf[..., 1:3]).max() < 4e-7  # N m, of up to 2.7e-3 N m
    assert np.abs(si_fw[..., 3] - si_cf[..., 3]).max() < 1e-7  # N m, of up to 4.4e-4 N m
    dsi = np.abs(si_fw - si_cf).reshape(-1, 4).max(0)
    print(f"\ncrazyflow vs firmware: thrust {rel.max():.2g} relative, torque commands {dt.max():.4g}, motors "
          f"{dm.max():.2g} PWM, force {dsi[0]:.2g} N, torques {dsi[1:3].max():.2g} / {dsi[3]:.2g} N m")
    np.testing.assert_allclose(fw["i_error"], cf["random/fw/i_error"], rtol=0, atol=1e-6)
    # the firmware integrates -eR in its legacy frame (eR.y negated); crazyflow in the standard body frame
    np.testing.assert_allclose(fw["i_error_m"] * [1, -1, 1], cf["random/fw/i_error_m"], rtol=0, atol=1e-6)
    from scipy.spatial.transform import Rotation

    rpy = cf["random/fw/rpyt"][:, -1, :3]
    z_cf = Rotation.from_euler("xyz", rpy).as_matrix()[..., 2]
    np.testing.assert_allclose(fw["z_des"], z_cf, rtol=0, atol=1e-6)


def test_crazyflows_public_attitude_stage_drops_the_setpoints_yaw_rate(runs):
    """``attitude2force_torque`` alone (not the pipeline) sets the body rate setpoint to zero: equal to the
    pipeline where the yaw rate is zero, and off by kw_z * yaw_rate (12000 PWM per rad/s) in the
    firmware's yaw command where it is not."""
    cf, pa, s = runs["cf"], runs["params"]["attitude2force_torque"], runs["inputs"]["random"]
    pipe, pub = _legacy(_pwm(cf["random/fw/ft"], pa), pa), _legacy(_pwm(cf["random/fw/ft_pub"], pa), pa)
    still = s["yaw_rate"][:, 0] == 0
    np.testing.assert_allclose(pub[still], pipe[still], rtol=0, atol=1e-6)
    # the firmware's yaw command is -M.z; ew.z = yaw_rate - r, so dropping the rate adds kw_z * yaw_rate
    np.testing.assert_allclose(pub[~still][..., 3] - pipe[~still][..., 3], pa["kw"][2] * s["yaw_rate"][~still],
                               rtol=1e-6, atol=1e-3)
    assert np.abs(s["yaw_rate"][~still]).max() > 0.4


def test_crazyflows_own_kd_z_changes_the_thrust_by_its_velocity_error(runs):
    """With crazyflow's own kd_z (0.5 for the firmware's 0.4) its thrust is off by 0.1 N s/m times the
    z velocity error (times massThrust in PWM): what the documented difference amounts to."""
    cf, pa, s = runs["cf"], runs["params"]["attitude2force_torque"], runs["inputs"]["random"]
    own, fwg = _legacy(_pwm(cf["random/own/ft"], pa), pa), _legacy(_pwm(cf["random/fw/ft"], pa), pa)
    ev = s["cmd"][..., 5] - s["vel"][..., 2]
    q = s["quat"]
    zz = 1 - 2 * (q[..., 0] ** 2 + q[..., 1] ** 2)  # body z axis' world z component (the thrust projection)
    np.testing.assert_allclose(own[..., 0] - fwg[..., 0], 132000 * 0.1 * ev * zz, rtol=1e-6, atol=1e-3)
    d = np.abs(own[..., 0] - fwg[..., 0])
    print(f"\ncrazyflow's kd_z: thrust off by up to {d.max() / 132000 * 1e3:.2g} mN ({(d / fwg[..., 0]).max():.2%})")


def test_where_the_motors_saturate_crazyflow_clips_each_motor_and_the_firmware_shifts_all(runs):
    """Saturated mixing differs by design: crazyflow clips each motor to [7000, 65535] (its pwm_min, the
    Crazyflie's idle), the firmware's powerDistributionCap lowers all four by the excess over 65535 and
    floors at its idle thrust (0 without arming). The control commands still agree."""
    fw, cf, pa = runs["fw"]["saturating"], runs["cf"], runs["params"]["attitude2force_torque"]
    ctl, m, p = fw["control"][0, 0], fw["motors"][0, 0], fw["pwm"][0, 0]
    assert np.all(np.abs(ctl[1:3]) == 32000) and m.max() > 65535 and m.min() < MIN_PWM
    assert p.max() == 65535 and np.array_equal(p, np.maximum(m - (m.max() - 65535), 0))
    c = _pwm(cf["saturating/fw/ft"], pa)[0, 0]
    assert c.max() == pytest.approx(65535) and c.min() == pytest.approx(MIN_PWM)
    unsat = (m > MIN_PWM) & (m < 65535)
    np.testing.assert_allclose(c[unsat], m[unsat], atol=4.0)
    print(f"\nsaturated: crazyflow motors {np.round(c).tolist()}, the firmware's {p.tolist()}")
