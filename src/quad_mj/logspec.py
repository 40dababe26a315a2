"""The log's columns, declared once.

:data:`LOG` is the layout of one logged sample as the closed loop's compiled
:func:`quad_mj.sim.kernels.log_row` writes it (one row per logged control tick, ``n_act``
actuators). The same declaration gives the log dict's fields and shapes
(:func:`log_columns`), the CSV header (``quad_mj.analysis.results``) and the log table of docs/formats.md
(``tests/system/test_docs.py`` checks that the table there is :meth:`Workspace.table` of it).
"""

from __future__ import annotations

from quad_mj.workspace import Field, Workspace

__all__ = ["LOG", "log_columns", "row_width", "L_T", "L_POS", "L_VEL", "L_POS_REF", "L_VEL_REF", "L_ATT", "L_ATT_REF",
           "L_OMEGA", "L_THRUST", "L_WRENCH_NU", "L_MASS_AFTER_WRENCH"]

XYZ = ("x", "y", "z")
RPY = ("roll", "pitch", "yaw")

LOG = Workspace("log", [
    Field("t", (1,), "s", "simulation time of each logged sample"),
    Field("pos", (3,), "m", "CoM position x, y, z; world frame, z up", XYZ),
    Field("vel", (3,), "m/s", "CoM linear velocity; world frame", XYZ),
    Field("pos_ref", (3,), "m", "reference position x, y, z; world frame", XYZ),
    Field("vel_ref", (3,), "m/s", "reference velocity; world frame", XYZ),
    Field("att", (3,), "rad", "attitude roll, pitch, yaw (ZYX Euler angles, body to world)", RPY),
    Field("att_ref", (3,), "rad", "commanded roll, pitch (from the position loop) and reference yaw", RPY),
    Field("omega", (3,), "rad/s", "angular velocity p, q, r; body frame", ("p", "q", "r")),
    Field("thrust", ("n_act",), "N (rotor motors)",
          "actuator commands (MjData.ctrl) as commanded, after clipping to ctrl_range", ()),
    Field("thrust_applied", ("n_act",), "N (rotor motors)",
          "actuator force MuJoCo applied (MjData.actuator_force) over the physics step ending at t: "
          "the command through the motor's first-order lag (plant.motor_tau), one physics step behind it", ()),
    Field("wrench", (4,), "N, N m",
          "commanded [U_t, tau_x, tau_y, tau_z]: total thrust along body z and body-frame torques",
          ("Ut", "tau_x", "tau_y", "tau_z")),
    Field("mass", (1,), "kg", "the plant's true mass (drops at the mass-drop instant)"),
])
"""One logged sample (a row of ``row_width(n_act)`` float64)."""

L_T, L_POS, L_VEL, L_POS_REF, L_VEL_REF, L_ATT, L_ATT_REF, L_OMEGA, L_THRUST = LOG.offsets(
    "t", "pos", "vel", "pos_ref", "vel_ref", "att", "att_ref", "omega", "thrust")
L_WRENCH_NU = 2
"""The fields after the per-actuator ones start at L_THRUST + 2 n_act: the wrench there ..."""
L_MASS_AFTER_WRENCH = 4
"""... and the mass 4 columns later (``tests/integration/test_runner.py`` checks both against :data:`LOG`)."""


def row_width(nu: int) -> int:
    """Columns of one log row for nu actuators."""
    return LOG.layout(n_act=nu).size


def log_columns(nu: int) -> dict[str, slice]:
    """Each log field's columns in a row, for nu actuators."""
    lay = LOG.layout(n_act=nu)
    return {f.name: lay.slice(f.name) for f in LOG.fields}
