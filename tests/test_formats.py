"""File formats (warpduel.formats): what the code writes carries its format version, readers
refuse a newer one and files of older layouts in one line naming the converter, and
``python -m warpduel.convert`` turns those into files the package reads; every file the
repository holds is at the current format, and every campaign store resumes from its state."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest
import tomli_w
import torch

from tests.test_transfer import _decoder
from warpduel.config import SimConfig
from warpduel.convert import LEGACY_DYNAMICS, convert_checkpoint, convert_paths, main as convert
from warpduel.errors import WarpduelError
from warpduel.formats import FORMAT_VERSION, VERSION_KEY
from warpduel.learn.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from warpduel.learn.config import PPOConfig
from warpduel.players import read_decoder, read_player, save_player
from warpduel.policy import Policy, PolicyConfig
from warpduel.sports import get as sport
from warpduel.transfer import TransferConfig, transfer

ROOT = Path(__file__).parents[1]
HELD = ("campaign", "assets", "bench/results", "tests")  # where the repository keeps files the package reads
PPO_TINY = PPOConfig(steps_per_env=4, minibatch_size=8, epochs=1, lr=1e-3)


def _one_line(e: pytest.ExceptionInfo, *words: str) -> str:
    text = str(e.value)
    assert "\n" not in text and all(w in text for w in words), text
    return text


def _without_version(path: Path) -> None:
    """A file as the code before format versions wrote it (today's layout, no key)."""
    if path.suffix == ".toml":
        data = tomllib.loads(path.read_text())
        data.pop(VERSION_KEY)
        path.write_text(tomli_w.dumps(data))
    else:
        payload = torch.load(path, weights_only=True)
        payload.pop(VERSION_KEY)
        torch.save(payload, path)


def _tracked(*suffixes: str) -> list[Path]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are unknown")
    files = subprocess.run(["git", "ls-files", *HELD], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / f for f in files.split() if f.endswith(suffixes)]


# ----- the files of the repository ---------------------------------------------------------------
def test_every_file_the_repository_holds_is_at_the_current_format():
    changed, current, errors = convert_paths([ROOT / d for d in HELD], check=True, out=lambda line: None)
    assert (changed, errors) == (0, []) and current >= len(_tracked(".pt"))


def test_every_file_the_repository_holds_reads_with_the_package_s_readers():
    from warpduel.pretrain import config_from_toml as pretrain_config
    from warpduel.transfer import config_from_toml as transfer_config

    kinds = {"checkpoint": 0, "player": 0, "decoder": 0, "config": 0}
    for path in _tracked(".pt"):
        fmt = torch.load(path, map_location="cpu", weights_only=True, mmap=True)["format"]
        if fmt == "warpduel.checkpoint/1":
            read_checkpoint(path)
            kinds["checkpoint"] += 1
        elif fmt == "warpduel-player-1":
            name = torch.load(path, weights_only=True, mmap=True)["sport"]
            read_player(path, name, sport(name).obs_dim, sport(name).action_dim)
            kinds["player"] += 1
        else:
            read_decoder(path)
            kinds["decoder"] += 1
    for path in _tracked(".toml"):
        data = tomllib.loads(path.read_text())
        (pretrain_config if {"imitation", "warm_start", "policy"} & set(data) else transfer_config)(path)
        kinds["config"] += 1
    assert all(n > 0 for n in kinds.values()), kinds


def _stores() -> list[Path]:
    return sorted(p.parent for p in (ROOT / "campaign").glob("*/*/config.toml"))


@pytest.mark.parametrize("store", _stores(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_campaign_store_resumes_from_its_state(store, tmp_path):
    """`--resume` of each store (a copy, at 2 worlds and a tiny batch) continues its iterations
    from its own players: the first updates after a compact store only re-estimate Adam's moments,
    so the weights the store holds are the weights the resumed run saves."""
    from warpduel.pretrain import PretrainConfig, pretrain

    run = tmp_path / store.name
    shutil.copytree(store, run)
    stored = read_checkpoint(run / "checkpoints" / "latest.pt")
    assert stored["compact"]
    changes = {"ppo": {"steps_per_env": 2, "minibatch_size": 8, "epochs": 1}, "_fixed": {"--worlds": ("worlds", 2)}}
    pretraining = "imitation" in tomllib.loads((run / "config.toml").read_text())
    if pretraining:
        result = pretrain(PretrainConfig(iterations=stored["iteration"] + 1), run, resume=True, resume_changes=changes)
    else:
        changes["eval"] = {"every": 0}  # (bouts beside the training: not what is checked here)
        result = transfer(TransferConfig(iterations=stored["iteration"] + 1), run, resume=True, resume_changes=changes)
    assert result.iterations == stored["iteration"] + 1
    resumed = read_checkpoint(run / "checkpoints" / "latest.pt")
    assert resumed[VERSION_KEY] == FORMAT_VERSION and resumed["iteration"] == stored["iteration"] + 1
    policies = [name for name in stored["state"] if name.startswith("policy")]
    assert policies
    for name in policies:
        part = stored["state"][name]
        for key in (k for k in part if k.startswith(("encoder.", "decoder."))):
            assert torch.equal(resumed["state"][name][key], part[key].float()), (name, key)
    rows = [json.loads(line) for line in (store / "metrics.jsonl").read_text().splitlines()]
    now = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert now[:-1] == rows and now[-1]["iteration"] == stored["iteration"] + 1  # the log goes on


# ----- what the code writes ----------------------------------------------------------------------
def test_a_run_writes_its_format_and_one_written_without_it_resumes_exactly(tmp_path):
    """Every file of a transfer run carries the version; the same files without it (as the code
    before versions wrote them: today's campaign stores) resume bit for bit like a straight run."""
    path, _ = _decoder(tmp_path, "boxing")
    cfg = TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=2, seed=3, checkpoint_every=1,
                         ppo=PPO_TINY)
    straight = transfer(cfg, tmp_path / "straight")
    run = tmp_path / "run"
    transfer(dataclasses.replace(cfg, iterations=1), run)
    assert (run / "config.toml").read_text().startswith(f"{VERSION_KEY} = {FORMAT_VERSION}\n")
    written = [run / "checkpoints" / n for n in ("latest.pt", "player_red.pt", "player_blue.pt")]
    written.append(run / "decoder_source.pt")
    assert all(torch.load(p, weights_only=True)[VERSION_KEY] == FORMAT_VERSION for p in written)
    for p in [run / "config.toml", *written]:
        _without_version(p)
    resumed = transfer(cfg, run, resume=True)
    assert resumed.last_metrics["red/reward_mean"] == straight.last_metrics["red/reward_mean"]
    a, b = (torch.load(r / "checkpoints" / "latest.pt", weights_only=True)["state"] for r in (tmp_path / "straight", run))
    for part in ("policy_red", "policy_blue"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part]), part


def test_pack_and_ship_stamp_their_copies(tmp_path):
    from warpduel.campaign import pack
    from warpduel.ship import compact_checkpoint

    path, _ = _decoder(tmp_path, "fencing")
    transfer(TransferConfig(sport="fencing", source=str(path), worlds=2, iterations=1, ppo=PPO_TINY), tmp_path / "run")
    _without_version(tmp_path / "run" / "checkpoints" / "latest.pt")
    pack(tmp_path / "run", tmp_path / "store")
    assert read_checkpoint(tmp_path / "store" / "checkpoints" / "latest.pt")[VERSION_KEY] == FORMAT_VERSION
    shipped = compact_checkpoint(tmp_path / "run" / "checkpoints" / "player_red.pt", tmp_path / "red16.pt")
    assert torch.load(shipped, weights_only=True)[VERSION_KEY] == FORMAT_VERSION


# ----- a newer format ----------------------------------------------------------------------------
def test_files_of_a_newer_format_are_refused_in_one_line(tmp_path, capsys):
    from warpduel.pretrain import config_from_toml

    newer = FORMAT_VERSION + 1
    words = (f"written by a newer warpduel (format {newer}); this one reads {FORMAT_VERSION}",)
    toml = tmp_path / "config.toml"
    toml.write_text(f"{VERSION_KEY} = {newer}\nworlds = 2\n")
    with pytest.raises(WarpduelError) as e:
        config_from_toml(toml)
    _one_line(e, "config.toml: ", *words)
    decoder, policy = _decoder(tmp_path, "boxing")
    player = save_player(tmp_path / "player.pt", "boxing", 3 * 266, policy, sim=SimConfig().dynamics())
    checkpoint = save_checkpoint(tmp_path / "ckpt.pt", {"policy": policy}, iteration=1)
    for p in (decoder, player, checkpoint):
        torch.save({**torch.load(p, weights_only=True), VERSION_KEY: newer}, p)
    for read in (lambda: read_decoder(decoder), lambda: read_player(player, "boxing", 3 * 266, 51),
                 lambda: read_checkpoint(checkpoint)):
        with pytest.raises(WarpduelError) as e:
            read()
        _one_line(e, *words)
    assert convert([str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("written by a newer warpduel") == 4
    toml.write_text(f'{VERSION_KEY} = "one"\n')
    with pytest.raises(WarpduelError, match="format_version must be a whole number"):
        config_from_toml(toml)


# ----- older layouts: refused by the package, converted by warpduel.convert -----------------------
def _old_run_config(tmp_path) -> Path:
    """A pretrain run's config.toml as runs before ppo.steps_per_env, value_norm and the reward's
    divisor saved it."""
    from warpduel.learn.rundir import config_to_dict
    from warpduel.pretrain import PretrainConfig

    data = config_to_dict(PretrainConfig(worlds=64).resolved())
    ppo = {k: v for k, v in data["ppo"].items() if k not in ("steps_per_env", "value_norm", "value_norm_rate")}
    data["ppo"] = {**ppo, "samples_per_iter": 1536, "horizon": 900}
    data["imitation"]["reward"] = {k: v for k, v in data["imitation"]["reward"].items()
                                   if k not in ("joint_error_norm", "ee_at_com")}
    path = tmp_path / "run" / "config.toml"
    path.parent.mkdir()
    path.write_text(tomli_w.dumps(data))
    return path


def test_an_old_run_config_is_refused_and_converts_to_the_settings_it_ran(tmp_path, capsys):
    from warpduel.pretrain import config_from_toml

    path = _old_run_config(tmp_path)
    with pytest.raises(WarpduelError) as e:
        config_from_toml(path)
    _one_line(e, f"{path}: written by an older warpduel", f"python -m warpduel.convert {path}")
    assert convert(["--check", str(path)]) == 1 and VERSION_KEY not in path.read_text()  # --check writes nothing
    assert "would convert" in capsys.readouterr().out
    assert convert([str(path)]) == 0
    cfg = config_from_toml(path)
    assert (cfg.ppo.steps_per_env, cfg.ppo.value_norm) == (24, False)  # 1536 samples / 64 worlds; the raw critic
    assert (cfg.imitation.reward.joint_error_norm, cfg.imitation.reward.ee_at_com) == (0.0, False)
    assert path.read_text().startswith(f"{VERSION_KEY} = {FORMAT_VERSION}\n")
    once = path.read_bytes()
    assert convert([str(tmp_path)]) == 0 and convert(["--check", str(tmp_path)]) == 0 and path.read_bytes() == once
    # a recipe without `worlds` names what the conversion needs
    recipe = tmp_path / "recipe.toml"
    recipe.write_text("[ppo]\nsamples_per_iter = 1536\n")
    capsys.readouterr()
    assert convert([str(recipe)]) == 2 and "--worlds" in capsys.readouterr().err
    assert convert([str(recipe), "--worlds", "4"]) == 0 and tomllib.loads(recipe.read_text())["ppo"] == {"steps_per_env": 384}
    # a user's partial table is not a saved run's: nothing to convert
    partial = tmp_path / "partial.toml"
    partial.write_text("[imitation.reward]\nk_pose = 20.0\n[ppo]\nlr = 1e-5\n")
    assert convert(["--check", str(partial)]) == 0


def test_an_old_player_is_refused_and_converts_to_the_raw_critic_it_computed(tmp_path):
    entry = sport("fencing")
    policy = Policy(entry.obs_dim, PolicyConfig.for_sport("fencing"))
    path = save_player(tmp_path / "player_red.pt", "fencing", entry.obs_dim, policy, sim=SimConfig().dynamics())
    payload = torch.load(path, weights_only=True)
    payload.pop(VERSION_KEY)
    payload["state_dict"] = {k: v for k, v in payload["state_dict"].items() if k not in ("value_loc", "value_scale")}
    torch.save(payload, path)
    with pytest.raises(WarpduelError) as e:
        read_player(path, "fencing", entry.obs_dim, entry.action_dim)
    _one_line(e, "value_loc / value_scale", f"python -m warpduel.convert {path}")
    assert convert([str(path)]) == 0
    player, meta = read_player(path, "fencing", entry.obs_dim, entry.action_dim)
    obs = torch.randn(3, entry.obs_dim)
    assert (float(player.value_loc), float(player.value_scale)) == (0.0, 1.0)
    torch.testing.assert_close(player.value(obs), player.critic(player.obs_norm(obs)).squeeze(-1))
    assert meta["sim"] == SimConfig().dynamics()  # recorded already: kept


def test_an_old_decoder_is_refused_and_converts_with_what_its_players_were_built_with(tmp_path, capsys):
    path, policy = _decoder(tmp_path, "boxing")
    payload = torch.load(path, weights_only=True)
    torch.save({k: v for k, v in payload.items() if k != VERSION_KEY} | {"meta": {}}, path)  # the first pretrain's
    with pytest.raises(WarpduelError) as e:
        read_decoder(path)
    _one_line(e, "no sport recorded", "python -m warpduel.convert")
    assert convert([str(path)]) == 2 and "--sport SPORT" in capsys.readouterr().err
    assert convert([str(path), "--sport", "boxing"]) == 0
    meta = read_decoder(path)["meta"]
    assert meta["sim"] == LEGACY_DYNAMICS and (meta["alpha"], meta["action_std"], meta["obs_clip"]) == (0.9, 0.1, 10.0)


def _checkpoint_parts():
    from warpduel.envs.factory import make_competition_env
    from warpduel.learn.ppo import PPO

    env = make_competition_env("boxing", num_envs=1, device="cpu", seed=0)
    policy = Policy(8, PolicyConfig(num_experts=2, body_dim=4, action_dim=3, encoder_hidden=(8,),
                                    expert_hidden=(8,), value_hidden=(8,)))
    return {"policy": policy, "ppo": PPO(policy, PPO_TINY, seed=1), "env": env}


def test_an_old_checkpoint_is_refused_and_converts_into_one_that_loads(tmp_path):
    """A training checkpoint from before the critic's scale, PPO's saved lr and phases, the moments'
    warm-up and the two-player env's potential close term."""
    parts = _checkpoint_parts()
    path = save_checkpoint(tmp_path / "latest.pt", parts, iteration=7, config={"ppo": {"lr": 1e-3}})
    payload = torch.load(path, weights_only=False)
    payload.pop(VERSION_KEY)
    state = payload["state"]
    state["policy"] = {k: v for k, v in state["policy"].items() if k not in ("value_loc", "value_scale")}
    state["ppo"] = {k: v for k, v in state["ppo"].items() if k not in ("lr", "phase", "phase_lr", "moment_warmup_left")}
    state["env"] = {k: v for k, v in state["env"].items() if k != "prev_close"}
    torch.save(payload, path)
    with pytest.raises(WarpduelError) as e:
        load_checkpoint(path, parts)
    _one_line(e, f"{path}: written by an older warpduel", f"python -m warpduel.convert {path}")
    assert convert([str(path)]) == 0
    fresh = _checkpoint_parts()
    assert load_checkpoint(path, fresh)["iteration"] == 7
    assert fresh["ppo"].target_lr == PPO_TINY.lr  # from the optimiser's groups, where those runs kept it
    assert float(fresh["policy"].value_scale) == 1.0
    assert not fresh["env"]._prev_close.numpy().any()


def test_an_old_pool_converts_its_scores_and_refuses_what_cannot_be_rebuilt(tmp_path, capsys):
    side = [{"w": torch.zeros(1)}] * 3
    pool = {"snapshots": [side, side], "choice": [torch.zeros(4, dtype=torch.long)] * 2, "omega": [], "obs": [],
            "generator": torch.Generator().get_state()}
    new, changes = convert_checkpoint({"state": {"pool": pool}})
    assert [s.tolist() for s in new["state"]["pool"]["scores"]] == [[[0.0, 0.0]] * 3] * 2
    assert new["state"]["pool"]["gate"].tolist() == [[0.0, 0.0]] * 2 and len(changes) == 2
    before = {k: v for k, v in pool.items() if k not in ("choice", "generator")} | {"active": [2, 1]}
    path = tmp_path / "latest.pt"
    torch.save({"format": "warpduel.checkpoint/1", "iteration": 1, "config": {}, "state": {"pool": before},
                "rng": {}}, path)
    assert convert([str(path)]) == 2
    err = capsys.readouterr().err
    assert "before per-world draws cannot be converted" in err and err.count("\n") == 1
