"""Players as UsdSkel characters (``warpduel fight --export bout.usd --skeleton``).

For each player, instead of one animated Xform per link:

    /World/Red                  SkelRoot
      /Skeleton                 Skeleton: one joint per link ("root/lhip/lknee", …); bind and
                                rest transforms = the bout's first frame
      /Animation                SkelAnimation: joint-local translations + rotations per frame
      /Geom/<link>_<shape>      Mesh per collision shape, rigidly bound to its link's joint
                                (constant skel:jointIndices, weight 1), points in the bind pose

Mesh points are given in the bind pose (world space at frame 0) with an identity
geomBindTransform, so skinning moves each mesh by joint_world(t) · joint_world(0)⁻¹ — exactly its
link's rigid motion. Primitive shapes are tessellated because UsdSkel skins point-based prims
only; the tessellation is coarse (display, not collision).
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

SPHERE_SEGMENTS = (6, 12)  # latitude rings, longitude segments


def joint_paths(link_names, parents) -> list[str]:
    """UsdSkel joint tokens: each link's path from the root through its ancestors."""
    paths: list[str] = []
    for name, parent in zip(link_names, parents):
        paths.append(name if parent < 0 else f"{paths[parent]}/{name}")
    return paths


def pose_matrices(pose: np.ndarray) -> list[Gf.Matrix4d]:
    """(links, 7) position + quaternion (x, y, z, w) → world matrices (USD row-vector convention)."""
    out = []
    for p in pose.astype(np.float64):
        m = Gf.Matrix4d(1.0)
        m.SetRotateOnly(Gf.Quatd(p[6], p[3], p[4], p[5]))
        m.SetTranslateOnly(Gf.Vec3d(*p[:3]))
        out.append(m)
    return out


def local_matrices(world: list[Gf.Matrix4d], parents) -> list[Gf.Matrix4d]:
    # row vectors: world_child = local · world_parent
    return [w if parents[j] < 0 else w * world[parents[j]].GetInverse() for j, w in enumerate(world)]


def _sphere(radius: float, half_height: float = 0.0, axis: str = "Z"):
    """UV sphere, or with ``half_height`` a capsule (two hemispheres joined by a cylinder), around
    the origin along ``axis``; returns points, face vertex counts and indices."""
    k, segs = SPHERE_SEGMENTS[0] // 2, SPHERE_SEGMENTS[1]
    rings = [(-np.pi / 2 + np.pi / 2 * i / k, -half_height) for i in range(1, k + 1)]  # up to the equator
    rings += [(np.pi / 2 * i / k, half_height) for i in range(0 if half_height > 0 else 1, k)]
    pts = [(0.0, 0.0, -radius - half_height)]
    for phi, dz in rings:
        for j in range(segs):
            th = 2 * np.pi * j / segs
            pts.append((radius * np.cos(phi) * np.cos(th), radius * np.cos(phi) * np.sin(th), radius * np.sin(phi) + dz))
    pts.append((0.0, 0.0, radius + half_height))
    counts, idx = [], []
    for j in range(segs):
        counts.append(3)
        idx += [0, 1 + (j + 1) % segs, 1 + j]
    for r in range(len(rings) - 1):
        a, b = 1 + r * segs, 1 + (r + 1) * segs
        for j in range(segs):
            counts.append(4)
            idx += [a + j, a + (j + 1) % segs, b + (j + 1) % segs, b + j]
    top, last = len(pts) - 1, 1 + (len(rings) - 1) * segs
    for j in range(segs):
        counts.append(3)
        idx += [top, last + j, last + (j + 1) % segs]
    p = np.array(pts)
    if axis == "X":
        p = p[:, [2, 0, 1]]
    elif axis == "Y":
        p = p[:, [1, 2, 0]]
    return p, counts, idx


def _cube(size: float):
    h = 0.5 * size
    p = np.array([(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return p, [4] * 6, [i for f in faces for i in f]


def shape_mesh(shape: Usd.Prim):
    """Points (in the shape's link frame), face counts and indices of a collision Gprim."""
    kind = shape.GetTypeName()
    if kind == "Sphere":
        p, c, i = _sphere(shape.GetAttribute("radius").Get())
    elif kind == "Capsule":
        p, c, i = _sphere(shape.GetAttribute("radius").Get(), 0.5 * shape.GetAttribute("height").Get(),
                          shape.GetAttribute("axis").Get() or "Z")
    elif kind == "Cube":
        p, c, i = _cube(shape.GetAttribute("size").Get() or 2.0)
    elif kind == "Mesh":
        m = UsdGeom.Mesh(shape)
        p = np.array(m.GetPointsAttr().Get(), dtype=np.float64)
        c, i = list(m.GetFaceVertexCountsAttr().Get()), list(m.GetFaceVertexIndicesAttr().Get())
    else:
        raise ValueError(f"cannot mesh a {kind}")
    local = UsdGeom.Xformable(shape).GetLocalTransformation()
    p = np.array([local.Transform(Gf.Vec3d(*v)) for v in p])
    return p, c, i


def define_skel_player(stage: Usd.Stage, scope_path: Sdf.Path, link_names, parents, body_q: np.ndarray,
                       shapes: dict, colour_of, times: list) -> Usd.Prim:
    """``body_q`` (frames, links, 7) of one player; ``shapes`` link name → collision Gprims;
    ``colour_of(shape)`` its display colour; ``times`` each frame's time code."""
    frames = body_q.shape[0]
    root = UsdSkel.Root.Define(stage, scope_path)
    joints = joint_paths(link_names, parents)
    skel = UsdSkel.Skeleton.Define(stage, scope_path.AppendChild("Skeleton"))
    bind = pose_matrices(body_q[0])
    skel.CreateJointsAttr(joints)
    skel.CreateJointNamesAttr(list(link_names))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(local_matrices(bind, parents)))

    anim = UsdSkel.Animation.Define(stage, scope_path.AppendChild("Animation"))
    anim.CreateJointsAttr(joints)
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(joints)))
    for f in range(frames):
        anim.SetTransforms(Vt.Matrix4dArray(local_matrices(pose_matrices(body_q[f]), parents)), times[f])
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    geom = UsdGeom.Scope.Define(stage, scope_path.AppendChild("Geom")).GetPath()
    for l, name in enumerate(link_names):
        for shape in shapes.get(name, []):
            pts, counts, idx = shape_mesh(shape)
            world = np.array([bind[l].Transform(Gf.Vec3d(*v)) for v in pts], dtype=np.float32)
            mesh = UsdGeom.Mesh.Define(stage, geom.AppendChild(f"{name}_{shape.GetName()}"))
            mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(world))
            mesh.CreateFaceVertexCountsAttr(counts)
            mesh.CreateFaceVertexIndicesAttr(idx)
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            mesh.CreateDisplayColorAttr([Gf.Vec3f(*colour_of(shape))])
            binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
            binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
            binding.CreateJointIndicesPrimvar(constant=True, elementSize=1).Set([l])
            binding.CreateJointWeightsPrimvar(constant=True, elementSize=1).Set([1.0])
            binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    return root.GetPrim()
