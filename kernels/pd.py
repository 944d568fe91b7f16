"""Actions → PD position targets."""

import warp as wp


@wp.kernel
def actions_to_targets(
    actions: wp.array2d[wp.float32],  # (worlds * players, action_dim)
    target_coord: wp.array[wp.int32],  # (players * action_dim,) coordinate index inside a world
    limit_lower: wp.array[wp.float32],  # (players * action_dim,)
    limit_upper: wp.array[wp.float32],
    coords_per_world: int,
    players: int,
    action_range: float,
    joint_target_q: wp.array[wp.float32],
):
    """Absolute joint angles around the rest pose, clipped to ±range and to the joint limits
    (a target beyond a limit only makes the servo push against the limit)."""
    row, k = wp.tid()
    world = row // players
    player = row - world * players
    a = actions.shape[1]
    slot = player * a + k
    target = wp.clamp(actions[row, k], -action_range, action_range)
    target = wp.clamp(target, limit_lower[slot], limit_upper[slot])
    joint_target_q[world * coords_per_world + target_coord[slot]] = target
