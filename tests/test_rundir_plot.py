"""Run directories (config, metrics, TensorBoard) and the learning-curve plot."""

from __future__ import annotations

import json

import pytest

from warpduel.config import WorldConfig
from warpduel.errors import WarpduelError
from warpduel.learn.rundir import RunDir, read_metrics
from warpduel.plot import plot_run


def _fake_run(path, iterations=5):
    run = RunDir(path)
    run.write_config(WorldConfig())
    for i in range(iterations):
        run.log(i, {"samples": 1000 * (i + 1), "mean_reward": 0.1 * i, "episode_length": 10 + i,
                    "samples_per_s": 500.0, "policy_loss": 1.0 / (i + 1), "value_loss": 2.0, "kl": 0.01,
                    "lr": 2e-5, "expert_0": 0.5, "expert_1": 0.5})
    run.close()
    return run


def test_rundir_writes_config_metrics_and_events(tmp_path):
    run = _fake_run(tmp_path / "run")
    assert "physics_hz = 240" in (run.path / "config.toml").read_text()
    rows = read_metrics(run.path)
    assert [r["iteration"] for r in rows] == list(range(5))
    assert any(p.name.startswith("events.out.tfevents") for p in (run.path / "tb").iterdir())


def test_rundir_refuses_to_overwrite_and_resume_needs_a_run(tmp_path):
    _fake_run(tmp_path / "run")
    RunDir(tmp_path / "run", tensorboard=False).close()  # rows but no checkpoint: nothing to keep, reused
    _fake_run(tmp_path / "run")
    (tmp_path / "run" / "checkpoints" / "latest.pt").write_bytes(b"saved")
    with pytest.raises(WarpduelError, match="already holds a run"):
        RunDir(tmp_path / "run", tensorboard=False)
    with pytest.raises(WarpduelError, match="nothing to resume"):
        RunDir(tmp_path / "empty", resume=True, tensorboard=False)
    with open(tmp_path / "run" / "metrics.jsonl", "a") as f:
        f.write('{"iteration": 5, "samples')  # killed while appending a row
    run = RunDir(tmp_path / "run", resume=True, tensorboard=False)
    with pytest.warns(UserWarning, match="dropped 1 unreadable row"):
        run.truncate_metrics(2)
    assert [r["iteration"] for r in read_metrics(run.path)] == [0, 1, 2]


def test_a_fresh_run_keeps_a_users_own_files_in_its_folder(tmp_path):
    """A config.toml the user wrote into --run-dir is not an unstarted run to clear away."""
    mine = tmp_path / "myexp"
    mine.mkdir()
    (mine / "config.toml").write_text("# my experiment\n[ppo]\nlr = 1e-4\n")
    with pytest.raises(WarpduelError, match="holds files no run wrote"):
        RunDir(mine, tensorboard=False)
    assert (mine / "config.toml").read_text().startswith("# my experiment")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(WarpduelError, match="a file, not a run directory"):
        RunDir(tmp_path / "afile", tensorboard=False)
    started = RunDir(tmp_path / "started", tensorboard=False)  # killed before its first checkpoint
    started.write_config({"x": 1})
    started.close()
    RunDir(tmp_path / "started", tensorboard=False).close()  # a fresh start reuses it


