"""Two-player competition kernels shared by boxing and fencing (see warpduel/envs/competition.py).

Rows are ``world * 2 + player`` like every DuelWorld buffer; player ``p``'s opponent is row
``world * 2 + (1 - p)``. Link ``l`` of player ``p`` in world ``e`` is body
``e * bodies_per_world + p * links + l``. Body velocities follow Newton: ``body_qd`` = (COM linear
velocity, angular velocity), world frame.

Geometry the kernels read is *player-local* and identical for every player (MuJoCo-Warp needs
identical worlds): for striker shapes (gloves / blade) and target shapes (the USD ``target`` tags)
the owning link and the shape's core segment ``a``–``b`` in that link's frame plus its radius
(a sphere is a segment of zero length, a capsule its axis, see ``shape_cores`` in
warpduel/envs/competition.py), and the observation points (glove centres / blade samples, target
shape centres) as (link, offset in the link frame).

Per-step reward terms are written unweighted into ``terms[row, T_*]``; the sport judges
(kernels/boxing.py, kernels/fencing.py) fill ``T_MATCH`` and ``T_PENALTY`` (already weighted,
summed over the penalties that fired) and :func:`finish_step` combines them.

(Why ~460 lines in one module: the row layout, the stat / reason constants and the kernels every
sport's env runs share them; a sport's own rules live in kernels/<sport>.py. Fencing's trigger
column and its reason flags are still named here: issue 41's "one home per sport" is not done.)
"""

import warp as wp

from warpduel.kernels.common import FREE_Q, FREE_QD, ROOT_ANGVEL, ROOT_QUAT, quat_at, vec_at
from warpduel.kernels.common import advance_counter, is_diverged  # noqa: F401  (re-exported)

from warpduel.kernels.math import heading_angle

# ---------------------------------------------------------------- indices and codes (host + device)
T_MATCH = wp.constant(0)
T_CLOSE = wp.constant(1)
T_FACING = wp.constant(2)
T_ENERGY = wp.constant(3)
T_PENALTY = wp.constant(4)
NUM_TERMS = 5
TERM_NAMES = ("r_match", "r_close", "r_facing", "r_energy", "penalty")

# per player, per step (``step_stats``) and summed per episode (``ep_stats``)
S_DEALT = wp.constant(0)  # damage dealt (boxing: clipped force of scoring touches; fencing: same, info only)
S_RECEIVED = wp.constant(1)
S_TOUCHES = wp.constant(2)  # scoring touches (boxing) / a fencer's first valid touch, counter-touch included (fencing)
S_FALL = wp.constant(3)
S_STUCK = wp.constant(4)
S_OUT = wp.constant(5)  # near the ropes too long is S_STUCK; S_OUT is leaving the piste
S_TOO_CLOSE = wp.constant(6)
S_RETURN = wp.constant(7)
S_TERMS = wp.constant(8)  # S_TERMS + T_* : the unweighted reward terms
NUM_STATS = 8 + NUM_TERMS
STAT_NAMES = ("damage_dealt", "damage_received", "touches", "falls", "stuck", "out_of_arena", "too_close",
              "return") + TERM_NAMES

# world totals since the last consume (float64)
M_EPISODES = wp.constant(0)
M_LENGTH = wp.constant(1)  # control steps of the finished episodes
M_WIN0 = wp.constant(2)
M_WIN1 = wp.constant(3)
M_DRAW = wp.constant(4)
M_STEPS = wp.constant(5)  # world-steps taken (for per-step means)
M_DIVERGED = wp.constant(6)  # worlds whose simulation turned non-finite (ended and reset)
NUM_MISC = 7

# ``winner`` per world: -1 while the episode runs (or ended without a result), else
WINNER_NONE = wp.constant(-1)
WINNER_P0 = wp.constant(0)
WINNER_P1 = wp.constant(1)
WINNER_DRAW = wp.constant(2)

