"""Motion capture (:class:`~warpduel.motion.mocap.Mocap`) -> a :class:`~warpduel.motion.clip.Clip`
of the character.

Pipeline (each step one function below):

1. **Joint map** (joint_map.py): character link -> source joint.
2. **Resample** to ``MotionConfig.fps`` (30 Hz): slerp of the source joints' global rotations,
   lerp of the root position. Frames land at k / fps; the last one at or before the source's end.
3. **Rest alignment.** Both skeletons define "rest" as identity rotations, but the poses differ
   (CMU: T-pose, legs splayed ~20°, facing -Y; character: arms down, legs straight, facing +X).
   We pose the *source* like the character's rest: a common heading turn ``F`` (source forward
   -> +X, from the hips' left-right axis), then per link the shortest-arc swing ``D`` taking
   the source bone (joint -> mean of its mapped children) onto the character bone. Feet are
   leaves: only their heading is aligned (source toe direction -> character foot box), so a foot
   that is flat in the source rest is flat on the character. Head, wrists, root: heading only.
   With ``S = D F`` the source's rotation in that matched rest pose, global rotations transfer as
   ``G_char = G_src · S^-1 · R_char_rest`` (exactly the issue's formula), then
   ``local = G_parent^-1 G_child`` and the joint's XYZ angles (euler.py: continuous, unwrapped,
   gimbal-safe).
4. **Limits**: angles clipped to the character's joint limits, reported per joint.

The character's own skeleton (warpduel's BVH export of a bout: :func:`is_own_skeleton`) needs none of
steps 3–5: its joints' global rotations are the links' world rotations, its root stands where the
physics put it, and its angles are kept as simulated (reported, not clipped, where they pass a limit).
5. **Root**: source root position scaled by the leg-length ratio (character / source); then the
   clip is lifted so the lowest point of the character's foot boxes over the clip is at
   ``ground_clearance`` (FK of the character, not of the source; a low percentile of the
   per-frame lowest point, see ``MotionConfig.ground_percentile``), and the frames still deeper
   than ``floor_tolerance`` below it are lifted too, smoothly (``floor_lift_s``): every frame's
   feet end within the tolerance of the floor.
6. **Velocities** by central differences (one-sided at the ends), in Newton's joint_qd convention:
   root COM linear velocity and angular velocity (world), angle rates.

(Why ~470 lines in one module: the steps above, one function each, in the order they run; the
joint map, the rig and the readers are their own modules.)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import AssetError, MotionError
from .clip import Clip
from .config import MotionConfig
from .euler import euler_xyz_continuous
from .joint_map import load_joint_map, resolve_joint_map
from .mocap import Mocap, rest_positions
from .quat import (heading_turn, make_continuous, quat_conj, quat_from_axis_angle, quat_mul, quat_rotate,
                   quat_slerp, quat_to_rotvec, shortest_arc)
from .rig import FIXED, CharacterRig, forward_kinematics, load_rig

# The character's left/right hip links define its left (+Y) and so, with Z up, its forward.
HIP_PAIR = ("lhip", "rhip")
# Joints that bend about one axis (their y): their flexion plane fixes the limb's twist.
HINGE_JOINTS = ("lknee", "rknee", "lelbow", "relbow")
MIN_FLEXION = 0.05  # rad of mean flexion below which a hinge's axis is not trusted
UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class RetargetReport:
    source: str
    frames: int
    fps: float
    joint_map: dict[str, str]
    scale: float  # character / source leg length, applied to the root translation
    ground_shift: float  # metres added to the root height so the feet touch the ground
    limit_frames: dict[str, int] = field(default_factory=dict)  # joint -> frames clipped at a limit
    limit_values: int = 0  # clipped (frame, joint, axis) entries
    max_limit_excess: float = 0.0  # rad, the largest clip

    def summary(self) -> str:
        hit = ", ".join(f"{j} {n}" for j, n in sorted(self.limit_frames.items(), key=lambda kv: -kv[1]) if n)
        return (f"{self.source}: {self.frames} frames at {self.fps:g} Hz, scale {self.scale:.3f}, "
                f"ground shift {self.ground_shift:+.3f} m; frames at a joint limit: {hit or 'none'}")


# ---------------------------------------------------------------- reading


def read_mocap(path: str | Path, asf: str | Path | None = None) -> Mocap:
    """A .bvh file, or a CMU .amc with its .asf (default: ``<subject>.asf`` next to the .amc).

    A BVH's frame 0 is dropped when all its rotations are exactly zero (a cgspeed T-pose)."""
    from .asf_amc import read_asf_amc
    from .bvh import read_bvh

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        # cgspeed conversions start with an all-zero T-pose frame that is not part of the take.
        return read_bvh(path, skip_first_frame=None)
    if suffix == ".amc":
        if asf is None:
            asf = path.with_name(path.stem.split("_")[0] + ".asf")
            if not asf.is_file():
                raise MotionError(str(path), f"no skeleton file {asf.name} next to it", hint="pass the .asf file")
        return read_asf_amc(asf, path)
    raise MotionError(str(path), f"unknown motion file type {path.suffix!r}", hint="use .bvh or .amc (+ .asf)")


