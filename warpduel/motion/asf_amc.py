"""CMU / Acclaim ASF (skeleton) + AMC (motion) reader -> :class:`~warpduel.motion.mocap.Mocap`.

Semantics (Acclaim ASF 1.10 as written by VICON BodyBuilder for the CMU database):

* ``direction`` is the bone's rest direction in *world* axes; the bone vector is
  ``direction * length`` (not re-normalised, as amc2bvh/cgspeed do).
* ``axis ax ay az XYZ`` gives the bone's local frame C (world axes, rest pose): rotations
  about fixed axes in the listed order, i.e. "XYZ" means C = Rz @ Ry @ Rx.
* AMC values of a bone are rotations about its local axes, in its ``dof`` order, which is
  also the order of application (x first for "rx ry rz": M = Rz @ Ry @ Rx). In the Mocap
  model (identity rest rotations, world-axis offsets) the bone's local rotation is then
  ``C M C^-1``: its world "rest-to-current" rotation is Q = Q_parent C M C^-1.
* The root: ``order`` lists the AMC root values (TX TY TZ RX RY RZ in any order; rotations
  about fixed axes in the listed order). ``position``/``orientation`` are pre-set offsets
  added on top (CMU always writes zeros): root position = position + T, root rotation =
  O @ M with O from ``orientation`` in ``axis`` order.
* Joints. Mocap joint ``b`` is where bone b *starts* (its parent bone's end), because that
  is where b's rotation acts; its offset is the parent bone's vector (zero for bones on the
  root). Joint 0 is "root". This is exactly the cgspeed/amc2bvh BVH layout (BVH "LeftUpLeg"
  = ASF "lfemur"). ``keep_end_sites=True`` adds ``<bone>_end`` joints at the tips of leaf
  bones (BVH End Sites).
* Units: metres = ASF length units * 0.0254 / ``:units length`` (CMU FAQ: inches / 0.45,
  see shared/mocap/SOURCES.md); ``scale=`` overrides. Angles: ``:units angle`` (deg or
  rad; degrees when absent), overridden by an AMC ``:DEGREES``/``:RADIANS`` line.
* Frame rate: AMC does not store it; CMU captures at 120 Hz, so ``fps=None`` means 120
  unless the AMC has a ``:samples-per-second`` line.
* Up axis: CMU is Y-up; ``up_axis=None`` detects it from the rest skeleton like the BVH
  reader. The result is always Z-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MotionError
from .mocap import Mocap, build_mocap, detect_up_axis, read_text, rest_positions
from .quat import quat_conj, quat_from_euler, quat_identity, quat_mul

CMU_FPS = 120.0
_ROT_DOFS = {"rx": "X", "ry": "Y", "rz": "Z"}


@dataclass(frozen=True, eq=False)
class AsfSkeleton:
    source: str
    names: list[str]  # bones, parents-first; the root is not a bone
    parents: list[int]  # index into names, -1 = the root
    vectors: np.ndarray  # (B, 3) direction * length, ASF length units, world axes
    axes: np.ndarray  # (B, 4) quaternion C of each bone's local frame
    dofs: list[list[str]]  # per bone, e.g. ["rx", "ry", "rz"], AMC order
    root_order: list[str]  # e.g. ["tx", "ty", "tz", "rx", "ry", "rz"]
    root_position: np.ndarray  # (3,) ASF length units
    root_orientation: np.ndarray  # (4,) quaternion O
    length_unit: float  # the ":units length" value (0.45 for CMU)
    angle_unit: str  # "deg" or "rad"


def read_asf(path) -> AsfSkeleton:
    return parse_asf(read_text(path), source=str(path))


def read_amc(path, skeleton: AsfSkeleton, **options) -> Mocap:
    """Options as for :func:`parse_amc`."""
    return parse_amc(read_text(path), skeleton, source=str(path), **options)


def read_asf_amc(
    asf_path,
    amc_path,
    *,
    scale: float | None = None,
    up_axis: str | None = None,
    fps: float | None = None,
    keep_end_sites: bool = False,
) -> Mocap:
    """Read a skeleton and one of its takes. See the module doc for the conventions."""
    return read_amc(
        amc_path, read_asf(asf_path), scale=scale, up_axis=up_axis, fps=fps, keep_end_sites=keep_end_sites
    )


def _lines(text: str) -> list[tuple[int, list[str]]]:
    """(line number, tokens) of the non-empty lines; '#' comments, commas and parentheses
    are whitespace (Acclaim spec)."""
    out = []
    table = str.maketrans("(),", "   ")
    for n, raw in enumerate(text.split("\n"), 1):
        parts = raw.split("#", 1)[0].translate(table).split()
        if parts:
            out.append((n, parts))
    return out


def _floats(source: str, n: int, values: list[str], count: int, what: str) -> np.ndarray:
    try:
        if len(values) != count:
            raise ValueError
        out = np.array([float(v) for v in values])
    except ValueError:
        got = " ".join(values) or "none"
        raise MotionError(source, f"{what} needs {count} number(s), got {got}", line=n) from None
    if not np.all(np.isfinite(out)):
        raise MotionError(source, f"{what} is not finite", line=n)
    return out


def _euler_fixed(angles: dict[str, float] | np.ndarray, order: str, degrees: bool) -> np.ndarray:
    """Rotations about fixed axes applied in ``order`` (first letter first).

    ``angles`` is (..., len(order)) in that order. Fixed-axes "XYZ" = matrix Rz @ Ry @ Rx,
    which is quat_from_euler's intrinsic convention with the order reversed.
    """
    angles = np.asarray(angles, dtype=np.float64)
    return quat_from_euler(angles[..., ::-1], order[::-1], degrees=degrees)


def _axis_order(source: str, n: int, token: str) -> str:
    order = token.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise MotionError(source, f"rotation order must be a permutation of XYZ, got {token!r}", line=n)
    return order


def parse_asf(text: str, source: str = "<string>") -> AsfSkeleton:
    lines = _lines(text)
    if not lines:
        raise MotionError(source, "file is empty")
    sections: dict[str, list[tuple[int, list[str]]]] = {}
    section_line: dict[str, int] = {}
    current = None
    for n, parts in lines:
        if parts[0].startswith(":"):
            current = parts[0][1:].lower()
            sections.setdefault(current, [])
            section_line[current] = n
            if len(parts) > 1:  # ":version 1.10", ":name VICON"
                sections[current].append((n, parts[1:]))
        elif current is None:
            raise MotionError(source, f"not an ASF file: expected a ':keyword', got {parts[0][:40]!r}", line=n)
        else:
            sections[current].append((n, parts))
    for required in ("root", "bonedata", "hierarchy"):
        if required not in sections:
            raise MotionError(source, f"no :{required} section (truncated or not an ASF file?)", line=lines[-1][0])

    # :units
    length_unit, angle_unit = 1.0, "deg"
    for n, parts in sections.get("units", []):
        key = parts[0].lower()
        if key == "length":
            length_unit = float(_floats(source, n, parts[1:], 1, "length unit")[0])
            if length_unit <= 0:
                raise MotionError(source, "length unit must be positive", line=n)
        elif key == "angle":
            if len(parts) != 2 or parts[1].lower() not in ("deg", "rad"):
                raise MotionError(source, "angle unit must be 'deg' or 'rad'", line=n)
            angle_unit = parts[1].lower()
    degrees = angle_unit == "deg"

    # :root
    root_order, root_axis = ["tx", "ty", "tz", "rx", "ry", "rz"], "XYZ"
    root_position, root_orient = np.zeros(3), np.zeros(3)
    for n, parts in sections["root"]:
        key = parts[0].lower()
        if key == "order":
            root_order = [p.lower() for p in parts[1:]]
            valid = all(p in ("tx", "ty", "tz", "rx", "ry", "rz") for p in root_order)
            if not valid or len(set(root_order)) != len(root_order):
                raise MotionError(source, f"bad root order {' '.join(parts[1:])!r}", line=n)
        elif key == "axis":
            if len(parts) != 2:
                raise MotionError(source, "root axis needs one order token like XYZ", line=n)
            root_axis = _axis_order(source, n, parts[1])
        elif key == "position":
            root_position = _floats(source, n, parts[1:], 3, "root position")
        elif key == "orientation":
            root_orient = _floats(source, n, parts[1:], 3, "root orientation")
    angles = [root_orient["XYZ".index(c)] for c in root_axis]
    root_orientation = _euler_fixed(angles, root_axis, degrees)

    # :bonedata
    bones: dict[str, dict] = {}
    bone: dict | None = None
    for n, parts in sections["bonedata"]:
        key = parts[0].lower()
        if key == "begin":
            if bone is not None:
                raise MotionError(source, "'begin' inside a bone (missing 'end')", line=n)
            bone = {"line": n, "axis": quat_identity(), "dof": []}
        elif key == "end":
            if bone is None:
                raise MotionError(source, "'end' without 'begin'", line=n)
            for field in ("name", "direction", "length"):
                if field not in bone:
                    raise MotionError(source, f"bone without '{field}'", line=bone["line"])
            if bone["name"] in bones or bone["name"] == "root":
                raise MotionError(source, f"duplicate bone name {bone['name']!r}", line=bone["line"])
            bones[bone["name"]] = bone
            bone = None
        elif bone is None:
            raise MotionError(source, f"{parts[0][:40]!r} outside a begin/end bone block", line=n)
        elif key == "name":
            if len(parts) != 2:
                raise MotionError(source, "bone name must be one word", line=n)
            bone["name"] = parts[1]
        elif key == "direction":
            bone["direction"] = _floats(source, n, parts[1:], 3, "direction")
        elif key == "length":
            bone["length"] = float(_floats(source, n, parts[1:], 1, "length")[0])
        elif key == "axis":
            if len(parts) != 5:
                raise MotionError(source, "axis needs 3 angles and an order like XYZ", line=n)
            vals = _floats(source, n, parts[1:4], 3, "axis")
            order = _axis_order(source, n, parts[4])
            bone["axis"] = _euler_fixed([vals["XYZ".index(c)] for c in order], order, degrees)
        elif key == "dof":
            dof = [p.lower() for p in parts[1:]]
            unsupported = [d for d in dof if d not in _ROT_DOFS]
            if unsupported or len(set(dof)) != len(dof):
                raise MotionError(
                    source, f"unsupported dof {' '.join(unsupported or dof)!r} (only rx, ry, rz, each once)", line=n
                )
            bone["dof"] = dof
        # Anything else (id, limits and their continuation lines, bodymass, cofmass, vendor
        # extensions) does not change the kinematics.
    if bone is not None:
        raise MotionError(source, "bone block not closed with 'end' (truncated file?)", line=bone["line"])

    # :hierarchy
    children: dict[str, list[str]] = {}
    parent_of: dict[str, str] = {}
    inside = False
    for n, parts in sections["hierarchy"]:
        key = parts[0].lower()
        if key == "begin":
            inside = True
            continue
        if key == "end":
            inside = False
            continue
        if not inside:
            raise MotionError(source, f"{parts[0][:40]!r} outside begin/end in :hierarchy", line=n)
        if parts[0] != "root" and parts[0] not in bones:
            raise MotionError(source, f"unknown bone {parts[0]!r} in :hierarchy", line=n)
        for child in parts[1:]:
            if child not in bones:
                raise MotionError(source, f"unknown bone {child!r} in :hierarchy", line=n)
            if child in parent_of:
                raise MotionError(source, f"bone {child!r} has two parents in :hierarchy", line=n)
            parent_of[child] = parts[0]
            children.setdefault(parts[0], []).append(child)
    if inside:
        raise MotionError(source, ":hierarchy not closed with 'end' (truncated file?)", line=lines[-1][0])

    # Parents-first order: depth first from the root, children as listed.
    names: list[str] = []
    parents: list[int] = []
    stack = [(c, -1) for c in reversed(children.get("root", []))]
    while stack:
        name, parent = stack.pop()
        names.append(name)
        parents.append(parent)
        stack.extend((c, len(names) - 1) for c in reversed(children.get(name, [])))
    missing = [b for b in bones if b not in set(names)]
    if missing:
        raise MotionError(
            source, f"bone {missing[0]!r} is not connected to the root in :hierarchy", line=bones[missing[0]]["line"]
        )
    return AsfSkeleton(
        source=source,
        names=names,
        parents=parents,
        vectors=np.array([bones[b]["direction"] * bones[b]["length"] for b in names]).reshape(-1, 3),
        axes=np.array([bones[b]["axis"] for b in names]).reshape(-1, 4),
        dofs=[bones[b]["dof"] for b in names],
        root_order=root_order,
        root_position=root_position,
        root_orientation=root_orientation,
        length_unit=length_unit,
        angle_unit=angle_unit,
    )


def parse_amc(
    text: str,
    skeleton: AsfSkeleton,
    source: str = "<string>",
    *,
    scale: float | None = None,
    up_axis: str | None = None,
    fps: float | None = None,
    keep_end_sites: bool = False,
) -> Mocap:
    """Parse AMC text for ``skeleton``. Every frame must list every bone that has dofs."""
    ndof = {"root": len(skeleton.root_order)} | {b: len(d) for b, d in zip(skeleton.names, skeleton.dofs)}
    required = {b for b, k in ndof.items() if k}
    values: dict[str, list[list[str]]] = {b: [] for b in ndof}
    where: dict[str, list[int]] = {b: [] for b in ndof}
    degrees = skeleton.angle_unit == "deg"
    frame, frame_line, seen, nf = None, 0, set(), 0
    samples_per_second = None

    def close_frame() -> None:
        if frame is not None and seen != required:
            absent = sorted(required - seen)
            problem = f"frame {frame} lacks bone(s) {', '.join(absent)} (truncated file?)"
            raise MotionError(source, problem, line=frame_line)

    for n, raw in enumerate(text.split("\n"), 1):
        parts = (raw.split("#", 1)[0] if "#" in raw else raw).split()
        if not parts:
            continue
        head = parts[0]
        if head[0] == ":":
            key = head.lower()
            if key == ":degrees":
                degrees = True
            elif key == ":radians":
                degrees = False
            elif key == ":samples-per-second" and len(parts) == 2:
                samples_per_second = float(_floats(source, n, parts[1:], 1, ":samples-per-second")[0])
            continue
        if len(parts) == 1 and head.isdigit():
            close_frame()
            if frame is not None and int(head) != frame + 1:
                raise MotionError(source, f"frame {head} follows frame {frame}", line=n)
            frame, frame_line, seen, nf = int(head), n, set(), nf + 1
            continue
        if frame is None:
            raise MotionError(source, f"not an AMC file: expected a frame number, got {head[:40]!r}", line=n)
        if head not in ndof:
            raise MotionError(source, f"unknown bone {head[:40]!r} (not in {skeleton.source})", line=n)
        if head in seen:
            raise MotionError(source, f"bone {head!r} twice in frame {frame}", line=n)
        if len(parts) - 1 != ndof[head]:
            raise MotionError(source, f"bone {head!r} has {len(parts) - 1} values, its dof has {ndof[head]}", line=n)
        seen.add(head)
        values[head].append(parts[1:])
        where[head].append(n)
    if frame is None:
        raise MotionError(source, "no frames")
    close_frame()

    arrays = {}
    for b in required:
        try:
            a = np.array(values[b], dtype=np.float64)
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
        except ValueError:  # locate the bad line only on the error path
            bad = [k for k, row in enumerate(values[b]) if not _all_numbers(row)]
        if len(bad):
            raise MotionError(source, f"bone {b!r}: a value is not a finite number", line=where[b][bad[0]])
        arrays[b] = a

    # Root: translation + rotation about fixed axes in 'order', then the ASF pre-sets.
    root_positions = np.broadcast_to(skeleton.root_position, (nf, 3)).copy()
    rot_cols, rot_order = [], ""
    for c, token in enumerate(skeleton.root_order):
        if token.startswith("t"):
            root_positions[:, "xyz".index(token[1])] += arrays["root"][:, c]
        else:
            rot_cols.append(c)
            rot_order += _ROT_DOFS[token]
    root_rot = np.broadcast_to(quat_identity(), (nf, 4))
    if rot_cols:
        root_rot = _euler_fixed(arrays["root"][:, rot_cols], rot_order, degrees)
    local = [quat_mul(skeleton.root_orientation, root_rot)]

    # Bones: C M C^-1 (see module doc).
    for b, axis, dof in zip(skeleton.names, skeleton.axes, skeleton.dofs):
        if dof:
            m = _euler_fixed(arrays[b], "".join(_ROT_DOFS[d] for d in dof), degrees)
            local.append(quat_mul(quat_mul(axis, m), quat_conj(axis)))
        else:
            local.append(np.broadcast_to(quat_identity(), (nf, 4)))

    names = ["root"] + list(skeleton.names)
    parents = [-1] + [p + 1 for p in skeleton.parents]  # +1: joint 0 is the root
    vectors = np.vstack([np.zeros((1, 3)), skeleton.vectors])  # the root has no length
    offsets = np.vstack([skeleton.root_position[None], vectors[parents[1:]]])
    leaves = [j for j in range(1, len(names)) if j not in set(parents)]
    rest = rest_positions(np.array(parents), offsets)
    # Detect the up axis with the leaf tips (head top, toes), as the BVH reader does.
    up = up_axis.upper() if up_axis else detect_up_axis(np.vstack([rest, rest[leaves] + vectors[leaves]]))
    if keep_end_sites:
        names += [f"{names[j]}_end" for j in leaves]
        offsets = np.vstack([offsets, vectors[leaves]])
        parents += leaves
        local += [np.broadcast_to(quat_identity(), (nf, 4))] * len(leaves)

    return build_mocap(
        joint_names=names,
        parents=np.array(parents),
        offsets=offsets,
        local_rotations=np.stack(local, axis=1),
        root_positions=root_positions,
        fps=fps or samples_per_second or CMU_FPS,
        source=source,
        up_axis=up,
        scale=scale if scale is not None else 0.0254 / skeleton.length_unit,
    )


def _all_numbers(row: list[str]) -> bool:
    try:
        return all(np.isfinite(float(v)) for v in row)
    except ValueError:
        return False
