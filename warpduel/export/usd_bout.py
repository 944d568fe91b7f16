"""Write a recorded bout as a USD animation (pxr only; no hand-written USD text).

Layout of the written stage (Z up, metres, 24 time codes per second, the bout's 30 frames a second at
their times: frame k at time code 0.8 k):

    /World                      Xform; layer customLayerData["warpduel"] holds sport, result and
                                events (a dictionary keyed "00000", "00001", … in time order)
      /Arena                    the arena's geometry (ropes, posts, piste markings), static
      /Red, /Blue               Scope per player
        /<link>                 Xform per link, time-sampled translate + orient at every frame
          /<shape>              the link's collision geometry as Gprims with display colours
      custom float warpduel:strikeForce on each player scope, time-sampled (N)

With ``skeleton=True`` each player is a UsdSkel SkelRoot instead (see usd_skel.py).

Why 24 time codes a second: Blender's USD importer maps time code k to its frame k and leaves the
scene at its own 24 fps (it reads no rate from the stage), so a stage at 30 time codes a second
played 1.25x slow there; at 24 (also USD's default) Blender, usdview and every client that honours
``timeCodesPerSecond`` play the bout in real time, sampling between the 30 Hz frames.

The file is written to a temporary sibling and renamed, so a crash never leaves half a file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics

from warpduel.atomic import atomic_output, disk_full_error
from warpduel.errors import WarpduelError

PLAYER_SCOPES = ("Red", "Blue")
BODY_COLOURS = ((0.80, 0.12, 0.10), (0.10, 0.25, 0.80))
STRIKER_COLOURS = ((0.98, 0.85, 0.20), (0.95, 0.95, 0.95))  # red gloves gold, blue gloves white
BLADE_COLOUR = (0.75, 0.75, 0.80)
TIME_CODES_PER_SECOND = 24.0  # see the module docstring


def frame_time(frame: int, fps: float) -> Usd.TimeCode:
    """The time code of recorded frame ``frame`` of a bout recorded at ``fps`` frames a second."""
    return Usd.TimeCode(frame * TIME_CODES_PER_SECOND / fps)


_GPRIMS = ("Sphere", "Capsule", "Cube", "Cylinder", "Mesh")
_GEOM_ATTRS = ("radius", "height", "axis", "size", "points", "faceVertexCounts", "faceVertexIndices",
               "displayColor")


@dataclass
class BoutRecording:
    """What the exporter needs: per-frame link poses of every player and the bout's story."""

    sport: str
    character: Path  # character USD the link geometry is taken from
    arena: Path
    link_names: tuple[str, ...]
    body_q: np.ndarray  # (frames, players, links, 7): position + quaternion (x, y, z, w), world frame
    strike_force: np.ndarray | None = None  # (frames, players)
    fps: float = 30.0
    result: dict = field(default_factory=dict)
    events: list[dict] = field(default_factory=list)


def check_export_path(path: Path, suffixes=(".usd", ".usda", ".usdc")) -> Path:
    """Fail before any simulation if the bout could not be written there."""
    from warpduel.atomic import check_output_path

    return check_output_path(path, suffixes)


def check_writable_dir(path: Path) -> Path:
    """``path`` can be created: its directory exists and is writable (checked before simulating)."""
    from warpduel.atomic import check_output_path

    return check_output_path(path)


def _copy_geometry(src: Usd.Prim, stage: Usd.Stage, dst_path: Sdf.Path, colour) -> None:
    """Recreate a Gprim (type, shape attributes, local xform ops) without its physics schemas."""
    dst = stage.DefinePrim(dst_path, src.GetTypeName())
    for name in _GEOM_ATTRS:
        attr = src.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            dst.CreateAttribute(name, attr.GetTypeName(), variability=attr.GetVariability()).Set(attr.Get())
    src_xf, dst_xf = UsdGeom.Xformable(src), UsdGeom.Xformable(dst)
    for op in src_xf.GetOrderedXformOps():
        dst_xf.AddXformOp(op.GetOpType(), op.GetPrecision(), op.GetOpName().split(":", 2)[-1]
                          if op.GetOpName().count(":") > 1 else "").Set(op.Get())
    if colour is not None:
        UsdGeom.Gprim(dst).CreateDisplayColorAttr([Gf.Vec3f(*colour)])


def _link_shapes(character: Usd.Stage) -> dict[str, list[Usd.Prim]]:
    out: dict[str, list[Usd.Prim]] = {}
    for prim in character.Traverse():
        if prim.HasAPI(UsdPhysics.RigidBodyAPI):
            out[prim.GetName()] = [c for c in prim.GetChildren() if c.GetTypeName() in _GPRIMS]
    return out


def _shape_colour(shape: Usd.Prim, player: int):
    role = shape.GetAttribute("warpduel:role")
    if role and role.Get() == "striker":
        return BLADE_COLOUR if shape.GetTypeName() == "Capsule" else STRIKER_COLOURS[player]
    return BODY_COLOURS[player]