# ---------------------------------------------------------------- the steps


def gaussian_lowpass(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian filter along axis 0 (``sigma`` in samples), ends padded with the edge values."""
    if sigma <= 0 or len(x) < 2:
        return x
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)])
    out = np.zeros_like(x, dtype=np.float64)
    for i, w in enumerate(k):  # 2r+1 shifted adds: vectorised over frames and channels
        out += w * pad[i:i + len(x)]
    return out


def smooth_rotations(q: np.ndarray, sigma: float) -> np.ndarray:
    """Low-pass unit quaternions (K, ..., 4): sign-continuous components filtered, renormalised
    (accurate for the small frame-to-frame rotations of mocap)."""
    if sigma <= 0:
        return q
    q = q.copy()
    for k in range(1, len(q)):  # hemisphere continuity, so averaging never crosses q ~ -q
        flip = (q[k] * q[k - 1]).sum(-1) < 0
        q[k][flip] *= -1
    f = gaussian_lowpass(q, sigma)
    return f / np.linalg.norm(f, axis=-1, keepdims=True)


def resample(mocap: Mocap, joints: list[int], fps: float, smooth_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations (K, len(joints), 4) and root positions (K, 3) at ``fps``; ``smooth_s``: a
    Gaussian low-pass (σ in seconds) at the source rate first, so that decimating 120 Hz capture to
    the control rate does not alias marker jitter into the reference velocities."""
    n = mocap.num_frames
    last = (n - 1) / mocap.fps
    k = int(np.floor(last * fps + 1e-6)) + 1
    u = np.arange(k) * (mocap.fps / fps)  # source frame coordinate of each output frame
    i0 = np.minimum(np.floor(u + 1e-9).astype(np.int64), n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    a = np.clip(u - i0, 0.0, 1.0)
    g = smooth_rotations(mocap.global_rotations()[:, joints], smooth_s * mocap.fps)
    rot = quat_slerp(g[i0], g[i1], np.broadcast_to(a[:, None], (k, len(joints))))
    root = gaussian_lowpass(mocap.root_positions, smooth_s * mocap.fps)
    pos = root[i0] + a[:, None] * (root[i1] - root[i0])
    return rot, pos


def rest_alignment(
    mocap: Mocap, rig: CharacterRig, jmap: dict[str, str], src_globals: dict[int, np.ndarray]
) -> dict[int, np.ndarray]:
    """Per mapped link, ``A = S^-1 R_char_rest``: G_char = G_src · A (see the module doc).

    ``src_globals``: link -> (K, 4) source global rotations, to find the hinges' flexion axes.
    """
    src_rest = rest_positions(mocap.parents, mocap.offsets)
    char_pos, char_rot = rig.rest_pose()
    src = {rig.link_index(k): mocap.joint_index(v) for k, v in jmap.items()}
    l, r = (rig.link_index(n) for n in HIP_PAIR)
    src_fwd = np.cross(src_rest[src[l]] - src_rest[src[r]], UP)
    char_fwd = np.cross(char_pos[l] - char_pos[r], UP)
    turn = heading_turn(src_fwd, char_fwd)
    src_children = [np.flatnonzero(mocap.parents == j) for j in range(len(mocap.joint_names))]
    rest: dict[int, np.ndarray] = {}  # S: the source's rotation in the character's rest pose
    for link, sj in src.items():
        kids = [k for k in rig.children(link) if k in src]
        swing = np.array([0.0, 0.0, 0.0, 1.0])
        if link == 0:
            pass  # root: heading only, the pelvis keeps the actor's tilt
        elif kids:
            d_char = char_pos[kids].mean(axis=0) - char_pos[link]
            d_src = src_rest[[src[k] for k in kids]].mean(axis=0) - src_rest[sj]
            if np.linalg.norm(d_src) > 1e-6 and np.linalg.norm(d_char) > 1e-6:
                swing = shortest_arc(quat_rotate(turn, d_src), d_char)
        elif link in rig.foot_corners and len(src_children[sj]):
            # A foot: turn the source toe direction onto the foot box's forward direction.
            toe = src_rest[src_children[sj]].mean(axis=0) - src_rest[sj]
            box = quat_rotate(char_rot[link], rig.foot_corners[link].mean(axis=0))
            if np.linalg.norm(toe[:2]) > 1e-6 and np.linalg.norm(box[:2]) > 1e-6:
                swing = heading_turn(quat_rotate(turn, toe), box)
        rest[link] = quat_mul(swing, turn)
    for hinge in HINGE_JOINTS:
        h = rig.link_index(hinge) if hinge in rig.link_names else -1
        if h in rest and rig.parents[h] in rest:
            twist = hinge_twist(rig, h, rest, src_globals, char_pos, char_rot)
            for link in (h, rig.parents[h]):
                rest[link] = quat_mul(twist, rest[link])
    return {link: quat_mul(quat_conj(s), char_rot[link]) for link, s in rest.items()}


def hinge_twist(rig: CharacterRig, h: int, rest: dict, src_globals: dict, char_pos, char_rot) -> np.ndarray:
    """Turn about the limb so the source's flexion axis becomes the character's hinge axis.

    Bone directions leave the twist of a limb free; for a knee or elbow the twist is fixed by
    the plane it bends in. The source flexion axis is the mean rotation vector of the hinge's
    local rotation over the clip (flexion has one sign); the character's is the joint's y axis,
    signed like the middle of its y limits (knee +, elbow -).
    """
    p = rig.parents[h]
    local = quat_mul(quat_conj(src_globals[p]), src_globals[h])
    mean = quat_to_rotvec(local).mean(axis=0)
    if np.linalg.norm(mean) < MIN_FLEXION:
        return np.array([0.0, 0.0, 0.0, 1.0])  # the limb hardly bends: keep the swing's twist
    axis_src = quat_rotate(rest[h], mean / np.linalg.norm(mean))  # in the character's rest frame
    j = int(np.flatnonzero(rig.joint_links == h)[0])
    sign = 1.0 if rig.lower[j, 1] + rig.upper[j, 1] >= 0.0 else -1.0
    y_world = quat_rotate(quat_mul(char_rot[p], rig.parent_rot[h]), rig.axes[h][1])
    kids = rig.children(h)
    bone = (char_pos[kids].mean(axis=0) if kids else char_pos[h]) - char_pos[p]
    bone = bone / np.linalg.norm(bone)

    def flat(v):
        v = v - np.dot(v, bone) * bone
        return v / max(np.linalg.norm(v), 1e-12)

    a, b = flat(axis_src), flat(sign * y_world)
    return quat_from_axis_angle(bone, np.arctan2(np.dot(np.cross(a, b), bone), np.dot(a, b)))


def character_globals(rig: CharacterRig, src_globals: dict[int, np.ndarray], frames: int) -> np.ndarray:
    """(K, L, 4) world rotations of every link: mapped ones given, fixed ones follow their parent."""
    g = np.zeros((frames, rig.num_links, 4))
    for j in range(rig.num_links):
        if j in src_globals:
            g[:, j] = src_globals[j]
        elif rig.joint_types[j] == FIXED:
            rel = quat_mul(rig.parent_rot[j], quat_conj(rig.child_rot[j]))
            g[:, j] = quat_mul(g[:, rig.parents[j]], rel)
        else:
            raise AssetError(rig.path, f"link {rig.link_names[j]} has no source joint")  # resolve prevents it
    return g


def joint_rotations(rig: CharacterRig, g: np.ndarray) -> np.ndarray:
    """(K, J, 4) rotation across each 3-DoF joint (X_j in Newton's FK) from link world rotations."""
    links = rig.joint_links
    parents = rig.parents[links]
    local = quat_mul(quat_conj(g[:, parents]), g[:, links])
    # X_wc = X_wp X_p X_j X_c^-1  =>  X_j = X_p^-1 (G_p^-1 G_c) X_c  (rotation part)
    return quat_mul(quat_mul(quat_conj(rig.parent_rot[links]), local), rig.child_rot[links])


def is_own_skeleton(mocap: Mocap, rig: CharacterRig, tolerance: float = 1e-3) -> bool:
    """Whether ``mocap`` is this character's own skeleton, as warpduel's BVH export writes it (a bout
    to import back): a joint per link, named and parented as the links, with the character's rest
    bones (in the file's units: compared after scaling by their lengths' ratio)."""
    if list(mocap.joint_names) != list(rig.link_names) or not np.array_equal(mocap.parents, rig.parents):
        return False
    char_pos, _ = rig.rest_pose()
    kids = np.flatnonzero(rig.parents >= 0)
    char_bones = char_pos[kids] - char_pos[rig.parents[kids]]
    src_bones = np.asarray(mocap.offsets)[kids]
    src_len = np.linalg.norm(src_bones, axis=1)
    if not np.all(src_len > 1e-9):
        return False
    scale = float(np.median(np.linalg.norm(char_bones, axis=1) / src_len))
    return bool(np.allclose(scale * src_bones, char_bones, atol=tolerance))


def finite_difference(x: np.ndarray, dt: float) -> np.ndarray:
    if len(x) < 2:
        return np.zeros_like(x)
    return np.gradient(x, dt, axis=0)


def angular_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """World angular velocity (K, 3) of world rotations q (K, 4), central differences."""
    k = len(q)
    if k < 2:
        return np.zeros((k, 3))
    nxt = np.concatenate([q[1:], q[-1:]])
    prv = np.concatenate([q[:1], q[:-1]])
    steps = np.full((k, 1), 2.0 * dt)
    steps[0] = steps[-1] = dt
    return quat_to_rotvec(quat_mul(nxt, quat_conj(prv))) / steps


def floor_lift(lowest: np.ndarray, floor: float, sigma: float) -> np.ndarray:
    """(K,) metres to lift each frame so that its lowest foot point is at ``floor`` or above: the
    deficits, widened by ±2σ (a running maximum) and low-passed, never below a frame's deficit."""
    deficit = np.maximum(0.0, floor - np.asarray(lowest, dtype=np.float64))
    if not deficit.any():
        return deficit
    w = max(1, int(np.ceil(2 * sigma)))
    padded = np.pad(deficit, w, mode="edge")
    widened = np.lib.stride_tricks.sliding_window_view(padded, 2 * w + 1).max(axis=1)
    return np.maximum(gaussian_lowpass(widened, sigma), deficit)


def foot_heights(rig: CharacterRig, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(K, feet) lowest world z of each foot's box corners."""
    out = []
    for link, corners in sorted(rig.foot_corners.items()):
        world = pos[:, link, None] + quat_rotate(rot[:, link, None], corners)
        out.append(world[..., 2].min(axis=1))
    return np.stack(out, axis=1)


def leg_length(points: np.ndarray, chain: list[int]) -> float:
    return float(sum(np.linalg.norm(points[b] - points[a]) for a, b in zip(chain[:-1], chain[1:])))


def _scale(mocap: Mocap, rig: CharacterRig, jmap: dict[str, str]) -> float:
    src_rest = rest_positions(mocap.parents, mocap.offsets)
    char_pos, _ = rig.rest_pose()
    ratios = []
    for side in "lr":
        chain = [f"{side}hip", f"{side}knee", f"{side}ankle"]
        src = leg_length(src_rest, [mocap.joint_index(jmap[c]) for c in chain])
        char = leg_length(char_pos, [rig.link_index(c) for c in chain])
        if src <= 0:
            raise MotionError(mocap.source, "the source legs have zero length")
        ratios.append(char / src)
    return float(np.mean(ratios))


def retarget(
    mocap: Mocap,
    rig: CharacterRig | None = None,
    *,
    joint_map: dict[str, str] | str | Path | None = None,
    config: MotionConfig = MotionConfig(),
    name: str | None = None,
) -> tuple[Clip, RetargetReport]:
    """Retarget ``mocap`` onto ``rig`` (default: the boxer). ``joint_map``: overrides, as a dict
    ``{character link: source joint}`` or a TOML file with a ``[joints]`` table."""
    rig = rig or load_rig()
    if not np.allclose(rig.axes[rig.joint_links], np.eye(3)):
        raise AssetError(rig.path, "retargeting needs 3-DoF joints about the joint frame's X, Y, Z axes")
    overrides, where = joint_map, "joint map"
    if isinstance(joint_map, (str, Path)):
        overrides, where = load_joint_map(joint_map), str(joint_map)
    required = ("root",) + rig.joint_names + HIP_PAIR
    jmap = resolve_joint_map(mocap.joint_names, mocap.source, rig.link_names, tuple(dict.fromkeys(required)),
                             overrides, where)

    links = [rig.link_index(k) for k in jmap]
    src_rot, src_root = resample(mocap, [mocap.joint_index(jmap[rig.link_names[j]]) for j in links], config.fps,
                                 config.smooth_s)
    frames = len(src_root)
    own = is_own_skeleton(mocap, rig)
    if own:  # warpduel's own export: its joints' global rotations are the links' world rotations
        align = {j: np.array([0.0, 0.0, 0.0, 1.0]) for j in links}
    else:
        align = rest_alignment(mocap, rig, jmap, {j: src_rot[:, i] for i, j in enumerate(links)})
    g = character_globals(rig, {j: quat_mul(src_rot[:, i], align[j]) for i, j in enumerate(links)}, frames)

    lower, upper = rig.lower, rig.upper
    angles = euler_xyz_continuous(joint_rotations(rig, g), lower, upper, gimbal_epsilon=config.gimbal_epsilon,
                                  switch_gain=config.branch_switch_gain)
    # a bout's own motion is kept as simulated: its joints pass their limits by the limits' give
    clipped = np.clip(angles, lower, upper) if config.clip_to_limits and not own else angles
    excess = np.abs(clipped - angles)
    at_limit = excess > config.limit_tolerance

    # Root link pose -> free-joint coordinates: X_j = X_p^-1 X_wc X_c.
    scale = _scale(mocap, rig, jmap)
    root_rot = g[:, 0]
    root_pos = scale * src_root
    xc_p, xc_q = rig.child_pos[0], rig.child_rot[0]
    j_pos = root_pos + quat_rotate(root_rot, xc_p)
    j_rot = quat_mul(root_rot, xc_q)
    inv_p = quat_conj(rig.parent_rot[0])
    j_pos = quat_rotate(inv_p, j_pos - rig.parent_pos[0])
    j_rot = make_continuous(quat_mul(inv_p, j_rot))

    q = np.concatenate([j_pos, j_rot, clipped.reshape(frames, -1)], axis=1)
    pos, rot, _, _ = forward_kinematics(rig, q)
    lowest = foot_heights(rig, pos, rot).min(axis=1)
    # a bout of the character stands where the physics put it: lifting it would move every frame
    shift = 0.0 if own else config.ground_clearance - float(np.percentile(lowest, config.ground_percentile))
    # the frames whose feet the rigid shift leaves deeper than the floor tolerance: lifted as well,
    # smoothly (a foot through the floor is a pose the physics cannot follow)
    lift = np.zeros(frames) if own else floor_lift(lowest + shift, config.ground_clearance - config.floor_tolerance,
                                                   sigma=config.fps * config.floor_lift_s)
    # The root joint frame may be rotated; lift along world Z expressed in it.
    q[:, 0:3] += quat_rotate(inv_p, UP * (shift + lift)[:, None])

    dt = 1.0 / config.fps
    world_rot = quat_mul(rig.parent_rot[0], q[:, 3:7])
    com = pos[:, 0] + quat_rotate(rot[:, 0], rig.body_com[0])  # root COM (the shift moves it rigidly)
    com = com + UP * lift[:, None]  # the frames lifted off the floor move it
    v_com = quat_rotate(inv_p, finite_difference(com, dt))
    w = quat_rotate(inv_p, angular_velocity(world_rot, dt))
    qd = np.concatenate([v_com, w, finite_difference(clipped, dt).reshape(frames, -1)], axis=1)

    names = rig.joint_names
    report = RetargetReport(
        source=mocap.source,
        frames=frames,
        fps=config.fps,
        joint_map=dict(jmap),
        scale=scale,
        ground_shift=shift,
        limit_frames={n: int(at_limit[:, i].any(axis=1).sum()) for i, n in enumerate(names)},
        limit_values=int(at_limit.sum()),
        max_limit_excess=float(excess.max(initial=0.0)),
    )
    clip = Clip(
        name=name or Path(mocap.source).stem,
        fps=config.fps,
        joint_q=q,
        joint_qd=qd,
        joint_names=names,
        source=mocap.source,
        mirrored=False,
        info={"retarget": asdict(report)},
    )
    return clip, report
