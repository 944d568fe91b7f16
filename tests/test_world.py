"""Duel worlds on CPU with real Newton/MuJoCo-Warp: standing, strikes, invariance, determinism, resets."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import warp as wp

from tests.conftest import PUNCH_DISTANCE, THRUST_DISTANCE
from warpduel.config import WorldConfig, sport_config
from warpduel.world import DuelWorld

BOXING = sport_config("boxing")


def _rest(world):
    q, qd = world.default_joint_state()
    world.reset(np.ones(world.worlds, bool), q, qd)
    return q, qd


@pytest.mark.parametrize("fixture", ["boxing_world", "fencing_world"])
def test_zero_actions_stand_for_two_seconds(fixture, request):
    world = request.getfixturevalue(fixture)
    _rest(world)
    root = lambda: world.state_0.body_q.numpy()[:: world.layout.links, 2]  # noqa: E731
    z0 = root()
    for _ in range(2 * world.sim.control_hz):
        world.step(np.zeros(world.actions.shape, np.float32))
    assert np.all(np.abs(root() - z0) <= 0.1 * z0), (z0, root())


def _strike(world, side, lateral_offset, steps=30):
    """Player 0 of world 0 raises one straight arm forward; everyone else holds the rest pose.
    Player 1 is shifted sideways so that arm points at its centre line."""
    q, qd = world.default_joint_state()
    q[:, 1, 1] += lateral_offset
    world.reset(np.ones(world.worlds, bool), q, qd)
    lay = world.layout
    actions = np.zeros(world.actions.shape, np.float32).reshape(world.worlds, world.players, -1)
    actions[0, 0, lay.action_index(f"{side}shoulder", 1)] = -1.57  # flex the shoulder: arm forward
    peak = np.zeros((world.worlds, world.players))
    for _ in range(steps):
        world.step(actions)
        peak = np.maximum(peak, world.strike_force.numpy().reshape(peak.shape))
    return peak


def test_scripted_punch_hits_only_the_right_slot(boxing_world):
    peak = _strike(boxing_world, "l", lateral_offset=0.21)  # left glove is at y = +0.21
    assert peak[0, 0] > 1.0, peak
    others = peak.copy()
    others[0, 0] = 0.0
    assert np.all(others == 0.0), peak


def test_scripted_thrust_hits_only_the_right_slot(fencing_world):
    peak = _strike(fencing_world, "r", lateral_offset=-0.21)  # the blade is in the right hand
    assert peak[0, 0] > 1.0, peak
    others = peak.copy()
    others[0, 0] = 0.0
    assert np.all(others == 0.0), peak


@pytest.mark.parametrize("fixture, side, offset", [("boxing_world", "l", 0.21), ("fencing_world", "r", -0.21)])
def test_red_and_blue_strikes_land_alike(fixture, side, offset, request):
    """World 0's red and world 1's blue throw the same straight arm at each other: the same peak
    force, each credited to its striker only (the glove/blade–target pairs exist both ways round)."""
    world = request.getfixturevalue(fixture)
    q, qd = world.default_joint_state()
    q[0, 1, 1] += offset  # blue stands in line with red's striking arm
    q[1, 0, 1] -= offset  # blue faces −x: its same arm is on the other side of the world
    world.reset(np.ones(world.worlds, bool), q, qd)
    actions = np.zeros(world.actions.shape, np.float32).reshape(world.worlds, world.players, -1)
    shoulder = world.layout.action_index(f"{side}shoulder", 1)
    actions[0, 0, shoulder] = actions[1, 1, shoulder] = -1.57
    peak = np.zeros((world.worlds, world.players))
    for _ in range(30):
        world.step(actions)
        peak = np.maximum(peak, world.strike_force.numpy().reshape(peak.shape))
    assert peak[0, 0] > 1.0 and peak[0, 1] == 0.0 and peak[1, 0] == 0.0, peak
    np.testing.assert_allclose(peak[1, 1], peak[0, 0], rtol=1e-3)


def _yaw_transform_state(world, yaw, shift):
    """Move and turn every body of the model about the vertical axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    qz = np.array([0, 0, np.sin(yaw / 2), np.cos(yaw / 2)])
    bq = world.state_0.body_q.numpy().astype(np.float64)
    bqd = world.state_0.body_qd.numpy().astype(np.float64)
    from warpduel.motion.quat import quat_mul

    bq[:, :3] = bq[:, :3] @ rot.T + shift
    bq[:, 3:7] = quat_mul(np.broadcast_to(qz, bq[:, 3:7].shape), bq[:, 3:7])
    bqd[:, :3] = bqd[:, :3] @ rot.T
    bqd[:, 3:6] = bqd[:, 3:6] @ rot.T
    world.state_0.body_q.assign(bq.astype(np.float32))
    world.state_0.body_qd.assign(bqd.astype(np.float32))


