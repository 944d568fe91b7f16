"""A bout drawn in 3D with matplotlib's mplot3d (headless, already a dependency; why not a GPU
renderer: previews must run on a CPU machine without a display): each player's links as thick
team-coloured limbs, gloves as spheres or the blade as a steel line, the arena as its USD draws it
(warpduel/export/arena_drawing.py), and a camera that looks across the line between the players
and follows them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from warpduel.export.arena_drawing import ArenaDrawing, arena_drawing, clip_polygon, hex_colour

COLOURS = ("#cc1f1a", "#1a40cc")
LIMB_COLOURS = ("#e8736f", "#6f8ce8")
EDGES = (("root", "lhip"), ("lhip", "lknee"), ("lknee", "lankle"), ("root", "rhip"), ("rhip", "rknee"),
         ("rknee", "rankle"), ("root", "lowerback"), ("lowerback", "upperback"), ("upperback", "chest"),
         ("chest", "lclavicle"), ("lclavicle", "lshoulder"), ("lshoulder", "lelbow"), ("lelbow", "lwrist"),
         ("chest", "rclavicle"), ("rclavicle", "rshoulder"), ("rshoulder", "relbow"), ("relbow", "rwrist"),
         ("chest", "lowerneck"), ("lowerneck", "upperneck"))


@lru_cache(maxsize=8)
def hand_items(character_path: str) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Strikers to draw, in their link's frame: name -> (start, end, radius) (a sphere: start = end)."""
    from warpduel.skeleton import spec_for_character

    spec = spec_for_character(character_path)
    items = {}
    for link in spec.links:
        for shape in link.shapes:
            if shape.role != "striker":
                continue
            centre = np.asarray(shape.pos, float)
            if shape.kind == "sphere":
                items[link.name] = (centre, centre, float(shape.radius))
            else:
                half = 0.5 * (shape.height or 0.0) + shape.radius
                axis = {"X": 0, "Y": 1, "Z": 2}[shape.axis]
                a, b = centre.copy(), centre.copy()
                a[axis] -= half
                b[axis] += half
                items[link.name] = (a, b, float(shape.radius))
    return items


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    from warpduel.motion.quat import quat_rotate

    return quat_rotate(q, v)


def _line(ax, points, box, **style) -> None:
    """A polyline clipped to the view ``box`` ((x0, x1), (y0, y1)): mplot3d does not clip."""
    pts = np.asarray(points, float)
    dense = np.concatenate([np.linspace(a, b, 60) for a, b in zip(pts[:-1], pts[1:])])
    (x0, x1), (y0, y1) = box
    outside = (dense[:, 0] < x0) | (dense[:, 0] > x1) | (dense[:, 1] < y0) | (dense[:, 1] > y1)
    dense[outside] = np.nan
    ax.plot(dense[:, 0], dense[:, 1], dense[:, 2], **style)


