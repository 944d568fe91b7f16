"""Bouts start from the shipped start-pose tables (assets/motion/), which match the built-in motion."""

from __future__ import annotations

import numpy as np
import pytest

from warpduel.errors import WarpduelError
from warpduel.motion import builtin, start_poses


@pytest.mark.parametrize("clip_set", builtin.SPORTS)
def test_each_table_holds_the_built_in_clips_as_the_device_samples_them(clip_set):
    table, clips = start_poses.start_clips(clip_set), builtin.builtin_clips(clip_set)
    assert [(c.name, c.fps, c.joint_names) for c in table] == [(c.name, c.fps, c.joint_names) for c in clips]
    for t, c in zip(table, clips):  # stale after a change to the built-in motion: rewrite with the command
        assert np.array_equal(t.joint_q, c.joint_q.astype(np.float32)), \
            f"{clip_set}: run python3 -m warpduel.motion.start_poses"
        assert np.array_equal(t.joint_qd, c.joint_qd.astype(np.float32))


def test_an_env_from_the_table_starts_as_one_from_the_clips_and_runs_no_keyframe_engine(monkeypatch):
    from warpduel.envs.factory import make_competition_env

    from_clips = make_competition_env("boxing", 3, seed=7, clips=builtin.builtin_clips("boxing"))
    expected = [from_clips.reset().numpy()] + [from_clips.reset().numpy()]

    def no_engine(*a, **kw):
        raise AssertionError("a bout ran the keyframe engine")
    monkeypatch.setattr(builtin, "build_clip", no_engine)
    env = make_competition_env("boxing", 3, seed=7)
    got = [env.reset().numpy()] + [env.reset().numpy()]
    assert all(np.array_equal(a, b) for a, b in zip(expected, got))


def test_a_clip_set_without_a_table_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setattr(start_poses, "table_path", lambda clip_set: tmp_path / f"{clip_set}_starts.npz")
    with pytest.raises(WarpduelError, match="no start-pose table for the clip set 'sumo'"):
        start_poses.start_clips("sumo")
    assert start_poses.write_table("boxing", tmp_path / "b.npz").stat().st_size > 0
