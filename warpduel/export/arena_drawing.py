"""What the previews and the viser scene draw of an arena, read from the arena's own USD.

An arena file says how it looks: ``warpduel:size`` (its x, y extent), ``warpduel:floorColor``
(optional), its capsules (ropes, posts: drawn as lines along their axis, as thick as they are) and
its floor markings (flat meshes: drawn filled, or as one line where a marking is a thin strip),
each in its ``displayColor``. The exporters draw whatever an arena holds, so a new
sport's arena (docs/rules.md) needs no drawing code of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

DEFAULT_FLOOR = (0.867, 0.890, 0.918)  # a neutral grey-blue
DEFAULT_LINE = (0.55, 0.55, 0.55)
THIN_STRIP_M = 0.1  # a marking narrower than this is a painted line: drawn as its centre line


@dataclass(frozen=True)
class ArenaLine:
    points: np.ndarray  # (N, 3) world frame, metres
    colour: tuple[float, float, float]
    width: float  # line width in points (matplotlib); the viser scene scales it
    name: str = ""  # the USD prim's name (the viser scene's node)


@dataclass(frozen=True)
class ArenaArea:
    points: np.ndarray  # (N, 3) a flat convex polygon (a marking), world frame
    colour: tuple[float, float, float]
    name: str = ""


@dataclass(frozen=True)
class ArenaDrawing:
    size: tuple[float, float]  # x, y extent (metres), centred on the origin
    floor: tuple[float, float, float]
    lines: list[ArenaLine] = field(default_factory=list)
    areas: list[ArenaArea] = field(default_factory=list)  # drawn first, in file order


def _colour(prim, default):
    from pxr import UsdGeom

    attr = UsdGeom.Gprim(prim).GetDisplayColorAttr()
    value = attr.Get() if attr and attr.HasAuthoredValue() else None
    return tuple(float(c) for c in value[0]) if value else default


def _translation(prim) -> np.ndarray:
    from pxr import Usd, UsdGeom

    m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    t = m.ExtractTranslation()
    return np.array([t[0], t[1], t[2]], float)


def _capsule_line(prim) -> ArenaLine:
    from pxr import UsdGeom

    cap = UsdGeom.Capsule(prim)
    axis = np.eye(3)["XYZ".index(str(cap.GetAxisAttr().Get() or "Z"))]
    half, radius = 0.5 * float(cap.GetHeightAttr().Get()), float(cap.GetRadiusAttr().Get())
    centre = _translation(prim)
    return ArenaLine(np.stack([centre - half * axis, centre + half * axis]), _colour(prim, DEFAULT_LINE),
                     max(1.0, 50.0 * radius), prim.GetName())


def _marking(prim) -> ArenaLine | ArenaArea | None:
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(prim)
    pts = mesh.GetPointsAttr().Get()
    if not pts or len(pts) < 3:
        return None
    p = np.array([[q[0], q[1], q[2]] for q in pts], float) + _translation(prim)
    colour = _colour(prim, DEFAULT_LINE)
    lo, hi = p[:, :2].min(0), p[:, :2].max(0)
    extent = hi - lo
    if len(p) == 4 and extent.min() < THIN_STRIP_M:  # a painted line: its centre line
        mid = 0.5 * (lo + hi)
        ends = ([[lo[0], mid[1]], [hi[0], mid[1]]] if extent[0] >= extent[1] else [[mid[0], lo[1]], [mid[0], hi[1]]])
        z = float(p[:, 2].max())
        return ArenaLine(np.array([[x, y, z] for x, y in ends]), colour, 1.0, prim.GetName())
    return ArenaArea(p, colour, prim.GetName())


@lru_cache(maxsize=8)
def arena_drawing(arena_path: str) -> ArenaDrawing:
    """The :class:`ArenaDrawing` of an arena USD (cached: the previews draw it every frame)."""
    from pxr import Usd, UsdGeom

    from warpduel.envs.competition import arena_size

    stage = Usd.Stage.Open(arena_path)
    floor, lines, areas = DEFAULT_FLOOR, [], []
    for prim in stage.Traverse():
        attr = prim.GetAttribute("warpduel:floorColor")
        if attr and attr.HasAuthoredValue():
            floor = tuple(float(c) for c in attr.Get())
        if prim.IsA(UsdGeom.Capsule):
            lines.append(_capsule_line(prim))
        elif prim.IsA(UsdGeom.Mesh):
            mark = _marking(prim)
            if isinstance(mark, ArenaLine):
                lines.append(mark)
            elif mark is not None:
                areas.append(mark)
    sx, sy = arena_size(Path(arena_path))
    return ArenaDrawing((float(sx), float(sy)), floor, lines, areas)


def clip_polygon(points: np.ndarray, box) -> np.ndarray:
    """A convex polygon (N, 3) clipped to the view ``box`` ((x0, x1), (y0, y1)) (Sutherland–Hodgman:
    mplot3d does not clip); fewer than 3 points where nothing is left."""
    poly = [np.asarray(q, float) for q in points]
    for axis, bound, keep_below in ((0, box[0][0], False), (0, box[0][1], True), (1, box[1][0], False),
                                    (1, box[1][1], True)):
        def inside(q):
            return q[axis] <= bound if keep_below else q[axis] >= bound
        out = []
        for i, cur in enumerate(poly):
            prev = poly[i - 1]
            if inside(cur) != inside(prev):
                t = (bound - prev[axis]) / (cur[axis] - prev[axis])
                out.append(prev + t * (cur - prev))
            if inside(cur):
                out.append(cur)
        poly = out
        if not poly:
            break
    return np.array(poly, float).reshape(-1, 3)


def rgb255(rgb: tuple[float, float, float]) -> tuple[int, int, int]:
    return tuple(round(255 * min(max(c, 0.0), 1.0)) for c in rgb)


def hex_colour(rgb: tuple[float, float, float]) -> str:
    return "#" + "".join(f"{c:02x}" for c in rgb255(rgb))
