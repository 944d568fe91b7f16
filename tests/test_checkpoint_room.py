"""A disk that cannot take the next checkpoint stops a run before the iterations that checkpoint
would save are trained, so the newest checkpoint on disk is all the work there was. The disk's
free-space figure is the one thing faked here (filling a real disk is not something a test suite
may do); the saves, the sizes they are measured by and the resume are real."""

from __future__ import annotations

import json
from collections import namedtuple

import pytest
import torch

import warpduel.atomic as atomic
from tests.test_pretrain import TINY_PPO, clip_file  # noqa: F401 (a fixture)
from warpduel.errors import WarpduelError
from warpduel.learn.checkpoint_room import SLACK_BYTES, CheckpointRoom, state_bytes
from warpduel.pretrain import PretrainConfig, pretrain

Usage = namedtuple("Usage", "total used free")


def _disk_with(monkeypatch, free: int) -> None:
    monkeypatch.setattr(atomic.shutil, "disk_usage", lambda path: Usage(free * 2, free, free))


def _cfg(clip_file, iterations):
    return PretrainConfig(sport="boxing", worlds=4, iterations=iterations, seed=5, motion=(str(clip_file),),
                          checkpoint_every=1, ppo=TINY_PPO)


def _rows(run):
    return [json.loads(x)["iteration"] for x in (run / "metrics.jsonl").read_text().splitlines()]


def test_a_checkpoint_is_measured_by_the_files_it_writes(tmp_path):
    folder = tmp_path / "checkpoints"
    room = CheckpointRoom(folder, first_estimate=lambda: 1000)
    assert room.need_bytes() == 1250 + SLACK_BYTES  # before any save: the estimate, with its margin
    assert room.check() is None  # this disk has that much room; a folder still to come is checked where it will be

    def save():
        (folder / "players").mkdir(parents=True, exist_ok=True)
        (folder / "latest.pt").write_bytes(b"x" * 3000)
        (folder / "players" / "red.pt").write_bytes(b"y" * 500)

    (tmp_path / "other.txt").write_bytes(b"z" * 10_000)  # outside checkpoints/: not the checkpoint's
    room.measured(save)()
    room.measured(lambda: None)()  # a stage's second save that writes nothing
    room.check()
    assert room.save_bytes == 3500
    (folder / "untouched.pt").write_bytes(b"u" * 7000)
    room.measured(lambda: (folder / "latest.pt").write_bytes(b"x" * 3100))()  # a rewrite counts, the rest does not
    room.check()
    assert room.save_bytes == 3100


def test_state_bytes_counts_tensors_and_arrays_in_nested_state():
    import numpy as np

    state = {"a": torch.zeros(10, dtype=torch.float32), "b": [torch.zeros(3, dtype=torch.float64), {"c": np.zeros(5)}],
             "lr": 1e-3, "name": "x"}
    assert state_bytes(state) == 40 + 24 + 40


def test_a_fresh_run_on_a_disk_too_full_for_its_first_checkpoint_trains_nothing(clip_file, tmp_path, monkeypatch):
    run = tmp_path / "run"
    _disk_with(monkeypatch, free=1 << 20)
    with pytest.raises(WarpduelError) as e:
        pretrain(_cfg(clip_file, 3), run)
    message = str(e.value)
    assert "free on its disk, and a checkpoint needs about" in message and "\n" not in message
    assert "stopped before the first iteration, so nothing was lost" in message
    assert not (run / "metrics.jsonl").exists() or not (run / "metrics.jsonl").read_text().strip()
    monkeypatch.undo()  # room again
    pretrain(_cfg(clip_file, 1), run)  # the folder it left is reusable for a fresh start
    assert _rows(run) == [1]


def test_a_disk_that_fills_mid_run_stops_it_at_its_last_checkpoint_and_resume_goes_on(clip_file, tmp_path, monkeypatch):
    run = tmp_path / "run"
    pretrain(_cfg(clip_file, 2), run)
    written = sum(p.stat().st_size for p in (run / "checkpoints").iterdir() if p.is_file())
    _disk_with(monkeypatch, free=written // 4)  # far less than one checkpoint's files
    with pytest.raises(WarpduelError, match="stopped before iteration 3; iteration 2 is saved, so nothing was lost") as e:
        pretrain(_cfg(clip_file, 4), run, resume=True)
    assert "--resume" in e.value.hint
    assert _rows(run) == [1, 2]
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == 2
    monkeypatch.undo()  # room again
    pretrain(_cfg(clip_file, 4), run, resume=True)
    assert _rows(run) == [1, 2, 3, 4]


@pytest.mark.parametrize("stage", ["pretrain", "transfer"])
def test_the_first_estimate_covers_what_the_first_checkpoint_writes(stage, clip_file, tmp_path, monkeypatch):
    """The estimate before any save may be generous but must not be short of the real first save."""
    seen = {}
    real = CheckpointRoom.check

    def check(self):
        if self.save_bytes is None and not self._written:
            seen["estimate"] = self.need_bytes()
        out = real(self)
        if self.save_bytes is not None:
            seen.setdefault("written", self.save_bytes)
        return out

    monkeypatch.setattr(CheckpointRoom, "check", check)
    if stage == "pretrain":
        pretrain(_cfg(clip_file, 2), tmp_path / "run")
    else:
        from tests.test_transfer import _decoder
        from warpduel.learn.config import PPOConfig
        from warpduel.transfer import TransferConfig, transfer

        path, _ = _decoder(tmp_path, "boxing")
        transfer(TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=2, seed=1, checkpoint_every=1,
                                ppo=PPOConfig(steps_per_env=16, minibatch_size=16, epochs=1)), tmp_path / "run")
    assert seen["written"] > 0 and seen["estimate"] >= seen["written"], seen
