"""Masked resets: overwrite the joint state of selected worlds only."""

import warp as wp


@wp.kernel
def write_masked_joint_state(
    world_mask: wp.array[wp.bool],  # (worlds,)
    src_q: wp.array2d[wp.float32],  # (worlds, coords_per_world)
    src_qd: wp.array2d[wp.float32],  # (worlds, dofs_per_world)
    joint_q: wp.array[wp.float32],
    joint_qd: wp.array[wp.float32],
):
    world, i = wp.tid()
    if not world_mask[world]:
        return
    nq = src_q.shape[1]
    nqd = src_qd.shape[1]
    if i < nq:
        joint_q[world * nq + i] = src_q[world, i]
    if i < nqd:
        joint_qd[world * nqd + i] = src_qd[world, i]


@wp.kernel
def expand_world_mask(
    world_mask: wp.array[wp.bool],
    players: int,
    articulation_mask: wp.array[wp.bool],  # (worlds * players,)
    solver_mask: wp.array[wp.bool],  # (worlds + 1,) last entry = global world, never reset
    force_max: wp.array[wp.float32],  # (worlds * players,) cleared for reset worlds
    fallen: wp.array[wp.int32],  # (worlds * players,) cleared for reset worlds
):
    row = wp.tid()
    world = row // players
    m = world_mask[world]
    articulation_mask[row] = m
    if row - world * players == 0:
        solver_mask[world] = m
    if m:
        force_max[row] = 0.0
        fallen[row] = 0
