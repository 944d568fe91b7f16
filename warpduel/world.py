"""W worlds of one sport on one device: Newton model, physics (MuJoCo-Warp, or MuJoCo's C library on
a CPU), and the device buffers (actions, body state, strike forces, falls) that torch reads
zero-copy. Contact sensing is :mod:`warpduel.contact_sensing`.

One control step (:meth:`DuelWorld.step`) = actions → PD targets → ``substeps`` physics steps
(contact forces sampled each substep, max kept) → body state. On CUDA the whole step is captured
once in a CUDA graph and replayed; on CPU it runs eagerly. Host code never loops over worlds.

(Why ~440 lines in one module: building the model, the solver and the buffers and stepping them all
work on one object's arrays; contact sensing and the CPU physics are their own modules already.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

import warpduel.kernels  # noqa: F401  (sets Warp to log warnings only)

from warpduel.character import CharacterInfo, inspect_character
from warpduel.config import SimConfig, SportConfig, WorldConfig
from warpduel.contact_sensing import ContactSensing, PlayerShapes
from warpduel.errors import AssetError, WarpduelError
from warpduel.kernels import body_state as bs_kernels
from warpduel.kernels.pd import actions_to_targets
from warpduel.kernels.reset import expand_world_mask, write_masked_joint_state
from warpduel.learn.phase_clock import phase

from warpduel.kernels.common import FREE_Q as FREE_COORDS, FREE_QD as FREE_DOFS  # noqa: F401  the root's free joint


@dataclass(frozen=True)
class Layout:
    """Index facts shared by every world (MuJoCo-Warp needs identical worlds)."""

    players: int
    links: int  # per player
    action_dim: int  # per player
    bodies_per_world: int
    coords_per_world: int
    dofs_per_world: int
    coords_per_player: int
    dofs_per_player: int
    link_names: tuple[str, ...]
    joint_names: tuple[str, ...]  # child link of each 3-DoF joint, in action order

    def action_index(self, joint: str, axis: int) -> int:
        """Slot of ``joint``'s rotation about ``axis`` (0=X, 1=Y, 2=Z) in a player's action."""
        return 3 * self.joint_names.index(joint) + axis

    @property
    def body_state_dim(self) -> int:
        return bs_kernels.body_state_dim(self.links)


def _import_newton():
    import newton  # heavy: kept out of the CLI's start-up

    return newton


def _new_builder(newton):
    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    return builder


def _yaw_quat(yaw: float) -> wp.quat:
    return wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), float(yaw))


class DuelWorld:
    """``worlds`` copies of an arena with ``players`` (1 or 2) characters of one sport."""

    def __init__(self, config: WorldConfig, device: str | None = None):
        config.sim.validate()
        if config.players not in (1, 2):
            raise WarpduelError(f"players must be 1 or 2, got {config.players}")
        if config.worlds < 1:
            raise WarpduelError(f"worlds must be at least 1, got {config.worlds}")
        self.config = config
        self.sport: SportConfig = config.sport
        self.sim: SimConfig = config.sim
        self.device = wp.get_device(device)
        self.worlds = config.worlds
        self.players = config.players
        self.character: CharacterInfo = inspect_character(self.sport.character_path())

        newton = _import_newton()
        self._newton = newton
        with wp.ScopedDevice(self.device):
            self._build_model(newton)
            self._build_solver(newton)
            self._build_buffers()
        self._graph = None
        self._raw_graph = None

    # ------------------------------------------------------------------ construction
    def _build_model(self, newton) -> None:
        char_path = self.sport.character_path()
        player = _new_builder(newton)
        try:
            player.add_usd(str(char_path), enable_self_collisions=False)
        except Exception as e:  # Newton raises many types for a bad file; name the file
            raise AssetError(str(char_path), f"Newton could not import it ({type(e).__name__}: {e})") from None
        if player.joint_count == 0 or player.joint_type[0] != newton.JointType.FREE:
            raise AssetError(str(char_path), "the articulation root must be a floating (free) body")
        self._player_builder = player

        world = _new_builder(newton)
        arena = self.sport.arena_path()
        if not arena.is_file():
            raise AssetError(str(arena), "arena file not found")
        world.add_usd(str(arena), load_visual_shapes=False)
        self._arena_shape_count = world.shape_count
        for p, (pos, yaw) in enumerate(self.start_placements()):
            world.add_builder(player, xform=wp.transform(wp.vec3(*pos), _yaw_quat(yaw)), label_prefix=f"p{p}")

        self._world_builder = world
        self.model = self._scene(newton, self.worlds)

        links = player.body_count
        q_start = list(player.joint_q_start) + [player.joint_coord_count]
        action_coords, lower, upper, joint_names = [], [], [], []
        for j, jt in enumerate(player.joint_type):
            if jt != newton.JointType.D6:
                continue
            joint_names.append(player.body_label[player.joint_child[j]].rsplit("/", 1)[-1])
            d0 = player.joint_qd_start[j]
            for k in range(3):
                action_coords.append(q_start[j] + k)
                lower.append(player.joint_limit_lower[d0 + k])
                upper.append(player.joint_limit_upper[d0 + k])
        action_dim = len(action_coords)
        if action_dim != self.character.action_dim:
            raise AssetError(str(char_path), f"Newton imported {action_dim // 3} 3-DoF joints, "
                                             f"the file declares {len(self.character.joints)}")
        coords_pp, dofs_pp = player.joint_coord_count, player.joint_dof_count
        self.layout = Layout(
            players=self.players,
            links=links,
            action_dim=action_dim,
            bodies_per_world=self.model.body_count // self.worlds,
            coords_per_world=self.model.joint_coord_count // self.worlds,
            dofs_per_world=self.model.joint_dof_count // self.worlds,
            coords_per_player=coords_pp,
            dofs_per_player=dofs_pp,
            link_names=tuple(label.rsplit("/", 1)[-1] for label in player.body_label),
            joint_names=tuple(joint_names),
        )
        assert self.layout.coords_per_world == self.players * coords_pp
        # Player p's coordinates start at p * coords_pp inside its world (players added in order).
        per_player = np.asarray(action_coords, dtype=np.int32)
        self._target_coord = wp.array(
            np.concatenate([per_player + p * coords_pp for p in range(self.players)]), dtype=wp.int32
        )
        self.shapes = PlayerShapes(self.model, player, self.character.role_shapes, self._arena_shape_count,
                                   self.worlds, self.players, self.layout.bodies_per_world, links)
        self.striker_shapes, self.target_shapes = self.shapes.of_role("striker"), self.shapes.of_role("target")
        self._limit_lower = wp.array(np.tile(np.asarray(lower, np.float32), self.players), dtype=wp.float32)
        self._limit_upper = wp.array(np.tile(np.asarray(upper, np.float32), self.players), dtype=wp.float32)
        self.joint_limits = (np.asarray(lower, np.float32), np.asarray(upper, np.float32))

    def _scene(self, newton, worlds: int):
        """The Newton model of ``worlds`` copies of the arena and its players, on one ground."""
        scene = _new_builder(newton)
        scene.replicate(self._world_builder, worlds)
        scene.add_ground_plane(cfg=newton.ModelBuilder.ShapeConfig(mu=self.sport.ground_friction))
        return scene.finalize(device=self.device)

    def start_placements(self) -> list[tuple[tuple[float, float, float], float]]:
        """Nominal (position, yaw) per player: facing each other along X across the centre."""
        if self.players == 1:
            return [((0.0, 0.0, 0.0), 0.0)]
        half = 0.5 * self.sport.start_distance
        return [((-half, 0.0, 0.0), 0.0), ((half, 0.0, 0.0), np.pi)]

    def _build_solver(self, newton) -> None:
        sim = self.sim
        self.state_0 = self.model.state()
        self.state_1 = self.model.state()
        self.control = self.model.control()
        newton.eval_fk(self.model, self.model.joint_q, self.model.joint_qd, self.state_0)
        rows = self.worlds * self.players
        self.strike_force = wp.zeros(rows, dtype=wp.float32)  # (world * players,) N, this control step
        self.fallen = wp.zeros(rows, dtype=wp.int32)
        if self.device.is_cpu and sim.cpu_solver == "mujoco-c":
            self.solver = None
            self._build_mujoco_c_batch(newton)
            return
        self.batch = None
        self.solver = newton.solvers.SolverMuJoCo(
            self.model,
            use_mujoco_contacts=sim.use_mujoco_contacts,
            njmax=sim.njmax,
            nconmax=sim.nconmax,
            iterations=sim.iterations,
            ls_iterations=sim.ls_iterations,
        )
        rigid_max = self.solver.get_max_contact_count() if sim.use_mujoco_contacts else None
        self.collision = newton.CollisionPipeline(self.model, rigid_contact_max=rigid_max, soft_contact_max=0)
        self.contacts = self.collision.contacts()
        self.observables = self.solver.observables(
            kinds={self.solver.ObservableKind.CONTACT_F}, contacts=self.contacts
        )
        self.sensing = ContactSensing(self.model, self.shapes, self.strike_force, self.fallen,
                                      str(self.sport.character_path()))

    def _build_mujoco_c_batch(self, newton) -> None:
        """MuJoCo's C library for every world (warpduel.mujoco_c), sensing the same contacts."""
        from warpduel.mujoco_c import MujocoCBatch

        template = self._scene(newton, 1)
        first = int(template.shape_world_start.numpy()[0]) + self._arena_shape_count
        local, per_player = self.shapes.local, self.shapes.per_player

        def shape(p, i):
            return first + p * per_player + i

        players = range(self.players)
        strike_pairs = [(shape(p, s), shape(q, t), p) for p in players for s in local("striker")
                        for q in players if q != p for t in local("target")]
        feet = set(local("foot"))
        ground_shapes = [(shape(p, i), p) for p in players for i in range(per_player) if i not in feet]
        ground = [i for i, label in enumerate(template.shape_label) if label == "ground_plane"]
        self.batch = MujocoCBatch(newton, template, self.model, self.sim, self.worlds, self.players,
                                  strike_pairs, ground_shapes, ground[0])

    def _build_buffers(self) -> None:
        rows = self.worlds * self.players
        lay = self.layout
        self.actions = wp.zeros((rows, lay.action_dim), dtype=wp.float32)
        self.body_state = wp.zeros((rows, lay.body_state_dim), dtype=wp.float32)
        self.facing = wp.zeros(rows, dtype=wp.transform)
        self._reset_mask = wp.zeros(self.worlds, dtype=wp.bool)
        self._art_mask = wp.zeros(rows, dtype=wp.bool)
        self._solver_mask = wp.zeros(self.worlds + 1, dtype=wp.bool)
        self._reset_q = wp.zeros((self.worlds, lay.coords_per_world), dtype=wp.float32)
        self._reset_qd = wp.zeros((self.worlds, lay.dofs_per_world), dtype=wp.float32)
        self.compute_body_state()

    # ------------------------------------------------------------------ torch views
    def torch_views(self) -> dict:
        """Zero-copy torch tensors of the device buffers, shaped (worlds, players, ...)."""
        shape = (self.worlds, self.players)
        return {
            "actions": wp.to_torch(self.actions).view(*shape, -1),
            "body_state": wp.to_torch(self.body_state).view(*shape, -1),
            "strike_force": wp.to_torch(self.strike_force).view(*shape),
            "fallen": wp.to_torch(self.fallen).view(*shape),
        }

    def link_poses(self) -> np.ndarray:
        """World-frame link poses (worlds, players, links, 7) as numpy (a host copy)."""
        lay = self.layout
        bq = self.state_0.body_q.numpy().reshape(self.worlds, lay.bodies_per_world, 7)
        return bq[:, : self.players * lay.links].reshape(self.worlds, self.players, lay.links, 7)

    # ------------------------------------------------------------------ stepping
    def _physics_substeps(self, with_sensor: bool) -> None:
        sim = self.sim
        for i in range(sim.substeps):
            if not sim.use_mujoco_contacts:
                self.collision.collide(self.state_0, self.contacts)
            last = i == sim.substeps - 1
            sample = with_sensor and (last or (i + 1) % sim.contact_sample_every == 0)
            obs = self.observables if sample else None
            self.solver.step(self.state_0, self.state_1, self.control, self.contacts, sim.physics_dt,
                             observables=obs)
            self.state_0, self.state_1 = self.state_1, self.state_0
            if sample:
                self.sensing.sample(self.state_0, self.contacts, self.observables, last)
        if sim.substeps % 2:
            # An odd number of swaps would leave the result in the other buffer; graphs need the
            # same buffer at the start of every replay.
            self.state_1.assign(self.state_0)
            self.state_0, self.state_1 = self.state_1, self.state_0

    def _apply_actions(self) -> None:
        lay = self.layout
        wp.launch(
            actions_to_targets,
            dim=(self.worlds * self.players, lay.action_dim),
            inputs=[self.actions, self._target_coord, self._limit_lower, self._limit_upper,
                    lay.coords_per_world, self.players, self.sim.action_range],
            outputs=[self.control.joint_target_q],
        )

    def compute_body_state(self) -> None:
        """Recompute :attr:`body_state` and :attr:`facing` from ``state_0`` (every step and reset
        does; call it after writing link poses or velocities into ``state_0`` yourself)."""
        lay = self.layout
        m = self.model
        wp.launch(
            bs_kernels.compute_body_state,
            dim=self.worlds * self.players,
            inputs=[self.state_0.body_q, self.state_0.body_qd, m.body_com, m.body_mass,
                    lay.bodies_per_world, lay.links, self.players],
            outputs=[self.body_state, self.facing],
        )

    def _control_step(self) -> None:
        self.strike_force.zero_()
        self._apply_actions()
        if self.batch is not None:
            self.batch.step(self.control.joint_target_q, self.layout.coords_per_world, self.state_0,
                            self.strike_force, self.fallen)
        else:
            self._physics_substeps(with_sensor=True)
        self.compute_body_state()

    def _use_graph(self) -> bool:
        return self.device.is_cuda and wp.is_mempool_enabled(self.device)

    def step(self, actions=None) -> None:
        """One 30 Hz control step for every world. ``actions`` (optional) is copied into
        :attr:`actions` first; writing into ``torch_views()["actions"]`` in place is cheaper."""
        if actions is not None:
            self._copy_actions(actions)
        with wp.ScopedDevice(self.device):
            if self.device.is_capturing:  # an env records its whole step (envs/captured.py): inline
                self._control_step()
                return
            with phase("physics", world=self):
                self._timed_step()

    def _timed_step(self) -> None:
        if not self._use_graph():
            self._control_step()
        elif self._graph is None:
            # The eager warm-up compiles kernels, allocates, and is this call's step; the
            # capture only records launches, it does not advance the simulation.
            self._control_step()
            with wp.ScopedCapture() as capture:
                self._control_step()
            self._graph = capture.graph
        else:
            wp.capture_launch(self._graph)

    def raw_step(self) -> None:
        """The physics substeps of one control step, nothing else: the benchmark's baseline."""
        with wp.ScopedDevice(self.device):
            if self._use_graph():
                if self._raw_graph is None:
                    self._physics_substeps(with_sensor=False)  # warm-up = this call's step
                    with wp.ScopedCapture() as capture:
                        self._physics_substeps(with_sensor=False)
                    self._raw_graph = capture.graph
                    return
                wp.capture_launch(self._raw_graph)
            elif self.batch is not None:
                self.batch.step(self.control.joint_target_q, self.layout.coords_per_world, self.state_0)
            else:
                self._physics_substeps(with_sensor=False)

    def _copy_actions(self, actions) -> None:
        a = np.asarray(actions, dtype=np.float32) if not hasattr(actions, "__cuda_array_interface__") else actions
        if hasattr(a, "shape") and tuple(a.shape)[-1] != self.layout.action_dim:
            raise WarpduelError(f"actions must have {self.layout.action_dim} values per player, got shape {tuple(a.shape)}")
        src = wp.from_torch(a.reshape(-1, self.layout.action_dim).contiguous()) if hasattr(a, "is_cuda") \
            else wp.array(np.reshape(a, (-1, self.layout.action_dim)), dtype=wp.float32, device=self.device)
        wp.copy(self.actions, src)

    # ------------------------------------------------------------------ resets
    def default_joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The model's start state, (worlds, players, coords) and (worlds, players, dofs)."""
        lay = self.layout
        q = self.model.joint_q.numpy().reshape(self.worlds, self.players, lay.coords_per_player)
        qd = self.model.joint_qd.numpy().reshape(self.worlds, self.players, lay.dofs_per_player)
        return q.copy(), qd.copy()

    def reset(self, mask, joint_q, joint_qd) -> None:
        """Set the joint state of the worlds where ``mask`` is true; other worlds are untouched.

        ``joint_q``: (worlds, players, coords_per_player), root as (x, y, z, qx, qy, qz, qw) then
        the 3-DoF joint angles; ``joint_qd``: (worlds, players, dofs_per_player). numpy or torch.
        """
        lay = self.layout
        with wp.ScopedDevice(self.device):
            self._reset_mask.assign(self._as_mask(mask))
            self._reset_q.assign(self._as_warp(joint_q, (self.worlds, lay.coords_per_world)))
            self._reset_qd.assign(self._as_warp(joint_qd, (self.worlds, lay.dofs_per_world)))
            wp.launch(write_masked_joint_state, dim=(self.worlds, max(lay.coords_per_world, lay.dofs_per_world)),
                      inputs=[self._reset_mask, self._reset_q, self._reset_qd],
                      outputs=[self.state_0.joint_q, self.state_0.joint_qd])
            wp.launch(expand_world_mask, dim=self.worlds * self.players,
                      inputs=[self._reset_mask, self.players],
                      outputs=[self._art_mask, self._solver_mask, self.strike_force, self.fallen])
            self._newton.eval_fk(self.model, self.state_0.joint_q, self.state_0.joint_qd, self.state_0,
                                 mask=self._art_mask)
            if self.batch is not None:
                self.batch.reset(self._reset_mask.numpy(), self.state_0)
            else:
                self.solver.reset(self.state_0, world_mask=self._solver_mask, flags=0)
            self.compute_body_state()

    # ------------------------------------------------------------------ checkpoints
    def _persistent_arrays(self) -> dict[str, wp.array]:
        """Everything a step reads that an earlier step wrote: enough to continue bit for bit."""
        arrays = {
            "joint_q": self.state_0.joint_q, "joint_qd": self.state_0.joint_qd,
            "body_q": self.state_0.body_q, "body_qd": self.state_0.body_qd,
            "joint_target_q": self.control.joint_target_q, "actions": self.actions,
            "body_state": self.body_state, "facing": self.facing,
            "strike_force": self.strike_force, "fallen": self.fallen,
        }
        if self.batch is not None:
            for k, a in self.batch.state_dict().items():
                arrays[k] = wp.array(a, dtype=wp.float64, device="cpu", copy=False)  # views: loading writes through
        data = getattr(self.solver, "mjw_data", None)
        if data is not None:
            arrays["mjw_qacc_warmstart"] = data.qacc_warmstart  # MuJoCo's solver warm start
        return arrays

    def state_dict(self) -> dict:
        """Host copies as torch tensors (checkpoints load with ``weights_only=True``)."""
        import torch

        return {k: torch.from_numpy(a.numpy().copy()) for k, a in self._persistent_arrays().items()}

    def load_state_dict(self, state: dict) -> None:
        for k, a in self._persistent_arrays().items():
            src = state[k]
            src = src.cpu().numpy() if hasattr(src, "cpu") else np.asarray(src)
            if src.shape != a.numpy().shape:
                raise WarpduelError(f"saved world state {k} has shape {src.shape}, this world has {tuple(a.shape)}",
                                    hint="resume with the same --worlds and character")
            a.assign(wp.array(src, dtype=a.dtype, device=self.device))

    def _as_mask(self, mask) -> wp.array:
        if isinstance(mask, wp.array):
            return mask
        if hasattr(mask, "is_cuda"):
            return wp.from_torch(mask.bool().contiguous())
        return wp.array(np.asarray(mask, dtype=bool).reshape(self.worlds), dtype=wp.bool, device=self.device)

    def _as_warp(self, x, shape) -> wp.array:
        if isinstance(x, wp.array):
            return x.reshape(shape)
        if hasattr(x, "is_cuda"):
            return wp.from_torch(x.reshape(shape).contiguous().float())
        return wp.array(np.asarray(x, dtype=np.float32).reshape(shape), dtype=wp.float32, device=self.device)
