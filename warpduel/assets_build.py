"""Author the shipped character and arena USD files from :mod:`warpduel.skeleton`.

Run ``python -m warpduel.assets_build [OUT_DIR]`` to regenerate ``assets/usd``; a test checks that
the committed files match this generator, so the skeleton table stays the one source of numbers.

Conventions the runtime relies on (see :mod:`warpduel.character`):
- one ``UsdPhysics.ArticulationRootAPI`` prim per character file, rigid-body links below it;
- 3-DoF joints are generic ``UsdPhysics.Joint`` prims (D6): translations locked, ``LimitAPI`` on
  rotX/rotY/rotZ (degrees), ``DriveAPI`` on rotX/rotY/rotZ with stiffness/damping per degree
  (Newton multiplies by 180/π) and ``maxForce`` = torque limit;
- collision prims may carry ``custom token warpduel:role`` = ``target`` | ``striker`` | ``foot``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

from warpduel.skeleton import ARMATURE, CHARACTERS, DEG, CharacterSpec, Shape

ROLE_ATTR = "warpduel:role"
PER_DEG = math.pi / 180.0
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "assets" / "usd"


def _new_stage(path: Path, root_name: str) -> tuple[Usd.Stage, Usd.Prim]:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, f"/{root_name}").GetPrim()
    stage.SetDefaultPrim(root)
    return stage, root


def _save(stage: Usd.Stage, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = stage.GetRootLayer().ExportToString()
    path.write_text(text)


def _set_role(prim: Usd.Prim, role: str | None) -> None:
    if role:
        prim.CreateAttribute(ROLE_ATTR, Sdf.ValueTypeNames.Token, custom=True).Set(role)


def _add_shape(stage: Usd.Stage, parent: Sdf.Path, shape: Shape, material: UsdShade.Material) -> None:
    path = parent.AppendChild(shape.name)
    if shape.kind == "sphere":
        geom = UsdGeom.Sphere.Define(stage, path)
        geom.CreateRadiusAttr(shape.radius)
    elif shape.kind == "capsule":
        geom = UsdGeom.Capsule.Define(stage, path)
        geom.CreateRadiusAttr(shape.radius)
        geom.CreateHeightAttr(shape.height)
        geom.CreateAxisAttr(shape.axis)
    elif shape.kind == "box":
        geom = UsdGeom.Cube.Define(stage, path)
        geom.CreateSizeAttr(1.0)
    else:
        raise ValueError(f"unknown shape kind {shape.kind}")
    xf = UsdGeom.Xformable(geom)
    xf.ClearXformOpOrder()
    xf.AddTranslateOp().Set(Gf.Vec3d(*(round(v, 6) for v in shape.pos)))
    if shape.kind == "box":
        xf.AddScaleOp().Set(Gf.Vec3f(*shape.size))
    prim = geom.GetPrim()
    UsdPhysics.CollisionAPI.Apply(prim)
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(
        material, UsdShade.Tokens.weakerThanDescendants, "physics"
    )
    _set_role(prim, shape.role)


def build_character(spec: CharacterSpec, path: Path) -> None:
    root_name = spec.name.capitalize()
    stage, root = _new_stage(path, root_name)
    root.CreateAttribute("warpduel:character", Sdf.ValueTypeNames.String, custom=True).Set(spec.name)
    UsdPhysics.ArticulationRootAPI.Apply(root)

    mat = UsdShade.Material.Define(stage, f"/{root_name}/PhysicsMaterial")
    mat_api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
    mat_api.CreateStaticFrictionAttr(spec.shape_friction)
    mat_api.CreateDynamicFrictionAttr(spec.shape_friction)
    mat_api.CreateRestitutionAttr(0.0)

    by_name = {link.name: link for link in spec.links}
    for link in spec.links:
        body_path = Sdf.Path(f"/{root_name}/{link.name}")
        body = UsdGeom.Xform.Define(stage, body_path)
        body.AddTranslateOp().Set(Gf.Vec3d(*(round(v, 6) for v in link.joint_pos)))
        UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
        UsdPhysics.MassAPI.Apply(body.GetPrim()).CreateMassAttr(link.mass)
        for shape in link.shapes:
            _add_shape(stage, body_path, shape, mat)

    for link in spec.links:
        if link.parent is None:
            continue
        parent = by_name[link.parent]
        jpath = f"/{root_name}/joints/{link.name}"
        if link.limits is None:
            joint = UsdPhysics.FixedJoint.Define(stage, jpath)
        else:
            joint = UsdPhysics.Joint.Define(stage, jpath)
        joint.CreateBody0Rel().SetTargets([f"/{root_name}/{parent.name}"])
        joint.CreateBody1Rel().SetTargets([f"/{root_name}/{link.name}"])
        offset = Gf.Vec3f(*(round(a - b, 6) for a, b in zip(link.joint_pos, parent.joint_pos)))
        joint.CreateLocalPos0Attr(offset)
        joint.CreateLocalPos1Attr(Gf.Vec3f(0, 0, 0))
        joint.CreateLocalRot0Attr(Gf.Quatf(1, 0, 0, 0))
        joint.CreateLocalRot1Attr(Gf.Quatf(1, 0, 0, 0))
        if link.limits is None:
            continue
        prim = joint.GetPrim()
        prim.CreateAttribute("newton:armature", Sdf.ValueTypeNames.Float, custom=True).Set(ARMATURE)
        for axis in ("transX", "transY", "transZ"):
            lim = UsdPhysics.LimitAPI.Apply(prim, axis)
            lim.CreateLowAttr(1.0)  # low > high locks the axis
            lim.CreateHighAttr(-1.0)
        for axis, (lo, hi) in zip(("rotX", "rotY", "rotZ"), (link.limits.x, link.limits.y, link.limits.z)):
            lim = UsdPhysics.LimitAPI.Apply(prim, axis)
            lim.CreateLowAttr(lo * DEG)
            lim.CreateHighAttr(hi * DEG)
            drive = UsdPhysics.DriveAPI.Apply(prim, axis)
            drive.CreateTypeAttr("force")
            drive.CreateStiffnessAttr(link.gains.kp * PER_DEG)
            drive.CreateDampingAttr(link.gains.kd * PER_DEG)
            drive.CreateMaxForceAttr(link.gains.torque_limit)
            drive.CreateTargetPositionAttr(0.0)
    _save(stage, path)


ROPE_HEIGHTS = (0.45, 0.85, 1.25)
ROPE_RADIUS = 0.025
# how the arenas look in previews, the viser scene and USD viewers (warpduel/export/arena_drawing.py)
CANVAS_COLOUR = (0.937, 0.902, 0.824)
ROPE_COLOUR = (0.784, 0.627, 0.251)
POST_COLOUR = (0.25, 0.25, 0.25)


def build_ring(path: Path, size: float = 7.0) -> None:
    stage, root = _new_stage(path, "Ring")
    root.CreateAttribute("warpduel:size", Sdf.ValueTypeNames.Float2, custom=True).Set(Gf.Vec2f(size, size))
    root.CreateAttribute("warpduel:floorColor", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(*CANVAS_COLOUR))
    half = size / 2
    for i, z in enumerate(ROPE_HEIGHTS):
        for side, (pos, axis) in enumerate(
            [((half, 0, z), "Y"), ((-half, 0, z), "Y"), ((0, half, z), "X"), ((0, -half, z), "X")]
        ):
            rope = UsdGeom.Capsule.Define(stage, f"/Ring/rope_{i}_{side}")
            rope.CreateRadiusAttr(ROPE_RADIUS)
            rope.CreateHeightAttr(size)
            rope.CreateAxisAttr(axis)
            rope.AddTranslateOp().Set(Gf.Vec3d(*pos))
            rope.CreateDisplayColorAttr([Gf.Vec3f(*ROPE_COLOUR)])
            UsdPhysics.CollisionAPI.Apply(rope.GetPrim())
    for k, (x, y) in enumerate([(half, half), (half, -half), (-half, half), (-half, -half)]):
        post = UsdGeom.Capsule.Define(stage, f"/Ring/post_{k}")
        post.CreateRadiusAttr(0.06)
        post.CreateHeightAttr(1.3)
        post.CreateAxisAttr("Z")
        post.AddTranslateOp().Set(Gf.Vec3d(x, y, 0.65))
        post.CreateDisplayColorAttr([Gf.Vec3f(*POST_COLOUR)])
        UsdPhysics.CollisionAPI.Apply(post.GetPrim())
    _save(stage, path)


def _marking(stage: Usd.Stage, path: str, center: tuple[float, float], extent: tuple[float, float],
             color: tuple[float, float, float]) -> None:
    """A flat quad lying 1 mm above the floor: paint, not a collider."""
    cx, cy = center
    hx, hy = extent[0] / 2, extent[1] / 2
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(cx - hx, cy - hy, 0.001), Gf.Vec3f(cx + hx, cy - hy, 0.001),
                           Gf.Vec3f(cx + hx, cy + hy, 0.001), Gf.Vec3f(cx - hx, cy + hy, 0.001)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateDisplayColorAttr([Gf.Vec3f(*color)])


def build_piste(path: Path, length: float = 12.0, width: float = 2.0) -> None:
    """FIE piste: centre line, en-garde lines 2 m each side, warning zone in the last 2 m."""
    stage, root = _new_stage(path, "Piste")
    root.CreateAttribute("warpduel:size", Sdf.ValueTypeNames.Float2, custom=True).Set(Gf.Vec2f(length, width))
    _marking(stage, "/Piste/strip", (0, 0), (length, width), (0.55, 0.55, 0.6))
    white = (0.95, 0.95, 0.95)
    _marking(stage, "/Piste/centre_line", (0, 0), (0.05, width), white)
    for sign, tag in ((1, "pos"), (-1, "neg")):
        _marking(stage, f"/Piste/en_garde_{tag}", (sign * 2.0, 0), (0.05, width), white)
        _marking(stage, f"/Piste/warning_{tag}", (sign * (length / 2 - 1.0), 0), (2.0, width), (0.8, 0.3, 0.2))
        _marking(stage, f"/Piste/end_line_{tag}", (sign * length / 2, 0), (0.05, width), white)
    _save(stage, path)


def build_all(out_dir: Path = DEFAULT_OUT) -> list[Path]:
    paths = []
    for name, make in CHARACTERS.items():
        p = out_dir / f"{name}.usda"
        build_character(make(), p)
        paths.append(p)
    build_ring(out_dir / "ring.usda")
    build_piste(out_dir / "piste.usda")
    paths += [out_dir / "ring.usda", out_dir / "piste.usda"]
    return paths


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT
    for p in build_all(out):
        print(p)
