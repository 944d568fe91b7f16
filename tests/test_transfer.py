"""Transfer on CPU: a smoke run per sport, the frozen decoder, and bad --from / schedule input."""

from __future__ import annotations

import dataclasses
import shutil

import pytest
import torch

from warpduel.config import SimConfig, load_toml
from warpduel.errors import WarpduelError
from warpduel.learn.config import PPOConfig
from warpduel.learn.schedule import TransferSchedule
from warpduel.policy import Policy, PolicyConfig
from warpduel.transfer import TransferConfig, transfer

TINY = ("--set", "ppo.steps_per_env=16", "--set", "ppo.minibatch_size=16", "--set", "ppo.epochs=1")


def _decoder(tmp_path, sport, action_std=0.1):
    """An imitation policy's decoder file, as pretrain writes it (untrained weights)."""
    policy = Policy(3 * 266, PolicyConfig.for_sport(sport, action_std=action_std))
    path = tmp_path / f"{sport}_decoder.pt"
    policy.save_decoder(path, sport=sport, sim=SimConfig().dynamics(), meta={"iteration": 0})
    return path, policy


@pytest.mark.parametrize("sport", ["boxing", "fencing"])
def test_transfer_smoke_and_frozen_decoder(sport, tmp_path):
    path, imitation = _decoder(tmp_path, sport)
    cfg = TransferConfig(sport=sport, source=str(path), worlds=2, iterations=2, seed=1, checkpoint_every=1,
                         ppo=PPOConfig(steps_per_env=16, minibatch_size=16, epochs=1, lr=1e-3))
    result = transfer(cfg, tmp_path / "run")
    assert result.iterations == 2
    for seat in ("red", "blue"):
        saved = torch.load(tmp_path / "run" / "checkpoints" / f"player_{seat}.pt", weights_only=True)
        assert saved["sport"] == sport
        for k, v in imitation.decoder.state_dict().items():  # enc-only for the first 300 iterations
            assert torch.equal(saved["state_dict"][f"decoder.{k}"], v), k
    m = result.last_metrics
    assert m["red/decoder_frozen"] == 1.0 and "step_r_match" in m


def test_e2e_schedule_trains_the_decoder(tmp_path):
    imitation = Policy(3 * 266, PolicyConfig.for_sport("boxing", action_std=0.05, alpha=0.5, obs_clip=5.0))
    path = imitation.save_decoder(tmp_path / "decoder.pt", sport="boxing", sim=SimConfig().dynamics(),
                                  meta={"iteration": 0})
    cfg = TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=1, checkpoint_every=1,
                         shared_policy=True, schedule=TransferSchedule("e2e"),
                         ppo=PPOConfig(steps_per_env=16, minibatch_size=16, epochs=1, lr=1e-3))
    transfer(cfg, tmp_path / "run")
    saved = torch.load(tmp_path / "run" / "checkpoints" / "player_shared.pt", weights_only=True)
    changed = [not torch.equal(saved["state_dict"][f"decoder.{k}"], v) for k, v in imitation.decoder.state_dict().items()]
    assert any(changed)
    # The player explores with the noise, filters expert weights with the α and clips observations
    # as its decoder was trained.
    assert saved["policy_config"]["action_std"] == 0.05
    assert (saved["policy_config"]["alpha"], saved["policy_config"]["obs_clip"]) == (0.5, 5.0)
    torch.testing.assert_close(saved["state_dict"]["log_std"].exp(), torch.full((51,), 0.05))


def test_wrong_sport_and_missing_source_fail_before_writing(tmp_path):
    path, _ = _decoder(tmp_path, "fencing")
    with pytest.raises(WarpduelError, match="for fencing, not boxing"):
        transfer(TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=1), tmp_path / "run")
    assert not (tmp_path / "run").exists()
    with pytest.raises(WarpduelError, match="needs the imitation policy"):
        transfer(TransferConfig(sport="boxing", worlds=2, iterations=1), tmp_path / "run")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(WarpduelError, match="not a warpduel decoder"):
        transfer(TransferConfig(sport="boxing", source=str(tmp_path / "junk.pt"), worlds=2), tmp_path / "run")


@pytest.fixture
def transfer_cli(cli):
    """``warpduel transfer ARGS`` in this process (exit code, stdout, stderr)."""
    return lambda *args: cli("transfer", *args)