def test_body_state_invariant_to_vertical_rotation_and_translation(boxing_world):
    world = boxing_world
    _rest(world)
    rng = np.random.default_rng(3)
    for _ in range(4):  # non-trivial poses and velocities
        world.step(rng.uniform(-0.5, 0.5, world.actions.shape).astype(np.float32))
    world.compute_body_state()
    before = world.body_state.numpy().copy()
    assert np.abs(before).max() > 0.1
    _yaw_transform_state(world, yaw=1.1, shift=np.array([0.7, -1.3, 0.0]))
    world.compute_body_state()
    after = world.body_state.numpy()
    np.testing.assert_allclose(after, before, atol=2e-5)
    assert before.shape[1] == 266


def _run(seed, steps=6):
    world = DuelWorld(WorldConfig(sport=BOXING, worlds=2, players=2, seed=seed), device="cpu")
    rng = np.random.default_rng(seed)
    q, qd = world.default_joint_state()
    q[..., 0:2] += rng.uniform(-0.05, 0.05, q[..., 0:2].shape)  # seeded start jitter
    world.reset(np.ones(2, bool), q, qd)
    for _ in range(steps):
        world.step(rng.uniform(-1, 1, world.actions.shape).astype(np.float32))
    return world.state_0.joint_q.numpy(), world.body_state.numpy()


def test_same_seed_same_states_different_seed_differs():
    q_a, bs_a = _run(7)
    q_b, bs_b = _run(7)
    np.testing.assert_array_equal(q_a, q_b)
    np.testing.assert_array_equal(bs_a, bs_b)
    q_c, _ = _run(8)
    assert not np.array_equal(q_a, q_c)


def test_masked_reset_touches_only_masked_worlds(boxing_world):
    world = boxing_world
    _rest(world)
    rng = np.random.default_rng(5)
    for _ in range(3):
        world.step(rng.uniform(-1, 1, world.actions.shape).astype(np.float32))
    lay = world.layout
    q_before = world.state_0.joint_q.numpy().reshape(world.worlds, -1).copy()
    qd_before = world.state_0.joint_qd.numpy().reshape(world.worlds, -1).copy()
    body_before = world.state_0.body_q.numpy().reshape(world.worlds, lay.bodies_per_world, 7).copy()
    bs_before = world.body_state.numpy().reshape(world.worlds, world.players, -1).copy()

    q_new, qd_new = world.default_joint_state()
    q_new[..., 0] += 0.25  # a distinguishable pose: both players shifted along X
    qd_new[..., 6:] = 0.1
    world.reset(np.array([True, False]), q_new, qd_new)

    q_after = world.state_0.joint_q.numpy().reshape(world.worlds, -1)
    qd_after = world.state_0.joint_qd.numpy().reshape(world.worlds, -1)
    body_after = world.state_0.body_q.numpy().reshape(world.worlds, lay.bodies_per_world, 7)
    np.testing.assert_array_equal(q_after[0], q_new[0].reshape(-1))
    np.testing.assert_array_equal(qd_after[0], qd_new[0].reshape(-1))
    np.testing.assert_array_equal(q_after[1], q_before[1])
    np.testing.assert_array_equal(qd_after[1], qd_before[1])
    np.testing.assert_array_equal(body_after[1], body_before[1])
    assert not np.allclose(body_after[0], body_before[0])
    # world 0's root moved to the requested position by forward kinematics
    np.testing.assert_allclose(body_after[0, 0, :3], q_new[0, 0, :3], atol=1e-6)
    bs_after = world.body_state.numpy().reshape(world.worlds, world.players, -1)
    np.testing.assert_array_equal(bs_after[1], bs_before[1])


def test_torch_views_share_memory(boxing_world):
    views = boxing_world.torch_views()
    assert tuple(views["body_state"].shape) == (2, 2, 266)
    views["actions"][1, 0, 0] = 0.5
    assert boxing_world.actions.numpy()[2, 0] == pytest.approx(0.5)
    views["actions"].zero_()


def test_distances_used_by_the_strike_tests_are_the_start_distance(boxing_world, fencing_world):
    for world, d in ((boxing_world, PUNCH_DISTANCE), (fencing_world, THRUST_DISTANCE)):
        q, _ = world.default_joint_state()
        assert q[0, 1, 0] - q[0, 0, 0] == pytest.approx(d)
        assert wp.get_device(world.device).is_cpu


