"""The body's own frame: forward, left and up found from the robot in its reference pose, not read
from the axes its description happens to give its base (``learner_axes: found``, the default).

ROS-free. A description need not follow REP 103 (x forward, y left, z up): iCub's base has x
backward, ERD's human model is y up, a quadruped may be described y forward. The frame is found
from the body's limbs (the branches of movable joints that hang from a branching frame), with
these cues, each a property of the body and so turned with it:

1. **Up: the legs.** The support limbs are the alike limbs (as many joints at the same distances)
   that hang from the trunk and end farthest from the root (legs, not arms or fingers). Up runs
   from their last joints (ankles) to their first (hips). Where the legs are too short for that,
   from their tips to the root (an ant bending its legs down at the ankles); where the tips lie
   level with the root, along the legs' first joint axes if they are parallel (the ant's hips).
2. **Left: the mirror plane.** Each pair of support limbs suggests a plane between them; one whose
   reflection maps every joint onto a joint is a mirror plane, and left lies along its normal.
   Where two planes do (a quadruped whose front and hind legs are alike), forward is the trunk's
   long axis: the one along which the hips spread most.
3. **Front or back: the knees.** A leg's knee is its middle pitch joint; a biped's, flexed to the
   middle of its range, moves the foot backward. A quadruped's knees, where all of them bend the
   same way, point backward (Spot, Unitree's, the Mini Cheetah): flexed, they move the feet
   forward. Where they bend opposite ways (ANYmal's), or where no range is given, the body is the
   same seen from either end, and forward keeps the side of the file's x axis (y where x is not
   across up).

Alike far limbs that hinge about no left line are arms on a mount, not legs (Baxter): up along
their first joints' axes, away from the mount; left from their mirror plane; front the way they
reach. A body with no alike limbs on its trunk (a serial arm): up along its first joint's axis, away
from its mount (or, where that joint sits on the mount, towards the joints next down the chain);
forward the way it reaches farthest, or across the mirror plane of two alike arms further out (an
upper body on a waist). Where the body gives no cue (a planar base, a cart,
the ant's four legs at right angles), the file's axis is kept and :attr:`BodyFrame.cues` says
``file``. The result is always a proper rotation: left is up x forward, never a mirror image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.kinematics import MOVABLE_TYPES, Configuration, KinematicChain

FloatArray = NDArray[np.float64]

#: Two limbs are alike when their sorted joint distances differ by less than this, in units of reach.
ALIKE_TOLERANCE = 0.05
#: A plane is a mirror plane when reflecting the joints moves each this close to a joint (of reach).
MIRROR_TOLERANCE = 0.03
#: The tips must lie this far below the root (of reach) for the feet to say where up is.
SUPPORT_DROP = 0.1
#: The long axis must be this much longer than the other for the trunk to say where forward is.
LONG_AXIS_RATIO = 1.1


@dataclass(frozen=True)
class BodyFrame:
    """The frame found for one body.

    :param rotation: A (3, 3) with rows forward, left, up in the description's base frame:
        ``A @ v`` turns a base-frame vector into the body frame (as :func:`axes_rotation` does).
    :param cues: which cue set each axis: keys ``up``, ``forward`` (the line) and ``front`` (its
        sign); ``file`` where the body gave none and the description's axis was kept.
    """

    rotation: FloatArray
    cues: dict[str, str] = field(default_factory=dict)

    @property
    def decided(self) -> bool:
        """Whether every axis was found from the body (no ``file`` cue)."""
        return "file" not in self.cues.values()


def axes_text(rotation: FloatArray) -> str:
    """``A``'s rows in the description's base frame: 'forward -x, left -y, up +z' where each is an
    axis of the file, else the vector."""
    out = []
    for name, row in zip(("forward", "left", "up"), np.asarray(rotation), strict=True):
        k = int(np.abs(row).argmax())
        if abs(abs(float(row[k])) - 1.0) < 1e-3:
            out.append(f"{name} {'+' if row[k] > 0 else '-'}{'xyz'[k]}")
        else:
            out.append(f"{name} ({', '.join(f'{v:.3f}' for v in row)})")
    return ", ".join(out)


def cues_text(cues: dict[str, str]) -> str:
    """'up from legs, forward from mirror plane, front from knees' (or that the axes were named)."""
    if set(cues.values()) == {"named"}:
        return "the axes named by learner_axes/expert_axes"
    return ", ".join(f"{axis} from {cue}" for axis, cue in cues.items())


def _norm(v: FloatArray) -> FloatArray:
    """Euclidean length along the last axis (np.linalg.norm's checks cost more than the sum here)."""
    return np.asarray(np.sqrt((v * v).sum(axis=-1)), dtype=np.float64)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b for two 3-vectors (np.cross's broadcasting costs more than the product here)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass
class _Limb:
    attach: int  # the branching frame it hangs from
    joints: list[int]  # its movable frames
    tip: int  # its frame farthest from the attachment
    signature: FloatArray  # sorted distances of its joints and tip from the attachment


def find_body_frame(
    graph: EmbodimentGraph, q_ref: Configuration | None = None, *, frames: FloatArray | None = None
) -> BodyFrame:
    """Forward, left and up of ``graph``'s body in its reference pose ``q_ref`` (module docstring).

    :param frames: the chain's frame poses at ``q_ref`` where the caller has them already.
    """
    chain = graph.chain
    if frames is None:
        q = np.zeros(chain.n_joints) if q_ref is None else chain.as_array(q_ref, where="reference pose")
        frames = chain.poses(q)
    pos = frames[:, :3, 3]
    if graph.base.kind == "planar":
        return BodyFrame(np.eye(3), {"up": "file", "forward": "file", "front": "file"})
    base_joints = set(graph.base.joints)
    movable = [
        k
        for k in range(chain.n_nodes)
        if chain.types[k] in MOVABLE_TYPES and chain.node_names[k] not in base_joints
    ]
    if not movable:
        return BodyFrame(np.eye(3), {"up": "file", "forward": "file", "front": "file"})
    root = int(np.flatnonzero(chain.parents < 0)[0])
    reach = max(float(np.max(_norm(pos - pos[root]))), 1e-9)
    limbs = _limbs(chain, movable, pos, reach)
    skeleton = pos[sorted({*movable, *(limb.tip for limb in limbs)})]
    # The limbs that can carry the body hang from its trunk (no movable joint above them): a
    # gripper's alike fingers are not legs.
    moving = set(movable)
    trunk = [
        g for g in _alike_groups(limbs) if not _has_movable_above(limbs[g[0]].attach, chain.parents, moving)
    ]
    if not trunk:
        if chain.types[movable[0]] == "prismatic":  # a cart or slider: nothing to turn by
            return BodyFrame(np.eye(3), {"up": "file", "forward": "file", "front": "file"})
        return _arm_frame(chain, frames, movable, pos, root, skeleton, limbs, reach)

    from_root = _norm(pos - pos[root])
    support = max(trunk, key=lambda g: float(from_root[[limbs[i].tip for i in g]].mean()))
    # Up along the legs, from their last joints (ankles) to their first (hips), where they are
    # long enough: past the ankle a foot points forward and would tilt it. Else from the tips to
    # the root (an ant whose legs spread from the torso and bend down at the ankle).
    legs = np.mean([pos[limbs[i].joints[0]] - pos[limbs[i].joints[-1]] for i in support], axis=0)
    feet = pos[root] - np.mean([pos[limbs[i].tip] for i in support], axis=0)
    cues: dict[str, str] = {}
    # Only the support limbs suggest mirror planes: a flat body is mirrored by its own plane too,
    # and a pair of fingers would suggest that one.
    candidates = _mirror_normals(limbs, [support], pos, skeleton, reach)
    far = float(from_root[[limb.tip for limb in limbs]].max())
    legged = float(from_root[[limbs[i].tip for i in support]].mean()) >= 0.8 * far
    long_enough = _norm(legs) >= SUPPORT_DROP * reach or _norm(feet) >= SUPPORT_DROP * reach
    if legged and long_enough and not _has_knees(chain, frames, [limbs[i] for i in support], candidates):
        # Alike far limbs that hinge about no left line are arms on a mount (Baxter), not legs.
        return _arms_on_trunk_frame(chain, frames, [limbs[i] for i in support], candidates, pos, root, reach)
    if not legged:  # the alike limbs are not the body's far ends (a dolphin's flippers): no feet
        up, cues["up"] = np.array([0.0, 0.0, 1.0]), "file"
    elif _norm(legs) >= SUPPORT_DROP * reach:
        up = legs / _norm(legs)
        cues["up"] = "legs"
    elif _norm(feet) >= SUPPORT_DROP * reach:
        up = feet / _norm(feet)
        cues["up"] = "feet"
    else:
        up, cues["up"] = _first_axis_up(chain, frames, [limbs[i].joints[0] for i in support])
    # Mirror planes are vertical: their normals lie across up.
    candidates = [n for n in candidates if abs(float(n @ up)) < 0.3]
    forward_line: FloatArray | None = None
    if len(candidates) == 1:
        left_line = candidates[0]
        if cues["up"] in ("legs", "feet"):
            up = _across(up, left_line)  # up from the legs, turned into the mirror plane
        forward_line = _cross(left_line, up)
        cues["forward"] = "mirror plane"
    elif len(candidates) > 1:
        forward_line = _long_axis(candidates, up, pos, support, limbs)
        if forward_line is not None:
            cues["forward"] = "trunk long axis"
    if forward_line is None:
        forward_line = _file_forward(up)
        cues["forward"] = "file"
    forward = _across(forward_line, up)
    sign = _knee_sign(chain, frames, [limbs[i] for i in support], forward, up, reach)
    if sign:
        cues["front"] = "knees"
    else:
        sign = _file_sign(forward)
        cues["front"] = "file"
    forward = sign * forward
    return BodyFrame(np.stack([forward, _cross(up, forward), up]), cues)


# -------------------------------------------------------------------- limbs
def _limbs(chain: KinematicChain, movable: list[int], pos: FloatArray, reach: float) -> list[_Limb]:
    """Every branch that holds movable joints and hangs from a frame with two or more such branches
    (or from the root): the legs from a pelvis, the arms from a chest."""
    parents = chain.parents.tolist()  # Python ints: this walks every frame, numpy scalars are slow
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for k, p in enumerate(parents):
        if p >= 0:
            children[p].append(k)
    is_movable = np.zeros(n, dtype=bool)
    is_movable[movable] = True
    holds = is_movable.tolist()  # whether its subtree holds a movable joint
    for k in range(n - 1, -1, -1):  # parents come first, so children are done before their parent
        if holds[k] and parents[k] >= 0:
            holds[parents[k]] = True
    # Preorder: each subtree is one slice of it, from the frame to the end of its descendants.
    order: list[int] = []
    start, end = [0] * n, [0] * n
    stack = [k for k in range(n) if parents[k] < 0][::-1]
    while stack:
        k = stack.pop()
        if k < 0:
            end[~k] = len(order)
            continue
        start[k] = len(order)
        order.append(k)
        stack.append(~k)
        stack.extend(reversed(children[k]))
    preorder = np.asarray(order, dtype=np.intp)
    hanging = [
        (k, c)
        for k in range(n)
        if len(branches := [c for c in children[k] if holds[c]]) >= 2 or parents[k] < 0
        for c in branches
    ]
    if not hanging:
        return []
    # All limbs at once, in preorder columns: row l is limb l's distances from where it hangs,
    # masked to its subtree's slice (its members), its movable joints and its bodies.
    attach = np.array([k for k, _ in hanging], dtype=np.intp)
    column = np.arange(n)
    first = np.array([start[c] for _, c in hanging])[:, None]
    last = np.array([end[c] for _, c in hanging])[:, None]
    members = (column >= first) & (column < last)
    joints = members & is_movable[preorder]
    bodies = members & np.asarray(chain.bodies, dtype=bool)[preorder]
    bodiless = ~bodies.any(axis=1)
    bodies[bodiless] = members[bodiless]  # no body: any member can be the tip
    dist = _norm(pos[preorder][None, :, :] - pos[attach][:, None, :])
    tip_column = np.argmax(np.where(bodies, dist, -np.inf), axis=1)  # the first farthest
    rows = np.arange(len(hanging))
    # Each signature: its joints' distances and its tip's, sorted (the unused places sort last).
    places = np.concatenate([np.where(joints, dist, np.inf), dist[rows, tip_column][:, None]], axis=1)
    signatures = np.sort(places, axis=1) / reach
    counts = (joints.sum(axis=1) + 1).tolist()
    tips = preorder[tip_column].tolist()
    return [
        _Limb(int(attach[r]), preorder[joints[r]].tolist(), tips[r], signatures[r, : counts[r]])
        for r in range(len(hanging))
    ]


def _has_movable_above(k: int, parents: NDArray[np.intp], moving: set[int]) -> bool:
    """Whether frame k or one of its ancestors is a movable joint."""
    while k >= 0:
        if k in moving:
            return True
        k = int(parents[k])
    return False


def _alike_groups(limbs: list[_Limb]) -> list[list[int]]:
    """Groups (two or more) of limbs hanging from one frame that are alike: as many joints, at the
    same distances from where they hang."""
    groups: list[list[int]] = []
    taken: set[int] = set()
    for i, a in enumerate(limbs):
        if i in taken:
            continue
        group = [i]
        for j in range(i + 1, len(limbs)):
            b = limbs[j]
            if (
                j not in taken
                and b.attach == a.attach
                and len(b.signature) == len(a.signature)
                and float(np.max(np.abs(b.signature - a.signature))) < ALIKE_TOLERANCE
            ):
                group.append(j)
        if len(group) > 1:
            groups.append(group)
            taken.update(group)
    return groups


def _mirror_normals(
    limbs: list[_Limb], groups: list[list[int]], pos: FloatArray, skeleton: FloatArray, reach: float
) -> list[FloatArray]:
    """The normals of the planes that alike limbs suggest and whose reflection maps the skeleton
    onto itself (one per plane, best first)."""
    centre = skeleton.mean(axis=0)
    found: list[tuple[float, FloatArray]] = []
    for group in groups:
        for a in group:
            for b in group:
                if b <= a:
                    continue
                d = _limb_centre(limbs[a], pos) - _limb_centre(limbs[b], pos)
                if _norm(d) < 1e-6 * reach:
                    continue
                n = d / _norm(d)
                if any(abs(float(n @ m)) > 0.99 for _, m in found):
                    continue
                mirrored = skeleton - 2.0 * np.outer((skeleton - centre) @ n, n)
                gaps = _norm(mirrored[:, None, :] - skeleton[None, :, :]).min(axis=1)
                residual = float(gaps.mean()) / reach
                if residual < MIRROR_TOLERANCE:
                    found.append((residual, n))
    return [n for _, n in sorted(found, key=lambda t: t[0])]


def _limb_centre(limb: _Limb, pos: FloatArray) -> FloatArray:
    return np.asarray(pos[[*limb.joints, limb.tip]].mean(axis=0), dtype=np.float64)


# -------------------------------------------------------------------- axes
def _across(v: FloatArray, normal: FloatArray) -> FloatArray:
    """v with its component along ``normal`` removed, unit length."""
    n = normal / _norm(normal)
    w = v - (v @ n) * n
    return np.asarray(w / _norm(w), dtype=np.float64)


def _first_axis_up(chain: KinematicChain, frames: FloatArray, firsts: list[int]) -> tuple[FloatArray, str]:
    """Up from the support limbs' first joint axes where they are parallel (the ant's hips), with
    the sign of the file's z; else the file's z."""
    axis = _parallel_axis(chain, frames, firsts)
    if axis is not None:
        return (axis if axis[2] >= 0 else -axis), "first joints"
    return np.array([0.0, 0.0, 1.0]), "file"


def _parallel_axis(chain: KinematicChain, frames: FloatArray, joints: list[int]) -> FloatArray | None:
    """The joints' common axis line (unit, the first joint's sign) where all of them are parallel
    to within about 18 degrees; None where they are not."""
    axes = np.stack([frames[k, :3, :3] @ chain.axes[k] for k in joints])
    ref = axes[0] / _norm(axes[0])
    if all(abs(float(a @ ref)) > 0.95 * _norm(a) for a in axes):
        return np.asarray(ref, dtype=np.float64)
    return None


def _long_axis(
    candidates: list[FloatArray],
    up: FloatArray,
    pos: FloatArray,
    support: list[int],
    limbs: list[_Limb],
) -> FloatArray | None:
    """Of the mirror planes' normals, the one along which the support limbs hang farthest apart
    (a quadruped's trunk is longer than it is wide); None where no normal is clearly the longest."""
    hips = np.stack([pos[limbs[i].joints[0]] for i in support])
    spreads = []
    for n in candidates:
        line = _across(n, up)
        along = hips @ line
        spreads.append(float(along.max() - along.min()))
    order = np.argsort(spreads)[::-1]
    if len(order) > 1 and spreads[order[0]] < LONG_AXIS_RATIO * spreads[order[1]]:
        return None
    return _across(candidates[int(order[0])], up)


def _file_forward(up: FloatArray) -> FloatArray:
    """The file's x axis across up (its y where x is nearly up)."""
    for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        if abs(float(axis @ up)) < 0.9:
            return _across(axis, up)
    return _across(np.array([0.0, 0.0, 1.0]), up)


def _file_sign(forward: FloatArray) -> float:
    """+1 where ``forward`` points to the file's +x side (+y where it lies across x)."""
    for c in (0, 1, 2):
        if abs(float(forward[c])) > 0.3:
            return 1.0 if forward[c] > 0 else -1.0
    return 1.0


def _knee_sign(
    chain: KinematicChain,
    frames: FloatArray,
    legs: list[_Limb],
    forward: FloatArray,
    up: FloatArray,
    reach: float,
) -> float:
    """+1 or -1: the side of ``forward`` that is the front, by the knees (0: they do not decide).

    A leg's knee is its middle pitch joint: of the revolute joints that turn about the left line
    (forward x up), the one farthest from both the hip and the foot. Flexed to the middle of its
    range, it moves the foot:

    - two legs (a biped): backward, as a person's knees do;
    - four or more: forward, where every leg's knee moves its foot the same way (all the knees
      point backward, as on Spot, Unitree's and the MIT Mini Cheetah). Where they bend opposite
      ways (ANYmal's front and hind legs point their knees at each other), the legs are the same
      seen from either end, and nothing is decided.

    A knee with no range, or one whose middle is straight, says nothing."""
    moves = [_knee_move(chain, frames, leg, forward, up, reach) for leg in legs]
    if len(legs) == 2:
        moved = sum(m for m in moves if m is not None)
        if abs(moved) < 0.05 * reach:
            return 0.0
        return -1.0 if moved > 0 else 1.0
    if len(legs) < 4 or any(m is None or abs(m) < 0.05 * reach for m in moves):
        return 0.0
    signs = {m > 0 for m in moves if m is not None}
    if len(signs) > 1:
        return 0.0
    return 1.0 if signs == {True} else -1.0


def _knee_move(
    chain: KinematicChain,
    frames: FloatArray,
    leg: _Limb,
    forward: FloatArray,
    up: FloatArray,
    reach: float,
) -> float | None:
    """How far along ``forward`` the leg's knee, flexed to the middle of its range, moves the foot
    (None: no knee, or one with no range)."""
    left = _cross(up, forward)
    hip, foot = frames[leg.joints[0], :3, 3], frames[leg.tip, :3, 3]
    best, knee = -1.0, -1
    for k in leg.joints:
        axis = frames[k, :3, :3] @ chain.axes[k]
        if chain.types[k] != "revolute" or abs(float(axis @ left)) < 0.9:
            continue  # not a pitch joint (one that turns about the left line)
        here = frames[k, :3, 3]
        middle = min(float(_norm(here - hip)), float(_norm(here - foot)))
        if middle > best:
            best, knee = middle, k
    if knee < 0 or chain.limits[knee] is None or best < 0.05 * reach:
        return None
    lo, hi = chain.limits[knee]  # type: ignore[misc]
    axis = frames[knee, :3, :3] @ chain.axes[knee]
    lever = foot - frames[knee, :3, 3]
    return float(_rotate(lever, axis, 0.5 * (lo + hi)) @ forward - lever @ forward)


def _rotate(v: FloatArray, axis: FloatArray, angle: float) -> FloatArray:
    """v turned by ``angle`` about the unit ``axis`` (Rodrigues)."""
    a = axis / _norm(axis)
    return np.asarray(
        v * np.cos(angle) + _cross(a, v) * np.sin(angle) + a * (a @ v) * (1 - np.cos(angle)),
        dtype=np.float64,
    )


def _has_knees(
    chain: KinematicChain, frames: FloatArray, legs: list[_Limb], normals: list[FloatArray]
) -> bool:
    """Whether every leg has a hinge about the left line of one of the mirror planes (a knee, a hip
    or ankle pitch): legs do, an arm held out from a mount need not. True where no plane says."""
    if not normals:
        return True
    for leg in legs:
        axes = [frames[k, :3, :3] @ chain.axes[k] for k in leg.joints if chain.types[k] == "revolute"]
        if not any(abs(float(a @ n)) > 0.9 * _norm(a) for a in axes for n in normals):
            return False
    return True


def _arms_on_trunk_frame(
    chain: KinematicChain,
    frames: FloatArray,
    arms: list[_Limb],
    normals: list[FloatArray],
    pos: FloatArray,
    root: int,
    reach: float,
) -> BodyFrame:
    """Alike arms on a mount (Baxter): up along their first joints' axes where those are parallel,
    away from the mount; left from their mirror plane; front the way they reach."""
    firsts = [arm.joints[0] for arm in arms]
    axis = _parallel_axis(chain, frames, firsts)
    rise = pos[firsts].mean(axis=0) - pos[root]
    cues: dict[str, str] = {}
    if axis is not None and abs(float(rise @ axis)) > 1e-6 * reach:
        up = axis if rise @ axis > 0 else -axis
        cues["up"] = "first joints"
    else:
        up, cues["up"] = np.array([0.0, 0.0, 1.0]), "file"
    forward, cues["forward"], cues["front"] = _mirrored_forward(arms, normals, pos, up, reach)
    return BodyFrame(np.stack([forward, _cross(up, forward), up]), cues)


def _mirrored_forward(
    arms: list[_Limb], normals: list[FloatArray], pos: FloatArray, up: FloatArray, reach: float
) -> tuple[FloatArray, str, str]:
    """Forward across the mirror plane of alike arms (the first plane across up), towards where
    they reach; the file's where no plane is across up or the arms reach neither way."""
    across = [n for n in normals if abs(float(n @ up)) < 0.3]
    if not across:
        forward = _file_forward(up)
        return _file_sign(forward) * forward, "file", "file"
    forward = _across(_cross(across[0], up), up)
    out = float(np.mean([(pos[arm.tip] - pos[arm.attach]) @ forward for arm in arms]))
    if abs(out) >= 0.05 * reach:
        return (1.0 if out > 0 else -1.0) * forward, "mirror plane", "reach"
    return _file_sign(forward) * forward, "mirror plane", "file"


def _arm_frame(
    chain: KinematicChain,
    frames: FloatArray,
    movable: list[int],
    pos: FloatArray,
    root: int,
    skeleton: FloatArray,
    limbs: list[_Limb],
    reach: float,
) -> BodyFrame:
    """A body with no alike limbs on its trunk (a serial arm): up along its first joint's axis, away
    from its mount (the root) or else towards the rest of the arm; forward the way the arm reaches
    farthest across up. Two alike long limbs further out (the arms of an upper body on a waist)
    give forward by their mirror plane instead, as on a trunk."""
    first = movable[0]
    axis = frames[first, :3, :3] @ chain.axes[first]
    up = axis / _norm(axis)
    rise = pos[first] - pos[root]
    if abs(float(rise @ up)) < 1e-6:
        rise = _next_joints_rise(chain, movable, pos, first, up)
    cues = {"up": "first joint"}
    if abs(float(rise @ up)) > 1e-6:
        up = up if rise @ up > 0 else -up
    else:
        up = up if up[2] >= 0 else -up
        cues["up"] = "file"
    arms = _long_alike_pair(limbs, reach)
    if arms and cues["up"] == "first joint":
        normals = _mirror_normals(limbs, [arms], pos, skeleton, reach)
        forward, forward_cue, front_cue = _mirrored_forward([limbs[i] for i in arms], normals, pos, up, reach)
        if forward_cue != "file":
            cues["forward"], cues["front"] = forward_cue, front_cue
            return BodyFrame(np.stack([forward, _cross(up, forward), up]), cues)
    reach_out = skeleton - pos[first]
    across = reach_out - np.outer(reach_out @ up, up)
    far = across[int(np.argmax(_norm(across)))]
    if _norm(far) > 1e-6:
        forward = far / _norm(far)
        cues["forward"] = cues["front"] = "reach"
    else:
        forward = _file_forward(up)
        cues["forward"] = cues["front"] = "file"
    return BodyFrame(np.stack([forward, _cross(up, forward), up]), cues)


def _next_joints_rise(
    chain: KinematicChain, movable: list[int], pos: FloatArray, first: int, up: FloatArray
) -> FloatArray:
    """Where the joints below ``first`` lie from it, for a first joint that sits on its mount: the
    mean offset of the nearest of them (in joints down the chain) that leave its plane. Nearest, so
    that many finger joints at the hands do not outvote the neck and shoulders above a waist."""
    hops: dict[int, list[int]] = {}
    moving = set(movable)
    for k in movable:
        n, j = 0, k
        while j >= 0 and j != first:
            j = int(chain.parents[j])
            n += j in moving
        if j == first and k != first:
            hops.setdefault(n, []).append(k)
    for n in sorted(hops):
        offset = pos[hops[n]].mean(axis=0) - pos[first]
        if abs(float(offset @ up)) > 1e-6:
            return np.asarray(offset, dtype=np.float64)
    return np.zeros(3)


def _long_alike_pair(limbs: list[_Limb], reach: float) -> list[int]:
    """The first two alike limbs that are each at least a quarter of the body's reach long: arms,
    not a gripper's fingers. Empty where there are none."""
    for group in _alike_groups(limbs):
        if len(group) == 2 and all(float(limbs[i].signature.max()) >= 0.25 for i in group):
            return group
    return []
