"""Imitation env bookkeeping on the device: clock, early termination, observation assembly."""

import warp as wp

from warpduel.kernels.body_state import COM_VEL, LINK_ANGVEL, LINK_QUAT, LINK_VEL, PER_LINK
from warpduel.kernels.common import is_diverged, quat_at, vec_at
from warpduel.kernels.math import canonical_quat


@wp.kernel
def advance_clock(time: wp.array[wp.float32], steps: wp.array[wp.int32], dt: float):
    i = wp.tid()
    time[i] = time[i] + dt
    steps[i] = steps[i] + 1


@wp.kernel
def time_ahead(time: wp.array[wp.float32], lead: float, out: wp.array[wp.float32]):
    i = wp.tid()
    out[i] = time[i] + lead


@wp.kernel
def episode_flags(
    reward: wp.array[wp.float32],
    terms: wp.array2d[wp.float32],  # (envs, TERMS) the reward's error terms
    body_state: wp.array2d[wp.float32],
    fallen: wp.array[wp.int32],
    clip: wp.array[wp.int32],
    time: wp.array[wp.float32],
    steps: wp.array[wp.int32],
    clip_duration: wp.array[wp.float32],
    history: wp.array2d[wp.float32],  # (envs, window) ring of recent rewards
    window: int,
    min_mean_reward: float,
    horizon: int,
    terminate_on_fall: int,
    terminated: wp.array[wp.bool],
    truncated: wp.array[wp.bool],
    done: wp.array[wp.bool],
    diverged_count: wp.array[wp.int32],  # (1,) diverged worlds so far (reset by the host)
):
    """Terminate on a fall or a mean reward over the last ``window`` steps below the threshold;
    truncate (time out, bootstrap) at the clip's end or the horizon."""
    i = wp.tid()
    n = steps[i]
    # A diverged simulation (non-finite state) ends the episode with reward 0 rather than
    # poisoning the batch; the reset restores a clean state and clears the solver's warm start.
    diverged = not wp.isfinite(reward[i]) or is_diverged(body_state, i)
    if diverged:
        reward[i] = 0.0
        for k in range(terms.shape[1]):  # nor its errors the iteration's metrics
            terms[i, k] = 0.0
        wp.atomic_add(diverged_count, 0, 1)
    history[i, (n - 1) % window] = reward[i]
    low = False
    if n >= window:
        s = float(0.0)
        for k in range(window):
            s += history[i, k]
        low = s / float(window) < min_mean_reward
    fell = terminate_on_fall != 0 and fallen[i] != 0
    term = fell or low or diverged
    trunc = (not term) and (time[i] >= clip_duration[clip[i]] or n >= horizon)
    terminated[i] = term
    truncated[i] = trunc
    done[i] = term or trunc


@wp.kernel
def restart_episodes(done: wp.array[wp.bool], steps: wp.array[wp.int32], history: wp.array2d[wp.float32]):
    i, k = wp.tid()
    if done[i]:
        history[i, k] = 0.0
        if k == 0:
            steps[i] = 0


@wp.kernel
def assemble_observation(
    sim_bs: wp.array2d[wp.float32],  # (envs, D)
    sim_facing: wp.array[wp.transform],  # (envs,)
    ref_bs: wp.array2d[wp.float32],  # (envs * K, D), each block in its own reference facing frame
    ref_facing: wp.array[wp.transform],  # (envs * K,)
    links: int,
    future: int,
    obs: wp.array2d[wp.float32],  # (envs, D * (1 + K))
):
    """obs = [own body state | future reference body states re-expressed in the *simulated*
    character's facing frame], so the policy sees where the reference is relative to itself."""
    e, j = wp.tid()  # j: 0 = own state copy, 1..K = future reference k = j - 1
    d = sim_bs.shape[1]
    if j == 0:
        for c in range(d):
            obs[e, c] = sim_bs[e, c]
        return
    r = e * future + (j - 1)
    to_sim = wp.transform_inverse(sim_facing[e]) * ref_facing[r]
    rot = wp.transform_get_rotation(to_sim)
    base = j * d
    for l in range(links + 1):  # links, then the COM block (position + velocity)
        o = l * PER_LINK
        p = wp.vec3(ref_bs[r, o], ref_bs[r, o + 1], ref_bs[r, o + 2])
        p = wp.transform_point(to_sim, p)
        for c in range(3):
            obs[e, base + o + c] = p[c]
        if l == links:
            v = wp.quat_rotate(rot, vec_at(ref_bs, r, o + COM_VEL))
            for c in range(3):
                obs[e, base + o + COM_VEL + c] = v[c]
        else:
            q = canonical_quat(rot * quat_at(ref_bs, r, o + LINK_QUAT))
            v = wp.quat_rotate(rot, vec_at(ref_bs, r, o + LINK_VEL))
            w = wp.quat_rotate(rot, vec_at(ref_bs, r, o + LINK_ANGVEL))
            for c in range(4):
                obs[e, base + o + LINK_QUAT + c] = q[c]
            for c in range(3):
                obs[e, base + o + LINK_VEL + c] = v[c]
                obs[e, base + o + LINK_ANGVEL + c] = w[c]
