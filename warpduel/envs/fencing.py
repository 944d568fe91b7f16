"""Fencing env (docs/rules.md#fencing, docs/rewards.md#fencing): two fencers on the 2 x 12 m piste (no walls).

Reward per player: r = r_match + w_close r_close − Σ w_pen r_pen (+ w_facing r_facing − w_energy
r_energy, both off by default as in the paper's eq. 7).
* A *touch* this step: world.strike_force (the blade on the opponent's target shapes, max over the
  substeps) ≥ min_touch_force (1 N). The trigger l of that fencer becomes 1 and stays 1 for the
  episode (observed as (l_pl, l_op)).
* First touch rule: the first touch wins unless the other fencer touches within counter_touch_s
  (0.3 s = 9 steps, inclusive) — then it is a draw; touches in the same step are a draw. The bout
  ends when the result is known: at the counter-touch (draw) or when the window has passed (win),
  ``terminated``. r_match = +match_scale to the winner, −match_scale to the loser, 0 on a draw,
  only on that step.
* penalties (each ends the episode, ``terminated``): fall → w_fall, leaving the piste (root outside
  the strip, less piste_margin) → w_out, both to the offender; roots closer than too_close_dist
  (0.5 m) → w_too_close to both (ends the episode unless too_close_terminates is off).
* bout_s (20 s) without a result → draw, ``truncated``.
* An episode that ends (penalty or time) while a touch waits out its counter-touch window
  counts that touch: its fencer wins (r_match paid). Otherwise a penalty end has no winner
  (winner -1).
"""

from __future__ import annotations

import warp as wp

from warpduel.envs.competition import CompetitionEnv
from warpduel.envs.fencing_config import FencingConfig
from warpduel.kernels import fencing as KF


class FencingEnv(CompetitionEnv):
    SPORT = "fencing"
    CONFIG = FencingConfig
    GAME_INIT = KF.GAME_INIT
    TRIGGER_COL = KF.TRIGGER_COL
    cfg: FencingConfig

    def _capsule_points(self) -> int:
        return max(1, int(self.cfg.blade_points))

    def _edge_margin(self) -> float:
        return self.cfg.piste_margin

    def _judge(self) -> None:
        w, c = self.world, self.cfg
        wp.launch(KF.fencing_judge, dim=self.num_envs,
                  inputs=[w.strike_force, w.fallen, w.body_state, self._player_dist, self._near_edge,
                          c.min_touch_force, c.force_clip, self.steps_of(c.counter_touch_s), self.steps_of(c.bout_s),
                          c.too_close_dist, int(c.too_close_terminates), c.match_scale, c.w_fall, c.w_out,
                          c.w_too_close, int(c.rear_limit_concedes)],
                  outputs=[self._steps, self._game, self._terms, self._step_stats, self._touch, self._damage,
                           self._terminated, self._truncated, self._done, self._winner, self._reason])
