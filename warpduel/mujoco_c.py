"""Many worlds on MuJoCo's C library: the CPU physics of ``sim.cpu_solver = "mujoco-c"``.

Newton's ``SolverMuJoCo(use_mujoco_cpu=True)`` simulates one world. Here Newton compiles the
MuJoCo model of *one* world (the template: arena + players, every conversion Newton does), and
MuJoCo's own threaded ``rollout`` steps one copy of the physics state per world through the
substeps of a control step, in C++ threads, returning the state and sensor values of every substep.
The Newton model of all worlds keeps serving everything else (joint/body state, forward kinematics,
the observation kernels), so the envs cannot tell the backends apart.

Why not Newton's contact sensor: rollout returns only states and MuJoCo sensor values, so the
strike and ground contacts are MuJoCo ``contact`` sensors added to the template while Newton
builds it (one per striker × opponent-target geom pair, one per non-foot geom × ground), reduced
per player by Warp kernels (``kernels/contact.py``) once per control step.

The authoritative state stays in float64 (MuJoCo's precision) between control steps; Newton's
float32 joint state is derived from it after each step and written back only on resets.
"""

from __future__ import annotations

import contextlib
import os

import numpy as np
import warp as wp

from warpduel.errors import WarpduelError
from warpduel.kernels.contact import ground_contact_flags, strike_forces_from_sensors

STRIKE_CONTACTS = 4  # contacts reported per striker/target geom pair (spheres and capsules make 1-2)


@contextlib.contextmanager
def _spec_with_sensors(mujoco, add_sensors):
    """While Newton converts the template, its ``mujoco.MjSpec()`` gets ``add_sensors`` run just
    before compiling. Newton edits the compiled model afterwards (gains, damping, solref), so
    adding the sensors before its compile keeps every one of those edits."""
    original = mujoco.MjSpec

    class SpecWithSensors(original):
        def compile(self, *args, **kwargs):
            if any(True for _ in self.geoms):  # Newton's model, not a helper catalogue
                add_sensors(self)
            return super().compile(*args, **kwargs)

    mujoco.MjSpec = SpecWithSensors
    try:
        yield
    finally:
        mujoco.MjSpec = original


def _geom_shape_index(name: str) -> int:
    """Newton names each MuJoCo geom ``<shape label>_<shape index>``."""
    try:
        return int(name.rsplit("_", 1)[1])
    except (IndexError, ValueError):
        raise WarpduelError(f"unexpected MuJoCo geom name {name!r} from Newton") from None


