"""How much imitation reward simple open-loop actions earn on a motion set (CPU is fine):
``rest`` (all-zero actions = the rest pose), ``mean`` (the clips' mean pose, where fresh policies
start) and ``track`` (PD targets = the next reference frame). Prints one JSON line per mode with
the mean reward over the first 5 and all steps after reference-state starts, and e_vel per joint.

    python3 bench/open_loop_tracking.py --sport boxing --motion builtin:boxing
    python3 bench/open_loop_tracking.py --sport boxing --motion clips.npz --steps 20
    python3 bench/open_loop_tracking.py --sport fencing --noise 0.1   # with exploration noise
    python3 bench/open_loop_tracking.py --sport boxing --lead 3       # targets 3 steps ahead
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch
import warp as wp

from warpduel.envs.imitation import ImitationEnv
from warpduel.motion.inputs import load_input
from warpduel.pretrain import mean_pose


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sport", default="boxing")
    ap.add_argument("--motion", default=None, help="a clip file, mocap file or builtin:SPORT")
    ap.add_argument("--worlds", type=int, default=8)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lead", type=int, default=1,
                    help="track mode: PD targets = the reference this many control steps ahead")
    ap.add_argument("--noise", type=float, default=0.0,
                    help="std of Gaussian noise added to every action (a policy's exploration)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    clips = load_input(args.motion or f"builtin:{args.sport}").clips
    env = ImitationEnv(clips, args.sport, num_envs=args.worlds, device="cpu", seed=args.seed)
    links = list(env.rig.link_names)
    joints = env.world.layout.joint_names
    child = [links.index(j) for j in joints]
    parent = [int(env.rig.parents[c]) for c in child]
    pose = mean_pose(clips)
    dt = env.world.sim.control_dt
    gen = torch.Generator().manual_seed(args.seed)
    for mode in ("rest", "mean", "track"):
        env.reset()
        rewards, e_vel = [], np.zeros(len(joints))
        for _ in range(args.steps):
            if mode == "rest":
                actions = torch.zeros(args.worlds, env.action_dim)
            elif mode == "mean":
                actions = pose.expand(args.worlds, -1)
            else:
                ahead = wp.array(env._time.numpy() + args.lead * dt, dtype=wp.float32, device="cpu")
                q, _ = env.library.joint_state(env._clip, ahead)
                actions = torch.as_tensor(q.numpy()[:, 7:])
            if args.noise > 0:
                actions = actions + args.noise * torch.randn(actions.shape, generator=gen)
            env.step(actions)
            rewards.append(float(env.reward_fn.reward.numpy().mean()))
            sim, ref = env.world.body_state.numpy(), env._ref_bs.numpy()

            def omega(b, link):
                return b[:, 13 * link + 10:13 * link + 13]

            for j, (c, p) in enumerate(zip(child, parent)):
                d = (omega(sim, c) - omega(sim, p)) - (omega(ref, c) - omega(ref, p))
                e_vel[j] += (d ** 2).sum(1).mean() / args.steps
        print(json.dumps({"mode": mode, "noise": args.noise, "lead": args.lead,
                          "reward_first5": round(float(np.mean(rewards[:5])), 4),
                          "reward_all": round(float(np.mean(rewards)), 4), "e_vel": round(float(e_vel.mean()), 3),
                          "e_vel_by_joint": {j: round(float(v), 2) for j, v in
                                             sorted(zip(joints, e_vel), key=lambda x: -x[1])[:6]}}), flush=True)


if __name__ == "__main__":
    main()
