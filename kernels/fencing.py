"""Fencing judge: first valid touch wins, a counter-touch within the window draws, penalties.

Episode state ``game (E, NUM_GAME)`` (int32): the step of each fencer's first touch (``G_FIRST``,
-1 = none) and the trigger vector (``G_TRIGGER``: 1 once that fencer touched the opponent, kept
until the episode ends). See warpduel/envs/fencing.py for the rules.
"""

import warp as wp

from warpduel.kernels.competition import (
    REASON_DIVERGED, REASON_DRAW, REASON_FALL, REASON_OUT, REASON_REAR_LIMIT, REASON_TIME, REASON_TOO_CLOSE,
    REASON_TOUCH, S_DEALT,
    S_FALL, S_OUT, S_RECEIVED, S_STUCK, S_TOO_CLOSE, S_TOUCHES, T_MATCH, T_PENALTY, WINNER_DRAW, WINNER_NONE,
    WINNER_P0, WINNER_P1, is_diverged,
)

G_FIRST = wp.constant(0)  # + player
G_TRIGGER = wp.constant(2)  # + player
TRIGGER_COL = 2
NUM_GAME = 4
GAME_INIT = (-1, -1, 0, 0)


@wp.func
def fencing_decide(touch0: bool, touch1: bool, step: int, first0: int, first1: int, window_steps: int):
    """One step of the first-touch rule. Returns (result, first0, first1): result is WINNER_NONE
    while undecided, WINNER_P0/P1 when a touch stood ``window_steps`` steps without a counter-touch,
    WINNER_DRAW on simultaneous touches or a counter-touch at most ``window_steps`` steps after
    the first touch."""
    result = int(WINNER_NONE)
    f0 = int(first0)
    f1 = int(first1)
    if f0 >= 0:
        if touch1:
            result = WINNER_DRAW
        elif step - f0 >= window_steps:
            result = WINNER_P0
    elif f1 >= 0:
        if touch0:
            result = WINNER_DRAW
        elif step - f1 >= window_steps:
            result = WINNER_P1
    else:
        if touch0 and touch1:
            result = WINNER_DRAW
            f0 = step
            f1 = step
        elif touch0:
            f0 = step
            if window_steps <= 0:
                result = WINNER_P0
        elif touch1:
            f1 = step
            if window_steps <= 0:
                result = WINNER_P1
    return result, f0, f1


@wp.kernel
def fencing_judge(
    strike_force: wp.array[wp.float32],  # (2E,) blade on the opponent's targets, N
    fallen: wp.array[wp.int32],
    body_state: wp.array2d[wp.float32],
    player_dist: wp.array[wp.float32],
    near_edge: wp.array[wp.int32],  # (2E,) outside the piste
    min_force: float,
    force_clip: float,
    window_steps: int,
    bout_steps: int,
    too_close_dist: float,
    too_close_terminates: int,
    match_scale: float,
    w_fall: float,
    w_out: float,
    w_too_close: float,
    rear_limit_concedes: int,
    steps: wp.array[wp.int32],
    game: wp.array2d[wp.int32],  # (E, NUM_GAME)
    terms: wp.array2d[wp.float32],
    step_stats: wp.array2d[wp.float32],
    touch: wp.array[wp.bool],
    damage: wp.array[wp.float32],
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
    t0 = strike_force[r0] >= min_force
    t1 = strike_force[r1] >= min_force
    if t0:
        game[e, G_TRIGGER] = 1
    if t1:
        game[e, G_TRIGGER + 1] = 1
    before0 = game[e, G_FIRST]
    before1 = game[e, G_FIRST + 1]
    result, first0, first1 = fencing_decide(t0, t1, n, before0, before1, window_steps)
    game[e, G_FIRST] = first0
    game[e, G_FIRST + 1] = first1

    too_close = player_dist[r0] < too_close_dist
    why = int(0)
    if result == WINNER_DRAW:
        why = why | REASON_DRAW
    elif result != WINNER_NONE:
        why = why | REASON_TOUCH
    for p in range(2):
        row = r0 + p
        fell = fallen[row] != 0
        out = near_edge[row] != 0
        if fell:
            why = why | REASON_FALL
        if out:
            why = why | REASON_OUT
        terms[row, T_PENALTY] = wp.where(fell, w_fall, 0.0) + wp.where(out, w_out, 0.0) \
            + wp.where(too_close, w_too_close, 0.0)
        hit = wp.where(p == 0, t0, t1)
        got = wp.where(p == 0, t1, t0)
        dealt = wp.where(hit, wp.min(strike_force[row], force_clip), 0.0)
        step_stats[row, S_DEALT] = dealt
        step_stats[row, S_RECEIVED] = wp.where(got, wp.min(strike_force[r0 + 1 - p], force_clip), 0.0)
        # a fencer's touch is its first valid one, counter-touches included (a blade held on
        # target through the counter-touch window is one touch, not one per step)
        registered = hit and wp.where(p == 0, before0, before1) < 0
        step_stats[row, S_TOUCHES] = wp.where(registered, 1.0, 0.0)
        step_stats[row, S_FALL] = wp.where(fell, 1.0, 0.0)
        step_stats[row, S_STUCK] = 0.0
        step_stats[row, S_OUT] = wp.where(out, 1.0, 0.0)
        step_stats[row, S_TOO_CLOSE] = wp.where(too_close, 1.0, 0.0)
        touch[row] = hit
        damage[row] = dealt
    if too_close and too_close_terminates != 0:
        why = why | REASON_TOO_CLOSE
    diverged = is_diverged(body_state, r0) or is_diverged(body_state, r1)
    if diverged:
        why = why | REASON_DIVERGED
    if rear_limit_concedes != 0 and result == WINNER_NONE and first0 < 0 and first1 < 0:
        # FIE t.28: a fencer who crosses the rear limit with both feet concedes a touch (a touch
        # waiting out its counter-touch window stands instead: docs/rules.md)
        rear0 = near_edge[r0] == 2
        rear1 = near_edge[r1] == 2
        if rear0 != rear1:
            result = wp.where(rear0, WINNER_P1, WINNER_P0)
            why = why | REASON_REAR_LIMIT
    time_over = n >= bout_steps
    if (why != 0 or time_over) and result == WINNER_NONE and not diverged:
        # The episode ends while a touch waits out its counter-touch window: the touch stands.
        if first0 >= 0:
            result = WINNER_P0
            why = why | REASON_TOUCH
        elif first1 >= 0:
            result = WINNER_P1
            why = why | REASON_TOUCH
    term = why != 0
    trunc = (not term) and time_over
    if time_over:
        why = why | REASON_TIME
        if result == WINNER_NONE and not diverged and not term:  # a penalty on the last step: no winner
            result = WINNER_DRAW
    m0 = float(0.0)
    if result == WINNER_P0:
        m0 = match_scale
    elif result == WINNER_P1:
        m0 = -match_scale
    if diverged:
        result = WINNER_NONE
        m0 = 0.0
    terms[r0, T_MATCH] = m0
    terms[r1, T_MATCH] = -m0
    terminated[e] = term
    truncated[e] = trunc
    done[e] = term or trunc
    reason[e] = why
    winner[e] = result
