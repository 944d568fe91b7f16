"""Compact campaign stores: pack a run, resume it, read its decoder, track it; a checkpoint's own decoder."""

from __future__ import annotations

import pytest
import torch

from tests.test_pretrain import _cfg, clip_file  # noqa: F401  (fixture)
from warpduel.campaign import pack
from warpduel.errors import WarpduelError
from warpduel.pretrain import pretrain
from warpduel.players import read_decoder, resolve_decoder


@pytest.fixture(scope="module")
def run(clip_file, tmp_path_factory):
    path = tmp_path_factory.mktemp("runs") / "pre"
    pretrain(_cfg(clip_file, 3), path)
    return path


def test_pack_keeps_the_learner_and_resume_goes_on_from_it(run, clip_file, tmp_path):
    sizes = pack(run, tmp_path / "store")
    exact = pack(run, tmp_path / "store_fp32", half=False)
    big = pack(run, tmp_path / "store_adam", keep_optimizer=True, half=False)
    assert set(sizes) >= {"config.toml", "metrics.jsonl", "checkpoints/latest.pt"}
    assert exact["checkpoints/latest.pt"] > 1.8 * sizes["checkpoints/latest.pt"]  # float16 weights
    assert big["checkpoints/latest.pt"] > 2.5 * exact["checkpoints/latest.pt"]  # Adam: two moments per weight
    full = torch.load(run / "checkpoints" / "latest.pt", weights_only=True)
    small = torch.load(tmp_path / "store" / "checkpoints" / "latest.pt", weights_only=True)
    assert small["compact"] and sorted(small["state"]) == ["policy", "ppo"]
    assert "optimizer" not in small["state"]["ppo"] and small["state"]["ppo"]["lr"] == full["state"]["ppo"]["lr"]
    fp32 = torch.load(tmp_path / "store_fp32" / "checkpoints" / "latest.pt", weights_only=True)
    for k, v in full["state"]["policy"].items():
        assert torch.equal(fp32["state"]["policy"][k], v)
        if v.is_floating_point():
            assert torch.allclose(small["state"]["policy"][k].to(v.dtype), v, rtol=1e-3, atol=1e-4), k
    # statistics stay exact: the normaliser's and the critic's output scale (a float16 loc of ~1e3
    # would be off by a sizeable share of the scale)
    kept = [k for k in small["state"]["policy"] if k.startswith(("obs_norm.", "value_"))]
    assert {"value_loc", "value_scale"} <= set(kept)
    assert all(torch.equal(small["state"]["policy"][k], full["state"]["policy"][k]) for k in kept)

    seen = {}
    result = pretrain(_cfg(clip_file, 5), tmp_path / "store", resume=True,
                      on_iteration=lambda i, m: seen.setdefault(i, m["lr"]))
    assert result.iterations == 5 and sorted(seen) == [4, 5]
    rows = (tmp_path / "store" / "metrics.jsonl").read_text().splitlines()
    assert len(rows) == 5  # the packed run's 3 rows, then 2 more
    with pytest.raises(WarpduelError, match="another directory"):
        pack(run, run)
    with pytest.raises(WarpduelError, match="not a run directory"):
        pack(tmp_path / "nothing", tmp_path / "x")


def test_pack_refuses_to_overwrite_a_full_run_a_live_run_or_a_file(run, tmp_path):
    import shutil

    from warpduel.learn.rundir import _lock_run

    victim = tmp_path / "victim"
    shutil.copytree(run, victim)
    before = sorted(p.name for p in (victim / "checkpoints").iterdir())
    with pytest.raises(WarpduelError, match="holds a full run"):
        pack(run, victim)  # RUN_DIR and DEST swapped by mistake would delete its checkpoints
    assert sorted(p.name for p in (victim / "checkpoints").iterdir()) == before
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(WarpduelError, match="not a folder"):
        pack(run, tmp_path / "a_file")
    store = tmp_path / "store"
    pack(run, store)
    (store / "decoder_source.pt").write_bytes(b"from another run")
    holder = _lock_run(store)  # a run resumed in the store is training there
    try:
        with pytest.raises(WarpduelError, match="in use"):
            pack(run, store)
    finally:
        holder.close()
    pack(run, store)  # a store is repacked in place; files the run does not have are not left behind
    assert not (store / "decoder_source.pt").exists()
    pack(run, victim, force=True)
    assert sorted(p.name for p in (victim / "checkpoints").iterdir()) == ["latest.pt"]


