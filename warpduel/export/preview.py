"""Quick looks at a recorded bout without a USD viewer: a filmstrip PNG, a GIF, or an mp4.

Drawn in 3D by :mod:`warpduel.export.render3d` (team-coloured players, gloves or blade, the ring
or the piste, a camera that follows the pair). PNG and GIF use matplotlib (+ Pillow); mp4 needs
imageio-ffmpeg, checked up front.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warpduel.atomic import atomic_output
from warpduel.errors import WarpduelError
from warpduel.export.usd_bout import check_writable_dir

SUFFIXES = (".png", ".gif", ".mp4")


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


def running_titles(title: str, events: list[dict], frames: int, result: str = ""):
    """``f -> str``: an animation's title at frame ``f``: the touches so far (red : blue) and, on the
    last frame only, ``result`` — not the bout's outcome from its first frame on."""
    touch_frames = {side: sorted(int(e["frame"]) for e in events if e.get("kind") == "touch" and e.get("player") == side)
                    for side in ("red", "blue")}

    def at(f: int) -> str:
        red, blue = (int(np.searchsorted(touch_frames[s], f, side="right")) for s in ("red", "blue"))
        end = f" — {result}" if result and f >= frames - 1 else ""
        return f"{title}, touches {red} : {blue}{end}"
    return at


def write_preview(body_q: np.ndarray, link_names, path: Path, fps: float = 30.0, title: str = "",
                  panels: int = 8, events: list[dict] | None = None, character: str | Path | None = None,
                  arena: str | Path | None = None, result: str = "") -> Path:
    """A filmstrip (.png: ``panels`` key frames in two rows, see :func:`key_frames`, titled with the
    ``result``) or an animation (.gif / .mp4, every frame, its title the running score, see
    :func:`running_titles`), drawn in 3D (:mod:`warpduel.export.render3d`): ``character`` and
    ``arena`` are the USD files of the bout (default: the boxer in the ring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warpduel.config import asset_path
    from warpduel.export.render3d import draw_frame

    path = check_preview_path(Path(path))
    character = str(character or asset_path("boxer.usda"))
    arena = str(arena or asset_path("ring.usda"))
    body_q = np.asarray(body_q)
    frames = body_q.shape[0]
    if path.suffix.lower() == ".png":
        picks = key_frames(frames, events or [], panels)
        cols = min(4, len(picks))
        rows = -(-len(picks) // cols)
        fig = plt.figure(figsize=(3.2 * cols, 3.0 * rows + 0.5))
        for k, (f, label) in enumerate(picks):
            ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
            draw_frame(ax, body_q[f], link_names, character, arena,
                       f"t = {f / fps:.2f} s" + (f" — {label}" if label else ""))
        fig.suptitle(f"{title} — {result}" if result else title, fontsize=9)
        fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.92, wspace=0.0, hspace=0.08)
        _save_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100))
        plt.close(fig)
        return path

    fig = plt.figure(figsize=(4.8, 3.6))
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.93)

    title_at = running_titles(title, events or [], frames, result)

    def render(f):
        draw_frame(ax, body_q[f], link_names, character, arena, f"{title_at(f)}  t = {f / fps:.2f} s")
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