def test_cli_errors_are_one_line(tmp_path, transfer_cli):
    res = transfer_cli("--sport", "boxing")
    assert res.returncode == 2 and "--from" in res.stderr and "Traceback" not in res.stderr
    path, _ = _decoder(tmp_path, "boxing")
    res = transfer_cli("--from", str(path), "--schedule", "e2e", "--enc-only-iters", "10")
    assert res.returncode == 2 and "only apply to --schedule alternating" in res.stderr
    res = transfer_cli("--from", str(path), "--alternate-every", "0")
    assert res.returncode == 2 and "--alternate-every" in res.stderr
    res = transfer_cli("--from", str(path), "--sport", "fencing", "--run-dir", str(tmp_path / "r"), *TINY)
    assert res.returncode == 2 and "for boxing, not fencing" in res.stderr
    assert not (tmp_path / "r").exists()
    res = transfer_cli("--from", str(path), "--run-dir", str(tmp_path / "r"), "--set", "boxing.start_distance_range=3")
    assert res.returncode == 2 and "start_distance_range must be in [0, start_distance)" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "r").exists()


def test_a_source_that_goes_away_while_the_run_starts_is_one_line(tmp_path, transfer_cli, monkeypatch):
    """The decoder is checked first and copied into the run once the worlds are built; a file moved
    away in between (another shell's mv) is one line naming it, not a traceback."""
    import warpduel.transfer as transfer_module

    path, _ = _decoder(tmp_path, "boxing")
    keep = transfer_module.keep_starting_decoder

    def moved_away_first(decoder_path, run_dir, resume):
        path.rename(tmp_path / "elsewhere.pt")
        return keep(decoder_path, run_dir, resume)

    monkeypatch.setattr(transfer_module, "keep_starting_decoder", moved_away_first)
    res = transfer_cli("--from", str(path), "--run-dir", str(tmp_path / "r"), "--worlds", "2", *TINY)
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert res.returncode == 2 and lines == [f"warpduel error: no such file or directory ({path})"], lines[-5:]


def test_sport_rules_come_from_the_sport_section(tmp_path):
    toml = tmp_path / "tr.toml"
    toml.write_text("[fencing]\nstart_distance_range = 2.5\nmatch_scale = 10\n[boxing]\nw_close = 0.5\n")
    cfg = load_toml(TransferConfig(sport="fencing"), toml)
    assert (cfg.rules().start_distance_range, cfg.rules().match_scale) == (2.5, 10.0)
    assert dataclasses.replace(cfg, sport="boxing").rules().w_close == 0.5
    with pytest.raises(WarpduelError, match="unknown key 'start_dist'"):
        load_toml(TransferConfig(), _write(tmp_path / "bad.toml", "[fencing]\nstart_dist = 1\n"))


def _write(path, text):
    path.write_text(text)
    return path


def test_flags_given_beat_the_config_file(tmp_path, transfer_cli):
    import tomllib

    path, _ = _decoder(tmp_path, "fencing")
    toml = tmp_path / "t.toml"
    toml.write_text("iterations = 7\nworlds = 3\n[pool]\nsize = 2\nevery = 9\n[schedule]\nenc_only_iters = 5\n")
    res = transfer_cli("--from", str(path), "--sport", "fencing", "--config", str(toml), "--iterations", "0",
               "--pool-size", "3", "--alternate-every", "4", "--worlds", "4", "--run-dir", str(tmp_path / "r"),
               "--device", "cpu", *TINY)
    assert res.returncode == 0, res.stderr
    saved = tomllib.loads((tmp_path / "r" / "config.toml").read_text())
    assert (saved["iterations"], saved["worlds"]) == (0, 4)
    assert saved["pool"]["size"] == 3 and saved["pool"]["every"] == 9
    assert saved["schedule"]["enc_only_iters"] == 5 and saved["schedule"]["alternate_every"] == 4


