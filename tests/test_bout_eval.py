"""Bouts inside training (transfer's [eval]) on CPU at tiny sizes: the rows that carry them, the
best players and their resume, bad settings, and a training run that learns the same with it."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from tests.test_transfer import _decoder
from warpduel.errors import WarpduelError
from warpduel.learn import bout_eval
from warpduel.learn.bout_eval import BoutEvaluator, EvalConfig, load_anchors
from warpduel.learn.config import PPOConfig
from warpduel.learn.schedule import TransferSchedule
from warpduel.transfer import TransferConfig, transfer

PPO_TINY = PPOConfig(steps_per_env=8, minibatch_size=16, epochs=1, lr=1e-3)
EVAL = EvalConfig(every=1, bouts=2, duration_s=1.0, anchors=("random",))


def _cfg(path, **changes) -> TransferConfig:
    return dataclasses.replace(TransferConfig(sport="boxing", source=str(path), worlds=2, iterations=1, seed=1,
                                              checkpoint_every=1, ppo=PPO_TINY), **changes)


def _rows(run) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def _eval_keys(row: dict) -> set[str]:
    return {k for k in row if k.startswith("eval/")}


def _weights(run, seat="red") -> dict:
    return torch.load(run / "checkpoints" / f"player_{seat}.pt", weights_only=True)["state_dict"]


def test_eval_rows_and_the_training_it_leaves_alone(tmp_path):
    """Every 2nd of 3 iterations: only row 2 carries eval/ keys, and the run learns what one
    without the evaluation learns (same weights, same rewards), iteration 3 included."""
    path, _ = _decoder(tmp_path, "boxing")
    base = _cfg(path, iterations=3)
    transfer(base, tmp_path / "off")
    transfer(dataclasses.replace(base, eval=dataclasses.replace(EVAL, every=2)), tmp_path / "on")
    off, on = _rows(tmp_path / "off"), _rows(tmp_path / "on")
    assert [bool(_eval_keys(r)) for r in on] == [False, True, False] and not any(_eval_keys(r) for r in off)
    got = on[1]
    for pairing in ("red_vs_blue", "red_vs_random", "random_vs_blue"):
        for key in ("decisive_share", "red_wins", "blue_wins", "draw_share", "fall_share", "damage_share",
                    "touches_per_bout", "mean_closest_m", "met_share"):
            assert f"eval/{pairing}/{key}" in got, (pairing, key)
        assert got[f"eval/{pairing}/red_wins"] + got[f"eval/{pairing}/blue_wins"] == \
            pytest.approx(got[f"eval/{pairing}/decisive_share"])
    assert got["eval/score"] == pytest.approx(got["eval/red_vs_blue/damage_share"] - got["eval/red_vs_blue/fall_share"])
    assert got["eval/elo/random"] == pytest.approx(1500.0) and {"eval/elo/red", "eval/elo/blue"} <= got.keys()
    assert got["eval/seconds"] > 0 and got["eval/best_score"] == got["eval/score"]
    for seat in ("red", "blue"):
        a, b = _weights(tmp_path / "off", seat), _weights(tmp_path / "on", seat)
        assert all(torch.equal(a[k], b[k]) for k in a), seat
    # and the global generators a checkpoint keeps (bouts seed torch's) are where training left them
    rng = [torch.load(tmp_path / r / "checkpoints" / "latest.pt", weights_only=False)["rng"] for r in ("off", "on")]
    assert torch.equal(rng[0]["torch"], rng[1]["torch"]) and rng[0]["python"] == rng[1]["python"]
    assert torch.equal(rng[0]["numpy"]["key"], rng[1]["numpy"]["key"])
    for r_off, r_on in zip(off, on):
        assert r_off["red/reward_mean"] == r_on["red/reward_mean"] and r_off["blue/reward_mean"] == r_on["blue/reward_mean"]
    best = json.loads((tmp_path / "on" / "checkpoints" / "best" / "best.json").read_text())
    assert best["iteration"] == 2 and best["score"] == got["eval/score"]


def _evaluator(tmp_path, cfg: EvalConfig = EVAL, sport: str = "boxing", shared: bool = False):
    """A BoutEvaluator of two fresh players on a tiny decoder, without a training env."""
    from warpduel.config import SimConfig, dynamics_of, with_dynamics
    from warpduel.players import build_player_policy, read_decoder
    from warpduel.sports import get

    path, _ = _decoder(tmp_path, sport)
    dec = read_decoder(path)
    entry = get(sport)
    policies = [build_player_policy(sport, entry.obs_dim, dec["decoder"]["body_dim"], entry.action_dim, path, dec,
                                    "cpu") for _ in range(1 if shared else 2)]
    sim = with_dynamics(SimConfig(), dynamics_of(dec["meta"]))
    anchors = load_anchors(cfg, sport, path, sim.dynamics())
    names = ("shared",) if shared else ("red", "blue")
    return BoutEvaluator(cfg, sport, names, policies, anchors, sim=sim, device="cpu", obs_dim=entry.obs_dim,
                         checkpoints=tmp_path / "checkpoints"), policies


def test_best_players_are_replaced_only_by_a_better_score(tmp_path, monkeypatch):
    ev, policies = _evaluator(tmp_path, dataclasses.replace(EVAL, anchors=("imitation", "random")))
    first = ev.evaluate(1)
    again = ev.evaluate(1)  # the same players play the same bouts
    assert {k: v for k, v in first.items() if k != "eval/seconds"} == {k: v for k, v in again.items() if k != "eval/seconds"}
    assert {"eval/red_vs_imitation/decisive_share", "eval/imitation_vs_blue/decisive_share"} <= first.keys()

    best = tmp_path / "checkpoints" / "best"
    scores = iter([0.5, 0.25, 0.75])
    monkeypatch.setattr(bout_eval, "score", lambda sport, stats: next(scores))

    def kept():
        return (json.loads((best / "best.json").read_text()),
                torch.load(best / "player_red.pt", weights_only=True)["state_dict"])

    ev.best = None
    ev.evaluate(10)
    at_10 = {k: v.clone() for k, v in policies[0].state_dict().items()}
    for it in (20, 30):
        with torch.no_grad():
            next(policies[0].encoder.parameters()).add_(1.0)
        m = ev.evaluate(it)
        info, red = kept()
        if it == 20:  # 0.25 < 0.5: best/ still holds iteration 10's players
            assert (info["iteration"], info["score"], m["eval/best_score"]) == (10, 0.5, 0.5)
            assert all(torch.equal(red[k], at_10[k]) for k in red)
    assert (info["iteration"], info["score"], m["eval/best_score"]) == (30, 0.75, 0.75)
    assert all(torch.equal(red[k], v) for k, v in policies[0].state_dict().items())
    assert info["stats"]["eval/score"] == 0.75 and info["settings"]["bouts"] == 2
    assert sorted(p.name for p in best.iterdir()) == ["best.json", "player_blue.pt", "player_red.pt"]


def test_an_evaluation_plays_the_weights_a_shipped_file_would_hold(tmp_path, monkeypatch):
    """as_shipped (on): the bouts see the float16-rounded weights, the live ones come back exact."""
    from warpduel import bout as bout_module
    from warpduel.ship import compact_checkpoint

    ev, policies = _evaluator(tmp_path)
    with torch.no_grad():  # weights float16 cannot hold, so rounding shows
        for p in policies:
            for w in p.encoder.parameters():
                w.add_(torch.rand_like(w) * 1e-3)
    live = [{k: v.clone() for k, v in p.state_dict().items()} for p in policies]
    seen = []
    real = bout_module.run_bouts

    def spy(sport, players, *a, **kw):
        seen.append([{k: v.clone() for k, v in pl.policy.state_dict().items()} for pl in players[:2]])
        return real(sport, players, *a, **kw)
    monkeypatch.setattr(bout_module, "run_bouts", spy)
    ev.evaluate(1)
    ev.keep_best(1, 0.0, {})
    shipped = compact_checkpoint(tmp_path / "checkpoints" / "best" / "player_red.pt", tmp_path / "red16.pt")
    red16 = torch.load(shipped, weights_only=True)["state_dict"]
    assert all(torch.equal(seen[0][0][k], red16[k].to(torch.float32)) for k in red16)  # what ships, what played
    assert not all(torch.equal(seen[0][0][k], live[0][k]) for k in live[0])
    for p, state in zip(policies, live):
        assert all(torch.equal(p.state_dict()[k], v) for k, v in state.items())
    plain, _ = _evaluator(tmp_path / "plain", dataclasses.replace(EVAL, as_shipped=False))
    assert plain.score_settings()["as_shipped"] is False and ev.score_settings()["as_shipped"] is True
    assert ev.score_settings()["start_skill"] == "guard"  # a best taken from other starts is another number


def test_a_shared_fencer_is_scored_by_its_touches(tmp_path):
    """Fencing has no damage share and counts exits of the piste; a shared policy meets itself
    (a bout that says nothing of its Elo) and the anchor from the red seat."""
    ev, _ = _evaluator(tmp_path, sport="fencing", shared=True)
    assert [label for label, _, _ in ev.pairings] == ["shared_vs_shared", "shared_vs_random"]
    m = ev.evaluate(1)
    assert "eval/shared_vs_shared/damage_share" not in m and "eval/shared_vs_random/out_share" in m
    own = {k.split("/")[-1]: v for k, v in m.items() if k.startswith("eval/shared_vs_shared/")}
    assert m["eval/score"] == pytest.approx(own["decisive_share"] - own["fall_share"] - own["out_share"])
    assert m["eval/elo/random"] == pytest.approx(1500.0) and "eval/elo/shared" in m


def test_a_best_response_is_scored_by_its_own_wins(tmp_path):
    """With one seat frozen the learner's wins less its losses is the score (a fencer that is
    touched without a counter-touch makes the bout decided, and the pair's score would keep it),
    recorded as another score than the pair's."""
    stats = {"red_wins": 0.75, "blue_wins": 0.125, "decisive_share": 0.875, "fall_share": 0.0, "out_share": 0.0}
    assert bout_eval.net_wins(stats, "blue") == pytest.approx(-0.625)
    assert bout_eval.net_wins(stats, "red") == pytest.approx(0.625)
    assert bout_eval.score("fencing", stats) == pytest.approx(0.875)
    path, _ = _decoder(tmp_path, "boxing")
    cfg = _cfg(path, eval=EVAL, schedule=TransferSchedule(frozen_seat="red"))
    transfer(cfg, tmp_path / "br")
    row = _rows(tmp_path / "br")[0]
    assert row["eval/score"] == pytest.approx(row["eval/red_vs_blue/blue_wins"] - row["eval/red_vs_blue/red_wins"])
    best = json.loads((tmp_path / "br" / "checkpoints" / "best" / "best.json").read_text())
    assert best["settings"]["score"] == "blue net wins"
    assert "score" not in _evaluator(tmp_path / "pair")[0].score_settings()  # a pair's best stays comparable