class MujocoCBatch:
    """Steps ``worlds`` copies of a one-world Newton ``template`` model with MuJoCo's C library.

    ``strike_pairs``: (striker shape, target shape, player) triples, shape indices of the template;
    the player's strike force sums the normal forces of those contacts. ``ground_shapes``:
    (shape, player) pairs whose contact with ``ground_shape`` is a fall.
    """

    def __init__(self, newton, template, model, sim, worlds: int, players: int,
                 strike_pairs, ground_shapes, ground_shape: int):
        import mujoco
        from mujoco import rollout

        self._mujoco = mujoco
        self._newton = newton
        self.worlds, self.players = worlds, players
        self.substeps = sim.substeps
        self.sample_every = sim.contact_sample_every
        self.dt = sim.physics_dt
        self.model = model  # the Newton model of all worlds
        labels = list(template.shape_label)

        def add_sensors(spec):
            geom_of_shape = {_geom_shape_index(g.name): g.name for g in spec.geoms}
            force = 1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
            for striker, target, _ in strike_pairs:
                spec.add_sensor(type=mujoco.mjtSensor.mjSENS_CONTACT,
                                objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=geom_of_shape[striker],
                                reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=geom_of_shape[target],
                                intprm=[force, 0, STRIKE_CONTACTS])  # reduce none: the first 4
            for shape, _ in ground_shapes:
                spec.add_sensor(type=mujoco.mjtSensor.mjSENS_CONTACT,
                                objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=geom_of_shape[shape],
                                reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=geom_of_shape[ground_shape],
                                intprm=[force, 2, 1])  # maxforce: > 0 iff any contact pushes

        with _spec_with_sensors(mujoco, add_sensors):
            self.template_solver = newton.solvers.SolverMuJoCo(
                template, use_mujoco_cpu=True, use_mujoco_contacts=True, disable_sensors=False,
                njmax=sim.njmax, nconmax=sim.nconmax, iterations=sim.iterations,
                ls_iterations=sim.ls_iterations)
        ts = self.template_solver
        m = self.mj_model = ts.mj_model
        m.opt.timestep = self.dt
        # A diverged world must show as non-finite, as on MuJoCo-Warp, so the envs end it, count it
        # and reset it; MuJoCo's own auto-reset would silently teleport it to the model's pose.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        expected = len(strike_pairs) * STRIKE_CONTACTS * 3 + len(ground_shapes) * 3
        if m.nsensordata != expected:
            raise WarpduelError(f"MuJoCo template has {m.nsensordata} sensor values, expected {expected}")
        self._check_geom_names(m, labels)

        # Actuator a drives MuJoCo qpos ``jnt_qposadr[trnid]``; find the Newton coordinate of that
        # qpos (hinge joints map one to one) so the PD targets gather straight into ``ctrl``.
        mj_q_start = ts.mj_q_start.numpy()
        q_start = template.joint_q_start.numpy()
        coord_of_qpos = {}
        for j, mq in enumerate(mj_q_start):
            if mq >= 0:
                for k in range(q_start[j + 1] - q_start[j]):
                    coord_of_qpos[mq + k] = q_start[j] + k
        qpos_of_act = m.jnt_qposadr[m.actuator_trnid[:, 0]]
        self._ctrl_coord = np.array([coord_of_qpos[int(q)] for q in qpos_of_act], dtype=np.int64)
        gain, bias = m.actuator_gainprm[:, 0], m.actuator_biasprm[:, :2]
        if not (np.all(m.actuator_gaintype == 0) and np.allclose(bias[:, 1], -gain) and np.all(bias[:, 0] == 0)):
            raise WarpduelError("the template's actuators are not position servos (ctrl = target angle)")

        spec = mujoco.mjtState
        self._state_spec = spec.mjSTATE_FULLPHYSICS
        self.nstate = mujoco.mj_stateSize(m, self._state_spec)
        self._qpos = slice(mujoco.mj_stateSize(m, spec.mjSTATE_TIME),
                           mujoco.mj_stateSize(m, spec.mjSTATE_TIME | spec.mjSTATE_QPOS))
        self._qvel = slice(self._qpos.stop, self._qpos.stop + m.nv)

        data = mujoco.MjData(m)
        self.initial_state_row = np.empty(self.nstate)
        mujoco.mj_getState(m, data, self.initial_state_row, self._state_spec)
        self.state = np.tile(self.initial_state_row, (worlds, 1))
        self.warmstart = np.zeros((worlds, m.nv))
        self.ctrl = np.zeros((worlds, 1, m.nu))
        self._traj = np.zeros((worlds, self.substeps, self.nstate))
        self._sensors = np.zeros((worlds, self.substeps, m.nsensordata))
        self.threads = sim.cpu_threads or os.cpu_count() or 1
        self._pool = rollout.Rollout(nthread=self.threads) if self.threads > 1 else None
        self._datas = [mujoco.MjData(m) for _ in range(self.threads)]

        # float32 views Newton's conversion kernels read, and the sensor reduction's inputs
        self._qpos32 = wp.zeros((worlds, m.nq), dtype=wp.float32, device="cpu")
        self._qvel32 = wp.zeros((worlds, m.nv), dtype=wp.float32, device="cpu")
        self._sensor_wp = wp.array(self._sensors, dtype=wp.float64, device="cpu", copy=False)
        self._strike_player = wp.array(np.array([p for _, _, p in strike_pairs], np.int32), dtype=wp.int32, device="cpu")
        self._ground_player = wp.array(np.array([p for _, p in ground_shapes], np.int32), dtype=wp.int32, device="cpu")
        self._ground_offset = len(strike_pairs) * STRIKE_CONTACTS * 3
        sampled = [i for i in range(self.substeps) if (i + 1) % self.sample_every == 0 or i == self.substeps - 1]
        self._sampled = wp.array(np.array(sampled, np.int32), dtype=wp.int32, device="cpu")
        self._joints_per_world = model.joint_count // worlds
        self._dof_ref = getattr(getattr(model, "mujoco", None), "dof_ref", None)

    @property
    def qvel_columns(self) -> slice:
        """The columns of :attr:`state` (MuJoCo's full physics state, one row per world) holding qvel."""
        return self._qvel

    def _check_geom_names(self, m, labels) -> None:
        for g in range(m.ngeom):
            name = m.geom(g).name
            index = _geom_shape_index(name)
            label = name.rsplit("_", 1)[0]
            if index >= len(labels) or labels[index].replace("/", "") != label.replace("/", ""):
                raise WarpduelError(f"MuJoCo geom {name!r} does not name Newton shape {index}")

    # ------------------------------------------------------------------ stepping
    def step(self, joint_target_q: wp.array, coords_per_world: int, state,
             strike_force: wp.array | None = None, fallen: wp.array | None = None) -> None:
        """One control step of every world: PD targets in, Newton ``state`` out, and with
        ``strike_force`` / ``fallen`` the contacts of the step."""
        targets = joint_target_q.numpy().reshape(self.worlds, coords_per_world)
        self.ctrl[:, 0, :] = targets[:, self._ctrl_coord]
        kwargs = dict(control=self.ctrl, nstep=self.substeps, initial_warmstart=self.warmstart,
                      state=self._traj, sensordata=self._sensors)
        if self._pool is not None:
            self._pool.rollout(self.mj_model, self._datas, self.state, **kwargs)
        else:
            self._mujoco.rollout.rollout(self.mj_model, self._datas[0], self.state, **kwargs)
        last = self._traj[:, -1]
        before = self._traj[:, -2] if self.substeps > 1 else self.state
        # MuJoCo warm-starts each substep's solver with the previous acceleration; rollout starts
        # a call from the one given, so carry the last substep's velocity change over.
        np.subtract(last[:, self._qvel], before[:, self._qvel], out=self.warmstart)
        self.warmstart /= self.dt
        self.state[:] = last
        self._to_newton(state)
        if strike_force is None:
            return
        wp.launch(strike_forces_from_sensors, dim=(self.worlds, self.players),
                  inputs=[self._sensor_wp, self._sampled, self._strike_player, STRIKE_CONTACTS],
                  outputs=[strike_force], device="cpu")
        wp.launch(ground_contact_flags, dim=(self.worlds, self.players),
                  inputs=[self._sensor_wp, self.substeps - 1, self._ground_offset, self._ground_player],
                  outputs=[fallen], device="cpu")

    def _to_newton(self, state) -> None:
        from newton._src.solvers.mujoco.kernels import convert_mj_coords_to_warp_kernel

        np.copyto(self._qpos32.numpy(), self.state[:, self._qpos])
        np.copyto(self._qvel32.numpy(), self.state[:, self._qvel])
        model, ts = self.model, self.template_solver
        joints, dof_ref = self._joints_per_world, self._dof_ref
        wp.launch(convert_mj_coords_to_warp_kernel, dim=(self.worlds, joints),
                  inputs=[self._qpos32, self._qvel32, joints, model.joint_type, model.joint_q_start,
                          model.joint_qd_start, model.joint_dof_dim, model.joint_child, model.joint_X_p,
                          model.joint_X_c, model.body_com, dof_ref, model.body_flags, state.joint_q,
                          state.joint_qd, ts.mj_q_start, ts.mj_qd_start],
                  outputs=[state.joint_q, state.joint_qd], device="cpu")
        self._newton.eval_fk(model, state.joint_q, state.joint_qd, state)

    # ------------------------------------------------------------------ resets / checkpoints
    def reset(self, mask: np.ndarray, state) -> None:
        """Take the Newton joint state of the worlds in ``mask`` as their new physics state."""
        from newton._src.solvers.mujoco.kernels import convert_warp_coords_to_mj_kernel

        model, ts = self.model, self.template_solver
        joints, dof_ref = self._joints_per_world, self._dof_ref
        wp.launch(convert_warp_coords_to_mj_kernel, dim=(self.worlds, joints),
                  inputs=[state.joint_q, state.joint_qd, None, joints, model.joint_type, model.joint_q_start,
                          model.joint_qd_start, model.joint_dof_dim, model.joint_child, model.joint_X_p,
                          model.joint_X_c, model.joint_axis, model.body_com, dof_ref, ts.mj_q_start,
                          ts.mj_qd_start, None, True],
                  outputs=[self._qpos32, self._qvel32, None, None, None], device="cpu")
        mask = np.asarray(mask, bool)
        fresh = np.tile(self.initial_state_row, (int(mask.sum()), 1))
        fresh[:, self._qpos] = self._qpos32.numpy()[mask]
        fresh[:, self._qvel] = self._qvel32.numpy()[mask]
        self.state[mask] = fresh
        self.warmstart[mask] = 0.0

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"mjc_state": self.state, "mjc_warmstart": self.warmstart}

    def load_state_dict(self, saved: dict) -> None:
        for key, dst in self.state_dict().items():
            src = np.asarray(saved[key], dtype=np.float64)
            if src.shape != dst.shape:
                raise WarpduelError(f"saved world state {key} has shape {src.shape}, this world has {dst.shape}",
                                    hint="resume with the same --worlds, character and sim settings")
            dst[:] = src
