"""Learning curves of a run directory (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

from warpduel.errors import WarpduelError
from warpduel.learn.rundir import read_metrics

# Panels in reading order; a panel is drawn when its first key was logged.
PANELS = (
    ("reward", ("mean_reward",)),
    ("episode length (steps)", ("episode_length",)),
    ("samples / s", ("samples_per_s",)),
    ("reward terms", ("e_pose", "e_vel", "e_ee", "e_root", "e_com")),
    ("losses", ("policy_loss", "value_loss")),
    ("KL and learning rate", ("kl", "lr")),
    ("damage per player", ("damage_dealt", "damage_received")),
    ("bout outcomes", ("wins", "losses", "draws")),
)


def plot_run(run_dir: str | Path, out: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise WarpduelError(f"{out}: unknown plot extension {out.suffix!r}", hint="use .png, .pdf or .svg")
    if not out.parent.is_dir():
        raise WarpduelError(f"{out}: directory {out.parent} does not exist")
    rows = read_metrics(run_dir)
    x_key = "samples" if all("samples" in r for r in rows) else "iteration"
    x = [r[x_key] for r in rows]
    panels = [(title, keys) for title, keys in PANELS if any(keys[0] in r for r in rows)]
    expert_keys = sorted({k for r in rows for k in r if k.startswith("expert_")})
    if expert_keys:
        panels.append(("expert usage", tuple(expert_keys)))
    if not panels:
        raise WarpduelError(f"{run_dir}: metrics hold none of the plotted quantities")
    cols = 2 if len(panels) > 1 else 1
    nrows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(6 * cols, 3.2 * nrows), squeeze=False)
    for ax, (title, keys) in zip(axes.ravel(), panels):
        for key in keys:
            pts = [(xi, r[key]) for xi, r in zip(x, rows) if key in r and r[key] is not None]
            if pts:
                ax.plot(*zip(*pts), label=key, lw=1.2)
        ax.set_title(title)
        ax.set_xlabel(x_key)
        ax.grid(alpha=0.3)
        if len(keys) > 1:
            ax.legend(fontsize=7)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    fig.suptitle(f"{Path(run_dir).name}: {len(rows)} iterations")
    fig.tight_layout()
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out)
    return out
