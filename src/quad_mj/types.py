"""Small mutable records passed through the hot loop.

They are allocated once and overwritten in place each control tick, so the loop
creates no objects per step. All quantities are SI; positions and linear velocities
are in the world frame (z up), angular velocity in the body frame.
"""

from __future__ import annotations


class RefSample:
    """One sample of a reference trajectory at time t (overwritten in place).

    x, y, z: position, m (world). vx, vy, vz: velocity, m/s. ax, ay, az:
    acceleration, m/s^2. yaw: rad; yaw_rate: rad/s; yaw_acc: rad/s^2.
    """

    __slots__ = ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "yaw_rate", "yaw_acc")

    def __init__(self) -> None:
        self.x = self.y = self.z = 0.0
        self.vx = self.vy = self.vz = 0.0
        self.ax = self.ay = self.az = 0.0
        self.yaw = self.yaw_rate = self.yaw_acc = 0.0

    def as_tuple(self) -> tuple[float, ...]:
        """(x, y, z, vx, vy, vz, ax, ay, az, yaw, yaw_rate, yaw_acc)."""
        return tuple(getattr(self, k) for k in self.__slots__)


class State:
    """The vehicle state a controller sees at one control tick (overwritten in place).

    x, y, z: CoM position, m (world). vx, vy, vz: CoM velocity, m/s (world).
    roll, pitch, yaw: ZYX Euler angles, rad. droll, dpitch, dyaw: Euler-angle rates,
    rad/s (``W(roll, pitch) @ omega``). p, q, r: angular velocity, rad/s (body frame).
    qw, qx, qy, qz: attitude quaternion (MuJoCo's wxyz, body to world).
    """

    __slots__ = (
        "t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw",
        "droll", "dpitch", "dyaw", "p", "q", "r", "qw", "qx", "qy", "qz",
    )

    def __init__(self) -> None:
        for k in self.__slots__:
            setattr(self, k, 0.0)
        self.qw = 1.0
