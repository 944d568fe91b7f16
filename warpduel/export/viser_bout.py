"""A bout as a viser recording (``bout.viser``) plus a self-contained page (``bout.html``) that
plays it in a browser from disk: no Python, no server.

Why viser's scene serializer and not Newton's ``ViewerViser(record_to_viser=...)`` (which uses the
same serializer underneath): that viewer draws a ``newton.Model`` from its ``State``s, while a
finished bout is per-link poses and events with no Model at hand; the serializer records exactly
the scene messages we send (shapes once, then a pose per link per frame, ``insert_sleep`` between
frames as the timeline) and runs on a CPU machine without a display. A local ``ViserServer`` is
started only because the serializer hangs off it; nothing connects to it.

Scene (Z up, metres): ``/arena`` (the floor and the arena's lines, as render3d draws
them), ``/red`` and ``/blue`` with one frame per link holding that link's capsules and spheres in
team colours, ``/scoreboard`` (a label whose text changes at every touch and at the end) and a
short ``/event`` label over the player who landed a touch.
"""

from __future__ import annotations

import base64
import contextlib
import io
from pathlib import Path

import numpy as np

from warpduel import sports
from warpduel.atomic import atomic_output
from warpduel.errors import WarpduelError
from warpduel.export.arena_drawing import arena_drawing, rgb255
from warpduel.export.render3d import COLOURS
from warpduel.skeleton import spec_for_character

SIDES = ("red", "blue")
BLADE_COLOUR = (190, 190, 205)
EVENT_SHOW_S = 1.0  # how long a touch's label stays up


def require_viser():
    try:
        import viser
    except ImportError as exc:  # an optional extra: the rest of warpduel runs without it
        raise WarpduelError("--export FILE.viser needs the viser package",
                            hint="pip install 'warpduel[viewer]'") from exc
    return viser


def _rgb(colour: str, scale: float = 1.0) -> tuple[int, int, int]:
    return tuple(int(min(255, round(int(colour[i:i + 2], 16) * scale))) for i in (1, 3, 5))


def html_path(path: str | Path) -> Path:
    """``bout.viser`` -> ``bout.html`` (the page that plays it)."""
    return Path(path).with_suffix(".html")


def _add_player(scene, side: int, spec, link_names) -> dict:
    """One frame per link with its collision shapes as meshes; returns link name -> frame handle."""
    import trimesh

    colour, glove = _rgb(COLOURS[side]), _rgb(COLOURS[side], 0.6)
    shapes = {link.name: link.shapes for link in spec.links}
    frames = {}
    for name in link_names:
        frame = scene.add_frame(f"/{SIDES[side]}/{name}", show_axes=False)
        for k, s in enumerate(shapes.get(name, ())):
            if s.kind == "capsule":
                mesh = trimesh.creation.capsule(height=s.height, radius=s.radius, count=[12, 12])
                # trimesh's capsule lies along Z; turn it onto the shape's axis
                turn = {"X": trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]),
                        "Y": trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])}.get(s.axis)
                if turn is not None:
                    mesh.apply_transform(turn)
            elif s.kind == "sphere":
                mesh = trimesh.creation.icosphere(subdivisions=2, radius=s.radius)
            else:
                mesh = trimesh.creation.box(extents=s.size)
            mesh.apply_translation(s.pos)
            c = (BLADE_COLOUR if s.name == "blade" else glove) if s.role == "striker" else colour
            scene.add_mesh_simple(f"/{SIDES[side]}/{name}/{s.name}_{k}", mesh.vertices.astype(np.float32),
                                  mesh.faces.astype(np.uint32), color=c)
        frames[name] = frame
    return frames


def _add_arena(scene, arena: Path) -> None:
    """The floor, the markings, its edge and every line the arena's USD holds
    (warpduel/export/arena_drawing.py)."""
    drawing = arena_drawing(str(arena))
    hx, hy = 0.5 * drawing.size[0], 0.5 * drawing.size[1]
    scene.add_box("/arena/floor", color=rgb255(drawing.floor), dimensions=(*drawing.size, 0.02),
                  position=(0.0, 0.0, -0.011))
    for k, area in enumerate(drawing.areas):  # a convex polygon: a fan of triangles
        n = len(area.points)
        faces = np.array([[0, i, i + 1] for i in range(1, n - 1)], np.uint32)
        lifted = (area.points + np.array([0.0, 0.0, 0.001 * (k + 1)])).astype(np.float32)
        scene.add_mesh_simple(f"/arena/{area.name or k}", lifted, faces, color=rgb255(area.colour),
                              side="double")
    corners = np.array([(-hx, -hy, 0.002), (hx, -hy, 0.002), (hx, hy, 0.002), (-hx, hy, 0.002)])
    scene.add_line_segments("/arena/edge", np.stack([corners, np.roll(corners, -1, axis=0)], axis=1),
                            _rgb("#8c8c8c"), thickness=0.02)
    for k, line in enumerate(drawing.lines):
        pts = line.points + np.array([0.0, 0.0, 0.002 + 0.001 * len(drawing.areas)])  # above the floor and areas
        scene.add_line_segments(f"/arena/{line.name or k}", np.stack([pts[:-1], pts[1:]], axis=1),
                                rgb255(line.colour), thickness=0.025 * line.width)


