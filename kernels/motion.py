"""Sampling the motion library on the device (see warpduel/motion/library.py).

The library stores every clip's frames back to back: per frame the link world poses and COM
twists (Newton's body_qd convention: COM linear velocity, angular velocity) from forward
kinematics, the whole-body COM and its velocity, and the player's joint_q / joint_qd. A query
(clip, time) is clamped to [0, duration] and interpolated between the two neighbouring frames:
positions and velocities linearly, rotations by slerp. Body states are written with the same
wp.funcs as the simulator's body-state kernel, so reference and simulated states share one
layout and one facing-frame computation.
"""

import warp as wp

from warpduel.kernels.common import FREE_Q, ROOT_QUAT, quat_at
from warpduel.kernels.common import advance_counter  # noqa: F401  (re-exported)

from warpduel.kernels.body_state import write_com_state, write_link_state
from warpduel.kernels.math import facing_frame

NLERP_DOT = 0.9995  # above this cos(angle) slerp's sin(theta) division is ill-conditioned


@wp.func
def quat_slerp_short(q0: wp.quat, q1: wp.quat, t: float) -> wp.quat:
    """Shortest-path slerp (nlerp when the two are nearly equal); the numpy twin is
    warpduel.motion.quat.quat_slerp."""
    d = wp.dot(q0, q1)
    b = q1
    if d < 0.0:
        b = -q1
        d = -d
    w0 = 1.0 - t
    w1 = t
    if d <= NLERP_DOT:
        theta = wp.acos(wp.clamp(d, -1.0, 1.0))
        s = wp.sin(theta)
        w0 = wp.sin((1.0 - t) * theta) / s
        w1 = wp.sin(t * theta) / s
    return wp.normalize(q0 * w0 + b * w1)


@wp.func
def frame_pair(start: int, frames: int, fps: float, t: float):
    """Global indices of the frames around time t (clamped to the clip) and the blend weight."""
    duration = float(frames - 1) / fps
    u = wp.clamp(t, 0.0, duration) * fps
    i0 = wp.min(int(wp.floor(u)), frames - 1)
    i1 = wp.min(i0 + 1, frames - 1)
    a = wp.clamp(u - float(i0), 0.0, 1.0)
    return start + i0, start + i1, a


@wp.func
def lerp_transform(x0: wp.transform, x1: wp.transform, a: float) -> wp.transform:
    p = wp.lerp(wp.transform_get_translation(x0), wp.transform_get_translation(x1), a)
    q = quat_slerp_short(wp.transform_get_rotation(x0), wp.transform_get_rotation(x1), a)
    return wp.transform(p, q)


@wp.kernel
def sample_body_state(
    clip_start: wp.array[wp.int32],
    clip_frames: wp.array[wp.int32],
    clip_fps: wp.array[wp.float32],
    link_x: wp.array2d[wp.transform],  # (frames, links) world poses
    link_qd: wp.array2d[wp.spatial_vector],  # (frames, links) (COM velocity, angular velocity)
    com: wp.array[wp.vec3],  # (frames,)
    com_vel: wp.array[wp.vec3],
    clip: wp.array[wp.int32],  # (N,) query clip
    time: wp.array[wp.float32],  # (N,) query time, seconds
    offsets: wp.array[wp.float32],  # (K,) added to time: one body-state block per offset
    out: wp.array2d[wp.float32],  # (N * K, body_state_dim), row n * K + k
    facing: wp.array[wp.transform],  # (N * K,) facing frame of each sampled reference
):
    n, k = wp.tid()
    c = clip[n]
    f0, f1, a = frame_pair(clip_start[c], clip_frames[c], clip_fps[c], time[n] + offsets[k])
    row = n * offsets.shape[0] + k
    links = link_x.shape[1]
    frame = facing_frame(lerp_transform(link_x[f0, 0], link_x[f1, 0], a))
    facing[row] = frame
    to_facing = wp.transform_inverse(frame)
    for l in range(links):
        x = lerp_transform(link_x[f0, l], link_x[f1, l], a)
        v0 = link_qd[f0, l]
        v1 = link_qd[f1, l]
        v = wp.lerp(wp.spatial_top(v0), wp.spatial_top(v1), a)
        w = wp.lerp(wp.spatial_bottom(v0), wp.spatial_bottom(v1), a)
        write_link_state(out, row, l, to_facing, x, v, w)
    write_com_state(out, row, links, to_facing, wp.lerp(com[f0], com[f1], a), wp.lerp(com_vel[f0], com_vel[f1], a))


@wp.kernel
def sample_joint_state(
    clip_start: wp.array[wp.int32],
    clip_frames: wp.array[wp.int32],
    clip_fps: wp.array[wp.float32],
    joint_q: wp.array2d[wp.float32],  # (frames, coords): root position, root quaternion, angles
    joint_qd: wp.array2d[wp.float32],  # (frames, dofs)
    clip: wp.array[wp.int32],
    time: wp.array[wp.float32],
    mask: wp.array[wp.bool],  # optional (N,): only rows where true are written
    q_out: wp.array2d[wp.float32],  # (N, coords)
    qd_out: wp.array2d[wp.float32],  # (N, dofs)
):
    n = wp.tid()
    if mask:
        if not mask[n]:
            return
    c = clip[n]
    f0, f1, a = frame_pair(clip_start[c], clip_frames[c], clip_fps[c], time[n])
    for i in range(3):
        q_out[n, i] = wp.lerp(joint_q[f0, i], joint_q[f1, i], a)
    r = quat_slerp_short(quat_at(joint_q, f0, ROOT_QUAT), quat_at(joint_q, f1, ROOT_QUAT), a)
    for i in range(4):
        q_out[n, ROOT_QUAT + i] = r[i]
    # Angles are unwrapped along each clip (continuous), so plain lerp is right.
    for i in range(FREE_Q, joint_q.shape[1]):
        q_out[n, i] = wp.lerp(joint_q[f0, i], joint_q[f1, i], a)
    for i in range(joint_qd.shape[1]):
        qd_out[n, i] = wp.lerp(joint_qd[f0, i], joint_qd[f1, i], a)


@wp.kernel
def draw_clip_times(
    seed: int,
    counter: wp.array[wp.int32],  # (1,) draws so far; advanced by advance_counter afterwards
    cum_weight: wp.array[wp.float32],  # (C,) inclusive cumulative clip weights
    clip_frames: wp.array[wp.int32],
    clip_fps: wp.array[wp.float32],
    mask: wp.array[wp.bool],  # optional (N,)
    clip: wp.array[wp.int32],  # (N,) out
    time: wp.array[wp.float32],  # (N,) out, uniform in [0, duration)
):
    n = wp.tid()
    if mask:
        if not mask[n]:
            return
    # One stream per (draw call, row): reproducible from the seed, independent of the mask and
    # of how many rows earlier calls had (the call's seed is hashed from the call counter).
    call = wp.rand_init(seed, counter[0])
    state = wp.rand_init(wp.randi(call), n)
    clips = cum_weight.shape[0]
    target = wp.randf(state) * cum_weight[clips - 1]
    c = int(0)
    while c < clips - 1 and cum_weight[c] <= target:
        c += 1
    duration = float(clip_frames[c] - 1) / clip_fps[c]
    clip[n] = c
    time[n] = wp.randf(state) * duration
