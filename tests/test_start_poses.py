"""Bouts start from the shipped start-pose tables (assets/motion/): the guard segments of the built-in motion."""

from __future__ import annotations

import numpy as np
import pytest

from warpduel.errors import WarpduelError
from warpduel.motion import builtin, start_poses


@pytest.mark.parametrize("clip_set", builtin.SPORTS)
def test_each_table_holds_the_start_skill_of_the_built_in_clips_as_the_device_samples_them(clip_set):
    skill = builtin.MOTIONS[clip_set].start_skill
    table, clips = start_poses.start_clips(clip_set), builtin.builtin_clips(clip_set)
    segments = [(c, s) for c in clips for s in c.info["skills"] if s[0] == skill]
    assert skill and len(table) == len(segments) > 4  # every guard of every clip
    seconds = sum(t.duration for t in table)
    assert seconds == pytest.approx(builtin.skill_seconds(clips)[skill], abs=len(table) / builtin.FPS)
    for t, (c, (_, t0, _, *_)) in zip(table, segments):  # stale after a change to the built-in motion
        f0 = int(round(t0 * c.fps))
        assert t.name.startswith(c.name) and t.fps == c.fps and t.joint_names == c.joint_names
        assert np.array_equal(t.joint_q, c.joint_q[f0:f0 + t.num_frames].astype(np.float32)), \
            f"{clip_set}: run python3 -m warpduel.motion.start_poses"
        assert np.array_equal(t.joint_qd, c.joint_qd[f0:f0 + t.num_frames].astype(np.float32))


def test_without_a_start_skill_the_table_is_the_whole_clips():
    clips = builtin.builtin_clips("boxing")
    whole = start_poses.table_of(clips)
    assert [c.num_frames for c in whole] == [c.num_frames for c in clips]
    with pytest.raises(WarpduelError, match="no segment of the start skill 'lunge'"):
        start_poses.table_of(clips, "lunge")


def test_an_env_from_the_table_starts_as_one_from_the_clips_and_runs_no_keyframe_engine(monkeypatch):
    from warpduel.envs.factory import make_competition_env

    guard = start_poses.table_of(builtin.builtin_clips("boxing"), "guard")
    from_clips = make_competition_env("boxing", 3, seed=7, clips=guard)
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