def test_a_store_and_a_checkpoint_give_their_own_decoder(run, tmp_path):
    pack(run, tmp_path / "store")
    from_store = read_decoder(resolve_decoder(tmp_path / "store"))  # no decoder.pt in a store
    assert from_store["meta"]["iteration"] == 3
    first = read_decoder(resolve_decoder(run / "checkpoints" / "iter_000001.pt"))
    assert first["meta"]["iteration"] == 1  # not the sibling decoder.pt of iteration 3
    latest = read_decoder(run / "checkpoints" / "decoder.pt")
    key = next(iter(latest["state_dict"]))
    assert torch.allclose(from_store["state_dict"][key], latest["state_dict"][key], rtol=1e-3, atol=1e-4)  # fp16 store
    assert not torch.equal(first["state_dict"][key], latest["state_dict"][key])


def test_a_decoder_taken_from_a_checkpoint_is_named_by_that_checkpoint_in_errors(run):
    from warpduel.players import check_decoder

    ckpt = run / "checkpoints" / "iter_000001.pt"
    path = resolve_decoder(ckpt)  # a temporary decoder.pt
    with pytest.raises(WarpduelError, match="for boxing, not fencing") as err:
        check_decoder("fencing", path, read_decoder(path))
    assert str(err.value).startswith(str(ckpt)) and "warpduel-decoder-" not in str(err.value)


def test_cli_pack_and_track_a_store(run, tmp_path, cli):
    out = cli("campaign", "pack", str(run), str(tmp_path / "s"))
    assert out.returncode == 0, out.stderr
    assert "latest.pt" in out.stdout and (tmp_path / "s" / "checkpoints" / "latest.pt").is_file()
    out = cli("track", str(tmp_path / "s"), "--worlds", "2", "--seconds", "0.2", "--device", "cpu", "--json")
    assert out.returncode == 0, out.stderr
    bad = cli("campaign", "pack", str(tmp_path / "none"), str(tmp_path / "t"))
    assert bad.returncode != 0 and "Traceback" not in bad.stderr and "not a run directory" in bad.stdout + bad.stderr


def test_shipped_imitation_files_track_and_still_serve_as_decoders(run, tmp_path):
    from warpduel.bout import imitation_player
    from warpduel.ship import compact_checkpoint
    from warpduel.track import evaluate_tracking

    shipped = compact_checkpoint(run, tmp_path / "boxing_imitation.pt", {"note": "test"})
    a = evaluate_tracking(run, worlds=2, seconds=0.5)
    b = evaluate_tracking(shipped, worlds=2, seconds=0.5)
    assert a["iteration"] == b["iteration"] == 3
    assert abs(a["reward_mean"] - b["reward_mean"]) < 0.05  # float16 weights
    assert imitation_player("boxing", shipped).sim["physics_hz"] == 240  # and fight's baseline reads it
    legacy = tmp_path / "legacy.pt"
    torch.save({k: v for k, v in torch.load(shipped, weights_only=True).items() if k != "imitation_policy"}, legacy)
    with pytest.raises(WarpduelError, match="without its imitation task encoder"):
        evaluate_tracking(legacy, worlds=2, seconds=0.5)


def test_a_pretrain_run_has_no_players_to_export_or_eval(run):
    from warpduel.player_specs import expand
    from warpduel.transfer import export_players

    with pytest.raises(WarpduelError, match="holds no player policy"):
        export_players(run)
    with pytest.raises(WarpduelError, match="no player_") as e:
        expand([str(run)])
    assert "campaign players" not in e.value.hint  # not a store: the hint for run directories


