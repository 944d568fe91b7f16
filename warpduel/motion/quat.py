"""Small vectorised quaternion helpers.

Convention: quaternions are (x, y, z, w) arrays with the components in the last axis; all
functions broadcast over leading axes. Rotations act on column vectors, so ``quat_mul(a, b)``
is the rotation "first b, then a" (matrix ``A @ B``).
"""

from __future__ import annotations

import numpy as np

_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def quat_identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    q = np.zeros(shape + (4,))
    q[..., 3] = 1.0
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b (rotate by b, then by a)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate = inverse for unit quaternions."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u, w = q[..., :3], q[..., 3:]
    # v' = v + 2w (u x v) + 2 u x (u x v): cheaper than building matrices.
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_from_axis_angle(axis: np.ndarray | str, angle: np.ndarray | float) -> np.ndarray:
    """Rotation by ``angle`` radians about ``axis`` (a 3-vector, normalised here, or "X"/"Y"/"Z")."""
    axis = _AXES[axis.upper()] if isinstance(axis, str) else np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([axis * np.sin(half), np.cos(half)], axis=-1)


def quat_from_euler(angles: np.ndarray, order: str, degrees: bool = False) -> np.ndarray:
    """Compose rotations about the axes named in ``order`` (any length, any letters of XYZ).

    ``angles[..., i]`` is the angle about ``order[i]``. The result is
    ``q(order[0]) * q(order[1]) * ...``, i.e. matrix ``R0 @ R1 @ ...``: intrinsic rotations
    in the listed order (the BVH convention), or equivalently rotations about fixed axes
    applied from the *last* letter to the first. For "x first about fixed axes" (ASF) pass
    the reversed order with reversed angles.
    """
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1] != len(order):
        raise ValueError(f"{len(order)} axes in order {order!r} but {angles.shape[-1]} angles")
    if degrees:
        angles = np.deg2rad(angles)
    q = quat_identity(angles.shape[:-1])
    for i, axis in enumerate(order):
        q = quat_mul(q, quat_from_axis_angle(axis, angles[..., i]))
    return q


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> unit quaternions with w >= 0 (Shepperd's method: built
    from the largest of w, x, y, z, so no division by a small component)."""
    m = np.asarray(m, dtype=np.float64)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = np.argmax(cand, -1)
    q = np.empty(m.shape[:-2] + (4,))
    r = np.sqrt(np.maximum(1.0 + 2.0 * cand.max(-1) - tr, 1e-300))  # 1 + 2*max - trace >= 1
    s = 0.5 / r
    w = np.stack([0.5 * r, (m[..., 2, 1] - m[..., 1, 2]) * s, (m[..., 0, 2] - m[..., 2, 0]) * s,
                  (m[..., 1, 0] - m[..., 0, 1]) * s], -1)
    x = np.stack([(m[..., 2, 1] - m[..., 1, 2]) * s, 0.5 * r, (m[..., 0, 1] + m[..., 1, 0]) * s,
                  (m[..., 0, 2] + m[..., 2, 0]) * s], -1)
    y = np.stack([(m[..., 0, 2] - m[..., 2, 0]) * s, (m[..., 0, 1] + m[..., 1, 0]) * s, 0.5 * r,
                  (m[..., 1, 2] + m[..., 2, 1]) * s], -1)
    z = np.stack([(m[..., 1, 0] - m[..., 0, 1]) * s, (m[..., 0, 2] + m[..., 2, 0]) * s,
                  (m[..., 1, 2] + m[..., 2, 1]) * s, 0.5 * r], -1)
    for i, cand_q in enumerate((w, x, y, z)):  # candidates are in (w, x, y, z) order: reorder
        sel = best == i
        q[sel] = cand_q[sel][..., [1, 2, 3, 0]]
    q = np.where(q[..., 3:] < 0.0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Shortest-path slerp, nlerp when nearly equal (the same formula as kernels/motion.py)."""
    q0, q1 = np.asarray(q0, dtype=np.float64), np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0.0, -q1, q1)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    near = d > 0.9995
    safe_s = np.where(near, 1.0, s)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe_s)
    w1 = np.where(near, t, np.sin(t * theta) / safe_s)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Axis * angle (..., 3) of unit quaternions, angle in [0, pi]."""
    q = np.where(q[..., 3:] < 0.0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., 3:])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * scale


def shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``a`` to direction ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-9:
        if c > 0:
            return np.array([0.0, 0.0, 0.0, 1.0])
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return quat_from_axis_angle(perp, np.pi)
    return quat_from_axis_angle(axis, np.arctan2(s, c))


def heading_turn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation about Z taking the ground projection of ``a`` onto that of ``b``."""
    ang = np.arctan2(b[1], b[0]) - np.arctan2(a[1], a[0])
    return quat_from_axis_angle("Z", ang)


def make_continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs along axis 0 so consecutive ones are in the same hemisphere."""
    q = np.array(q)
    for f in range(1, len(q)):
        q[f] = np.where(np.sum(q[f] * q[f - 1], axis=-1, keepdims=True) < 0.0, -q[f], q[f])
    return q
