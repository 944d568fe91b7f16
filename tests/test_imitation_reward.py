"""Imitation reward kernel vs a float64 numpy reference; a character exactly on its reference gets 1."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp

from warpduel.envs.imitation_config import AUTHORS_JOINT_ERROR_NORM, AUTHORS_JOINT_WEIGHTS, ImitationRewardConfig
from warpduel.envs.imitation_reward import ImitationReward, reference_numpy
from warpduel.kernels.body_state import body_state_dim
from warpduel.pretrain import PretrainConfig, apply_overrides
from warpduel.skeleton import boxer

JOINTS = ("lhip", "lknee", "lankle", "lowerback", "upperback", "chest", "lclavicle", "lshoulder", "lelbow",
          "lowerneck", "upperneck", "rclavicle", "rshoulder", "relbow", "rhip", "rknee", "rankle")
LINKS = ("root", "lhip", "lknee", "lankle", "lowerback", "upperback", "chest", "lclavicle", "lshoulder",
         "lelbow", "lwrist", "lowerneck", "upperneck", "rclavicle", "rshoulder", "relbow", "rwrist", "rhip",
         "rknee", "rankle")
_PARENT_NAME = {link.name: link.parent for link in boxer().links}
PARENTS = tuple(-1 if _PARENT_NAME[n] is None else LINKS.index(_PARENT_NAME[n]) for n in LINKS)
COMS = np.random.default_rng(9).normal(0, 0.05, (len(LINKS), 3))  # each link's centre of mass, link frame


def _states(rng, n, scale):
    q = rng.normal(0, scale, (n, 58)).astype(np.float32)
    root = rng.normal(0, 1, (n, 4))
    q[:, 3:7] = root / np.linalg.norm(root, axis=1, keepdims=True)
    qd = rng.normal(0, scale, (n, 57)).astype(np.float32)
    bs = rng.normal(0, scale, (n, body_state_dim(20))).astype(np.float32)
    return q, qd, _unit_link_quats(bs)


def _unit_link_quats(bs):
    for link in range(20):
        quat = bs[:, 13 * link + 3:13 * link + 7]
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return bs


@pytest.mark.parametrize("weights, at_com", [((), True), ((("lshoulder", 3.0), ("rknee", 0.5)), True), ((), False)])
def test_kernel_matches_numpy(weights, at_com):
    cfg = ImitationRewardConfig(joint_weights=weights, ee_at_com=at_com)
    rng = np.random.default_rng(0)
    n = 16
    sim = _states(rng, n, 0.3)
    ref = [s.copy() for s in sim]
    # perturb the reference a little so rewards spread over (0, 1)
    ref[0][:, 7:] += rng.normal(0, 0.05, ref[0][:, 7:].shape).astype(np.float32)
    ref[0][:, :3] += rng.normal(0, 0.05, (n, 3)).astype(np.float32)
    ref[1] += rng.normal(0, 0.3, ref[1].shape).astype(np.float32)
    ref[2] = _unit_link_quats(ref[2] + rng.normal(0, 0.05, ref[2].shape).astype(np.float32))
    rew = ImitationReward(cfg, JOINTS, LINKS, PARENTS, COMS, n, "cpu")
    arrays = [wp.array(a, dtype=wp.float32, device="cpu") for a in (sim[0], sim[1], ref[0], ref[1], sim[2], ref[2])]
    out = rew.compute(*arrays).numpy()
    expect, terms = reference_numpy(cfg, JOINTS, LINKS, PARENTS, COMS, sim[0], sim[1], ref[0], ref[1], sim[2], ref[2])
    np.testing.assert_allclose(rew.terms.numpy(), terms, rtol=2e-3, atol=1e-5)
    np.testing.assert_allclose(out, expect, rtol=2e-3, atol=1e-6)
    assert 0.0 < out.min() < out.max() < 1.0


def test_on_reference_reward_is_one():
    rng = np.random.default_rng(1)
    q, qd, bs = _states(rng, 4, 0.5)
    rew = ImitationReward(ImitationRewardConfig(), JOINTS, LINKS, PARENTS, COMS, 4, "cpu")
    arrays = [wp.array(a, dtype=wp.float32, device="cpu") for a in (q, qd, q, qd, bs, bs)]
    np.testing.assert_allclose(rew.compute(*arrays).numpy(), 1.0, atol=1e-6)


def test_each_term_scale():
    """A pure root offset of 0.1 m gives exp(-2.5 * 1 * 0.01)."""
    rng = np.random.default_rng(2)
    q, qd, bs = _states(rng, 1, 0.2)
    ref_q = q.copy()
    ref_q[:, 0] += 0.1
    rew = ImitationReward(ImitationRewardConfig(), JOINTS, LINKS, PARENTS, COMS, 1, "cpu")
    arrays = [wp.array(a, dtype=wp.float32, device="cpu") for a in (q, qd, ref_q, qd, bs, bs)]
    assert rew.compute(*arrays).numpy()[0] == pytest.approx(np.exp(-2.5 * 0.01), rel=1e-4)


@pytest.mark.parametrize("cfg, lelbow_share", [
    (ImitationRewardConfig(), 0.2 / AUTHORS_JOINT_ERROR_NORM),  # the authors' weight and divisor
    (ImitationRewardConfig(joint_weights=(), joint_error_norm=0.0), 1.0 / len(JOINTS)),  # a plain mean
])
def test_velocity_term_is_joint_relative(cfg, lelbow_share):
    """One angular velocity added to every link (a whole-body spin) is no joint velocity error;
    spinning one forearm against its upper arm is, in the share its weight and the divisor give."""
    rng = np.random.default_rng(3)
    q, qd, bs = _states(rng, 2, 0.2)
    sim_bs = bs.copy()
    for link in range(len(LINKS)):
        sim_bs[0, 13 * link + 10:13 * link + 13] += (0.7, -0.4, 1.1)
    sim_bs[1, 13 * LINKS.index("lelbow") + 10] += 2.0  # the lelbow joint; no 3-DoF joint has lelbow as parent
    rew = ImitationReward(cfg, JOINTS, LINKS, PARENTS, COMS, 2, "cpu")
    arrays = [wp.array(a, dtype=wp.float32, device="cpu") for a in (q, qd, q, qd, sim_bs, bs)]
    rew.compute(*arrays)
    e_vel = rew.terms.numpy()[:, 1]
    assert e_vel[0] == pytest.approx(0.0, abs=1e-5)
    assert e_vel[1] == pytest.approx(4.0 * lelbow_share, rel=1e-4)  # only the lelbow joint sees it


def test_the_authors_weights_cover_every_joint_and_their_errors_are_23_times_milder():
    assert sorted(dict(AUTHORS_JOINT_WEIGHTS)) == sorted(JOINTS)
    assert sum(dict(AUTHORS_JOINT_WEIGHTS).values()) + 1.0 == pytest.approx(6.3)  # the root weighs 1
    rng = np.random.default_rng(4)
    q, qd, bs = _states(rng, 8, 0.3)
    ref_q = q.copy()
    ref_q[:, 7:] += rng.normal(0, 0.1, ref_q[:, 7:].shape).astype(np.float32)
    arrays = [wp.array(a, dtype=wp.float32, device="cpu") for a in (q, qd, ref_q, qd, bs, bs)]
    e_pose = {}
    for name, cfg in (("authors", ImitationRewardConfig()), ("mean", ImitationRewardConfig(joint_error_norm=0.0))):
        rew = ImitationReward(cfg, JOINTS, LINKS, PARENTS, COMS, 8, "cpu")
        rew.compute(*arrays)
        e_pose[name] = rew.terms.numpy()[:, 0]
    sum_w = sum(dict(AUTHORS_JOINT_WEIGHTS).values())
    np.testing.assert_allclose(e_pose["authors"], e_pose["mean"] * sum_w / AUTHORS_JOINT_ERROR_NORM, rtol=1e-4)
    assert 20 < AUTHORS_JOINT_ERROR_NORM / sum_w < 25


def test_end_effectors_are_measured_at_their_centre_of_mass():
    """A hand turned about its wrist, the wrist in place: an end-effector error at the hand's
    centre of mass, none at the wrist joint (ee_at_com off)."""
    rng = np.random.default_rng(5)
    q, qd, bs = _states(rng, 1, 0.2)
    hand = LINKS.index("rwrist")
    turned = bs.copy()
    turned[0, 13 * hand + 3:13 * hand + 7] = (0.0, 0.0, np.sin(0.25), np.cos(0.25))  # 0.5 rad about z
    bs[0, 13 * hand + 3:13 * hand + 7] = (0.0, 0.0, 0.0, 1.0)
    arrays = [wp.array(a, dtype=wp.float32, device="cpu") for a in (q, qd, q, qd, turned, bs)]
    c = COMS[hand]
    moved = np.array([c[0] * np.cos(0.5) - c[1] * np.sin(0.5), c[0] * np.sin(0.5) + c[1] * np.cos(0.5), c[2]]) - c
    for at_com, expect in ((True, (moved**2).sum() / 4), (False, 0.0)):
        rew = ImitationReward(ImitationRewardConfig(ee_at_com=at_com), JOINTS, LINKS, PARENTS, COMS, 1, "cpu")
        rew.compute(*arrays)
        assert rew.terms.numpy()[0, 2] == pytest.approx(expect, rel=1e-4, abs=1e-9)
    assert expect == 0.0 < (moved**2).sum()


def test_a_partial_reward_table_takes_the_defaults_for_what_it_leaves_out():
    """A user's partial table is not a saved run's (those are converted: tests/test_formats.py)."""
    new = dataclasses.asdict(PretrainConfig().imitation.reward)
    assert apply_overrides(PretrainConfig(), {"imitation": {"reward": new}}, "saved").imitation.reward == \
        PretrainConfig().imitation.reward
    partial = apply_overrides(PretrainConfig(), {"imitation": {"reward": {"k_pose": 20.0}}}, "user")
    assert partial.imitation.reward.joint_error_norm == AUTHORS_JOINT_ERROR_NORM
    assert partial.imitation.reward.ee_at_com is True
    assert partial.imitation.reward.k_pose == 20.0