# ``reason`` per world: bit flags of why the episode ended this step (0 = it goes on)
REASON_TOUCH = wp.constant(1)  # fencing: a valid touch won the bout
REASON_DRAW = wp.constant(2)  # fencing: counter-touch within the window, or simultaneous touches
REASON_TIME = wp.constant(4)  # match / bout time over
REASON_FALL = wp.constant(8)
REASON_STUCK = wp.constant(16)  # boxing: too close too long, or near the ropes too long
REASON_OUT = wp.constant(32)  # fencing: left the piste
REASON_TOO_CLOSE = wp.constant(64)  # fencing: closer than the too-close distance
REASON_DIVERGED = wp.constant(128)  # non-finite simulation state (reward 0, world reset)
REASON_REAR_LIMIT = wp.constant(256)  # fencing: crossed the rear limit of the piste (concedes a touch)
REASON_NAMES = {1: "touch", 2: "draw", 4: "time", 8: "fall", 16: "stuck", 32: "out_of_arena",
                64: "too_close", 128: "diverged", 256: "rear_limit"}
EDGE_IN, EDGE_OUT, EDGE_REAR = 0, 1, 2  # near_edge codes: inside, out (or near the edge), out behind own start


# ---------------------------------------------------------------- geometry helpers
@wp.func
def segment_distance(p1: wp.vec3, q1: wp.vec3, p2: wp.vec3, q2: wp.vec3) -> float:
    """Closest distance between segments p1-q1 and p2-q2 (Ericson, Real-Time Collision Detection
    5.1.9); a segment of zero length is a point."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    eps = 1.0e-12
    s = float(0.0)
    t = float(0.0)
    if a <= eps and e <= eps:
        return wp.length(r)
    if a <= eps:
        t = wp.clamp(f / e, 0.0, 1.0)
    else:
        c = wp.dot(d1, r)
        if e <= eps:
            s = wp.clamp(-c / a, 0.0, 1.0)
        else:
            b = wp.dot(d1, d2)
            denom = a * e - b * b
            if denom > eps:
                s = wp.clamp((b * f - c * e) / denom, 0.0, 1.0)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = wp.clamp(-c / a, 0.0, 1.0)
            elif t > 1.0:
                t = 1.0
                s = wp.clamp((b - c) / a, 0.0, 1.0)
    return wp.length((p1 + d1 * s) - (p2 + d2 * t))


@wp.func
def point_state(body_q: wp.array[wp.transform], body_qd: wp.array[wp.spatial_vector],
                body_com: wp.array[wp.vec3], b: int, offset: wp.vec3):
    """World position and velocity of a point fixed on body ``b`` (offset in the body frame)."""
    x = body_q[b]
    p = wp.transform_point(x, offset)
    com = wp.transform_point(x, body_com[b])
    qd = body_qd[b]
    v = wp.spatial_top(qd) + wp.cross(wp.spatial_bottom(qd), p - com)
    return p, v


@wp.func
def ground_direction(frame: wp.transform) -> wp.vec3:
    return wp.quat_rotate(wp.transform_get_rotation(frame), wp.vec3(1.0, 0.0, 0.0))


@wp.func
def kappa_dist(l: float, k: float, free_dist: float) -> float:
    """κ_dist = 1 − exp(−k · max(0, l − free_dist)²): 0 while the players are close."""
    x = wp.max(0.0, l - free_dist)
    return 1.0 - wp.exp(-k * x * x)


@wp.func
def write_relative(obs: wp.array2d[wp.float32], row: int, k: int, inv_rot: wp.quat,
                   dp: wp.vec3, dv: wp.vec3) -> int:
    a = wp.quat_rotate(inv_rot, dp)
    b = wp.quat_rotate(inv_rot, dv)
    for c in range(3):
        obs[row, k + c] = a[c]
        obs[row, k + 3 + c] = b[c]
    return k + 6


# ---------------------------------------------------------------- per-step geometry and shared terms
@wp.kernel
def competition_geometry(
    body_q: wp.array[wp.transform],
    facing: wp.array[wp.transform],  # (2E,) facing frames from the body-state kernel
    joint_qd: wp.array[wp.float32],  # flat, player p of world e at (2e + p) * dofs_per_player
    prev_qd: wp.array[wp.float32],  # the same, one control step earlier
    dofs_per_player: int,
    root_dofs: int,
    bodies_per_world: int,
    links: int,
    striker_link: wp.array[wp.int32],
    striker_a: wp.array[wp.vec3],
    striker_b: wp.array[wp.vec3],
    striker_r: wp.array[wp.float32],
    target_link: wp.array[wp.int32],
    target_a: wp.array[wp.vec3],
    target_b: wp.array[wp.vec3],
    target_r: wp.array[wp.float32],
    arena_half: wp.vec2,  # half extents of the arena (x, y), centred on the origin
    edge_margin: float,  # a root further out than half - margin is "near the edge"
    close_k: float,
    close_potential: int,  # 1: T_CLOSE = Φ(s') − Φ(s), Φ = exp(−close_k d²) (potential-based shaping); 0: Φ(s')
    steps: wp.array[wp.int32],  # (E,) control steps of the episode before this one (0: its first step)
    facing_k: float,
    kappa_k: float,
    kappa_free: float,
    qd_scale: float,  # 1/dt → angular accelerations; 1 → velocity changes per step
    energy_deadzone: float,
    prev_close: wp.array[wp.float32],  # (2E,) Φ of the previous step (potential shaping), updated here
    terms: wp.array2d[wp.float32],  # (2E, NUM_TERMS): writes T_CLOSE, T_FACING, T_ENERGY
    close_dist: wp.array[wp.float32],  # (2E,) d of r_close
    player_dist: wp.array[wp.float32],  # (2E,) l: horizontal root distance
    near_edge: wp.array[wp.int32],  # (2E,)
):
    row = wp.tid()
    e = row // 2
    p = row - 2 * e
    orow = 2 * e + (1 - p)
    own = facing[row]
    opp = facing[orow]
    pos = wp.transform_get_translation(own)
    delta = wp.transform_get_translation(opp) - pos
    l = wp.length(delta)
    player_dist[row] = l
    # r_facing = exp(-k |v̄·v̂ − 1|), v̄ towards the opponent's ground position, v̂ own heading
    dot = float(1.0)
    if l > 1.0e-6:
        dot = wp.dot(delta / l, ground_direction(own))
    terms[row, T_FACING] = wp.exp(-facing_k * wp.abs(dot - 1.0))

    # r_close: closest surface distance between own strikers and the opponent's targets
    first = e * bodies_per_world + p * links
    ofirst = e * bodies_per_world + (1 - p) * links
    d = float(1.0e6)
    for i in range(striker_link.shape[0]):
        xs = body_q[first + striker_link[i]]
        sa = wp.transform_point(xs, striker_a[i])
        sb = wp.transform_point(xs, striker_b[i])
        for j in range(target_link.shape[0]):
            xt = body_q[ofirst + target_link[j]]
            ta = wp.transform_point(xt, target_a[j])
            tb = wp.transform_point(xt, target_b[j])
            d = wp.min(d, segment_distance(sa, sb, ta, tb) - striker_r[i] - target_r[j])
    d = wp.max(d, 0.0)
    close_dist[row] = d
    phi = wp.exp(-close_k * d * d)
    if close_potential != 0:
        # Σ_t (Φ_t+1 − Φ_t) telescopes: standing close earns nothing, only closing in does. The
        # first step of an episode has no previous Φ and earns 0 (docs/rewards.md#close-shaping).
        shaped = wp.where(steps[e] == 0, 0.0, phi - prev_close[row])
        prev_close[row] = phi
        terms[row, T_CLOSE] = shaped
    else:
        terms[row, T_CLOSE] = phi

    # r_energy = κ_dist(l) · max(0, Σ_j ‖a_j‖² − deadzone), joint (not root) rates
    s = float(0.0)
    base = row * dofs_per_player
    for k in range(root_dofs, dofs_per_player):
        a = (joint_qd[base + k] - prev_qd[base + k]) * qd_scale
        s += a * a
    terms[row, T_ENERGY] = kappa_dist(l, kappa_k, kappa_free) * wp.max(0.0, s - energy_deadzone)

    inside = wp.abs(pos[0]) <= arena_half[0] - edge_margin and wp.abs(pos[1]) <= arena_half[1] - edge_margin
    # player 0 starts on the -x side, player 1 on the +x side: beyond that end is behind them
    behind = wp.abs(pos[0]) > arena_half[0] - edge_margin and wp.where(p == 0, pos[0] < 0.0, pos[0] > 0.0)
    near_edge[row] = wp.where(inside, 0, wp.where(behind, 2, 1))


# ---------------------------------------------------------------- observation
@wp.kernel
def competition_observation(
    body_state: wp.array2d[wp.float32],  # (2E, B) own body state (facing frame)
    facing: wp.array[wp.transform],
    body_q: wp.array[wp.transform],
    body_qd: wp.array[wp.spatial_vector],
    body_com: wp.array[wp.vec3],
    bodies_per_world: int,
    links: int,
    arena_inv: wp.array[wp.transform],  # (2,) world → player p's arena frame
    spoint_link: wp.array[wp.int32],  # (S,) striker observation points
    spoint_off: wp.array[wp.vec3],
    tpoint_link: wp.array[wp.int32],  # (T,) target observation points
    tpoint_off: wp.array[wp.vec3],
    game: wp.array2d[wp.int32],  # (E, K) sport episode state
    trigger_col: int,  # fencing: game[e, trigger_col + p] is player p's touch history; -1: none
    obs: wp.array2d[wp.float32],  # (2E, D)
):
    """[body state | p_arena (2) | d_arena (2) | opponent links: position, COM velocity in the own
    facing frame (links x 6) | per own striker point s: every opponent target point, then every
    opponent striker point, relative position and velocity in s's link frame (S x (T + S) x 6) |
    per own target point t: every opponent striker point relative to t in t's link frame
    (T x S x 6) | (fencing) trigger (l_pl, l_op)]."""
    row = wp.tid()
    e = row // 2
    p = row - 2 * e
    nb = body_state.shape[1]
    for c in range(nb):
        obs[row, c] = body_state[row, c]
    k = nb
    own = facing[row]
    ainv = arena_inv[p]
    pa = wp.transform_point(ainv, wp.transform_get_translation(own))
    da = wp.quat_rotate(wp.transform_get_rotation(ainv), ground_direction(own))
    obs[row, k] = pa[0]
    obs[row, k + 1] = pa[1]
    obs[row, k + 2] = da[0]
    obs[row, k + 3] = da[1]
    k += 4

    to_facing = wp.transform_inverse(own)
    frot = wp.transform_get_rotation(to_facing)
    first = e * bodies_per_world + p * links
    ofirst = e * bodies_per_world + (1 - p) * links
    for l in range(links):
        x = body_q[ofirst + l]
        lp = wp.transform_point(to_facing, wp.transform_get_translation(x))
        lv = wp.quat_rotate(frot, wp.spatial_top(body_qd[ofirst + l]))
        for c in range(3):
            obs[row, k + c] = lp[c]
            obs[row, k + 3 + c] = lv[c]
        k += 6

    ns = spoint_link.shape[0]
    nt = tpoint_link.shape[0]
    for s in range(ns):
        b = first + spoint_link[s]
        ps, vs = point_state(body_q, body_qd, body_com, b, spoint_off[s])
        inv_rot = wp.quat_inverse(wp.transform_get_rotation(body_q[b]))
        for t in range(nt):
            pt, vt = point_state(body_q, body_qd, body_com, ofirst + tpoint_link[t], tpoint_off[t])
            k = write_relative(obs, row, k, inv_rot, pt - ps, vt - vs)
        for s2 in range(ns):
            po, vo = point_state(body_q, body_qd, body_com, ofirst + spoint_link[s2], spoint_off[s2])
            k = write_relative(obs, row, k, inv_rot, po - ps, vo - vs)
    for t in range(nt):
        b = first + tpoint_link[t]
        pt, vt = point_state(body_q, body_qd, body_com, b, tpoint_off[t])
        inv_rot = wp.quat_inverse(wp.transform_get_rotation(body_q[b]))
        for s in range(ns):
            po, vo = point_state(body_q, body_qd, body_com, ofirst + spoint_link[s], spoint_off[s])
            k = write_relative(obs, row, k, inv_rot, po - pt, vo - vt)
    if trigger_col >= 0:
        obs[row, k] = float(game[e, trigger_col + p])
        obs[row, k + 1] = float(game[e, trigger_col + 1 - p])


# ---------------------------------------------------------------- episode end bookkeeping
@wp.kernel
def finish_step(
    w_close: float,
    w_facing: float,
    w_energy: float,
    done: wp.array[wp.bool],  # (E,)
    reason: wp.array[wp.int32],  # (E,)
    winner: wp.array[wp.int32],  # (E,)
    steps: wp.array[wp.int32],  # (E,) control steps of the episode so far (this one included)
    terms: wp.array2d[wp.float32],  # (2E, NUM_TERMS)
    step_stats: wp.array2d[wp.float32],  # (2E, NUM_STATS): event columns filled by the judge
    reward: wp.array[wp.float32],  # (2E,)
    ep_stats: wp.array2d[wp.float32],  # (2E, NUM_STATS) running sums of this episode
    tot_stats: wp.array2d[wp.float64],  # (2, NUM_STATS) sums over finished episodes
    tot_terms: wp.array2d[wp.float64],  # (2, NUM_TERMS) sums over every step
    tot_misc: wp.array[wp.float64],  # (NUM_MISC,)
):
    """reward = r_match + w_close r_close + w_facing r_facing − w_energy r_energy − penalties
    (0 for a diverged world); episode sums; totals of finished episodes for consume_stats."""
    e = wp.tid()
    diverged = (reason[e] & REASON_DIVERGED) != 0
    for p in range(2):
        row = 2 * e + p
        r = terms[row, T_MATCH] + w_close * terms[row, T_CLOSE] + w_facing * terms[row, T_FACING] \
            - w_energy * terms[row, T_ENERGY] - terms[row, T_PENALTY]
        if diverged or not wp.isfinite(r):
            r = 0.0
            for j in range(NUM_TERMS):
                terms[row, j] = 0.0
        reward[row] = r
        step_stats[row, S_RETURN] = r
        for j in range(NUM_TERMS):
            step_stats[row, S_TERMS + j] = terms[row, j]
            wp.atomic_add(tot_terms, p, j, wp.float64(terms[row, j]))
        for j in range(NUM_STATS):
            ep_stats[row, j] = ep_stats[row, j] + step_stats[row, j]
    wp.atomic_add(tot_misc, M_STEPS, wp.float64(1.0))
    if diverged:
        wp.atomic_add(tot_misc, M_DIVERGED, wp.float64(1.0))
    if done[e]:
        for p in range(2):
            for j in range(NUM_STATS):
                wp.atomic_add(tot_stats, p, j, wp.float64(ep_stats[2 * e + p, j]))
        wp.atomic_add(tot_misc, M_EPISODES, wp.float64(1.0))
        wp.atomic_add(tot_misc, M_LENGTH, wp.float64(float(steps[e])))
        w = winner[e]
        if w == WINNER_P0:
            wp.atomic_add(tot_misc, M_WIN0, wp.float64(1.0))
        elif w == WINNER_P1:
            wp.atomic_add(tot_misc, M_WIN1, wp.float64(1.0))
        elif w == WINNER_DRAW:
            wp.atomic_add(tot_misc, M_DRAW, wp.float64(1.0))


# ---------------------------------------------------------------- resets
@wp.kernel
def expand_rows(world_mask: wp.array[wp.bool], row_mask: wp.array[wp.bool]):
    row = wp.tid()
    row_mask[row] = world_mask[row // 2]


@wp.kernel
def place_start_states(
    mask: wp.array[wp.bool],  # (E,)
    base_q: wp.array2d[wp.float32],  # (2E, coords_per_player) pose source (reference or rest pose)
    base_qd: wp.array2d[wp.float32],  # (2E, dofs_per_player)
    seed: int,
    counter: wp.array[wp.int32],  # (1,) restarts so far (advanced by advance_counter)
    half_distance: float,
    half_distance_range: wp.array[wp.float32],  # (1,) on the device: a schedule may change it between steps
    pair_yaw_range: float,
    jitter_pos: float,
    jitter_yaw: float,
    velocity_scale: float,  # the pose's velocities times this (0: the players start at rest)
    reset_q: wp.array2d[wp.float32],  # (E, 2 * coords_per_player)
    reset_qd: wp.array2d[wp.float32],  # (E, 2 * dofs_per_player)
):
    """Players face each other across the arena centre: player 0 at (-half, 0) heading +X,
    player 1 at (+half, 0) heading -X, half drawn per world in [half_distance -
    half_distance_range, half_distance] (one value for both players), the pair turned by a random yaw in ±pair_yaw_range about
    the centre, each root jittered by ±jitter_pos (x, y) and ±jitter_yaw. The pose (joint angles,
    root height and tilt, velocities) comes from ``base``; its root is moved and turned about the
    vertical so its heading is the placement's (velocities turned with it)."""
    e, p = wp.tid()
    if not mask[e]:
        return
    call = wp.rand_init(seed, counter[0])
    pair_state = wp.rand_init(wp.randi(call), e * 3)
    pair = (2.0 * wp.randf(pair_state) - 1.0) * pair_yaw_range
    half = half_distance - wp.randf(pair_state) * half_distance_range[0]  # drawn after the yaw: same yaws as before
    state = wp.rand_init(wp.randi(call), e * 3 + 1 + p)
    jx = (2.0 * wp.randf(state) - 1.0) * jitter_pos
    jy = (2.0 * wp.randf(state) - 1.0) * jitter_pos
    jyaw = (2.0 * wp.randf(state) - 1.0) * jitter_yaw
    side = wp.where(p == 0, -1.0, 1.0)
    c = wp.cos(pair)
    s = wp.sin(pair)
    x = side * half * c + jx
    y = side * half * s + jy
    yaw = pair + wp.where(p == 0, 0.0, wp.pi) + jyaw

    row = 2 * e + p
    nq = base_q.shape[1]
    nd = base_qd.shape[1]
    q0 = wp.normalize(quat_at(base_q, row, ROOT_QUAT))
    turn = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), yaw - heading_angle(q0))
    q1 = turn * q0
    oq = p * nq
    reset_q[e, oq + 0] = x
    reset_q[e, oq + 1] = y
    reset_q[e, oq + 2] = base_q[row, 2]
    for i in range(4):
        reset_q[e, oq + ROOT_QUAT + i] = q1[i]
    for i in range(FREE_Q, nq):
        reset_q[e, oq + i] = base_q[row, i]
    od = p * nd
    v = wp.quat_rotate(turn, wp.vec3(base_qd[row, 0], base_qd[row, 1], base_qd[row, 2])) * velocity_scale
    w = wp.quat_rotate(turn, vec_at(base_qd, row, ROOT_ANGVEL)) * velocity_scale
    for i in range(3):
        reset_qd[e, od + i] = v[i]
        reset_qd[e, od + ROOT_ANGVEL + i] = w[i]
    for i in range(FREE_QD, nd):
        reset_qd[e, od + i] = base_qd[row, i] * velocity_scale


@wp.kernel
def restart_rows(
    mask: wp.array[wp.bool],  # (E,)
    steps: wp.array[wp.int32],  # (E,)
    ep_stats: wp.array2d[wp.float32],  # (2E, NUM_STATS)
    int_state: wp.array2d[wp.int32],  # (E, K) sport episode state, restarted to int_init
    int_init: wp.array[wp.int32],  # (K,)
):
    e = wp.tid()
    if not mask[e]:
        return
    steps[e] = 0
    for p in range(2):
        for j in range(NUM_STATS):
            ep_stats[2 * e + p, j] = 0.0
    for j in range(int_state.shape[1]):
        int_state[e, j] = int_init[j]
