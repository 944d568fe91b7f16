"""Two-player competitive envs on DuelWorld: the machinery boxing and fencing share.

One env = ``num_envs`` worlds (E) × 2 players of one sport, all state on the device. A step:

    actions (E, 2, 51) → world.step() (physics substeps, strike forces, falls, body state)
      → competition_geometry  per player: r_close, r_facing, r_energy, distance, near-edge flag
      → <sport>_judge         per world: touches, r_match, penalties, episode flags, events
      → finish_step           per world: reward, episode sums, totals for consume_stats()
      → observation → final_obs copy → masked restart of finished worlds → observation

Every per-world rule is a Warp kernel (kernels/competition.py, kernels/boxing.py,
kernels/fencing.py); the host never loops over worlds and never reads device memory in
``step`` (on CUDA torch runs on Warp's stream, as in the imitation env).

Protocol (two-player form of the learner's env protocol, warpduel.learn.rollout):
    ``reset() -> obs (E, 2, D)``
    ``step(actions (E, 2, action_dim)) -> obs (E, 2, D), reward (E, 2), terminated (E,),
    truncated (E,), info`` with ``info["final_obs"] (E, 2, D)`` (the observation the step ended
    in, before the auto-reset), the step's events ``info["touch"] (E, 2) bool`` (a valid hit this
    step: boxing's scoring touches, a fencing blade on target), ``info["scored"] (E, 2)`` (1 where
    the judge put a touch on the scoreboard this step: boxing's touches, a fencer's first one),
    ``info["fell"] (E, 2)`` (1 where the player fell this step),
    ``info["damage"] (E, 2)`` (damage dealt this step), ``info["winner"] (E,)`` (WINNER_* at an
    episode end, -1 otherwise), ``info["reason"] (E,)`` (REASON_* bit flags, 0 while running) and
    ``info["reward_terms"] (E, 2, 5)`` (r_match, r_close, r_facing, r_energy unweighted; penalty
    weighted). Tensors are views the next step overwrites.
    ``consume_stats()``: means since the last call (one host sync; once per iteration).

Observation per player (``obs_layout()`` lists the blocks with sizes and frames):
    body state (266, own facing frame) | p_arena (2) | d_arena (2) | opponent links' positions
    and COM velocities (20 × 6, own facing frame) | striker block: for each own striker point s,
    each opponent target point then each opponent striker point, relative position and velocity
    (S × (T + S) × 6, in s's link frame) | target block: for each own target point t, each
    opponent striker point relative to t (T × S × 6, in t's link frame) | fencing: trigger (2).
"Upper body" and "targets" are the USD ``target`` tags (head, neck, chest, waist/upper back,
belly/lower back, both clavicles: T = 7 points at the target shapes' centres); striker points
are the glove centres (boxing, S = 2) or samples along the blade, tip first (fencing, S = 3).
The arena frame of player p is the arena centre turned by p's nominal start heading (player 0:
+X, player 1: -X), so the two players' arena coordinates are symmetric.

Totals: boxing 266 + 4 + 120 + 108 + 84 = 582, fencing 266 + 4 + 120 + 180 + 126 + 2 = 698. The
paper's 623 (boxing) is not broken down in its text; the authors' published env has the same
blocks (their d_arena is 3-D with a constant 0, their opponent block leaves out the root, and their
character and body state differ), so the totals differ while the content is the same.

r_close's d is the exact closest *surface* distance between own striker shapes and opponent
target shapes, each treated as its core segment (capsule axis; a sphere's centre) minus its
radius, clamped at 0 (boxes, which the shipped characters do not tag, would be centre points
with their smallest half extent as radius).

(Why ~450 lines in one module: one class whose device buffers every kernel of a step reads and
writes — geometry, judge inputs, stats, restarts, checkpoint state; each sport's rules and judge are
in their own modules, the kernels in kernels/.)

(Why ~450 lines in one module: a fifth of it is this docstring, the step protocol and the
observation layout written down where they are built; the sports' own parts are envs/<sport>.py.)
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
import warp as wp

from warpduel.config import SimConfig, SportConfig, WorldConfig, sport_config
from warpduel.envs.captured import CapturedSteps
from warpduel.envs.competition_config import CompetitionConfig
from warpduel.envs.state import arrays_state, load_arrays
from warpduel.learn.phase_clock import phase
from warpduel.errors import AssetError, WarpduelError
from warpduel.kernels import competition as K
from warpduel.world import FREE_DOFS, DuelWorld

SPHERE, CAPSULE, BOX = 3, 4, 7  # newton.GeoType values (checked at construction)
# Scoreboard codes (info["winner"], info["reason"] bits); the kernels' constants, re-exported.
WINNER_NONE, WINNER_P0, WINNER_P1, WINNER_DRAW = K.WINNER_NONE, K.WINNER_P0, K.WINNER_P1, K.WINNER_DRAW
REASON_NAMES = K.REASON_NAMES


def arena_size(path) -> tuple[float, float]:
    """The arena's (x, y) extent from its ``warpduel:size`` attribute (metres)."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    for prim in stage.Traverse():
        attr = prim.GetAttribute("warpduel:size")
        if attr and attr.HasAuthoredValue():
            v = attr.Get()
            return float(v[0]), float(v[1])
    raise AssetError(str(path), "no warpduel:size attribute (the arena's x, y extent in metres)")


