"""The kinematic facts of a character that motions are retargeted to, and numpy forward kinematics.

A :class:`CharacterRig` is read from the character USD through Newton's own importer, so its link
order, joint frames, joint-coordinate layout, COMs and limits are exactly those of the simulated
player (``world.layout``), including for a user's own character file. :func:`forward_kinematics`
reproduces ``newton.eval_fk`` (same recursion, same velocity convention) for many frames at once
in float64; ``tests/test_motion_library.py`` checks the two agree.

Newton conventions used here (newton/_src/sim/articulation.py):
* FREE root: joint_q = (x, y, z, qx, qy, qz, qw) of the root link in the joint's parent frame
  (the world for a one-player world at the origin); joint_qd = (linear velocity of the root
  link's *centre of mass*, angular velocity), both in that frame.
* D6 with three angular axes a0, a1, a2: rotation = R(a0, q0) R(a1, q1) R(a2, q2) (intrinsic),
  joint_qd = the angle rates dq/dt.
* body_qd = (COM linear velocity, angular velocity), world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import AssetError
from .quat import quat_conj, quat_from_axis_angle, quat_mul, quat_rotate

FREE, D6, FIXED = "free", "d6", "fixed"


@dataclass(frozen=True, eq=False)
class CharacterRig:
    path: str
    link_names: tuple[str, ...]  # Newton body order = world.layout.link_names
    parents: np.ndarray  # (L,) parent link, -1 for the root; parents[j] < j
    joint_types: tuple[str, ...]  # (L,) joint whose child is link j: FREE, D6 or FIXED
    parent_pos: np.ndarray  # (L, 3) joint frame in the parent link (X_p)
    parent_rot: np.ndarray  # (L, 4)
    child_pos: np.ndarray  # (L, 3) joint frame in the child link (X_c)
    child_rot: np.ndarray  # (L, 4)
    axes: np.ndarray  # (L, 3, 3) angular axes of D6 joints (rows), zeros otherwise
    coord_start: np.ndarray  # (L,) first joint_q slot of each joint
    dof_start: np.ndarray  # (L,)
    body_com: np.ndarray  # (L, 3) COM in the link frame
    body_mass: np.ndarray  # (L,)
    lower: np.ndarray  # (J, 3) angle limits of the 3-DoF joints, action order
    upper: np.ndarray  # (J, 3)
    rest_q: np.ndarray  # (coords,) the file's rest state (root placement, zero angles)
    foot_corners: dict[int, np.ndarray]  # link -> (8, 3) corners of its foot boxes, link frame

    @property
    def num_links(self) -> int:
        return len(self.link_names)

    @property
    def joint_links(self) -> np.ndarray:
        """Links driven by a 3-DoF joint, in action (joint_q) order."""
        return np.array([j for j, t in enumerate(self.joint_types) if t == D6], dtype=np.int64)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.link_names[j] for j in self.joint_links)

    @property
    def coords(self) -> int:
        return len(self.rest_q)

    @property
    def dofs(self) -> int:
        return self.coords - 1  # one free root (7 coords, 6 dofs), otherwise angles

    def link_index(self, name: str) -> int:
        return self.link_names.index(name)

    def children(self, link: int) -> list[int]:
        return [j for j in range(self.num_links) if self.parents[j] == link]

    def rest_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (L, 3) and rotations (L, 4) of the links in the rest pose."""
        pos, rot, _, _ = forward_kinematics(self, self.rest_q[None])
        return pos[0], rot[0]


def _transform_parts(t) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(t, dtype=np.float64)
    return a[:3], a[3:7]


