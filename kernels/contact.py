"""Per-(world, player) strike forces from Newton's contact sensor.

``SensorContact.force_matrix[row, col]`` is the force on striker shape ``row`` from target shape
``counterpart_indices[row][col]``. A player's strike force is the sum, over its strikers and the
*opponent's* target shapes, of the normal-force magnitudes (friction is not a hit).
"""

import warp as wp


@wp.kernel
def reduce_strike_forces(
    force_matrix: wp.array2d[wp.vec3],
    friction_matrix: wp.array2d[wp.vec3],
    row_slot: wp.array[wp.int32],  # (rows,) world * players + player of the striker's owner
    col_is_opponent: wp.array2d[wp.int32],  # (rows, cols) 1 where the target belongs to another player
    force_now: wp.array[wp.float32],  # (worlds * players,) accumulated, zeroed by the caller
):
    row, col = wp.tid()
    if col_is_opponent[row, col] == 0:
        return
    normal = force_matrix[row, col] - friction_matrix[row, col]
    magnitude = wp.length(normal)
    if magnitude > 0.0:
        wp.atomic_add(force_now, row_slot[row], magnitude)


@wp.kernel
def keep_max_and_clear(force_now: wp.array[wp.float32], force_max: wp.array[wp.float32]):
    """Max over the substeps of a control step; clears the per-substep accumulator."""
    i = wp.tid()
    force_max[i] = wp.max(force_max[i], force_now[i])
    force_now[i] = 0.0


@wp.kernel
def flag_positive(force: wp.array[wp.float32], flag: wp.array[wp.int32]):
    """1 where a (world, player) felt any ground force on a non-foot shape this step."""
    i = wp.tid()
    flag[i] = wp.where(force[i] > 0.0, 1, 0)