def test_best_survives_resume_of_an_older_run_and_of_its_store(tmp_path, monkeypatch):
    """A run saved without [eval] (older config.toml) resumes and switches it on; a later resume
    keeps the best of the earlier one unless it beats it; a campaign store carries best/."""
    import tomllib

    import tomli_w

    from warpduel.campaign import pack

    path, _ = _decoder(tmp_path, "boxing")
    run = tmp_path / "run"
    transfer(_cfg(path), run)
    saved = tomllib.loads((run / "config.toml").read_text())
    del saved["eval"]
    (run / "config.toml").write_text(tomli_w.dumps(saved))
    on = {"eval": {"every": 1, "bouts": 2, "duration_s": 1.0, "anchors": ["random"]}}
    monkeypatch.setattr(bout_eval, "score", lambda sport, stats: 0.5)
    transfer(_cfg(path, iterations=2), run, resume=True, resume_changes=on)
    assert "every = 1" in (run / "config.toml").read_text()
    monkeypatch.setattr(bout_eval, "score", lambda sport, stats: 0.25)
    result = transfer(_cfg(path, iterations=3), run, resume=True)
    info = json.loads((run / "checkpoints" / "best" / "best.json").read_text())
    assert (info["iteration"], info["score"]) == (2, 0.5)
    assert result.last_metrics["eval/score"] == 0.25 and result.last_metrics["eval/best_score"] == 0.5
    assert [bool(_eval_keys(r)) for r in _rows(run)] == [False, True, True]

    from warpduel.player_specs import expand

    names = [n for _, n in expand([str(run / "checkpoints" / "best"), str(run / "checkpoints")])]
    assert names == ["blue@best", "red@best", "blue@latest", "red@latest"]  # `warpduel eval` best vs latest
    pack(run, tmp_path / "store")
    kept = tmp_path / "store" / "checkpoints" / "best"
    assert sorted(p.name for p in kept.iterdir()) == ["best.json", "player_blue.pt", "player_red.pt"]
    red = torch.load(kept / "player_red.pt", weights_only=True)["state_dict"]
    assert red["encoder.0.weight"].dtype == torch.float16  # as shipped players are: half the size
    result = transfer(_cfg(path, iterations=4), tmp_path / "store", resume=True)
    assert result.last_metrics["eval/best_score"] == 0.5