def rig_from_builder(builder, path: str, foot_shapes: set[str]) -> CharacterRig:
    """Read a one-character Newton ModelBuilder (``add_usd`` of the character file)."""
    import newton

    jt = newton.JointType
    names = tuple(label.rsplit("/", 1)[-1] for label in builder.body_label)
    n = len(names)
    if builder.joint_count != n or list(builder.joint_child) != list(range(n)):
        raise AssetError(path, "expected one joint per link, in link order")
    parents = np.asarray(builder.joint_parent, dtype=np.int64)
    if parents[0] != -1 or np.any(parents[1:] >= np.arange(1, n)) or np.any(parents[1:] < 0):
        raise AssetError(path, "links must be ordered parents first with a single root")
    types, axes = [], np.zeros((n, 3, 3))
    for j, t in enumerate(builder.joint_type):
        if t == jt.FREE:
            types.append(FREE)
        elif t == jt.FIXED:
            types.append(FIXED)
        elif t == jt.D6 and tuple(builder.joint_dof_dim[j]) == (0, 3):
            types.append(D6)
            d0 = builder.joint_qd_start[j]
            axes[j] = np.asarray(builder.joint_axis[d0:d0 + 3], dtype=np.float64)
        else:
            raise AssetError(path, f"joint of link {names[j]!r} is neither free, fixed nor a 3-DoF rotation")
    if types[0] != FREE or FREE in types[1:]:
        raise AssetError(path, "the root joint must be the only free joint")
    xp = [_transform_parts(t) for t in builder.joint_X_p]
    xc = [_transform_parts(t) for t in builder.joint_X_c]
    lower, upper = [], []
    for j in range(n):
        if types[j] == D6:
            d0 = builder.joint_qd_start[j]
            lower.append(builder.joint_limit_lower[d0:d0 + 3])
            upper.append(builder.joint_limit_upper[d0:d0 + 3])

    corners: dict[int, list[np.ndarray]] = {}
    box = newton.GeoType.BOX
    for s, label in enumerate(builder.shape_label):
        if label not in foot_shapes or builder.shape_type[s] != box:
            continue
        half = np.asarray(builder.shape_scale[s], dtype=np.float64)  # Newton: box half extents
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        p, q = _transform_parts(builder.shape_transform[s])
        corners.setdefault(int(builder.shape_body[s]), []).append(p + quat_rotate(q, signs * half))
    if not corners:
        raise AssetError(path, "no foot box (a box collision shape tagged warpduel:role = foot)")
    return CharacterRig(
        path=path,
        link_names=names,
        parents=parents,
        joint_types=tuple(types),
        parent_pos=np.array([p for p, _ in xp]),
        parent_rot=np.array([q for _, q in xp]),
        child_pos=np.array([p for p, _ in xc]),
        child_rot=np.array([q for _, q in xc]),
        axes=axes,
        coord_start=np.asarray(builder.joint_q_start, dtype=np.int64),
        dof_start=np.asarray(builder.joint_qd_start, dtype=np.int64),
        body_com=np.asarray(builder.body_com, dtype=np.float64).reshape(n, 3),
        body_mass=np.asarray(builder.body_mass, dtype=np.float64),
        lower=np.asarray(lower, dtype=np.float64).reshape(-1, 3),
        upper=np.asarray(upper, dtype=np.float64).reshape(-1, 3),
        rest_q=np.asarray(builder.joint_q, dtype=np.float64),
        foot_corners={k: np.vstack(v) for k, v in corners.items()},
    )


@lru_cache(maxsize=8)
def _load(path: str) -> CharacterRig:
    import newton

    from ..character import inspect_character

    info = inspect_character(path)
    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    builder.add_usd(path, enable_self_collisions=False)  # exactly as world.py imports a player
    return rig_from_builder(builder, path, set(info.role_shapes.get("foot", ())))


def load_rig(character: str | Path = "boxer.usda") -> CharacterRig:
    """The rig of a character USD (a path, or a shipped asset name like ``"boxer.usda"``)."""
    from ..config import _resolve_asset

    return _load(str(_resolve_asset(str(character))))


# ---------------------------------------------------------------- forward kinematics


def d6_rotation(axes: np.ndarray, angles: np.ndarray, rates: np.ndarray | None = None):
    """Rotation of a 3-axis joint (Newton's intrinsic chain) and its angular velocity, joint frame.

    ``axes`` (3, 3) rows; ``angles``/``rates`` (..., 3).
    """
    q0 = quat_from_axis_angle(axes[0], angles[..., 0])
    a1 = quat_rotate(q0, axes[1])
    q1 = quat_from_axis_angle(a1, angles[..., 1])
    q10 = quat_mul(q1, q0)
    a2 = quat_rotate(q10, axes[2])
    q2 = quat_from_axis_angle(a2, angles[..., 2])
    rot = quat_mul(q2, q10)
    if rates is None:
        return rot, None
    w = axes[0] * rates[..., 0:1] + a1 * rates[..., 1:2] + a2 * rates[..., 2:3]
    return rot, w


