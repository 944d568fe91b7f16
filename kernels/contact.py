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


@wp.kernel
def strike_forces_from_sensors(
    sensordata: wp.array3d[wp.float64],  # (worlds, substeps, values) from MuJoCo's rollout
    sampled: wp.array[wp.int32],  # substeps whose contacts count (sim.contact_sample_every)
    sensor_player: wp.array[wp.int32],  # owner of each striker/target contact sensor
    contacts_per_sensor: int,
    force_max: wp.array[wp.float32],  # (worlds * players,) max over the control step, not cleared
):
    """MuJoCo ``contact`` sensors (force data, 3 values per contact in the contact frame, normal
    first) → a player's strike force: the sum of normal forces, max over the sampled substeps."""
    world, player = wp.tid()
    players = force_max.shape[0] // sensordata.shape[0]
    best = float(0.0)
    for k in range(sampled.shape[0]):
        step = sampled[k]
        total = float(0.0)
        for s in range(sensor_player.shape[0]):
            if sensor_player[s] != player:
                continue
            for c in range(contacts_per_sensor):
                total += wp.abs(float(sensordata[world, step, (s * contacts_per_sensor + c) * 3]))
        best = wp.max(best, total)
    slot = world * players + player
    force_max[slot] = wp.max(force_max[slot], best)


@wp.kernel
def ground_contact_flags(
    sensordata: wp.array3d[wp.float64],
    step: int,  # the control step's last substep
    offset: int,  # where the ground sensors start
    sensor_player: wp.array[wp.int32],
    flag: wp.array[wp.int32],  # (worlds * players,)
):
    """1 where a player's non-foot geom pushes on the ground (a fall), from MuJoCo ``contact``
    sensors reporting the strongest contact of each geom with the ground."""
    world, player = wp.tid()
    players = flag.shape[0] // sensordata.shape[0]
    hit = int(0)
    for s in range(sensor_player.shape[0]):
        if sensor_player[s] == player and wp.abs(float(sensordata[world, step, offset + 3 * s])) > 0.0:
            hit = 1
    flag[world * players + player] = hit
