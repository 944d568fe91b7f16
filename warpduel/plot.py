"""Learning curves of a run directory (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

from warpduel.atomic import atomic_output
from warpduel.errors import WarpduelError
from warpduel.learn.rundir import read_metrics

# Panels in reading order; a panel is drawn when any of its keys was logged.
PANELS = (
    ("reward", ("mean_reward", "red/reward_mean", "blue/reward_mean", "shared/reward_mean")),
    ("episode length (steps)", ("episode_length", "red/episode_length", "shared/episode_length")),
    ("samples / s", ("samples_per_s",)),
    ("reward terms", ("e_pose", "e_vel", "e_ee", "e_root", "e_com")),
    ("losses", ("policy_loss", "value_loss", "red/policy_loss", "blue/policy_loss", "red/value_loss",
                "blue/value_loss")),
    ("critic: explained variance of the returns", ("explained_variance", "red/explained_variance",
                                                   "blue/explained_variance", "shared/explained_variance")),
    ("KL and learning rate", ("approx_kl", "lr", "red/approx_kl", "blue/approx_kl", "red/lr", "blue/lr")),
    ("damage dealt per bout", ("damage_dealt_p0", "damage_dealt_p1")),
    ("touches per bout", ("touches_p0", "touches_p1")),
    ("bout outcomes", ("win_p0", "win_p1", "draw")),
    ("learner vs past opponents (pool)", ("red/vs_pool_win_rate", "blue/vs_pool_win_rate",
                                          "red/vs_pool_loss_rate", "blue/vs_pool_loss_rate")),
    ("falls / stuck / out of arena", ("falls", "stuck", "out_of_arena")),
    # transfer's eval.* (mean action, official distance): what the players do, not the training metrics
    ("bouts inside training: red vs blue", ("eval/score", "eval/red_vs_blue/decisive_share",
                                            "eval/red_vs_blue/damage_share", "eval/red_vs_blue/fall_share",
                                            "eval/red_vs_blue/met_share")),
    ("bouts inside training: Elo (anchors at 1500)", ("eval/elo/red", "eval/elo/blue", "eval/elo/shared")),
    ("decoder frozen (schedule)", ("red/decoder_frozen", "shared/decoder_frozen")),
)


def _on_log_axis(key: str) -> bool:
    """Learning rates (~1e-5) drawn against KL (~0.1) on one linear axis are a flat line at 0."""
    return key.split("/")[-1] == "lr"


def plot_run(run_dir: str | Path, out: str | Path) -> Path:
    out = Path(out)
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise WarpduelError(f"{out}: unknown plot extension {out.suffix!r}", hint="use .png, .pdf or .svg")
    if not out.parent.is_dir():
        raise WarpduelError(f"{out}: directory {out.parent} does not exist")
    return save_figure(build_figure(read_metrics(run_dir), str(run_dir)), out)


def save_figure(fig, out: Path) -> Path:
    """Write ``fig`` atomically (no half-written image on failure) and release it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_output(out, suffix=out.suffix) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return out


def build_figure(rows: list[dict], run_dir: str):
    """The learning-curve figure of a run's metric rows (one panel per logged quantity group)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_key = "samples" if all("samples" in r for r in rows) else "iteration"
    x = [r[x_key] for r in rows]
    present = {k for r in rows for k in r}
    panels = [(title, keys) for title, keys in PANELS if present & set(keys)]
    expert_keys = sorted(k for k in present if k.split("/")[-1].startswith("expert_"))
    if expert_keys:
        panels.append(("expert usage", tuple(expert_keys)))
    if not panels:
        raise WarpduelError(f"{run_dir}: metrics hold none of the plotted quantities")
    cols = 2 if len(panels) > 1 else 1
    nrows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(6 * cols, 3.2 * nrows), squeeze=False)
    for ax, (title, keys) in zip(axes.ravel(), panels):
        twin = None
        for i, key in enumerate(keys):
            pts = [(xi, r[key]) for xi, r in zip(x, rows) if key in r and r[key] is not None]
            if not pts:
                continue
            target = ax
            if _on_log_axis(key) and all(v > 0 for _, v in pts):
                twin = twin or ax.twinx()
                twin.set_yscale("log")
                twin.set_ylabel(key, fontsize=8)
                target = twin
            target.plot(*zip(*pts), label=key, lw=1.2, color=f"C{i}", ls="--" if target is twin else "-")
        ax.set_title(title)
        ax.set_xlabel(x_key)
        ax.grid(alpha=0.3)
        if len(keys) > 1:
            handles = ax.get_legend_handles_labels()
            more = twin.get_legend_handles_labels() if twin is not None else ([], [])
            ax.legend(handles[0] + more[0], handles[1] + more[1], fontsize=7)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    fig.suptitle(f"{Path(run_dir).name}: {len(rows)} iterations")
    fig.tight_layout()
    return fig
