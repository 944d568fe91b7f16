"""Boxing env (docs/rules.md#boxing, docs/rewards.md#boxing): two boxers in the 7 x 7 m roped ring.

Reward per player: r = r_match + w_close r_close + w_facing r_facing − w_energy r_energy − Σ w_pen r_pen
* r_match = dmg(pl → op) − dmg(op → pl). A player's strike this step is world.strike_force (the
  max over the substeps of the summed normal force its gloves apply to the opponent's target
  shapes); it is a *scoring touch* when ≥ min_touch_force (1 N) and the player's last scoring
  touch is at least touch_cooldown_s (0.5 s = 15 steps) ago; its damage is the force clipped at
  force_clip (200 N). Zero-sum: what one deals the other receives.
* r_close = exp(−3 d²), d = closest surface distance between own gloves and the opponent's target
  shapes (see warpduel/envs/competition.py).
* r_facing = exp(−5 |v̄·v̂ − 1|), v̄ = unit vector from own to opponent root on the ground, v̂ = own
  facing direction.
* r_energy = κ_dist(l) max(0, Σ_j ‖a_j‖² − energy_deadzone), a_j = Δ joint_qd over the control step
  (the 51 joint angle rates, root excluded; / dt with energy_per_second, the paper's form),
  κ_dist = 1 − exp(−50 max(0, l − 1)²), l = horizontal root distance (docs/rewards.md#boxing).
* knock-down (off by default, w_knockdown = 0): a player who falls while the opponent stays up
  pays w_knockdown to the opponent through r_match (zero-sum, on top of the faller's w_fall).
* penalties (binary, each ends the episode, ``terminated``): fall (world.fallen: a non-foot shape
  on the ground) → w_fall to the faller; stuck → w_stuck: the players' roots closer than 0.4 m
  for more than 5 s (both players), or a player's root within rope_margin of the ring's edge for
  more than 5 s (that player).
* 60 s → ``truncated``.
Scoreboard winner at an episode end: a lone faller loses (knock-down), otherwise the player with
more damage dealt this episode wins, equal damage is a draw.
"""

from __future__ import annotations

import warp as wp

from warpduel.envs.competition import CompetitionEnv
from warpduel.envs.boxing_config import BoxingConfig
from warpduel.kernels import boxing as KB


class BoxingEnv(CompetitionEnv):
    SPORT = "boxing"
    CONFIG = BoxingConfig
    GAME_INIT = KB.GAME_INIT
    cfg: BoxingConfig

    def _edge_margin(self) -> float:
        return self.cfg.rope_margin

    def _judge(self) -> None:
        w, c = self.world, self.cfg
        wp.launch(KB.boxing_judge, dim=self.num_envs,
                  inputs=[w.strike_force, w.fallen, w.body_state, self._player_dist, self._near_edge,
                          c.min_touch_force, c.force_clip, self.steps_of(c.touch_cooldown_s), c.too_close_dist,
                          self.steps_of(c.too_close_s), self.steps_of(c.near_ropes_s), self.steps_of(c.match_s),
                          c.w_fall, c.w_stuck, c.w_knockdown, c.w_received],
                  outputs=[self._steps, self._game, self._ep_stats, self._terms, self._step_stats, self._touch,
                           self._damage, self._terminated, self._truncated, self._done, self._winner, self._reason])
