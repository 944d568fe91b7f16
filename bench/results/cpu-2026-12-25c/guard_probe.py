"""Shipped players from the official distance: starts from every clip frame against starts from the
frames of one skill (the guard) only, as chosen in session 30 (campaign/LOG.md).

    python3 bench/results/cpu-2026-12-25c/guard_probe.py boxing guard|all 4242 100
"""
import json
import sys

from warpduel.bout import competition_config, load_player, run_bouts
from warpduel.bout_stats import summarize
from warpduel.envs.factory import make_competition_env
from warpduel.motion.builtin import builtin_clips
from warpduel.motion.start_poses import table_of

sport, skill, seed, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
clips = table_of(builtin_clips(sport), "" if skill == "all" else skill)
red = load_player(f"assets/policies/{sport}_red.pt", sport, "red")
blue = load_player(f"assets/policies/{sport}_blue.pt", sport, "blue")
env = make_competition_env(sport, n, device="cpu", seed=seed, config=competition_config(sport, 20.0), clips=clips)
rows = [{"sport": sport, **b.as_dict()} for b in run_bouts(sport, [red, blue], [(0, 1)] * n, duration=20.0,
                                                             seed=seed, env=env).bouts]
stats = summarize(rows)
keys = ("damage_share", "decisive_share", "fall_share", "met_share", "touches_per_bout")
print(json.dumps({"starts": skill, "clips": len(clips), "seed": seed,
                  "early_falls": sum(1 for r in rows if any(r["fell"]) and r["end_s"] < 3.0),
                  **{k: stats[k] for k in keys if stats.get(k) is not None}}))