def _build_stage(rec: BoutRecording, skeleton: bool = False) -> Usd.Stage:
    frames, players, links, _ = rec.body_q.shape
    if links != len(rec.link_names):
        raise ValueError(f"{links} links recorded but {len(rec.link_names)} link names")
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(TIME_CODES_PER_SECOND)
    stage.SetFramesPerSecond(TIME_CODES_PER_SECOND)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(frame_time(max(frames - 1, 0), rec.fps).GetValue())
    world = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    stage.SetDefaultPrim(world)
    stage.GetRootLayer().customLayerData = {"warpduel": {
        "sport": rec.sport, "frames": frames, "fps": float(rec.fps),
        "result": _usd_dict(rec.result),
        # USD dictionaries hold no lists of dictionaries: key events by their zero-padded index
        "events": {f"{i:05d}": _usd_dict(e) for i, e in enumerate(rec.events)},
    }}

    arena = Usd.Stage.Open(str(rec.arena))
    arena_root = arena.GetDefaultPrim()
    UsdGeom.Xform.Define(stage, "/World/Arena")
    for prim in Usd.PrimRange(arena_root):
        if prim.GetTypeName() in _GPRIMS:
            rel = prim.GetPath().MakeRelativePath(arena_root.GetPath())
            colour = None if prim.GetAttribute("primvars:displayColor").HasAuthoredValue() else (0.3, 0.3, 0.3)
            _copy_geometry(prim, stage, Sdf.Path("/World/Arena").AppendPath(rel), colour)
            src_colour = prim.GetAttribute("primvars:displayColor")
            if src_colour and src_colour.HasAuthoredValue():
                UsdGeom.Gprim(stage.GetPrimAtPath(Sdf.Path("/World/Arena").AppendPath(rel))) \
                    .CreateDisplayColorAttr(src_colour.Get())

    character = Usd.Stage.Open(str(rec.character))
    shapes = _link_shapes(character)
    times = [frame_time(f, rec.fps) for f in range(frames)]
    parents = _link_parents(rec) if skeleton else None
    for p in range(players):
        scope_path = Sdf.Path(f"/World/{PLAYER_SCOPES[p]}")
        if skeleton:
            from warpduel.export.usd_skel import define_skel_player

            scope = define_skel_player(stage, scope_path, rec.link_names, parents, rec.body_q[:, p], shapes,
                                       lambda shape, p=p: _shape_colour(shape, p), times)
        else:
            scope = UsdGeom.Scope.Define(stage, scope_path).GetPrim()
        for l, name in enumerate(rec.link_names if not skeleton else ()):
            xf = UsdGeom.Xform.Define(stage, scope_path.AppendChild(name))
            t_op = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)
            o_op = xf.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
            pose = rec.body_q[:, p, l].astype(np.float32)
            for f, tc in enumerate(times):
                t_op.Set(Gf.Vec3f(*pose[f, :3].tolist()), tc)
                x, y, z, w = pose[f, 3:7].tolist()
                o_op.Set(Gf.Quatf(w, x, y, z), tc)
            for shape in shapes.get(name, []):
                _copy_geometry(shape, stage, xf.GetPath().AppendChild(shape.GetName()), _shape_colour(shape, p))
        if rec.strike_force is not None:
            attr = scope.CreateAttribute("warpduel:strikeForce", Sdf.ValueTypeNames.Float, custom=True)
            for f, tc in enumerate(times):
                attr.Set(float(rec.strike_force[f, p]), tc)
    return stage


def _link_parents(rec: BoutRecording) -> list[int]:
    from warpduel.motion.rig import load_rig

    rig = load_rig(rec.character)
    if tuple(rig.link_names) != tuple(rec.link_names):
        raise ValueError("the recording's links are not the character's")
    return [int(x) for x in rig.parents]


def _usd_dict(d: dict) -> dict:
    """customLayerData holds only USD value types: turn numpy scalars and None into plain values."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out[k] = _usd_dict(v)
        elif isinstance(v, (np.floating, float)):
            out[k] = float(v)
        elif isinstance(v, (np.integer, int)) and not isinstance(v, bool):
            out[k] = int(v)
        elif v is None:
            out[k] = ""
        else:
            out[k] = v
    return out


def write_bout_usd(rec: BoutRecording, path: str | Path, skeleton: bool = False) -> Path:
    """Export ``rec`` to ``path`` (.usda text or .usd/.usdc binary) atomically; ``skeleton``:
    players as UsdSkel characters (see :mod:`warpduel.export.usd_skel`) instead of link Xforms."""
    path = check_export_path(Path(path))
    stage = _build_stage(rec, skeleton)
    with atomic_output(path, suffix=path.suffix) as tmp:  # the suffix picks USD's text or binary format
        export_layer(stage.GetRootLayer(), tmp, path)
    return path


def export_layer(layer, tmp: str, path: Path) -> None:
    """``layer.Export(tmp)`` with USD's own error reports kept, not printed: on a full disk USD
    reports every failed buffer flush (tens of thousands of lines for a bout); one line says why."""
    from pxr import Tf

    mark = Tf.Error.Mark()
    errors: list[str] = []
    try:
        ok = layer.Export(tmp)
    except Tf.ErrorException as e:  # the errors USD posted, as one exception
        ok, errors = False, [str(e)]
    errors += [e.commentary for e in mark.GetErrors()] if not mark.IsClean() else []
    mark.Clear()
    if ok and not errors:
        return
    if any(m in text for text in errors for m in _FULL) or _disk_full(tmp):
        raise disk_full_error(path)
    first = errors[0].strip().splitlines()[0] if errors else ""
    raise WarpduelError(f"{path}: USD export failed" + (f" ({first})" if first else ""))


# how USD's writers report a full disk (the OS's words, then its own when the buffer flush fails)
_FULL = ("No space left", "File too large", "Disk quota", "Failed to write bytes")


def _disk_full(tmp: str) -> bool:
    st = os.statvfs(os.path.dirname(os.path.abspath(tmp)))
    return st.f_bavail == 0
