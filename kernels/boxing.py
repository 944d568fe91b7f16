"""Boxing judge: scoring touches with a cool-down, stuck timers, falls, r_match, episode flags.

Episode state ``game (E, NUM_GAME)`` (int32): the step of each player's last scoring touch
(``G_LAST``; far in the past at the start), the consecutive steps the players have been too close
(``G_CLOSE``) and each player's consecutive steps near the ropes (``G_ROPE``). See
warpduel/envs/boxing.py for the rules.
"""

import warp as wp

from warpduel.kernels.competition import (
    REASON_DIVERGED, REASON_FALL, REASON_STUCK, REASON_TIME, S_DEALT, S_FALL, S_OUT, S_RECEIVED, S_STUCK,
    S_TOO_CLOSE, S_TOUCHES, T_MATCH, T_PENALTY, WINNER_DRAW, WINNER_NONE, WINNER_P0, WINNER_P1, is_diverged,
)

G_LAST = wp.constant(0)  # + player
G_CLOSE = wp.constant(2)
G_ROPE = wp.constant(3)  # + player
NUM_GAME = 5
NEVER = -1000000  # "last touch" of a fresh episode
GAME_INIT = (NEVER, NEVER, 0, 0, 0)


@wp.func
def scoring_damage(force: float, step: int, last_touch: int, min_force: float, force_clip: float,
                   cooldown_steps: int) -> float:
    """Damage a strike scores: its force clipped at ``force_clip`` if it is a touch (>= min_force)
    and the striker's last scoring touch was at least ``cooldown_steps`` ago, else 0 (exactly)."""
    if force >= min_force and step - last_touch >= cooldown_steps:
        return wp.min(force, force_clip)
    return 0.0


@wp.kernel
def boxing_judge(
    strike_force: wp.array[wp.float32],  # (2E,) N, max over the substeps (world.strike_force)
    fallen: wp.array[wp.int32],  # (2E,)
    body_state: wp.array2d[wp.float32],  # (2E, B) for the divergence check
    player_dist: wp.array[wp.float32],  # (2E,) horizontal root distance
    near_edge: wp.array[wp.int32],  # (2E,) near the ropes
    min_force: float,
    force_clip: float,
    cooldown_steps: int,
    too_close_dist: float,
    too_close_steps: int,
    rope_steps: int,
    match_steps: int,
    w_fall: float,
    w_stuck: float,
    w_knockdown: float,  # zero-sum: to the player whose opponent fell alone, from the faller
    w_received: float,  # r_match = dealt − w_received · received (1: zero-sum, the paper's)
    steps: wp.array[wp.int32],  # (E,) advanced here
    game: wp.array2d[wp.int32],  # (E, NUM_GAME)
    ep_stats: wp.array2d[wp.float32],  # (2E, NUM_STATS) this episode so far (for the winner)
    terms: wp.array2d[wp.float32],  # (2E, NUM_TERMS): writes T_MATCH, T_PENALTY
    step_stats: wp.array2d[wp.float32],  # (2E, NUM_STATS): event columns
    touch: wp.array[wp.bool],  # (2E,) scoring touch this step
    damage: wp.array[wp.float32],  # (2E,) damage dealt this step
    terminated: wp.array[wp.bool],
    truncated: wp.array[wp.bool],
    done: wp.array[wp.bool],
    winner: wp.array[wp.int32],
    reason: wp.array[wp.int32],
):
    e = wp.tid()
    n = steps[e] + 1
    steps[e] = n
    r0 = 2 * e
    r1 = r0 + 1
    d0 = scoring_damage(strike_force[r0], n, game[e, G_LAST], min_force, force_clip, cooldown_steps)
    d1 = scoring_damage(strike_force[r1], n, game[e, G_LAST + 1], min_force, force_clip, cooldown_steps)
    if d0 > 0.0:
        game[e, G_LAST] = n
    if d1 > 0.0:
        game[e, G_LAST + 1] = n

    if player_dist[r0] < too_close_dist:
        game[e, G_CLOSE] = game[e, G_CLOSE] + 1
    else:
        game[e, G_CLOSE] = 0
    stuck_close = game[e, G_CLOSE] > too_close_steps
    why = int(0)
    for p in range(2):
        row = r0 + p
        if near_edge[row] != 0:
            game[e, G_ROPE + p] = game[e, G_ROPE + p] + 1
        else:
            game[e, G_ROPE + p] = 0
        stuck = stuck_close or game[e, G_ROPE + p] > rope_steps
        fell = fallen[row] != 0
        dealt = wp.where(p == 0, d0, d1)
        got = wp.where(p == 0, d1, d0)
        opp_fell = fallen[r0 + 1 - p] != 0
        knockdown = wp.where(opp_fell and not fell, w_knockdown, 0.0) - wp.where(fell and not opp_fell, w_knockdown, 0.0)
        terms[row, T_MATCH] = dealt - w_received * got + knockdown
        terms[row, T_PENALTY] = wp.where(fell, w_fall, 0.0) + wp.where(stuck, w_stuck, 0.0)
        step_stats[row, S_DEALT] = dealt
        step_stats[row, S_RECEIVED] = got
        step_stats[row, S_TOUCHES] = wp.where(dealt > 0.0, 1.0, 0.0)
        step_stats[row, S_FALL] = wp.where(fell, 1.0, 0.0)
        step_stats[row, S_STUCK] = wp.where(stuck, 1.0, 0.0)
        step_stats[row, S_OUT] = 0.0
        step_stats[row, S_TOO_CLOSE] = 0.0
        touch[row] = dealt > 0.0
        damage[row] = dealt
        if fell:
            why = why | REASON_FALL
        if stuck:
            why = why | REASON_STUCK
    if is_diverged(body_state, r0) or is_diverged(body_state, r1):
        why = why | REASON_DIVERGED
    term = why != 0
    trunc = (not term) and n >= match_steps
    if trunc:
        why = why | REASON_TIME
    terminated[e] = term
    truncated[e] = trunc
    done[e] = term or trunc
    reason[e] = why
    w = int(WINNER_NONE)
    if (term or trunc) and (why & REASON_DIVERGED) == 0:
        f0 = fallen[r0] != 0
        f1 = fallen[r1] != 0
        if f0 and not f1:
            w = WINNER_P1  # knock-down
        elif f1 and not f0:
            w = WINNER_P0
        else:
            total0 = ep_stats[r0, S_DEALT] + d0
            total1 = ep_stats[r1, S_DEALT] + d1
            if total0 > total1:
                w = WINNER_P0
            elif total1 > total0:
                w = WINNER_P1
            else:
                w = WINNER_DRAW
    winner[e] = w