def test_a_run_resumes_after_its_pretrain_run_is_gone(tmp_path, cli, capsys):
    """A transfer keeps the decoder it started from (decoder_source.pt) and resumes from that copy;
    a run written before that (here: the copy removed) is refused in one line naming the converter,
    whose --decoder gives it one and refuses decoders of another sport, shape, noise or α;
    `campaign pack` keeps it in float16."""
    from warpduel.convert import keep_decoder

    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=2, iterations=1, checkpoint_every=1,
                         ppo=PPOConfig(steps_per_env=8, minibatch_size=16, epochs=1))
    run = tmp_path / "run"
    transfer(cfg, run)
    kept = run / "decoder_source.pt"
    assert kept.read_bytes() == path.read_bytes()
    path.rename(tmp_path / "moved.pt")  # the pretrain run is gone
    assert transfer(dataclasses.replace(cfg, iterations=2), run, resume=True).iterations == 2

    from warpduel.campaign import pack

    sizes = pack(run, tmp_path / "store")
    assert "decoder_source.pt" in sizes
    stored = torch.load(tmp_path / "store" / "decoder_source.pt", weights_only=True)
    assert all(v.dtype == torch.float16 for v in stored["state_dict"].values())

    kept.unlink()
    with pytest.raises(WarpduelError, match="written by an older warpduel .no decoder_source.pt") as e:
        transfer(dataclasses.replace(cfg, iterations=3), run, resume=True)
    assert f"python -m warpduel.convert {run} --decoder PRETRAIN_RUN" in str(e.value)
    res = cli("campaign", "players", str(run))
    assert res.returncode == 2 and "python -m warpduel.convert" in res.stderr and "Traceback" not in res.stderr
    boxing, _ = _decoder(tmp_path, "boxing")
    with pytest.raises(WarpduelError, match="for boxing, not fencing"):
        keep_decoder(run, boxing)
    other = Policy(3 * 266, PolicyConfig.for_sport("fencing", expert_hidden=(64, 64), action_std=0.1))
    other.save_decoder(tmp_path / "narrow.pt", sport="fencing", sim=SimConfig().dynamics())
    with pytest.raises(WarpduelError, match="does not fit"):
        keep_decoder(run, tmp_path / "narrow.pt")
    noisy, _ = _decoder(tmp_path, "fencing", action_std=0.05)
    with pytest.raises(WarpduelError, match="noise std 0.05"):
        keep_decoder(run, noisy)
    other = Policy(3 * 266, PolicyConfig.for_sport("fencing", alpha=0.5))  # players of that age had α 0.9
    other.save_decoder(tmp_path / "alpha.pt", sport="fencing", sim=SimConfig().dynamics())
    with pytest.raises(WarpduelError, match="policy.alpha = 0.5"):
        keep_decoder(run, tmp_path / "alpha.pt")
    assert not kept.exists()
    from warpduel.convert import main as convert

    capsys.readouterr()
    assert convert([str(run), "--check"]) == 2
    assert "--decoder PRETRAIN_RUN gives it one" in capsys.readouterr().err
    assert convert([str(run), "--decoder", str(tmp_path / "moved.pt")]) == 0 and kept.is_file()
    assert convert([str(run), "--check"]) == 0  # nothing left to convert
    assert transfer(dataclasses.replace(cfg, iterations=3), run, resume=True).iterations == 3


def test_a_start_that_saved_nothing_does_not_block_its_directory(tmp_path):
    """What a transfer writes before its first checkpoint (config, empty logs, its decoder copy)
    leaves the directory free for a fresh start, which copies its own --from."""
    path, _ = _decoder(tmp_path, "boxing")
    (tmp_path / "older").mkdir()
    other, _ = _decoder(tmp_path / "older", "boxing", action_std=0.05)
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.toml").write_text("sport = 'boxing'\n")
    (run / "metrics.jsonl").write_text("")
    (run / ".lock").write_text("")  # the lock every run takes first
    (run / "decoder_source.pt").write_bytes(other.read_bytes())
    cfg = TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=1, checkpoint_every=1,
                         ppo=PPOConfig(steps_per_env=8, minibatch_size=16, epochs=1))
    assert transfer(cfg, run).iterations == 1
    assert (run / "decoder_source.pt").read_bytes() == path.read_bytes()


