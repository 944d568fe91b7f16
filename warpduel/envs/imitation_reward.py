"""Host side of the imitation reward: constant arrays built once, one launch per step."""

from __future__ import annotations

import numpy as np
import warp as wp

from warpduel.envs.imitation_config import ImitationRewardConfig
from warpduel.kernels.imitation_reward import TERMS, imitation_reward


class ImitationReward:
    def __init__(self, cfg: ImitationRewardConfig, joint_names, link_names, link_parents, link_com, worlds: int,
                 device):
        """``link_com`` (links, 3): each link's centre of mass in its own frame."""
        self.cfg = cfg
        weights = dict(cfg.joint_weights)
        unknown = set(weights) - set(joint_names)
        if unknown:
            from warpduel.errors import WarpduelError

            raise WarpduelError(f"reward joint_weights name unknown joints: {', '.join(sorted(unknown))}")
        missing = [n for n in cfg.end_effectors if n not in link_names]
        if missing:
            from warpduel.errors import WarpduelError

            raise WarpduelError(f"reward end_effectors name unknown links: {', '.join(missing)}",
                                hint=f"the character's links: {', '.join(link_names)}")
        self.links = len(link_names)
        with wp.ScopedDevice(device):
            self.joint_weight = wp.array([weights.get(j, 1.0) for j in joint_names], dtype=wp.float32)
            # a 3-DoF joint is named after its child link (see warpduel.world.Layout.joint_names)
            child = [list(link_names).index(j) for j in joint_names]
            self.joint_child = wp.array(child, dtype=wp.int32)
            self.joint_parent = wp.array([int(link_parents[c]) for c in child], dtype=wp.int32)
            ee = [list(link_names).index(n) for n in cfg.end_effectors]
            self.ee_links = wp.array(ee, dtype=wp.int32)
            self.ee_offset = wp.array(ee_offsets(cfg, link_com, ee), dtype=wp.vec3)
            self.k = wp.array([cfg.k_pose, cfg.k_vel, cfg.k_ee, cfg.k_root, cfg.k_com], dtype=wp.float32)
            self.reward = wp.zeros(worlds, dtype=wp.float32)
            self.terms = wp.zeros((worlds, TERMS), dtype=wp.float32)
        self.root_w = wp.vec4(cfg.root_w_pos, cfg.root_w_rot, cfg.root_w_vel, cfg.root_w_angvel)
        self.com_w = wp.vec2(cfg.com_w_pos, cfg.com_w_vel)

    def compute(self, sim_q, sim_qd, ref_q, ref_qd, sim_bs, ref_bs) -> wp.array:
        wp.launch(imitation_reward, dim=self.reward.shape[0],
                  inputs=[sim_q, sim_qd, ref_q, ref_qd, sim_bs, ref_bs, self.joint_weight, self.joint_child,
                          self.joint_parent, self.ee_links, self.ee_offset,
                          self.links, float(self.cfg.joint_error_norm), self.k, self.root_w, self.com_w],
                  outputs=[self.reward, self.terms])
        return self.reward


def ee_offsets(cfg: ImitationRewardConfig, link_com, ee: list[int]) -> np.ndarray:
    """(end effectors, 3): where e_ee measures each end effector, in its link's frame."""
    com = np.asarray(link_com, dtype=np.float32).reshape(-1, 3)
    return com[ee] if cfg.ee_at_com else np.zeros((len(ee), 3), np.float32)


def reference_numpy(cfg: ImitationRewardConfig, joint_names, link_names, link_parents, link_com, sim_q, sim_qd,
                    ref_q, ref_qd, sim_bs, ref_bs) -> tuple[np.ndarray, np.ndarray]:
    """Float64 numpy version of the kernel, for tests."""
    from warpduel.motion.quat import quat_from_euler, quat_mul, quat_conj, quat_rotate

    def angle_sq(a, b):
        r = quat_mul(quat_conj(a), b)
        return (2 * np.arctan2(np.linalg.norm(r[..., :3], axis=-1), np.abs(r[..., 3]))) ** 2

    weights = dict(cfg.joint_weights)
    wj = np.array([weights.get(j, 1.0) for j in joint_names])
    J = len(joint_names)
    ang_s = sim_q[:, 7:7 + 3 * J].reshape(-1, J, 3)
    ang_r = ref_q[:, 7:7 + 3 * J].reshape(-1, J, 3)
    qs, qr = quat_from_euler(ang_s, "XYZ"), quat_from_euler(ang_r, "XYZ")
    norm = cfg.joint_error_norm if cfg.joint_error_norm > 0 else wj.sum()
    e_pose = (angle_sq(qs, qr) * wj).sum(1) / norm
    child = [list(link_names).index(j) for j in joint_names]
    def omega(bs, link):
        return bs[:, 13 * link + 10:13 * link + 13].astype(np.float64)

    dv = np.stack([(omega(sim_bs, c) - omega(sim_bs, link_parents[c])) - (omega(ref_bs, c) - omega(ref_bs, link_parents[c]))
                   for c in child], 1)
    e_vel = ((dv ** 2).sum(-1) * wj).sum(1) / norm
    ee = [list(link_names).index(n) for n in cfg.end_effectors]
    off = ee_offsets(cfg, link_com, ee).astype(np.float64)

    def point(bs, n, i):
        return bs[:, 13 * i:13 * i + 3] + quat_rotate(bs[:, 13 * i + 3:13 * i + 7].astype(np.float64), off[n])

    pe = np.stack([point(sim_bs, n, i) - point(ref_bs, n, i) for n, i in enumerate(ee)], 1)
    e_ee = (pe ** 2).sum(-1).mean(1)
    e_root = (cfg.root_w_pos * ((sim_q[:, :3] - ref_q[:, :3]) ** 2).sum(1)
              + cfg.root_w_rot * angle_sq(sim_q[:, 3:7], ref_q[:, 3:7])
              + cfg.root_w_vel * ((sim_qd[:, :3] - ref_qd[:, :3]) ** 2).sum(1)
              + cfg.root_w_angvel * ((sim_qd[:, 3:6] - ref_qd[:, 3:6]) ** 2).sum(1))
    oc = 13 * len(link_names)
    e_com = (cfg.com_w_pos * ((sim_bs[:, oc:oc + 3] - ref_bs[:, oc:oc + 3]) ** 2).sum(1)
             + cfg.com_w_vel * ((sim_bs[:, oc + 3:oc + 6] - ref_bs[:, oc + 3:oc + 6]) ** 2).sum(1))
    terms = np.stack([e_pose, e_vel, e_ee, e_root, e_com], 1)
    k = np.array([cfg.k_pose, cfg.k_vel, cfg.k_ee, cfg.k_root, cfg.k_com])
    return np.exp(-(terms * k).sum(1)), terms