def test_plot_writes_png(tmp_path):
    run = _fake_run(tmp_path / "run")
    out = plot_run(run.path, tmp_path / "curves.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_cli_and_errors(tmp_path, cli):
    run = _fake_run(tmp_path / "run")
    res = cli("plot", str(run.path), "-o", str(tmp_path / "c.png"))
    assert res.returncode == 0, res.stderr
    res = cli("plot", str(tmp_path / "nope"))
    assert res.returncode == 2 and "no metrics.jsonl" in res.stderr and "Traceback" not in res.stderr
    (run.path / "metrics.jsonl").write_text(json.dumps({"iteration": 0}) + "\nnot json\n")
    with pytest.raises(WarpduelError, match=":2: not a JSON line"):
        read_metrics(run.path)


def test_plot_reads_the_complete_rows_before_a_torn_last_one(tmp_path, cli):
    """A kill or a full disk while a row was appended: --resume drops it, plot refused the whole run."""
    run = _fake_run(tmp_path / "run")
    with open(run.path / "metrics.jsonl", "a") as f:
        f.write('{"iteration": 5, "samples')
    assert [r["iteration"] for r in read_metrics(run.path)] == list(range(5))
    res = cli("plot", str(run.path), "-o", str(tmp_path / "c.png"))
    assert res.returncode == 0 and (tmp_path / "c.png").is_file(), res.stderr


def test_learning_rate_gets_its_own_log_axis(tmp_path):
    """lr (~1e-5) next to KL (~0.1) on one linear axis would be a flat line at zero."""
    from warpduel.plot import build_figure

    rows = [{"iteration": i, "approx_kl": 0.1 + 0.01 * i, "lr": 1e-5 * (i + 1)} for i in range(4)]
    fig = build_figure(rows, str(tmp_path / "run"))
    panel = next(ax for ax in fig.axes if ax.get_title() == "KL and learning rate")
    twins = [ax for ax in fig.axes if ax is not panel and ax.bbox.bounds == panel.bbox.bounds]
    assert len(twins) == 1 and twins[0].get_yscale() == "log"
    assert [ln.get_label() for ln in panel.get_lines()] == ["approx_kl"]
    assert [ln.get_label() for ln in twins[0].get_lines()] == ["lr"]
    assert sorted(t.get_text() for t in panel.get_legend().get_texts()) == ["approx_kl", "lr"]


def test_a_second_process_cannot_open_a_run_in_use(tmp_path):
    import subprocess
    import sys

    from warpduel.errors import WarpduelError
    from warpduel.learn.rundir import RunDir

    run = RunDir(tmp_path / "run", tensorboard=False)
    code = ("import sys; from warpduel.learn.rundir import RunDir\n"
            "try:\n    RunDir(sys.argv[1], resume=True, tensorboard=False)\n"
            "except Exception as e:\n    print(e); sys.exit(3)\n")
    (tmp_path / "run" / "config.toml").write_text("")
    (tmp_path / "run" / "checkpoints" / "latest.pt").write_bytes(b"saved")
    other = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True)
    assert other.returncode == 3 and "in use by pid" in other.stdout, other.stdout + other.stderr
    run.close()
    again = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True)
    assert again.returncode == 0, again.stdout + again.stderr
    assert WarpduelError  # the message above is a WarpduelError's


def test_bouts_inside_training_get_their_panels_from_the_evaluated_rows_only(tmp_path):
    from warpduel.plot import build_figure

    rows = [{"iteration": i, "red/reward_mean": 0.1 * i} for i in range(1, 7)]
    for r in rows[1::2]:  # eval.every = 2
        r.update({"eval/score": 0.1 * r["iteration"], "eval/red_vs_blue/fall_share": 0.5, "eval/elo/red": 1510.0})
    fig = build_figure(rows, str(tmp_path / "run"))
    panel = next(ax for ax in fig.axes if ax.get_title() == "bouts inside training: red vs blue")
    score = next(ln for ln in panel.get_lines() if ln.get_label() == "eval/score")
    assert list(score.get_xdata()) == [2, 4, 6]
    assert any(ax.get_title().startswith("bouts inside training: Elo") for ax in fig.axes)


def _strict(line: str) -> dict:
    """json.loads as other languages' parsers read it: a bare NaN / Infinity is an error."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(line, parse_constant=refuse)


def test_metrics_rows_are_strict_json_and_readers_take_null_and_old_nan(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    run = RunDir(tmp_path / "run", tensorboard=False)
    run.write_config(WorldConfig())
    for i in range(1, 4):
        run.log(i, {"samples": 1000.0 * i, "mean_reward": float("nan") if i == 2 else 0.1 * i,
                    "kl": float("inf"), "episode_length": 10.0, "train_time_s": float(i)})
    run.close()
    lines = (run.path / "metrics.jsonl").read_text().splitlines()
    rows = [_strict(line) for line in lines]
    assert rows[1]["mean_reward"] is None and all(r["kl"] is None for r in rows)
    assert read_metrics(run.path)[1]["mean_reward"] is None
    plot_run(run.path, tmp_path / "null.png")
    # a log written before: bare NaN (Python's json reads it) still plots and summarises
    with open(run.path / "metrics.jsonl", "a") as f:
        f.write('{"iteration": 4, "samples": 4000.0, "mean_reward": NaN, "episode_length": 10.0, "train_time_s": NaN}\n')
    plot_run(run.path, tmp_path / "nan.png")
    repo = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(repo / "bench" / "run_summary.py"), str(run.path), "--every", "1"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    summary = [_strict(line) for line in out.stdout.splitlines()]
    assert summary[-1]["best_iteration"] == 3 and "mean_reward" not in summary[1]
