"""How far the players' collision shapes go below the floor in bouts (issue 40: within 1 cm).

    python3 bench/bout_floor_clearance.py SPORT [--bouts N] [--duration S] [--seed K] [--red P --blue P]

Plays the bouts in parallel worlds with the shipped players (or those given), reads every world's
link poses after every control step, and takes each shape's lowest point (sphere: centre − r;
capsule: the lower end of its segment − r; box: its lowest corner) in the world frame. Prints one
JSON object: the lowest point over everything, and per player-frame the share below −5 mm and
−1 cm, separately for frames where the player stands (only feet touch) and the rest.
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from warpduel.motion.quat import quat_to_matrix


def lowest_points(poses: np.ndarray, spec, link_names) -> tuple[np.ndarray, np.ndarray]:
    """poses (…, links, 7) → (lowest point of any shape, lowest point of a non-foot shape), (…,)."""
    links = {link.name: link for link in spec.links}
    R = quat_to_matrix(poses[..., 3:7])  # (…, L, 3, 3)
    low_all = np.full(poses.shape[:-2], np.inf)
    low_body = np.full(poses.shape[:-2], np.inf)
    for i, name in enumerate(link_names):
        for s in links[name].shapes if name in links else ():
            rz = R[..., i, 2, :]  # the world z row: z of a local vector v is rz · v
            cz = poses[..., i, 2] + rz @ np.asarray(s.pos, float)
            if s.kind == "sphere":
                low = cz - s.radius
            elif s.kind == "capsule":
                axis = {"X": 0, "Y": 1, "Z": 2}[s.axis]
                low = cz - np.abs(rz[..., axis]) * 0.5 * (s.height or 0.0) - s.radius
            else:
                low = cz - 0.5 * np.abs(rz) @ np.asarray(s.size, float)
            low_all = np.minimum(low_all, low)
            if s.role != "foot":
                low_body = np.minimum(low_body, low)
    return low_all, low_body


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sport")
    ap.add_argument("--bouts", type=int, default=16)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--red", default=None)
    ap.add_argument("--blue", default=None)
    args = ap.parse_args()

    from warpduel.bout import check_duration, competition_config, load_player, players_physics, run_bouts, shipped_policy
    from warpduel.config import SimConfig, with_dynamics
    from warpduel.envs.factory import make_competition_env
    from warpduel.skeleton import spec_for_character

    players = [load_player(str(p or shipped_policy(args.sport, side)), args.sport)
               for p, side in ((args.red, "red"), (args.blue, "blue"))]
    physics = players_physics(players)
    duration = check_duration(args.duration, args.sport)
    env = make_competition_env(args.sport, args.bouts, device="cpu", seed=args.seed,
                               config=competition_config(args.sport, duration, None),
                               sim=with_dynamics(SimConfig(), physics) if physics else None)
    world = env.world
    spec = spec_for_character(str(world.sport.character_path()))
    names = world.layout.link_names
    lows, bodies = [], []

    def on_step(_seconds: float) -> None:
        low, body = lowest_points(world.link_poses(), spec, names)  # (worlds, 2)
        lows.append(low)
        bodies.append(body)

    run_bouts(args.sport, players, [(0, 1)] * args.bouts, duration=duration, seed=args.seed, env=env, on_step=on_step)
    low, body = np.stack(lows), np.stack(bodies)  # (steps, worlds, 2)
    standing = body > 0.02  # only the feet near the floor (a body shape within 2 cm counts as down)
    row = {"sport": args.sport, "bouts": args.bouts, "duration_s": duration, "seed": args.seed,
           "player_frames": int(low.size), "lowest_m": float(low.min()),
           "lowest_standing_m": float(low[standing].min()) if standing.any() else None,
           "lowest_down_m": float(low[~standing].min()) if (~standing).any() else None}
    for cut in (0.005, 0.01):
        key = f"{int(cut * 1000)}mm"
        row[f"share_below_{key}_standing"] = float((low[standing] < -cut).mean()) if standing.any() else None
        row[f"share_below_{key}_down"] = float((low[~standing] < -cut).mean()) if (~standing).any() else None
    print(json.dumps(row))


if __name__ == "__main__":
    main()