def test_decoder_anchor_pulls_toward_the_pretrained_decoder_across_a_resume(tmp_path):
    """schedule.decoder_anchor = ρ: after each e2e update the decoder is (1 − ρ)·trained + ρ·pretrained.
    The pretrained one is the --from decoder, also after a resume (not the checkpoint's decoder):
    two iterations straight and one + one resumed give the same decoder."""
    path, imitation = _decoder(tmp_path, "boxing")
    pretrained = imitation.decoder.state_dict()

    def run(name, anchor, iterations, resume=False):
        cfg = TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=iterations, seed=3,
                             checkpoint_every=1, shared_policy=True,
                             schedule=TransferSchedule("e2e", decoder_anchor=anchor),
                             ppo=PPOConfig(steps_per_env=8, minibatch_size=16, epochs=1, lr=1e-3))
        transfer(cfg, tmp_path / name, resume=resume)
        saved = torch.load(tmp_path / name / "checkpoints" / "player_shared.pt", weights_only=True)["state_dict"]
        return {k: saved[f"decoder.{k}"] for k in pretrained}

    free, pulled = run("free", 0.0, 1), run("pulled", 0.5, 1)
    assert any(not torch.equal(free[k], pretrained[k]) for k in pretrained)
    for k in pretrained:
        torch.testing.assert_close(pulled[k], 0.5 * free[k] + 0.5 * pretrained[k])
    straight = run("straight", 0.5, 2)
    resumed = run("pulled", 0.5, 2, resume=True)
    assert all(torch.equal(straight[k], resumed[k]) for k in pretrained)
    assert any(not torch.equal(straight[k], pulled[k]) for k in pretrained)


def test_exploration_noise_annealing_plays_each_iterations_sigma_and_resumes_exactly(tmp_path, cli):
    """--set schedule.explore_std_final: each iteration's rollout explores with the annealed σ (the
    metric), the players keep the last one, and a resumed run goes on as an unbroken one."""
    import json

    path, _ = _decoder(tmp_path, "fencing", action_std=0.08)
    anneal = ("--set", "schedule.explore_std_final=0.02", "--set", "schedule.explore_anneal_start=1",
              "--set", "schedule.explore_anneal_iters=2")

    def run(name, iterations, *extra):
        out = cli("transfer", "--sport", "fencing", "--from", str(path), "--worlds", "2", "--seed", "2",
                  "--iterations", str(iterations), "--run-dir", str(tmp_path / name), "--device", "cpu",
                  "--shared-policy", *TINY, *extra)
        assert out.returncode == 0, out.stderr
        rows = [json.loads(line) for line in (tmp_path / name / "metrics.jsonl").read_text().splitlines()]
        saved = torch.load(tmp_path / name / "checkpoints" / "player_shared.pt", weights_only=True)
        return rows, saved["state_dict"]

    rows, player = run("straight", 4, *anneal)
    assert [r["shared/explore_std"] for r in rows] == pytest.approx([0.08, 0.08, 0.04, 0.02])
    torch.testing.assert_close(player["log_std"].exp(), torch.full((51,), 0.02))
    run("resumed", 2, *anneal)
    rows_r, player_r = run("resumed", 4, "--resume")
    assert [r["shared/explore_std"] for r in rows_r] == pytest.approx([0.08, 0.08, 0.04, 0.02])
    assert all(torch.equal(player[k], player_r[k]) for k in player)


def test_keep_players_every_keeps_past_players_to_bout(tmp_path):
    """keep_players_every: the players of every such iteration stay under checkpoints/players/N/,
    as the latest were at that iteration, and a resumed run may switch it on."""
    path, _ = _decoder(tmp_path, "boxing")
    ppo = PPOConfig(steps_per_env=16, minibatch_size=16, epochs=1, lr=1e-3)
    cfg = TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=4, seed=3, checkpoint_every=1,
                         keep_players_every=2, schedule=TransferSchedule("e2e"), ppo=ppo)
    run = tmp_path / "run"
    transfer(cfg, run)
    kept = run / "checkpoints" / "players"
    assert sorted(p.name for p in kept.iterdir()) == ["2", "4"]
    for seat in ("red", "blue"):
        assert (kept / "4" / f"player_{seat}.pt").read_bytes() == (run / "checkpoints" / f"player_{seat}.pt").read_bytes()
        two = torch.load(kept / "2" / f"player_{seat}.pt", weights_only=True)["state_dict"]
        four = torch.load(kept / "4" / f"player_{seat}.pt", weights_only=True)["state_dict"]
        assert any(not torch.equal(two[k], four[k]) for k in two)  # trained in between
    from warpduel.campaign import pack

    store = tmp_path / "store"
    pack(run, store)
    assert not (store / "checkpoints" / "players").exists()  # a compact store leaves them out
    shutil.copytree(kept, store / "checkpoints" / "players")  # as a store resumed in place would keep them
    pack(run, store, force=True)
    assert not (store / "checkpoints" / "players").exists()
    with pytest.raises(WarpduelError, match="multiple of checkpoint_every"):
        dataclasses.replace(cfg, checkpoint_every=2, keep_players_every=3).validate()
    with pytest.raises(WarpduelError, match="multiple of checkpoint_every"):
        dataclasses.replace(cfg, keep_players_every=-1).validate()