def _score_text(rec, upto: float, final: bool) -> str:
    hits = [sum(1 for e in rec.events if e.get("kind") == "touch" and e.get("player") == s
                and float(e["time"]) <= upto) for s in SIDES]
    r = rec.result
    names = f"{r.get('red', 'red')} (red) vs {r.get('blue', 'blue')} (blue)"
    line = f"{rec.sport}: {names}\ntouches {hits[0]} : {hits[1]}"
    if final:
        if sports.get(rec.sport).scored_by == "damage" and "damage_red" in r:
            line += f", damage {r['damage_red']:.0f} : {r['damage_blue']:.0f}"
        why = f" ({r['reason']})" if r.get("reason") else ""
        line += f"\nresult: {r.get('winner', '?')}{why} at {float(r.get('end_s', upto)):.1f} s"
    return line


def bout_scene_bytes(rec) -> bytes:
    """The ``.viser`` bytes of a :class:`~warpduel.export.usd_bout.BoutRecording`."""
    viser = require_viser()
    links = rec.body_q.shape[2]
    if links != len(rec.link_names):
        raise ValueError(f"{links} links recorded but {len(rec.link_names)} link names")
    # viser prints its URL banner (and "Server stopped" from its thread) whatever ``verbose`` says;
    # it would break ``fight --json`` and name a server nobody should open: keep it off stdout
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)  # port 0: any free one
        try:
            return _record(server, rec)
        finally:
            server.stop()


def _record(server, rec) -> bytes:
    frames, players, links, _ = rec.body_q.shape
    scene = server.scene
    scene.set_up_direction("+z")
    scene.world_axes.visible = False
    serializer = server.get_scene_serializer()
    roots = rec.body_q[0, :, 0, :3].astype(np.float64)
    centre = roots.mean(0)
    across = np.cross(np.append((roots[-1] - roots[0])[:2], 0.0), (0.0, 0.0, 1.0))
    across = across / (np.linalg.norm(across) or 1.0)
    # look across the line between the players from slightly above, as the previews do
    server.initial_camera.position = tuple(centre + 6.0 * across + (0.0, 0.0, 1.6))
    server.initial_camera.look_at = (float(centre[0]), float(centre[1]), 0.9)
    server.initial_camera.fov = np.radians(45.0)
    _add_arena(scene, rec.arena)
    spec = spec_for_character(rec.character)
    handles = [_add_player(scene, p, spec, rec.link_names) for p in range(players)]
    board = scene.add_label("/scoreboard", _score_text(rec, 0.0, False), position=(0.0, 0.0, 2.4),
                            anchor="bottom-center", font_screen_scale=1.2)
    head = rec.link_names.index("upperneck") if "upperneck" in rec.link_names else 0
    touches = sorted((e for e in rec.events if e.get("kind") == "touch"), key=lambda e: float(e["time"]))
    label, label_until, next_touch = None, -1.0, 0
    end_frame = min(frames - 1, int(round(float(rec.result.get("end_s", frames / rec.fps)) * rec.fps)))
    pose = rec.body_q.astype(np.float64)
    for f in range(frames):
        t = f / rec.fps
        for p in range(players):
            for l, name in enumerate(rec.link_names):
                h = handles[p][name]
                h.position = pose[f, p, l, :3]
                h.wxyz = pose[f, p, l, [6, 3, 4, 5]]  # (x, y, z, w) -> viser's (w, x, y, z)
        changed = False
        while next_touch < len(touches) and float(touches[next_touch]["time"]) <= t + 0.5 / rec.fps:
            e = touches[next_touch]
            p = SIDES.index(e["player"]) if e.get("player") in SIDES else 0
            text = f"{e['player']} touch {float(e.get('force', 0.0)):.0f} N"
            label = scene.add_label("/event", text, position=pose[f, p, head, :3] + (0.0, 0.0, 0.35),
                                    anchor="bottom-center")  # same name: replaces the last one
            label_until, next_touch, changed = t + EVENT_SHOW_S, next_touch + 1, True
        if label is not None and t > label_until:
            label.visible, label = False, None
        if changed or f == end_frame:
            board.text = _score_text(rec, t, f >= end_frame)
        serializer.insert_sleep(1.0 / rec.fps)
    return serializer.serialize()


def viewer_html(data: bytes) -> str:
    """viser's static client (shipped in its wheel) with the recording embedded, as
    ``StateSerializer.as_html`` builds it; done here because ``serialize()`` may run only once and
    we want both the ``.viser`` file and the page from one recording."""
    import viser

    client = (Path(viser.__file__).parent / "client" / "build" / "index.html").read_text()
    inject = (f'<script>window.__VISER_EMBED_DATA__="{base64.b64encode(data).decode("ascii")}";'
              "window.__VISER_EMBED_CONFIG__={darkMode:false};</script>")
    end = client.index("</head>")
    return client[:end] + inject + client[end:]


def write_bout_viser(rec, path: str | Path) -> tuple[Path, Path]:
    """Write ``path`` (.viser) and the page beside it (.html); returns both."""
    path = Path(path)
    data = bout_scene_bytes(rec)
    with atomic_output(path) as tmp:
        Path(tmp).write_bytes(data)
    page = html_path(path)
    with atomic_output(page) as tmp:
        Path(tmp).write_text(viewer_html(data))
    return path, page


def read_viser(path: str | Path) -> dict:
    """Decode a ``.viser`` file (viser's layout: uint64 size, then zstd of [uint64 msgpack length,
    msgpack {durationSeconds, messages: [(time, message)], ...}, binary buffers]). For tests and
    for anyone checking what a recording holds."""
    import msgspec
    import zstandard

    raw = Path(path).read_bytes()
    size = int.from_bytes(raw[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + n])
