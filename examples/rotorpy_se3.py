"""RotorPy's ``SE3Control`` (rotorpy 3.0.0, unchanged) flying in quad-mj: the oracle of quad-mj's ``se3``.

    pip install rotorpy
    quad-mj run --set controller.module=examples/rotorpy_se3.py --set controller.name=rotorpy_se3

It takes the same ``controller.params`` as ``se3`` (``k_x``, ``k_v``, ``k_R``, ``k_Omega``, acceleration
units; RotorPy multiplies them by its mass and inertia, here the airframe's). RotorPy's own mixer
(Crazyflie rotors) is not used: quad-mj mixes the wrench it returns. ``tests/unit/test_se3.py`` compares it
with ``se3`` state by state.
"""

import numpy as np
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.crazyflie_params import quad_params
from scipy.spatial.transform import Rotation

from quad_mj.cfgbase import from_dict
from quad_mj.controllers import Controller, register
from quad_mj.controllers.se3 import SE3Params


@register("rotorpy_se3")
class RotorPySE3(Controller):
    Params = SE3Params

    def __init__(self, airframe, cfg, dt):
        super().__init__(airframe, cfg, dt)
        p = from_dict(SE3Params, cfg.params, "controller.params")
        (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = airframe.inertia.tolist()
        self.rp = SE3Control({**quad_params, "mass": airframe.mass, "Ixx": ixx, "Iyy": iyy, "Izz": izz,
                              "Ixy": ixy, "Ixz": ixz, "Iyz": iyz})
        self.rp.g = airframe.gravity
        self.rp.kp_pos, self.rp.kd_pos = np.array(p.k_x), np.array(p.k_v)
        self.rp.kp_att, self.rp.kd_att = np.array(p.k_R), np.array(p.k_Omega)

    def reset(self):
        pass

    def update(self, t, s, r):
        state = {"x": np.array([s.x, s.y, s.z]), "v": np.array([s.vx, s.vy, s.vz]),
                 "q": np.array([s.qx, s.qy, s.qz, s.qw]), "w": np.array([s.p, s.q, s.r])}  # RotorPy: xyzw
        flat = {"x": np.array([r.x, r.y, r.z]), "x_dot": np.array([r.vx, r.vy, r.vz]),
                "x_ddot": np.array([r.ax, r.ay, r.az]), "x_dddot": np.zeros(3), "x_ddddot": np.zeros(3),
                "yaw": r.yaw, "yaw_dot": r.yaw_rate}
        u = self.rp.update(t, state, flat)
        self.ut = float(u["cmd_thrust"])
        self.tx, self.ty, self.tz = (float(v) for v in u["cmd_moment"])
        yaw, self.pitch_d, self.roll_d = Rotation.from_quat(u["cmd_q"]).as_euler("ZYX")  # logged reference
        self.yaw_d = r.yaw