def test_fall_flag_set_only_for_the_fallen_player(boxing_world):
    world = boxing_world
    q, qd = world.default_joint_state()
    # world 1, player 1 lies on its back just above the ground; everyone else stands
    q[1, 1, 2] = 0.12
    q[1, 1, 3:7] = [0.0, -np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]
    world.reset(np.ones(world.worlds, bool), q, qd)
    for _ in range(10):
        world.step(np.zeros(world.actions.shape, np.float32))
    fallen = world.fallen.numpy().reshape(world.worlds, world.players)
    assert fallen.tolist() == [[0, 0], [0, 1]]


def test_mujoco_c_solver_matches_mujoco_warp():
    """sim.cpu_solver = "mujoco-c" (every CPU world on MuJoCo's C library) simulates what
    MuJoCo-Warp does: the same strike in world 0, the same stance in world 1."""
    import dataclasses

    from warpduel.config import SimConfig
    from warpduel.errors import WarpduelError

    sport = dataclasses.replace(BOXING, start_distance=PUNCH_DISTANCE)
    worlds = {s: DuelWorld(WorldConfig(sport=sport, worlds=2, players=2, seed=1, sim=SimConfig(cpu_solver=s)),
                           device="cpu") for s in ("mujoco-warp", "mujoco-c")}
    assert worlds["mujoco-c"].batch is not None and worlds["mujoco-warp"].batch is None
    peaks = {s: _strike(w, "l", lateral_offset=0.21, steps=20) for s, w in worlds.items()}
    assert peaks["mujoco-c"][0, 0] > 1.0 and np.all(peaks["mujoco-c"][1] == 0.0)
    np.testing.assert_allclose(peaks["mujoco-c"], peaks["mujoco-warp"], rtol=1e-3)
    np.testing.assert_allclose(worlds["mujoco-c"].state_0.body_q.numpy(),
                               worlds["mujoco-warp"].state_0.body_q.numpy(), atol=1e-3)
    np.testing.assert_allclose(worlds["mujoco-c"].body_state.numpy(),
                               worlds["mujoco-warp"].body_state.numpy(), atol=2e-2)
    with pytest.raises(WarpduelError, match="cpu_solver"):
        SimConfig(cpu_solver="bullet").validate()
    with pytest.raises(WarpduelError, match="cpu_threads"):
        SimConfig(cpu_threads=-1).validate()


def _random_steps(world, rng, steps):
    for _ in range(steps):
        world.step(rng.normal(0.0, 0.4, size=world.actions.shape).astype(np.float32))


def test_mujoco_c_is_the_same_on_any_thread_count_and_resumes_bit_for_bit():
    """MuJoCo's rollout threads pick worlds in any order: results must not depend on it, and a
    world's saved state (float64 physics state + solver warm start) continues exactly."""
    from warpduel.config import SimConfig

    def make(threads):
        return DuelWorld(WorldConfig(sport=BOXING, worlds=3, players=2, seed=2, sim=SimConfig(cpu_threads=threads)),
                         device="cpu")

    one, two = make(1), make(2)
    assert (one.batch.threads, two.batch.threads) == (1, 2)
    for world in (one, two):
        rng = np.random.default_rng(5)
        _random_steps(world, rng, 8)
        q, qd = world.default_joint_state()
        world.reset(np.array([False, True, False]), q, qd)  # a masked reset mid-way
        _random_steps(world, rng, 8)
    for name in ("body_q", "body_qd", "joint_q"):
        np.testing.assert_array_equal(getattr(one.state_0, name).numpy(), getattr(two.state_0, name).numpy())
    np.testing.assert_array_equal(one.body_state.numpy(), two.body_state.numpy())
    assert np.any(one.state_0.joint_q.numpy() != make(1).state_0.joint_q.numpy())  # it moved

    saved = one.state_dict()
    assert saved["mjc_state"].dtype == torch.float64
    resumed = make(2)
    resumed.load_state_dict(saved)
    for world in (one, resumed):
        _random_steps(world, np.random.default_rng(9), 6)
    np.testing.assert_array_equal(one.batch.state, resumed.batch.state)  # float64: warm start matters at 1e-15
    np.testing.assert_array_equal(one.state_0.body_q.numpy(), resumed.state_0.body_q.numpy())
    np.testing.assert_array_equal(one.strike_force.numpy(), resumed.strike_force.numpy())