def test_a_resumed_run_may_start_keeping_players(tmp_path, cli):
    path, _ = _decoder(tmp_path, "fencing")
    common = ("transfer", "--sport", "fencing", "--from", str(path), "--worlds", "2", "--run-dir", str(tmp_path / "r"),
              "--device", "cpu", "--shared-policy", *TINY, "--set", "checkpoint_every=1")
    assert (out := cli(*common, "--iterations", "1")).returncode == 0, out.stderr
    assert not (tmp_path / "r" / "checkpoints" / "players").exists()
    out = cli(*common, "--iterations", "2", "--resume", "--set", "keep_players_every=1")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "r" / "checkpoints" / "players" / "2" / "player_shared.pt").is_file()
    bad = cli(*common, "--iterations", "3", "--resume", "--set", "keep_players_every=-2")
    assert bad.returncode != 0 and "multiple of checkpoint_every" in bad.stderr and "Traceback" not in bad.stderr


def test_campaign_players_gives_a_stores_players_to_fight(tmp_path, cli):
    """A store's compact latest.pt (float16 learners only) gives back the player files the run
    itself saved, to within float16, and `fight` plays them; a pretrain checkpoint is refused."""
    from warpduel.campaign import pack
    from warpduel.transfer import export_players

    path, _ = _decoder(tmp_path, "fencing")
    cfg = TransferConfig(sport="fencing", source=str(path), worlds=2, iterations=2, seed=5, checkpoint_every=1,
                         schedule=TransferSchedule("e2e"), ppo=PPOConfig(steps_per_env=16, minibatch_size=16, epochs=1, lr=1e-3))
    run = tmp_path / "run"
    transfer(cfg, run)
    store = tmp_path / "store"
    pack(run, store)
    res = cli("campaign", "players", str(store), "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    for seat in ("red", "blue"):
        live = torch.load(run / "checkpoints" / f"player_{seat}.pt", weights_only=True)
        back = torch.load(tmp_path / "out" / f"player_{seat}.pt", weights_only=True)
        assert back["policy_config"] == live["policy_config"] and back["meta"] == live["meta"]
        assert back["state_dict"].keys() == live["state_dict"].keys()
        for k, v in live["state_dict"].items():
            assert back["state_dict"][k].dtype == v.dtype, k
            torch.testing.assert_close(back["state_dict"][k], v, atol=2e-3, rtol=2e-3, msg=k)
        assert any(not torch.equal(back["state_dict"][k], v) for k, v in live["state_dict"].items())  # were float16
    from warpduel.player_specs import expand

    with pytest.raises(WarpduelError, match="no player_") as e:  # eval of a store before: what to run
        expand([str(store)])
    assert f"campaign players {store}" in e.value.hint
    assert [p.name for p in export_players(store)] == ["player_red.pt", "player_blue.pt"]  # default: its checkpoints/
    assert [n for _, n in expand([str(store)])] == ["blue@latest", "red@latest"]
    bout = cli("fight", "--sport", "fencing", "--red", str(store / "checkpoints" / "player_red.pt"),
               "--blue", str(tmp_path / "out" / "player_blue.pt"), "--bouts", "1", "--duration", "0.2", "--device", "cpu")
    assert bout.returncode == 0, bout.stderr
    with pytest.raises(WarpduelError, match="not a transfer run"):
        export_players(tmp_path / "nothing")
    with pytest.raises(WarpduelError, match="a file, not a folder"):
        export_players(store, store / "config.toml")
    pack(run, store)  # the exported players do not make the store a full run; packing replaces them
    assert not (store / "checkpoints" / "player_red.pt").exists()
    latest = torch.load(run / "checkpoints" / "latest.pt", weights_only=False)
    latest["state"] = {k: v for k, v in latest["state"].items() if not k.startswith("policy_")}
    torch.save(latest, store / "checkpoints" / "latest.pt")
    res = cli("campaign", "players", str(store))
    assert res.returncode != 0 and "holds no player policy" in res.stderr and "Traceback" not in res.stderr


def _player(tmp_path, name, sport="boxing", sim=None, **policy):
    """A player file as transfer saves one, with weights unlike any fresh policy's; by default under
    the physics of ``_decoder``'s file (the default)."""
    from warpduel.players import save_player
    from warpduel.sports import get

    torch.manual_seed(len(name))
    obs_dim = get(sport).obs_dim
    player = Policy(obs_dim, PolicyConfig.for_sport(sport, action_std=0.1, **policy))
    with torch.no_grad():
        for p in player.parameters():
            p.add_(torch.randn_like(p))
    return save_player(tmp_path / f"{name}.pt", sport, obs_dim, player, sim=sim or SimConfig().dynamics()), player


def test_init_players_start_each_seat_from_its_file_and_a_resume_keeps_the_checkpoint(tmp_path, cli):
    """--init-players RED BLUE: a new run's seats start from those files (their decoders too, not
    --from's); enc-only training leaves the decoders as the files had them; --resume continues from
    the checkpoint."""
    path, _ = _decoder(tmp_path, "boxing")
    red, red_policy = _player(tmp_path, "red")
    blue, blue_policy = _player(tmp_path, "blue_player")
    run = tmp_path / "run"
    args = ("--from", str(path), "--worlds", "2", "--seed", "1", "--run-dir", str(run), "--device", "cpu", *TINY)
    out = cli("transfer", *args, "--iterations", "1", "--init-players", str(red), "--init-players", str(blue))
    assert out.returncode == 0, out.stderr
    for seat, start in (("red", red_policy), ("blue", blue_policy)):
        saved = torch.load(run / "checkpoints" / f"player_{seat}.pt", weights_only=True)["state_dict"]
        for k, v in start.decoder.state_dict().items():
            assert torch.equal(saved[f"decoder.{k}"], v), (seat, k)
    before = torch.load(run / "checkpoints" / "player_red.pt", weights_only=True)["state_dict"]
    out = cli("transfer", *args, "--iterations", "2", "--resume")
    assert out.returncode == 0, out.stderr
    after = torch.load(run / "checkpoints" / "player_red.pt", weights_only=True)["state_dict"]
    # the critic learns every iteration (the files' random weights saturate the encoder's softmax,
    # so its gradient can round to nothing), and the iteration went on from the checkpoint's
    assert any(not torch.equal(after[k], before[k]) for k in before if k.startswith("critic"))
    assert torch.load(run / "checkpoints" / "latest.pt", weights_only=False)["iteration"] == 2


def test_init_players_refuses_wrong_counts_physics_and_architecture_before_writing(tmp_path):
    path, _ = _decoder(tmp_path, "boxing")
    red, _ = _player(tmp_path, "red")
    base = TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=1)
    with pytest.raises(WarpduelError, match="2 player files for the shared policy"):
        transfer(dataclasses.replace(base, shared_policy=True, init_players=(str(red), str(red))), tmp_path / "a")
    other_hz, _ = _player(tmp_path, "hz", sim={**SimConfig().dynamics(), "physics_hz": 480})  # under a 240 Hz decoder
    with pytest.raises(WarpduelError, match="other physics than this run"):
        transfer(dataclasses.replace(base, init_players=(str(other_hz),)), tmp_path / "b")
    wide, _ = _player(tmp_path, "wide", num_experts=4)
    with pytest.raises(WarpduelError, match="another policy than --from's decoder gives .*num_experts 4 vs 8"):
        transfer(dataclasses.replace(base, init_players=(str(wide),)), tmp_path / "c")
    fencer, _ = _player(tmp_path, "fencer", sport="fencing")
    with pytest.raises(WarpduelError, match="a fencing player, not boxing"):
        transfer(dataclasses.replace(base, shared_policy=True, init_players=(str(fencer),)), tmp_path / "d")
    assert not any((tmp_path / d).exists() for d in "abcd")