def forward_kinematics(rig: CharacterRig, joint_q: np.ndarray, joint_qd: np.ndarray | None = None):
    """Link world poses (and COM twists) for frames of joint coordinates, as ``newton.eval_fk``.

    Returns ``pos (F, L, 3)``, ``rot (F, L, 4)`` and, when ``joint_qd`` is given,
    ``vel (F, L, 3)`` (COM linear velocity) and ``ang (F, L, 3)`` (angular velocity), world frame.
    """
    q = np.asarray(joint_q, dtype=np.float64)
    qd = None if joint_qd is None else np.asarray(joint_qd, dtype=np.float64)
    frames, n = q.shape[0], rig.num_links
    pos, rot = np.zeros((frames, n, 3)), np.zeros((frames, n, 4))
    vel, ang = np.zeros((frames, n, 3)), np.zeros((frames, n, 3))
    for j in range(n):
        parent, kind = rig.parents[j], rig.joint_types[j]
        c, d = rig.coord_start[j], rig.dof_start[j]
        # Joint motion X_j and its twist (linear, angular) in the joint parent frame.
        vj_lin = vj_ang = np.zeros((frames, 3))
        if kind == FREE:
            xj_p, xj_q = q[:, c:c + 3], q[:, c + 3:c + 7]
            if qd is not None:
                vj_lin, vj_ang = qd[:, d:d + 3], qd[:, d + 3:d + 6]
        elif kind == D6:
            xj_p = np.zeros((frames, 3))
            xj_q, w = d6_rotation(rig.axes[j], q[:, c:c + 3], None if qd is None else qd[:, d:d + 3])
            if qd is not None:
                vj_ang = w
        else:
            xj_p, xj_q = np.zeros((frames, 3)), np.broadcast_to(np.array([0.0, 0, 0, 1]), (frames, 4))
        if parent >= 0:
            wp_p, wp_q = pos[:, parent], rot[:, parent]
            wpj_p = wp_p + quat_rotate(wp_q, rig.parent_pos[j])
            wpj_q = quat_mul(wp_q, rig.parent_rot[j])
        else:
            wpj_p = np.broadcast_to(rig.parent_pos[j], (frames, 3))
            wpj_q = np.broadcast_to(rig.parent_rot[j], (frames, 4))
        wcj_p = wpj_p + quat_rotate(wpj_q, xj_p)
        wcj_q = quat_mul(wpj_q, xj_q)
        inv_c_q = quat_conj(rig.child_rot[j])
        inv_c_p = -quat_rotate(inv_c_q, rig.child_pos[j])
        pos[:, j] = wcj_p + quat_rotate(wcj_q, inv_c_p)
        rot[:, j] = quat_mul(wcj_q, inv_c_q)
        if qd is None:
            continue
        com_w = quat_rotate(rot[:, j], rig.body_com[j])  # child COM offset, world axes
        lin_w = quat_rotate(wpj_q, vj_lin)
        ang_w = quat_rotate(wpj_q, vj_ang)
        if parent >= 0:
            parent_com = pos[:, parent] + quat_rotate(rot[:, parent], rig.body_com[parent])
            v_parent_origin = vel[:, parent] + np.cross(ang[:, parent], pos[:, j] - parent_com)
            w_parent = ang[:, parent]
        else:
            v_parent_origin, w_parent = 0.0, 0.0
        if kind == FREE:
            lin_origin = lin_w - np.cross(ang_w, com_w)  # free-joint velocity is COM-referenced
        else:
            lin_origin = lin_w + np.cross(ang_w, pos[:, j] - wcj_p)
        omega = w_parent + ang_w
        vel[:, j] = v_parent_origin + lin_origin + np.cross(omega, com_w)
        ang[:, j] = omega
    if qd is None:
        return pos, rot, None, None
    return pos, rot, vel, ang


def center_of_mass(rig: CharacterRig, pos, rot, vel=None):
    """Whole-body COM position (F, 3) and, with ``vel``, its velocity, as body_state.py sums it."""
    m = rig.body_mass
    com_world = pos + quat_rotate(rot, rig.body_com)
    com = np.einsum("l,flk->fk", m, com_world) / m.sum()
    if vel is None:
        return com, None
    return com, np.einsum("l,flk->fk", m, vel) / m.sum()
