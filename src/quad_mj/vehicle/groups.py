"""Group models: N copies of one vehicle in one MjModel, for the batched runner.

Copy i's names are prefixed ``v{i}/`` (copy 0 keeps the file's names). A group is physics
only (:mod:`quad_mj.vehicle.physics_only`: nothing draws it) and its vehicles never touch one another
(every pair of bodies of two copies is excluded from contact: they all start at the same place).
Each vehicle then follows the trajectory it would follow alone, bit for bit, as long as it has
no constraint rows at all: MuJoCo solves every contact, limit and equality of a model together
(with dot products over the whole model's velocities), so even contacts with the world alone
change the round-off. :func:`lane_coupling` says, from the single-vehicle model, whether that
can happen; such airframes fly one vehicle per model.
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path

import mujoco
import numpy as np

from quad_mj.errors import ConfigError, ModelError
from quad_mj.vehicle.mjcf import name_unnamed, set_motor_dynamics
from quad_mj.vehicle.physics_only import strip_copies

__all__ = ["LanesCoupledError", "floor_lift", "group_model", "lane_coupling", "lane_prefix", "start_contacts"]


class LanesCoupledError(ModelError):
    """The vehicle can have constraints (contacts, limits, equalities): its copies cannot share one
    model with the results of flying alone."""


def lane_prefix(v: int) -> str:
    """Names of lane v's elements in a group model (lane 0 keeps the file's names)."""
    return "" if v == 0 else f"v{v}/"


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int, what: str) -> str:
    n = mujoco.mj_id2name(m, obj, i)
    if n:
        return f"{what} '{n}'"
    if obj == mujoco.mjtObj.mjOBJ_GEOM:  # unnamed (Menagerie's collision boxes): name its body
        b = int(m.geom_bodyid[i])
        return f"{what} #{i} (of {'the world' if b == 0 else _name(m, mujoco.mjtObj.mjOBJ_BODY, b, 'body')})"
    return f"{what} #{i}"


def _excluded(m: mujoco.MjModel, b1: int, b2: int) -> bool:
    sig = (min(b1, b2) << 16) + max(b1, b2)
    return bool(np.any(m.exclude_signature == sig))


def _can_touch(m: mujoco.MjModel, g1: int, g2: int) -> bool:
    """Whether MuJoCo's filters let geoms g1 and g2 collide (their bits, the bodies' exclusions
    and the parent-child filter, which never applies to the world)."""
    if not ((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1])):
        return False
    b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
    if b1 == b2 or _excluded(m, b1, b2):
        return False
    filterparent = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    w1, w2 = int(m.body_weldid[b1]), int(m.body_weldid[b2])
    if w1 == w2:
        return False
    p1, p2 = int(m.body_weldid[m.body_parentid[w1]]), int(m.body_weldid[m.body_parentid[w2]])
    return not (filterparent and w1 != 0 and w2 != 0 and (p1 == w2 or p2 == w1))


def lane_coupling(m: mujoco.MjModel, root: int) -> str | None:
    """Why copies of the vehicle under body ``root`` of the single-vehicle model ``m`` cannot share
    a model bit for bit (what could give it constraint rows), or None when they can."""
    dis = int(m.opt.disableflags)
    if dis & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT:
        return None
    if m.neq and np.any(m.eq_active0):
        return f"it has an equality constraint ({_name(m, mujoco.mjtObj.mjOBJ_EQUALITY, 0, 'equality')})"
    for j in range(m.njnt):
        if m.jnt_limited[j] and not dis & mujoco.mjtDisableBit.mjDSBL_LIMIT:
            return f"{_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, 'joint')} has limits"
    if np.any(m.dof_frictionloss > 0) and not dis & mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS:
        return "a joint has friction loss"
    if m.ntendon and (np.any(m.tendon_limited) or np.any(m.tendon_frictionloss > 0)):
        return "a tendon has limits or friction loss"
    if dis & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        return None
    if m.npair:
        return f"it has explicit contact pairs ({_name(m, mujoco.mjtObj.mjOBJ_PAIR, 0, 'pair')})"
    own = m.body_rootid[m.geom_bodyid] == root
    alive = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
    live = np.flatnonzero(alive)
    for g1 in np.flatnonzero(own & alive):  # (not np.intersect1d: its np.unique imports numpy.ma, 20 ms)
        for g2 in live:  # (a pair of its own geoms once: g2 > g1)
            if g2 != g1 and (not own[g2] or g2 > g1) and _can_touch(m, int(g1), int(g2)):
                geom = mujoco.mjtObj.mjOBJ_GEOM
                return f"its {_name(m, geom, int(g1), 'geom')} can touch {_name(m, geom, int(g2), 'geom')}"
    return None


def start_contacts(m: mujoco.MjModel, root: int, position: list[float], yaw: float) -> list[str]:
    """The contacts of the single-vehicle model ``m`` with its free body ``root`` at ``position`` (m,
    world) and ``yaw`` (rad), as ``"geom 'a' with geom 'b'"``, one per geom pair (empty: none)."""
    if lane_coupling(m, root) is None:
        return []
    d = mujoco.MjData(m)
    qa = int(m.jnt_qposadr[m.body_jntadr[root]])
    d.qpos[qa : qa + 7] = (*position, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    mujoco.mj_forward(m, d)
    geom = mujoco.mjtObj.mjOBJ_GEOM
    pairs = dict.fromkeys((int(c.geom1), int(c.geom2)) for c in d.contact[: d.ncon])
    return [f"{_name(m, geom, a, 'geom')} with {_name(m, geom, b, 'geom')}" for a, b in pairs]


def floor_lift(m: mujoco.MjModel, root: int, position: list[float], yaw: float, clearance: float) -> float:
    """How far (m) to raise a start at ``position`` (m, world), ``yaw`` (rad) so that the free body
    ``root`` of ``m`` touches nothing, plus ``clearance`` (m); 0.0 when it touches nothing already.
    The touching height is found to 1 mm (doubling, then bisection on :func:`start_contacts`).

    Raises:
      ConfigError: naming sim.floor_lift, when 100 m up still touches.
    """
    x, y, z = (float(v) for v in position)

    def touches(dz: float) -> bool:
        return bool(start_contacts(m, root, [x, y, z + dz], yaw))

    if not touches(0.0):
        return 0.0
    hi = 0.01
    while touches(hi):
        hi *= 2.0
        if hi > 100.0:
            raise ConfigError(f"sim.floor_lift: the start at {list(position)} still touches something 100 m up; "
                              "set sim.floor_lift: false or move sim.initial_position")
    lo = 0.0
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if touches(mid) else (lo, mid)
    return hi + clearance


def _drop_textures(spec: mujoco.MjSpec) -> None:
    """Nothing draws a group: its textures go (a skybox is ~2.5 MB a copy, and copying the group
    model for each group then cost ~30 ms). Done on each copy's spec before it is attached (MuJoCo
    3.3 resolves an attached copy's texture names from its own spec); materials stay, textureless."""
    for mt in spec.materials:
        mt.textures = [""] * len(mt.textures)
    for t in list(spec.textures):
        spec.delete(t)