def draw_arena(ax, arena: ArenaDrawing, box) -> None:
    """The arena's floor, its markings, its edge and every line its USD holds (ropes, posts,
    painted lines), clipped to the view ``box``."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    hx, hy = 0.5 * arena.size[0], 0.5 * arena.size[1]
    (x0, x1), (y0, y1) = box
    fx0, fx1, fy0, fy1 = max(x0, -hx), min(x1, hx), max(y0, -hy), min(y1, hy)
    if fx0 < fx1 and fy0 < fy1:  # the floor of the arena in view
        ax.add_collection3d(Poly3DCollection([[(fx0, fy0, 0), (fx1, fy0, 0), (fx1, fy1, 0), (fx0, fy1, 0)]],
                                             facecolor=hex_colour(arena.floor), edgecolor="none", zorder=0))
    for area in arena.areas:
        poly = clip_polygon(area.points, box)
        if len(poly) >= 3:
            ax.add_collection3d(Poly3DCollection([poly], facecolor=hex_colour(area.colour), edgecolor="none",
                                                 zorder=0))
    corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)]
    _line(ax, [(x, y, 0.0) for x, y in corners], box, color="0.55", lw=1.0)
    for line in arena.lines:
        _line(ax, line.points, box, color=hex_colour(line.colour), lw=line.width)


def draw_players(ax, body_q: np.ndarray, link_names, character_path: str) -> None:
    """``body_q`` (players, links, 7) of one frame."""
    index = {n: i for i, n in enumerate(link_names)}
    edges = [(index[a], index[b]) for a, b in EDGES if a in index and b in index]
    items = hand_items(str(character_path))
    for p in range(body_q.shape[0]):
        pos, rot = body_q[p, :, :3].astype(np.float64), body_q[p, :, 3:7].astype(np.float64)
        for a, b in edges:
            ax.plot(*pos[[a, b]].T, color=LIMB_COLOURS[p % 2], lw=5.0, solid_capstyle="round")
        ax.scatter(*pos.T, s=10, color=COLOURS[p % 2], depthshade=False)
        head = index.get("upperneck")
        if head is not None:
            ax.scatter(*pos[head], s=160, color=COLOURS[p % 2], depthshade=False)
        for link, (a, b, radius) in items.items():
            if link not in index:
                continue
            i = index[link]
            wa, wb = pos[i] + _rotate(rot[i], a), pos[i] + _rotate(rot[i], b)
            if np.allclose(a, b):  # a glove
                ax.scatter(*wa, s=2000.0 * radius, color=COLOURS[p % 2], edgecolor="k", depthshade=False)
            else:  # the blade
                ax.plot(*np.stack([wa, wb]).T, color="0.2", lw=1.6)


def view_box(body_q: np.ndarray, margin: float = 1.2):
    """((x0, x1), (y0, y1)) around both players, ``margin`` beyond them, at least 3.2 m wide."""
    roots = body_q[:, 0, :3].astype(np.float64)
    centre = roots.mean(0)
    d = roots[-1, :2] - roots[0, :2] if len(roots) > 1 else np.zeros(2)
    half = max(2.0, 0.5 * float(np.linalg.norm(d)) + margin)
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


WHOLE_ARENA_M = 8.0  # an arena at most this wide is framed whole (the ring, 7 m: its posts and ropes in view)


def arena_box(body_q: np.ndarray, sx: float, sy: float):
    """The view box: the whole arena with a little room where it is small (a boxing ring), else
    :func:`view_box` around the players (a 14 m piste would leave the fencers tiny)."""
    if max(sx, sy) <= WHOLE_ARENA_M:
        half = 0.5 * max(sx, sy) + 0.3
        return (-half, half), (-half, half)
    return view_box(body_q)


def frame_camera(ax, body_q: np.ndarray, box=None) -> None:
    """Look horizontally across the players' line from slightly above, framing ``box`` (default:
    :func:`view_box` around the players)."""
    roots = body_q[:, 0, :3].astype(np.float64)
    d = roots[-1, :2] - roots[0, :2] if len(roots) > 1 else np.array([1.0, 0.0])
    azim = np.degrees(np.arctan2(d[1], d[0])) - 90.0 if np.linalg.norm(d) > 1e-6 else -90.0
    (x0, x1), (y0, y1) = box if box is not None else view_box(body_q)
    half = 0.5 * (x1 - x0)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(0.0, 2.2)
    ax.set_box_aspect((2 * half, 2 * half, 2.2), zoom=1.5)
    ax.view_init(elev=12.0, azim=azim)
    ax.set_axis_off()


def draw_frame(ax, body_q: np.ndarray, link_names, character_path: str, arena_path: str, title: str = "") -> None:
    ax.clear()
    ax.computed_zorder = False  # draw in call order: floor, arena lines, then the players on top
    arena = arena_drawing(str(arena_path))
    box = arena_box(body_q, *arena.size)
    draw_arena(ax, arena, box)
    draw_players(ax, body_q, link_names, character_path)
    frame_camera(ax, body_q, box)
    ax.set_title(title, fontsize=8)