def test_imitation_colon_plays_a_runs_decoder_under_an_untrained_encoder(run, tmp_path):
    """``imitation:RUN`` (fight / eval specs): the decoder of a pretrain run or store as the
    tactics-free baseline, so a campaign decoder's falls can be counted before any transfer."""
    from warpduel.bout import load_player, run_bouts

    store = tmp_path / "store"
    pack(run, store)
    for where in (run, store, resolve_decoder(run)):
        player = load_player(f"imitation:{where}", "boxing")
        assert player.name == f"imitation:{where.name}" and player.policy is not None
    result = run_bouts("boxing", [player, player], [(0, 1)], duration=0.2, device="cpu")
    assert len(result.bouts) == 1
    with pytest.raises(WarpduelError, match="no imitation decoder found"):
        load_player(f"imitation:{tmp_path / 'none'}", "boxing")


def test_pack_on_a_full_disk_leaves_the_old_store_whole(run, tmp_path):
    """The new store is written beside the old one before anything is removed: a write that fails
    (here the file-size limit of the process, as a full disk fails it) leaves the store resumable."""
    import subprocess
    import sys

    store = tmp_path / "store"
    pack(run, store)
    before = {p.relative_to(store): p.read_bytes() for p in store.rglob("*") if p.is_file() and p.name != ".lock"}
    script = ("import resource, signal\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              "resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, resource.RLIM_INFINITY))\n"
              "from warpduel.campaign import pack\n"
              "from warpduel.errors import WarpduelError\n"
              f"try:\n    pack({str(run)!r}, {str(store)!r}, half=False)\n"
              "except WarpduelError as e:\n    print('REFUSED', e.message)\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert "REFUSED" in out.stdout and "unchanged" in out.stdout, out.stdout + out.stderr
    after = {p.relative_to(store): p.read_bytes() for p in store.rglob("*") if p.is_file() and p.name != ".lock"}
    assert after == before and not (store / ".packing").exists()


def test_pack_refuses_a_folder_of_other_files(run, tmp_path):
    other = tmp_path / "photos"
    other.mkdir()
    (other / "holiday.jpg").write_bytes(b"jpg")
    with pytest.raises(WarpduelError, match="not a store's"):
        pack(run, other)
    assert sorted(p.name for p in other.iterdir()) == ["holiday.jpg"]


def test_a_pretrain_store_continues_at_another_number_of_worlds(run, clip_file, tmp_path):
    """A CPU lineage's store (64 worlds) continues on a GPU at 4096: a compact store has no env
    state to keep its size; a full run's resume keeps its worlds."""
    store = tmp_path / "store"
    pack(run, store)
    fewer = {"_fixed": {"--worlds": ("worlds", 3)}}
    result = pretrain(_cfg(clip_file, 4), store, resume=True, resume_changes=fewer)
    assert result.iterations == 4 and "worlds = 3" in (store / "config.toml").read_text()
    with pytest.raises(WarpduelError, match="--worlds was 4"):
        pretrain(_cfg(clip_file, 5), run, resume=True, resume_changes=fewer)


def test_resume_with_fewer_iterations_than_done_is_refused(run, clip_file, tmp_path):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    with pytest.raises(WarpduelError, match="--iterations 2 is fewer than the 3 this run has done"):
        pretrain(_cfg(clip_file, 2), copy, resume=True)
    assert pretrain(_cfg(clip_file, 4), copy, resume=True).iterations == 4


def test_players_into_a_folder_whose_parent_is_missing_is_refused(run, tmp_path, cli):
    """As every other -o: a typo in the path does not create a tree of folders."""
    res = cli("campaign", "players", str(run), "-o", str(tmp_path / "nodir" / "x"))
    assert res.returncode == 2 and "does not exist" in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "nodir").exists()
