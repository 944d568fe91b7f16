"""Quick looks at a recorded bout without a USD viewer: a filmstrip PNG, a GIF, or an mp4.

Stick figures (link origins joined along the skeleton) seen from the side: the view axis is
horizontal and perpendicular to the line between the two players' roots at the first frame.
PNG and GIF use matplotlib (+ Pillow); mp4 needs imageio-ffmpeg, checked up front.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warpduel.atomic import atomic_output
from warpduel.errors import WarpduelError
from warpduel.export.usd_bout import check_writable_dir

SUFFIXES = (".png", ".gif", ".mp4")
COLOURS = ("#cc1f1a", "#1a40cc")
_EDGES = (("root", "lhip"), ("lhip", "lknee"), ("lknee", "lankle"), ("root", "rhip"), ("rhip", "rknee"),
          ("rknee", "rankle"), ("root", "lowerback"), ("lowerback", "upperback"), ("upperback", "chest"),
          ("chest", "lclavicle"), ("lclavicle", "lshoulder"), ("lshoulder", "lelbow"), ("lelbow", "lwrist"),
          ("chest", "rclavicle"), ("rclavicle", "rshoulder"), ("rshoulder", "relbow"), ("relbow", "rwrist"),
          ("chest", "lowerneck"), ("lowerneck", "upperneck"))


def _have_ffmpeg() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
        import imageio  # noqa: F401
    except ImportError:
        return False
    return True


def check_preview_path(path: Path) -> Path:
    """Fail before any simulation if the preview could not be written there."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise WarpduelError(f"{path}: unknown preview extension {path.suffix!r}", hint=f"use one of {', '.join(SUFFIXES)}")
    if suffix == ".mp4" and not _have_ffmpeg():
        raise WarpduelError(f"{path}: mp4 previews need imageio-ffmpeg", hint="pip install imageio-ffmpeg, or use .gif")
    return check_writable_dir(path)


def _project(body_q: np.ndarray) -> np.ndarray:
    """(frames, players, links, 7) → (frames, players, links, 2): side view (horizontal, up)."""
    pos = body_q[..., :3].astype(np.float64)
    d = pos[0, 1, 0, :2] - pos[0, 0, 0, :2] if pos.shape[1] > 1 else np.array([1.0, 0.0])
    n = np.linalg.norm(d)
    d = d / n if n > 1e-9 else np.array([1.0, 0.0])
    h = pos[..., 0] * d[0] + pos[..., 1] * d[1]
    return np.stack([h, pos[..., 2]], axis=-1)


def _draw(ax, xy: np.ndarray, edges, lims, title: str) -> None:
    for p in range(xy.shape[0]):
        for a, b in edges:
            ax.plot(xy[p, [a, b], 0], xy[p, [a, b], 1], color=COLOURS[p % 2], lw=1.5)
        ax.scatter(xy[p, :, 0], xy[p, :, 1], s=4, color=COLOURS[p % 2])
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def _save_atomic(path: Path, write) -> Path:
    with atomic_output(path, suffix=path.suffix) as tmp:  # the suffix tells writers the format
        write(tmp)
    return path


def key_frames(frames: int, events: list[dict], panels: int = 8) -> list[tuple[int, str]]:
    """The filmstrip's panels: the start, every touch (as many as fit, strongest first), the end,
    and evenly spaced frames of the approach and exchanges in between; in time order."""
    picks: dict[int, str] = {0: "start", frames - 1: "end"}
    touches = sorted((e for e in events if e.get("kind") == "touch"), key=lambda e: -float(e.get("force", 0)))
    for e in touches[:max(0, panels - 2)]:
        f = min(max(int(e["frame"]), 0), frames - 1)
        picks[f] = f"{e['player']} touch {float(e.get('force', 0)):.0f} N"
    for f in np.linspace(0, frames - 1, panels).round().astype(int):
        if len(picks) >= min(panels, frames):
            break
        picks.setdefault(int(f), "")
    return sorted(picks.items())


def write_preview(body_q: np.ndarray, link_names, path: Path, fps: float = 30.0, title: str = "",
                  panels: int = 8, events: list[dict] | None = None) -> Path:
    """A filmstrip (.png: ``panels`` key frames, see :func:`key_frames`) or an animation
    (.gif / .mp4, every frame)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = check_preview_path(Path(path))
    index = {n: i for i, n in enumerate(link_names)}
    edges = [(index[a], index[b]) for a, b in _EDGES if a in index and b in index]
    xy = _project(np.asarray(body_q))
    frames = xy.shape[0]
    lo, hi = xy.reshape(-1, 2).min(0), xy.reshape(-1, 2).max(0)
    pad = 0.2
    lims = ((lo[0] - pad, hi[0] + pad), (min(lo[1], 0.0) - pad, hi[1] + pad))
    if path.suffix.lower() == ".png":
        picks = key_frames(frames, events or [], panels)
        # panel height from the scene's aspect: a 12 m piste in a square panel leaves the fencers tiny
        aspect = (lims[1][1] - lims[1][0]) / (lims[0][1] - lims[0][0])
        width = 1.8 if aspect > 0.6 else 2.6
        fig, axes = plt.subplots(1, len(picks), figsize=(width * len(picks), width * min(aspect, 1.4) + 0.7),
                                 squeeze=False)
        for ax, (f, label) in zip(axes[0], picks):
            _draw(ax, xy[f], edges, lims, f"t = {f / fps:.2f} s" + (f"\n{label}" if label else ""))
        fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        _save_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100, bbox_inches="tight"))
        plt.close(fig)
        return path

    fig, ax = plt.subplots(figsize=(4, 3))

    def render(f):
        ax.clear()
        _draw(ax, xy[f], edges, lims, f"{title}  t = {f / fps:.2f} s")
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()

    images = [render(f) for f in range(frames)]
    plt.close(fig)
    if path.suffix.lower() == ".gif":
        from PIL import Image

        pil = [Image.fromarray(im) for im in images]
        _save_atomic(path, lambda tmp: pil[0].save(tmp, save_all=True, append_images=pil[1:],
                                                    duration=int(round(1000 / fps)), loop=0))
        return path
    import imageio

    _save_atomic(path, lambda tmp: imageio.mimwrite(tmp, images, fps=fps, format="FFMPEG"))
    return path
