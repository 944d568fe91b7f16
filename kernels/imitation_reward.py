"""Multiplicative imitation reward (docs/rewards.md#imitation), one thread per world, player 0.

Terms (weighted sums over the 3-DoF joints divided by n = joint_error_norm, or by Σ_j w_j when it
is 0; end effectors in the facing frame):
    e_pose = Σ_j w_j θ_j² / n   θ_j = angle of q_sim,j⁻¹ q_ref,j, q = Rx·Ry·Rz of the joint angles
    e_vel  = Σ_j w_j |ω_sim,j − ω_ref,j|² / n   ω_j = joint j's angular velocity, its child
             link's minus its parent link's (facing frame). Not joint-angle rates: those blow up
             near the XYZ gimbal (a jab's shoulder at −90° about Y), where link angular
             velocities stay well defined. Relative, so one whole-body spin counts once (e_root),
             not once per joint.
    e_ee   = mean_e |p_sim,e − p_ref,e|²   p_e = link e's origin + its rotation · ee_offset_e (its
             centre of mass with imitation.reward.ee_at_com, else zero: the wrist / ankle joint)
    e_root = w_p Δp² + w_θ Δθ² + w_v Δv² + w_ω Δω²   (root joint coordinates and velocities)
    e_com  = w_p Δp² + w_v Δv²                         (centre of mass, facing frame)
"""

import warp as wp

from warpduel.kernels.body_state import COM_VEL, LINK_ANGVEL, LINK_QUAT, PER_LINK
from warpduel.kernels.common import FREE_Q, ROOT_ANGVEL, ROOT_QUAT, quat_at, vec_at

TERMS = 5  # e_pose, e_vel, e_ee, e_root, e_com


@wp.func
def joint_quat(a: float, b: float, c: float) -> wp.quat:
    qx = wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), a)
    qy = wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), b)
    qz = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), c)
    return qx * qy * qz


@wp.func
def quat_angle_sq(q0: wp.quat, q1: wp.quat) -> float:
    # atan2 of the relative rotation stays exact near zero, where acos(dot) loses float32 precision
    r = wp.quat_inverse(q0) * q1
    angle = 2.0 * wp.atan2(wp.length(wp.vec3(r[0], r[1], r[2])), wp.abs(r[3]))
    return angle * angle


@wp.kernel
def imitation_reward(
    sim_q: wp.array2d[wp.float32],  # (worlds, coords_per_player) player 0's joint_q
    sim_qd: wp.array2d[wp.float32],  # (worlds, dofs_per_player)
    ref_q: wp.array2d[wp.float32],
    ref_qd: wp.array2d[wp.float32],
    sim_bs: wp.array2d[wp.float32],  # (worlds, body_state_dim)
    ref_bs: wp.array2d[wp.float32],
    joint_weight: wp.array[wp.float32],  # (joints,)
    joint_child: wp.array[wp.int32],  # (joints,) link index of each joint's child
    joint_parent: wp.array[wp.int32],  # (joints,) link index of each joint's parent
    ee_links: wp.array[wp.int32],
    ee_offset: wp.array[wp.vec3],  # (end effectors,) the measured point in the link's frame
    links: int,
    joint_error_norm: float,  # divides the weighted joint errors; 0: their weights' sum (a weighted mean)
    k: wp.array[wp.float32],  # k_pose, k_vel, k_ee, k_root, k_com
    root_w: wp.vec4,
    com_w: wp.vec2,
    reward: wp.array[wp.float32],
    terms: wp.array2d[wp.float32],  # (worlds, TERMS)
):
    w = wp.tid()
    joints = joint_weight.shape[0]
    e_pose = float(0.0)
    e_vel = float(0.0)
    w_sum = float(0.0)
    for j in range(joints):
        o = FREE_Q + 3 * j
        qs = joint_quat(sim_q[w, o], sim_q[w, o + 1], sim_q[w, o + 2])
        qr = joint_quat(ref_q[w, o], ref_q[w, o + 1], ref_q[w, o + 2])
        wj = joint_weight[j]
        e_pose += wj * quat_angle_sq(qs, qr)
        oc = joint_child[j] * PER_LINK + LINK_ANGVEL
        op = joint_parent[j] * PER_LINK + LINK_ANGVEL
        dv = (vec_at(sim_bs, w, oc) - vec_at(sim_bs, w, op)) - (vec_at(ref_bs, w, oc) - vec_at(ref_bs, w, op))
        e_vel += wj * wp.dot(dv, dv)
        w_sum += wj
    norm = w_sum
    if joint_error_norm > 0.0:
        norm = joint_error_norm
    e_pose = e_pose / norm
    e_vel = e_vel / norm

    e_ee = float(0.0)
    n_ee = ee_links.shape[0]
    for i in range(n_ee):
        o = ee_links[i] * PER_LINK
        off = ee_offset[i]
        d = (vec_at(sim_bs, w, o) + wp.quat_rotate(quat_at(sim_bs, w, o + LINK_QUAT), off)) \
            - (vec_at(ref_bs, w, o) + wp.quat_rotate(quat_at(ref_bs, w, o + LINK_QUAT), off))
        e_ee += wp.dot(d, d)
    e_ee = e_ee / float(n_ee)

    dp = vec_at(sim_q, w, 0) - vec_at(ref_q, w, 0)
    rs = quat_at(sim_q, w, ROOT_QUAT)
    rr = quat_at(ref_q, w, ROOT_QUAT)
    dv = vec_at(sim_qd, w, 0) - vec_at(ref_qd, w, 0)
    dw = vec_at(sim_qd, w, ROOT_ANGVEL) - vec_at(ref_qd, w, ROOT_ANGVEL)
    e_root = root_w[0] * wp.dot(dp, dp) + root_w[1] * quat_angle_sq(rs, rr) \
        + root_w[2] * wp.dot(dv, dv) + root_w[3] * wp.dot(dw, dw)

    oc = links * PER_LINK
    dc = vec_at(sim_bs, w, oc) - vec_at(ref_bs, w, oc)
    dcv = vec_at(sim_bs, w, oc + COM_VEL) - vec_at(ref_bs, w, oc + COM_VEL)
    e_com = com_w[0] * wp.dot(dc, dc) + com_w[1] * wp.dot(dcv, dcv)

    terms[w, 0] = e_pose
    terms[w, 1] = e_vel
    terms[w, 2] = e_ee
    terms[w, 3] = e_root
    terms[w, 4] = e_com
    reward[w] = wp.exp(-(k[0] * e_pose + k[1] * e_vel + k[2] * e_ee + k[3] * e_root + k[4] * e_com))