class CompetitionEnv:
    """Base class; subclasses set SPORT, CONFIG, GAME_INIT, TRIGGER_COL and ``_judge``."""

    SPORT = ""
    CONFIG = CompetitionConfig
    GAME_INIT: tuple[int, ...] = ()
    TRIGGER_COL = -1
    TERM_NAMES = K.TERM_NAMES
    STAT_NAMES = K.STAT_NAMES
    REASONS = K.REASON_NAMES

    def __init__(self, num_envs: int = 16, device: str = "cpu", seed: int = 0, clips=None,
                 config: CompetitionConfig | None = None, sim: SimConfig | None = None,
                 sport: SportConfig | str | None = None):
        sport = sport_config(sport or self.SPORT) if sport is None or isinstance(sport, str) else sport
        self.cfg = config if config is not None else self.CONFIG()
        self.cfg.validate()
        # The world's nominal placement (world.default_joint_state) is the env's unjittered start.
        sport = dataclasses.replace(sport, start_distance=self.cfg.start_distance)
        if num_envs < 1:
            raise WarpduelError(f"num_envs must be at least 1, got {num_envs}")
        self.num_envs = num_envs
        self.players = 2
        self.seed = int(seed)
        # False: a finished world is not restarted inside step(), so a bout recorder still sees
        # its last state (the knock-down); its later steps mean nothing and must be ignored.
        self.auto_reset = True
        self.world = DuelWorld(WorldConfig(sport=sport, sim=sim or SimConfig(), worlds=num_envs, players=2,
                                           seed=seed), device=device)
        w = self.world
        self.wp_device = w.device
        self.device = torch.device("cuda", w.device.ordinal) if w.device.is_cuda else torch.device("cpu")
        lay = w.layout
        self.body_dim = lay.body_state_dim
        self.action_dim = lay.action_dim
        self.dt = w.sim.control_dt
        self.arena_size = arena_size(sport.arena_path())
        self.library = None
        if clips and self.cfg.use_reference_init:
            from warpduel.motion.library import MotionLibrary
            from warpduel.motion.rig import load_rig

            self.library = MotionLibrary(list(clips), rig=load_rig(str(sport.character_path())), device=w.device,
                                         seed=seed)
        with wp.ScopedDevice(self.wp_device):
            self._build_geometry()
            self._build_buffers()
        self._check_obs_dim(sport.name)
        self._captured = CapturedSteps(self.wp_device, w.sim.graph and w.batch is None, f"the {sport.name} env's step")
        if self.wp_device.is_cuda:
            torch.cuda.set_stream(wp.stream_to_torch(self.wp_device.stream))

    # ------------------------------------------------------------------ construction
    def _check_obs_dim(self, name: str) -> None:
        """Player files are checked against the registry's size before any world is built."""
        from warpduel import sports

        if name in sports.names() and sports.get(name).obs_dim != self.obs_dim:
            raise WarpduelError(f"{name}: the observation layout gives {self.obs_dim} values per player, the sports "
                                f"registry says {sports.get(name).obs_dim}", hint="update obs_dim in warpduel/sports.py")

    def _capsule_points(self) -> int:
        return 1

    def _edge_margin(self) -> float:
        return 0.0

    def _local_shapes(self, shapes: list[int]) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
        """(link, type, scale, transform in the link frame) of world 0 player 0's shapes."""
        m = self.world.model
        links = self.world.layout.links
        body, kind = m.shape_body.numpy(), m.shape_type.numpy()
        scale, tf = m.shape_scale.numpy().astype(np.float64), m.shape_transform.numpy().astype(np.float64)
        out = []
        for s in shapes:
            if 0 <= body[s] < links:
                out.append((int(body[s]), int(kind[s]), scale[s], tf[s]))
        return out

    @staticmethod
    def _core(kind: int, scale: np.ndarray, tf: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        from warpduel.motion.quat import quat_rotate

        c = tf[:3]
        if kind == CAPSULE:
            axis = quat_rotate(tf[3:7], np.array([0.0, 0.0, 1.0]))
            return c - axis * scale[1], c + axis * scale[1], float(scale[0])
        if kind == SPHERE:
            return c, c, float(scale[0])
        return c, c, float(np.min(scale[:3])) if kind == BOX else 0.0

    def _build_geometry(self) -> None:
        import newton

        geo = newton.GeoType
        assert (int(geo.SPHERE), int(geo.CAPSULE), int(geo.BOX)) == (SPHERE, CAPSULE, BOX)
        w = self.world
        strikers = self._local_shapes(w.striker_shapes)
        targets = self._local_shapes(w.target_shapes)
        f32 = np.float32

        def cores(shapes):
            link, a, b, r = [], [], [], []
            for l, kind, scale, tf in shapes:
                ca, cb, rad = self._core(kind, scale, tf)
                link.append(l)
                a.append(ca)
                b.append(cb)
                r.append(rad)
            return (wp.array(np.asarray(link, np.int32), dtype=wp.int32), wp.array(np.asarray(a, f32), dtype=wp.vec3),
                    wp.array(np.asarray(b, f32), dtype=wp.vec3), wp.array(np.asarray(r, f32), dtype=wp.float32))

        self._striker_core = cores(strikers)
        self._target_core = cores(targets)
        # Observation points: target shape centres; glove centres; K samples along a blade.
        s_link, s_off = [], []
        for l, kind, scale, tf in strikers:
            if kind == CAPSULE and self._capsule_points() > 1:
                a, b, r = self._core(kind, scale, tf)
                axis = (b - a) / max(np.linalg.norm(b - a), 1e-9)
                ends = (a - axis * r, b + axis * r)
                tip, hilt = sorted(ends, key=lambda x: -np.linalg.norm(x))  # tip: the far end
                n = self._capsule_points()
                for k in range(n):
                    s_link.append(l)
                    s_off.append(tip + (hilt - tip) * k / n)
            else:
                s_link.append(l)
                s_off.append(tf[:3])
        self.striker_points = len(s_link)
        self.target_points = len(targets)
        self._spoint_link = wp.array(np.asarray(s_link, np.int32), dtype=wp.int32)
        self._spoint_off = wp.array(np.asarray(s_off, f32), dtype=wp.vec3)
        self._tpoint_link = wp.array(np.asarray([t[0] for t in targets], np.int32), dtype=wp.int32)
        self._tpoint_off = wp.array(np.asarray([t[3][:3] for t in targets], f32), dtype=wp.vec3)
        self.striker_point_links = tuple(w.layout.link_names[i] for i in s_link)
        self.target_point_links = tuple(w.layout.link_names[t[0]] for t in targets)
        # player p's arena frame: the centre, turned by p's nominal heading (0, π)
        inv = [[0.0, 0.0, 0.0, 0.0, 0.0, np.sin(-yaw / 2), np.cos(-yaw / 2)] for yaw in (0.0, np.pi)]
        self._arena_inv = wp.array(np.asarray(inv, f32), dtype=wp.transform)

    def obs_layout(self) -> list[tuple[str, int, str]]:
        """(block, size, frame) in observation order."""
        lay = self.world.layout
        S, T = self.striker_points, self.target_points
        blocks = [
            ("body_state", self.body_dim, "own facing frame (the body state)"),
            ("p_arena", 2, "own arena frame (x, y of the root on the ground)"),
            ("d_arena", 2, "own arena frame (heading unit vector x, y)"),
            ("p_op_v_op", 6 * lay.links, "own facing frame (opponent link positions, COM velocities)"),
            ("striker_rel", 6 * S * (T + S),
             "own striker point's link frame (opponent targets, then opponent strikers)"),
            ("target_rel", 6 * T * S, "own target point's link frame (opponent striker points)"),
        ]
        if self.TRIGGER_COL >= 0:
            blocks.append(("trigger", 2, "(l_pl, l_op), 0/1"))
        return blocks

    def _build_buffers(self) -> None:
        w = self.world
        lay = w.layout
        E, R = self.num_envs, 2 * self.num_envs
        self.obs_dim = sum(size for _, size, _ in self.obs_layout())
        f, i = wp.float32, wp.int32
        self._obs = wp.zeros((R, self.obs_dim), dtype=f)
        self._final_obs = wp.zeros((R, self.obs_dim), dtype=f)
        self._terms = wp.zeros((R, K.NUM_TERMS), dtype=f)
        self._close_dist = wp.zeros(R, dtype=f)
        self._prev_close = wp.zeros(R, dtype=f)
        self._player_dist = wp.zeros(R, dtype=f)
        self._near_edge = wp.zeros(R, dtype=i)
        self._prev_qd = wp.zeros(w.state_0.joint_qd.shape[0], dtype=f)
        self._steps = wp.zeros(E, dtype=i)
        self._game_init = wp.array(np.asarray(self.GAME_INIT, np.int32), dtype=i)
        self._game = wp.array(np.tile(np.asarray(self.GAME_INIT, np.int32), (E, 1)), dtype=i)
        self._reward = wp.zeros(R, dtype=f)
        self._terminated = wp.zeros(E, dtype=wp.bool)
        self._truncated = wp.zeros(E, dtype=wp.bool)
        self._done = wp.zeros(E, dtype=wp.bool)
        self._winner = wp.full(E, -1, dtype=i)
        self._reason = wp.zeros(E, dtype=i)
        self._touch = wp.zeros(R, dtype=wp.bool)
        self._damage = wp.zeros(R, dtype=f)
        self._step_stats = wp.zeros((R, K.NUM_STATS), dtype=f)
        self._ep_stats = wp.zeros((R, K.NUM_STATS), dtype=f)
        self._tot_stats = wp.zeros((2, K.NUM_STATS), dtype=wp.float64)
        self._tot_terms = wp.zeros((2, K.NUM_TERMS), dtype=wp.float64)
        self._tot_misc = wp.zeros(K.NUM_MISC, dtype=wp.float64)
        # restarts
        q, qd = w.default_joint_state()
        self._base_q = wp.array(q.reshape(R, lay.coords_per_player), dtype=f)  # rest pose
        self._base_qd = wp.zeros((R, lay.dofs_per_player), dtype=f)
        self._reset_q = wp.zeros((E, lay.coords_per_world), dtype=f)
        self._reset_qd = wp.zeros((E, lay.dofs_per_world), dtype=f)
        self._row_mask = wp.zeros(R, dtype=wp.bool)
        self._rng_counter = wp.zeros(1, dtype=i)
        # half of the start-distance range now (a device value: captured steps read it as it changes)
        self._half_start_range = wp.array([0.5 * self.cfg.start_distance_range], dtype=f)
        self._clip = wp.zeros(R, dtype=i)
        self._time = wp.zeros(R, dtype=f)

        shape = (E, 2)
        self.obs_t = wp.to_torch(self._obs).view(*shape, -1)
        self.final_obs_t = wp.to_torch(self._final_obs).view(*shape, -1)
        self.reward_t = wp.to_torch(self._reward).view(*shape)
        self.terminated_t = wp.to_torch(self._terminated)
        self.truncated_t = wp.to_torch(self._truncated)
        self.actions_t = wp.to_torch(w.actions).view(*shape, -1)
        self._info = {
            "final_obs": self.final_obs_t,
            "touch": wp.to_torch(self._touch).view(*shape),
            "scored": wp.to_torch(self._step_stats).view(*shape, -1)[..., int(K.S_TOUCHES)],
            "fell": wp.to_torch(self._step_stats).view(*shape, -1)[..., int(K.S_FALL)],
            "damage": wp.to_torch(self._damage).view(*shape),
            "winner": wp.to_torch(self._winner),
            "reason": wp.to_torch(self._reason),
            "reward_terms": wp.to_torch(self._terms).view(*shape, -1),
        }

    # ------------------------------------------------------------------ protocol
    def reset(self) -> torch.Tensor:
        with wp.ScopedDevice(self.wp_device):
            self._done.fill_(True)
            self._restart(self._done)
            self._observe()
            wp.copy(self._prev_qd, self.world.state_0.joint_qd)
        return self.obs_t

    def step(self, actions: torch.Tensor):
        with wp.ScopedDevice(self.wp_device), phase("env"):
            self.actions_t.copy_(actions.reshape(self.actions_t.shape))
            self._captured(self._advance, key=self.auto_reset)
        return self.obs_t, self.reward_t, self.terminated_t, self.truncated_t, self._info

    def _advance(self) -> None:
        """The device work of one step after the actions are in: one graph when captured."""
        self.world.step()
        self._geometry()
        self._judge()
        self._finish()
        self._observe()
        wp.copy(self._final_obs, self._obs)
        if self.auto_reset:
            self._restart(self._done)
            self._observe()
        wp.copy(self._prev_qd, self.world.state_0.joint_qd)

    def consume_stats(self) -> dict[str, float]:
        """Means since the last call (one host sync): per finished episode (``episodes``,
        ``episode_length_s``, ``win_p0``/``win_p1``/``draw`` fractions, and each of STAT_NAMES per
        player-episode, also split ``_p0``/``_p1``) and per player-step (``step_<term>``)."""
        misc = self._tot_misc.numpy()
        stats = self._tot_stats.numpy()
        terms = self._tot_terms.numpy()
        out: dict[str, float] = {}
        steps = misc[K.M_STEPS]
        if steps > 0:
            for j, name in enumerate(K.TERM_NAMES):
                out[f"step_{name}"] = float(terms[:, j].sum() / (2 * steps))
        n = misc[K.M_EPISODES]
        out["episodes"] = float(n)
        out["diverged_worlds"] = float(misc[K.M_DIVERGED])
        if n > 0:
            out["episode_length_s"] = float(misc[K.M_LENGTH] / n * self.dt)
            out["win_p0"] = float(misc[K.M_WIN0] / n)
            out["win_p1"] = float(misc[K.M_WIN1] / n)
            out["draw"] = float(misc[K.M_DRAW] / n)
            for j, name in enumerate(K.STAT_NAMES):
                out[name] = float(stats[:, j].sum() / (2 * n))
                out[f"{name}_p0"] = float(stats[0, j] / n)
                out[f"{name}_p1"] = float(stats[1, j] / n)
        self._tot_misc.zero_()
        self._tot_stats.zero_()
        self._tot_terms.zero_()
        return out

    # ------------------------------------------------------------------ internals
    def _geometry(self) -> None:
        w = self.world
        lay = w.layout
        c = self.cfg
        sl, sa, sb, sr = self._striker_core
        tl, ta, tb, tr = self._target_core
        wp.launch(K.competition_geometry, dim=2 * self.num_envs,
                  inputs=[w.state_0.body_q, w.facing, w.state_0.joint_qd, self._prev_qd, lay.dofs_per_player, FREE_DOFS,
                          lay.bodies_per_world, lay.links, sl, sa, sb, sr, tl, ta, tb, tr,
                          wp.vec2(0.5 * self.arena_size[0], 0.5 * self.arena_size[1]), self._edge_margin(),
                          c.close_k, int(c.close_shaping == "potential"), self._steps, c.facing_k, c.kappa_k,
                          c.kappa_free_dist, 1.0 / self.dt if c.energy_per_second else 1.0, c.energy_deadzone,
                          self._prev_close],
                  outputs=[self._terms, self._close_dist, self._player_dist, self._near_edge])

    def _judge(self) -> None:
        raise NotImplementedError

    def _finish(self) -> None:
        c = self.cfg
        wp.launch(K.finish_step, dim=self.num_envs,
                  inputs=[c.w_close, c.w_facing, c.w_energy, self._done, self._reason, self._winner, self._steps,
                          self._terms, self._step_stats],
                  outputs=[self._reward, self._ep_stats, self._tot_stats, self._tot_terms, self._tot_misc])

    def _observe(self) -> None:
        w = self.world
        lay = w.layout
        wp.launch(K.competition_observation, dim=2 * self.num_envs,
                  inputs=[w.body_state, w.facing, w.state_0.body_q, w.state_0.body_qd, w.model.body_com,
                          lay.bodies_per_world, lay.links, self._arena_inv, self._spoint_link, self._spoint_off,
                          self._tpoint_link, self._tpoint_off, self._game, self.TRIGGER_COL],
                  outputs=[self._obs])

    def _restart(self, mask: wp.array) -> None:
        """Fresh episodes for the worlds where ``mask``: start placement and pose, game state."""
        c = self.cfg
        if self.library is not None:
            wp.launch(K.expand_rows, dim=2 * self.num_envs, inputs=[mask], outputs=[self._row_mask])
            self.library.draw(mask=self._row_mask, clip=self._clip, time=self._time)
            self.library.joint_state(self._clip, self._time, mask=self._row_mask, q_out=self._base_q,
                                     qd_out=self._base_qd)
        wp.launch(K.place_start_states, dim=(self.num_envs, 2),
                  inputs=[mask, self._base_q, self._base_qd, self.seed, self._rng_counter, 0.5 * c.start_distance,
                          self._half_start_range, c.start_pair_yaw, c.start_jitter_pos, c.start_jitter_yaw,
                          c.start_velocity_scale],
                  outputs=[self._reset_q, self._reset_qd])
        wp.launch(K.advance_counter, dim=1, inputs=[self._rng_counter])
        self.world.reset(mask, self._reset_q, self._reset_qd)
        wp.launch(K.restart_rows, dim=self.num_envs, inputs=[mask, self._steps, self._ep_stats, self._game,
                                                                self._game_init])

    def set_start_distance_range(self, metres: float) -> None:
        """Restarts from now on draw their distance from [start_distance − metres, start_distance]
        (a training schedule widening the starts to the official distance; no recapture needed)."""
        if not 0.0 <= metres < self.cfg.start_distance:
            raise WarpduelError(f"a start-distance range must be in [0, {self.cfg.start_distance}), got {metres}")
        self._half_start_range.fill_(0.5 * float(metres))

    def steps_of(self, seconds: float) -> int:
        return int(round(seconds / self.dt))

    # ------------------------------------------------------------------ checkpoints
    _STATE = ("_steps", "_game", "_prev_qd", "_obs", "_ep_stats", "_rng_counter", "_clip", "_time", "_base_q",
              "_base_qd", "_tot_stats", "_tot_terms", "_tot_misc", "_prev_close")

    def state_dict(self) -> dict[str, Any]:
        state = arrays_state(self, self._STATE)
        state["world"] = self.world.state_dict()
        if self.library is not None:
            state.update(self.library.rng_state())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_arrays(self, self._STATE, state, self.wp_device)
        self.world.load_state_dict(state["world"])
        if self.library is not None and "library_counter" in state:
            self.library.load_rng_state(state)
        self._captured.invalidate()  # the library's seed is a launch argument