def test_bad_eval_settings_fail_before_any_world(tmp_path, cli):
    path, _ = _decoder(tmp_path, "boxing")
    for bad, match in ((dict(bouts=0), "eval.bouts"), (dict(every=-1), "eval.every"),
                       (dict(duration_s=-1.0), "eval.duration_s"), (dict(seed=-1), "eval.seed"),
                       (dict(anchors=("random", "random")), "twice"), (dict(anchors=("",)), "eval.anchors")):
        with pytest.raises(WarpduelError, match=match):
            transfer(_cfg(path, eval=dataclasses.replace(EVAL, **bad)), tmp_path / "run")
    with pytest.raises(WarpduelError, match="player checkpoint not found"):
        transfer(_cfg(path, eval=dataclasses.replace(EVAL, anchors=(str(tmp_path / "gone.pt"),))), tmp_path / "run")
    # an anchor that learnt under other physics than the run's decoder
    from warpduel.config import dynamics_of
    from warpduel.players import build_player_policy, read_decoder, save_player
    from warpduel.sports import get

    dec = read_decoder(path)
    other = {**dynamics_of(dec["meta"]), "physics_hz": 480}  # the tiny decoder's: 240 Hz
    entry = get("boxing")
    policy = build_player_policy("boxing", entry.obs_dim, dec["decoder"]["body_dim"], entry.action_dim, path, dec, "cpu")
    save_player(tmp_path / "other.pt", "boxing", entry.obs_dim, policy, sim=other)
    with pytest.raises(WarpduelError, match="other physics than this run"):
        transfer(_cfg(path, eval=dataclasses.replace(EVAL, anchors=("random", str(tmp_path / "other.pt")))),
                 tmp_path / "run")
    assert not (tmp_path / "run").exists()
    res = cli("transfer", "--from", str(path), "--set", "eval.every=-5", "--run-dir", str(tmp_path / "r"))
    assert res.returncode == 2 and "eval.every must be 0" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()
