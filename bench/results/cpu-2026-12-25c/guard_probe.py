"""Shipped players from the official distance, starts from every clip frame vs from the start skill's frames only."""
import json, sys
import numpy as np
from warpduel.bout import load_player, run_bouts, competition_config
from warpduel.bout_stats import summarize
from warpduel.envs.factory import make_competition_env
from warpduel.motion.builtin import builtin_clips
from warpduel.motion.clip import Clip
sport, skill, seed, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
clips = builtin_clips(sport)
if skill != "all":
    cut = []
    for c in clips:
        for k, (name, t0, t1, _) in enumerate(s for s in c.info["skills"] if s[0] == skill):
            f0, f1 = int(round(t0 * c.fps)), min(int(round(t1 * c.fps)), c.num_frames - 1)
            if f1 > f0:
                cut.append(Clip(name=f"{c.name}_{skill}{k}", fps=c.fps, joint_q=c.joint_q[f0:f1 + 1],
                                joint_qd=c.joint_qd[f0:f1 + 1], joint_names=c.joint_names, source=c.source))
    clips = cut
rules = competition_config(sport, 20.0)
red = load_player(f"assets/policies/{sport}_red.pt", sport, "red"); blue = load_player(f"assets/policies/{sport}_blue.pt", sport, "blue")
env = make_competition_env(sport, n, device="cpu", seed=seed, config=rules, clips=clips)
run = run_bouts(sport, [red, blue], [(0, 1)] * n, duration=20.0, seed=seed, env=env)
rows = [{"sport": sport, **b.as_dict()} for b in run.bouts]
early = sum(1 for r in rows if any(r["fell"]) and r["end_s"] < 3.0)
s = summarize(rows)
print(json.dumps({"starts": skill, "clips": len(clips), "seed": seed, "early_falls": early,
                  **{k: s[k] for k in ("damage_share", "decisive_share", "fall_share", "met_share", "touches_per_bout") if s.get(k) is not None}}))
