"""A third sport that exists only in the tests: sumo. Its own rules (push the opponent out of a
4.55 m circle, or make them fall), its own judge kernel, its own arena (a round dohyo with two
start lines) — registered with ``warpduel.sports.register`` and built from this file alone, to
show that a sport needs no edit of the package. It borrows the boxer and its clips.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import warp as wp

from warpduel import sports
from warpduel.config import SportConfig
from warpduel.envs.competition import CompetitionEnv
from warpduel.envs.competition_config import CompetitionConfig
from warpduel.errors import WarpduelError
from warpduel.kernels.competition import (
    REASON_DIVERGED, REASON_FALL, REASON_OUT, REASON_TIME, S_DEALT, S_FALL, S_OUT, S_RECEIVED, S_STUCK,
    S_TOO_CLOSE, S_TOUCHES, T_MATCH, T_PENALTY, WINNER_DRAW, WINNER_NONE, WINNER_P0, WINNER_P1, is_diverged,
)

DOHYO_RADIUS = 2.275  # m: a 15-shaku circle
SAND = (0.86, 0.74, 0.52)


@dataclasses.dataclass(frozen=True)
class SumoConfig(CompetitionConfig):
    ring_radius: float = DOHYO_RADIUS
    bout_s: float = 2.0  # short: a test sport
    start_distance: float = 1.0
    w_close: float = 0.0
    w_fall: float = 1.0
    w_win: float = 1.0  # r_match: +w_win to the winner, −w_win to the loser

    def validate(self) -> None:
        super().validate()
        if not self.ring_radius > 0.5 * self.start_distance:
            raise WarpduelError(f"sumo: ring_radius {self.ring_radius} m leaves the players outside at the start")


@wp.kernel
def sumo_judge(
    facing: wp.array[wp.transform],  # (2E,) the players' ground frames: their roots on the floor
    fallen: wp.array[wp.int32],
    body_state: wp.array2d[wp.float32],
    ring_radius: float,
    bout_steps: int,
    w_fall: float,
    w_win: float,
    steps: wp.array[wp.int32],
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
    """A player loses by leaving the circle or by falling; both at once is a draw."""
    e = wp.tid()
    n = steps[e] + 1
    steps[e] = n
    r0 = 2 * e
    why = int(0)
    lost0 = False
    lost1 = False
    for p in range(2):
        row = r0 + p
        pos = wp.transform_get_translation(facing[row])
        out = pos[0] * pos[0] + pos[1] * pos[1] > ring_radius * ring_radius
        fell = fallen[row] != 0
        if out:
            why = why | REASON_OUT
        if fell:
            why = why | REASON_FALL
        if p == 0:
            lost0 = out or fell
        else:
            lost1 = out or fell
        terms[row, T_PENALTY] = wp.where(fell, w_fall, 0.0)
        step_stats[row, S_DEALT] = 0.0
        step_stats[row, S_RECEIVED] = 0.0
        step_stats[row, S_TOUCHES] = 0.0
        step_stats[row, S_FALL] = wp.where(fell, 1.0, 0.0)
        step_stats[row, S_STUCK] = 0.0
        step_stats[row, S_OUT] = wp.where(out, 1.0, 0.0)
        step_stats[row, S_TOO_CLOSE] = 0.0
        touch[row] = False
        damage[row] = 0.0
    won0 = lost1 and not lost0
    won1 = lost0 and not lost1
    terms[r0, T_MATCH] = wp.where(won0, w_win, 0.0) - wp.where(won1, w_win, 0.0)
    terms[r0 + 1, T_MATCH] = wp.where(won1, w_win, 0.0) - wp.where(won0, w_win, 0.0)
    if is_diverged(body_state, r0) or is_diverged(body_state, r0 + 1):
        why = why | REASON_DIVERGED
    term = why != 0
    trunc = (not term) and n >= bout_steps
    if trunc:
        why = why | REASON_TIME
    terminated[e] = term
    truncated[e] = trunc
    done[e] = term or trunc
    reason[e] = why
    w = int(WINNER_NONE)
    if (term or trunc) and (why & REASON_DIVERGED) == 0:
        w = WINNER_DRAW
        if won0:
            w = WINNER_P0
        elif won1:
            w = WINNER_P1
    winner[e] = w


class SumoEnv(CompetitionEnv):
    SPORT = "sumo"
    CONFIG = SumoConfig
    GAME_INIT = (0,)  # sumo keeps no episode state of its own
    cfg: SumoConfig

    def _judge(self) -> None:
        w, c = self.world, self.cfg
        wp.launch(sumo_judge, dim=self.num_envs,
                  inputs=[w.facing, w.fallen, w.body_state, c.ring_radius, self.steps_of(c.bout_s), c.w_fall,
                          c.w_win],
                  outputs=[self._steps, self._terms, self._step_stats, self._touch, self._damage, self._terminated,
                           self._truncated, self._done, self._winner, self._reason])


def build_dohyo(path: Path) -> Path:
    """The arena: a square of floor with a round clay ring painted on it and two start lines; no
    colliders (sumo has no ropes)."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Dohyo").GetPrim()
    stage.SetDefaultPrim(root)
    side = 2 * DOHYO_RADIUS + 1.0
    root.CreateAttribute("warpduel:size", Sdf.ValueTypeNames.Float2, custom=True).Set(Gf.Vec2f(side, side))
    root.CreateAttribute("warpduel:floorColor", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(0.7, 0.6, 0.4))
    a = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    ring = UsdGeom.Mesh.Define(stage, "/Dohyo/ring")
    ring.CreatePointsAttr([Gf.Vec3f(float(DOHYO_RADIUS * np.cos(t)), float(DOHYO_RADIUS * np.sin(t)), 0.001) for t in a])
    ring.CreateFaceVertexCountsAttr([len(a)])
    ring.CreateFaceVertexIndicesAttr(list(range(len(a))))
    ring.CreateDisplayColorAttr([Gf.Vec3f(*SAND)])
    for tag, x in (("red", -0.35), ("blue", 0.35)):  # shikiri-sen: 6 cm x 80 cm white lines
        line = UsdGeom.Mesh.Define(stage, f"/Dohyo/start_line_{tag}")
        line.CreatePointsAttr([Gf.Vec3f(x - 0.03, -0.4, 0.002), Gf.Vec3f(x + 0.03, -0.4, 0.002),
                               Gf.Vec3f(x + 0.03, 0.4, 0.002), Gf.Vec3f(x - 0.03, 0.4, 0.002)])
        line.CreateFaceVertexCountsAttr([4])
        line.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        line.CreateDisplayColorAttr([Gf.Vec3f(0.95, 0.95, 0.95)])
    stage.GetRootLayer().Save()
    return path


def register(arena: Path) -> sports.Sport:
    return sports.register(sports.Sport(
        "sumo", SportConfig("sumo", "boxer.usda", str(arena), ground_friction=1.0, start_distance=1.0),
        rules=SumoConfig, env="tests.sumo_sport:SumoEnv", experts=2, obs_dim=582, clips="boxing",
        length_key="bout_s", scored_by="touches"))