def _vehicle_bodies(root: mujoco.MjsBody) -> list[str]:
    """Names of the bodies of the vehicle ``root`` (itself first) that have geoms that can collide;
    unnamed ones get a name (``_body{k}``) so that a contact exclusion can name them."""
    out = []
    for k, b in enumerate([root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]):
        if not any(g.contype or g.conaffinity for g in b.geoms):
            continue
        if not b.name:
            b.name = f"_body{k}"
        out.append(b.name)
    return out


def _exclude_lane_pairs(spec: mujoco.MjSpec, lanes: list[list[str]]) -> None:
    """Every pair of bodies of two lanes is excluded from contact."""
    for i, a in enumerate(lanes):
        for b in lanes[i + 1 :]:
            for x in a:
                for y in b:
                    spec.add_exclude(bodyname1=x, bodyname2=y)


def group_model(path: Path, body: str, n: int, motor_tau: float = 0.0,
                motor_dyntype: str = "filterexact") -> mujoco.MjModel:
    """The MJCF at ``path`` with n copies of its vehicle ``body`` (see the module docstring);
    compiled once per process (the 8 last used kept), then copied. motor_tau (s), motor_dyntype: as
    :func:`load_model`."""
    return copy.copy(_group(str(path), path.stat().st_mtime_ns, body, n, motor_tau, motor_dyntype))


@functools.lru_cache(maxsize=8)
def _group(path: str, mtime_ns: int, body: str, n: int, motor_tau: float, motor_dyntype: str) -> mujoco.MjModel:
    """:func:`group_model`'s compiled model of the file as modified at ``mtime_ns`` (part of the cache's key)."""
    return group_spec(path, body, n, motor_tau, motor_dyntype).compile()


def group_spec(path: str, body: str, n: int, motor_tau: float, motor_dyntype: str, strip: bool = True) -> mujoco.MjSpec:
    """The spec :func:`group_model` compiles; ``strip`` False: with every lane's visual geoms kept
    (:func:`quad_mj.vehicle.physics_only.strip_visual_geoms` of it removes what stripping the lanes did)."""
    spec = mujoco.MjSpec.from_file(path)
    name_unnamed(spec)  # as load_model does for one vehicle
    set_motor_dynamics(spec, motor_tau, motor_dyntype)
    _drop_textures(spec)
    for k in list(spec.keys):  # keyframes do not survive a change of nq
        spec.delete(k)
    lanes = [_vehicle_bodies(spec.body(body))]
    children = []
    for _ in range(1, n):
        child = mujoco.MjSpec.from_file(path)
        name_unnamed(child)
        set_motor_dynamics(child, motor_tau, motor_dyntype)
        _drop_textures(child)
        _vehicle_bodies(child.body(body))  # names its unnamed bodies as in lane 0
        children.append(child)
    if strip:  # each lane loses the geoms lane 0 does, before the group exists
        strip_copies(spec, children)
    for i, child in enumerate(children, 1):
        spec.worldbody.add_frame().attach_body(child.body(body), lane_prefix(i), "")
        lanes.append([lane_prefix(i) + b for b in lanes[0]])
    _exclude_lane_pairs(spec, lanes)
    return spec
