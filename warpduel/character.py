"""Read and check a character USD before Newton imports it.

A character file must hold one articulation (``UsdPhysics.ArticulationRootAPI``) of rigid-body
links; every non-fixed joint must be a 3-DoF joint (D6: translations locked, rotX/rotY/rotZ
limited and driven); collision prims carry ``warpduel:role`` tags: ``target`` (scoring targets,
at least one), ``striker`` (gloves or blade, at least one) and ``foot`` (may touch the ground).
Problems are reported as :class:`~warpduel.errors.AssetError` naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from warpduel.errors import AssetError

ROLE_ATTR = "warpduel:role"
ROLES = ("target", "striker", "foot")
ROT_AXES = ("rotX", "rotY", "rotZ")


@dataclass(frozen=True)
class CharacterInfo:
    path: Path
    root_prim: str
    links: tuple[str, ...]  # rigid-body prim paths
    joints: tuple[str, ...]  # 3-DoF joint prim paths
    role_shapes: dict[str, tuple[str, ...]]  # role -> collision prim paths
    mass: float

    @property
    def action_dim(self) -> int:
        return 3 * len(self.joints)

    def link_name(self, prim_path: str) -> str:
        return prim_path.rsplit("/", 1)[-1]


def inspect_character(path: str | Path) -> CharacterInfo:
    """Validate ``path`` against warpduel's character conventions."""
    from pxr import Usd, UsdPhysics

    path = Path(path)
    if not path.is_file():
        raise AssetError(str(path), "character file not found", hint="pass a .usd/.usda file or a shipped asset name")
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as e:  # pxr raises Tf.ErrorException with a multi-line message
        first = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
        raise AssetError(str(path), f"not a readable USD file ({first.strip()})") from None
    if stage is None:
        raise AssetError(str(path), "not a readable USD file")

    prims = list(stage.Traverse())
    roots = [p for p in prims if p.HasAPI(UsdPhysics.ArticulationRootAPI)]
    if not roots:
        raise AssetError(str(path), "no articulation (no prim with UsdPhysics.ArticulationRootAPI)")
    if len(roots) > 1:
        raise AssetError(str(path), f"{len(roots)} articulations; a character file holds exactly one")
    root = roots[0]
    root_path = str(root.GetPath())

    links = [p for p in prims if p.HasAPI(UsdPhysics.RigidBodyAPI)]
    if not links:
        raise AssetError(str(path), "no rigid-body links (UsdPhysics.RigidBodyAPI)")

    joints = []
    for prim in prims:
        if not prim.IsA(UsdPhysics.Joint) or prim.IsA(UsdPhysics.FixedJoint):
            continue
        if type(UsdPhysics.Joint(prim)) is not UsdPhysics.Joint or prim.GetTypeName() != "PhysicsJoint":
            raise AssetError(
                str(path), f"joint {prim.GetPath()} is a {prim.GetTypeName()}; warpduel needs 3-DoF D6 joints",
                hint="use a generic UsdPhysics.Joint with LimitAPI/DriveAPI on rotX/rotY/rotZ",
            )
        for axis in ROT_AXES:
            lim = UsdPhysics.LimitAPI(prim, axis)
            if not prim.HasAPI(UsdPhysics.LimitAPI, axis):
                raise AssetError(str(path), f"joint {prim.GetPath()} has no limits on {axis}")
            lo, hi = lim.GetLowAttr().Get(), lim.GetHighAttr().Get()
            if lo is None or hi is None or not lo < hi:
                raise AssetError(str(path), f"joint {prim.GetPath()} has an empty or unset {axis} limit")
            if not prim.HasAPI(UsdPhysics.DriveAPI, axis):
                raise AssetError(str(path), f"joint {prim.GetPath()} has no drive (PD servo) on {axis}")
        joints.append(str(prim.GetPath()))
    if not joints:
        raise AssetError(str(path), "no 3-DoF joints")

    role_shapes: dict[str, list[str]] = {r: [] for r in ROLES}
    for prim in prims:
        attr = prim.GetAttribute(ROLE_ATTR)
        if attr and attr.HasAuthoredValue():
            role = str(attr.Get())
            if role not in ROLES:
                raise AssetError(str(path), f"{prim.GetPath()} has unknown {ROLE_ATTR} {role!r}",
                                 hint=f"use one of {', '.join(ROLES)}")
            if not prim.HasAPI(UsdPhysics.CollisionAPI):
                raise AssetError(str(path), f"{prim.GetPath()} is tagged {role!r} but is not a collider")
            role_shapes[role].append(str(prim.GetPath()))
    for role in ("target", "striker"):
        if not role_shapes[role]:
            raise AssetError(str(path), f"no {role} tags (custom token {ROLE_ATTR} = \"{role}\" on collision prims)")

    mass = 0.0
    for link in links:
        m = _authored_mass(path, link)
        mass += float(m or 0.0)
    return CharacterInfo(
        path=path,
        root_prim=root_path,
        links=tuple(str(p.GetPath()) for p in links),
        joints=tuple(joints),
        role_shapes={k: tuple(v) for k, v in role_shapes.items()},
        mass=mass,
    )


def _authored_mass(path: Path, link) -> float | None:
    """A link's authored mass, checked with its authored inertia: NaN, infinite or non-positive
    values would reach Newton (a warning, then worlds that blow up or never move). Unauthored (or
    USD's 0 = "derive it from the colliders' density") stays for Newton to compute."""
    import math

    from pxr import UsdPhysics

    if not link.HasAPI(UsdPhysics.MassAPI):
        return None
    api = UsdPhysics.MassAPI(link)
    where = link.GetPath()
    attr = api.GetMassAttr()
    m = attr.Get() if attr.HasAuthoredValue() else None
    if m is not None and not (math.isfinite(m) and m >= 0.0):
        raise AssetError(str(path), f"link {where} has mass {m}; a mass must be a finite number of kg, "
                                    "above 0 (0 or unauthored: derived from its colliders' density)")
    attr = api.GetDiagonalInertiaAttr()
    inertia = tuple(attr.Get()) if attr.HasAuthoredValue() else ()
    if inertia and any(inertia) and not all(math.isfinite(v) and v > 0.0 for v in inertia):
        raise AssetError(str(path), f"link {where} has diagonal inertia {inertia}; each must be a finite number "
                                    "of kg·m² above 0", hint="or leave physics:diagonalInertia unauthored")
    return m
