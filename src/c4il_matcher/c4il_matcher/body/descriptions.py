"""Robot descriptions read into kinematic trees: URDF and MJCF -> :class:`JointSpec` frames.

The frames are every joint of the description, fixed ones included, parents first; which of them
become graph nodes is :mod:`c4il_matcher.body.graph`'s node rule.

Descriptions. URDF (parsed by yourdfpy, validated here: one root link, a tree, known joint types)
and MJCF (compiled by MuJoCo). In MJCF a body without joints is a fixed joint (a node named after
the body), sites are fixed nodes, and a leaf body without a site gets an end-point node
``<body>_end`` at the far end of its longest capsule/cylinder geom. MJCF names are unique per
element kind only: a body or site whose name is taken by a joint gets a ``_body`` / ``_site``
suffix (joint names are kept exactly, they are what ``JointState`` messages carry). Where the root
link (URDF) or the world (MJCF) carries more than one joint, a fixed root node named after it
joins them, so the graph is always one tree.
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from c4il_matcher.body.kinematics import MOVABLE_TYPES, JointSpec
from c4il_matcher.errors import RobotDescriptionError

FloatArray = NDArray[np.float64]

_URDF_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}


def unique_name(name: str, taken: Sequence[str]) -> str:
    """``name``, or the first of ``name_1``, ``name_2`` ... not in ``taken``."""
    out, i = name, 1
    while out in taken:
        out, i = f"{name}_{i}", i + 1
    return out


# -------------------------------------------------------------------- URDF
def urdf_joint_specs(xml: str, source: str = "<string>") -> tuple[str, list[JointSpec], str]:
    """A URDF document's robot name, its frames (every joint, parents first) and its root link.

    :raises RobotDescriptionError: naming the problem (malformed XML, an unknown joint type, a
        non-finite origin, not one tree, a zero axis...).
    """
    import yourdfpy

    root = urdf_root(xml, source)
    if not (root.get("name") or "").strip():
        raise RobotDescriptionError(
            f'{source}: the <robot> element has no name; a URDF starts with <robot name="...">'
        )
    # yourdfpy accepts unknown joint types silently: check them first, by name.
    # (Direct children only: <transmission> also holds <joint> elements, without a type.)
    for j in root.findall("joint"):
        if j.get("type") not in _URDF_TYPES:
            raise RobotDescriptionError(
                f"{source}: joint {j.get('name')!r} has unknown type {j.get('type')!r}; "
                f"expected one of {sorted(_URDF_TYPES - {'planar'})}"
            )
        _check_origin(j, source)
    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(xml.encode("utf-8")), build_scene_graph=False, load_meshes=False
        )
    except Exception as exc:  # yourdfpy raises many kinds; the message is what matters
        raise RobotDescriptionError(f"{source}: yourdfpy could not parse the URDF ({exc})") from exc
    robot = model.robot
    specs, root_link = _urdf_joints(robot, source)
    if not specs:
        raise RobotDescriptionError(
            f"{source}: robot {robot.name!r} has no joints; an embodiment graph needs at least one "
            f"<joint> between two <link>s (it has the links {[link.name for link in robot.links]})"
        )
    return robot.name or "robot", specs, root_link


def _check_origin(joint: ET.Element, source: str) -> None:
    """A joint's ``<origin xyz rpy>`` must be finite: yourdfpy reads "nan" and "inf" as numbers, and
    they would give non-finite poses and edge lengths (and a solver failing far from the cause)."""
    origin = joint.find("origin")
    if origin is None:
        return
    for attr in ("xyz", "rpy"):
        text = origin.get(attr)
        if text is None:
            continue
        try:
            values = [float(v) for v in text.split()]
        except ValueError:
            continue  # not numbers at all: yourdfpy's parse error says so
        if not all(math.isfinite(v) for v in values):
            raise RobotDescriptionError(
                f"{source}: joint {joint.get('name')!r} has a non-finite <origin {attr}={text!r}>; "
                "expected finite numbers"
            )


def urdf_root(xml: str, source: str = "<string>") -> ET.Element:
    """The parsed ``<robot>`` element of a URDF document; :class:`RobotDescriptionError` otherwise."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"{source}: malformed XML ({exc}); expected a URDF document") from exc
    if root.tag != "robot":
        raise RobotDescriptionError(f"{source}: root element is <{root.tag}>; a URDF starts with <robot>")
    return root


def _urdf_joints(robot: Any, source: str) -> tuple[list[JointSpec], str]:
    links = [link.name for link in robot.links]
    links_by_name = {link.name: link for link in robot.links}
    link_set = set(links)
    joints = list(robot.joints)
    if not links:
        raise RobotDescriptionError(
            f"{source}: the robot has no links and no joints; expected a tree of links"
        )
    # Checked before the tree walk, which would otherwise report a repeated name as a cycle.
    for kind, names in (("link", links), ("joint", [j.name for j in joints])):
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise RobotDescriptionError(
                f"{source}: duplicate {kind} name{'s' if len(dupes) > 1 else ''} "
                f"{', '.join(repr(n) for n in dupes)}; each {kind} needs its own name"
            )
    child_of: dict[str, str] = {}
    for j in joints:
        if j.type == "planar":
            raise RobotDescriptionError(
                f"{source}: joint {j.name!r} has type 'planar', which the correspondence core does not "
                "support; expected revolute, continuous, prismatic, fixed or floating"
            )
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in link_set:
                raise RobotDescriptionError(
                    f"{source}: joint {j.name!r} names {role} link {link!r}, which does not exist"
                )
        if j.child in child_of:
            raise RobotDescriptionError(
                f"{source}: link {j.child!r} is the child of two joints ({child_of[j.child]!r} and "
                f"{j.name!r}); a URDF must be a tree"
            )
        child_of[j.child] = j.name
    roots = [link for link in links if link not in child_of]
    if not roots:
        raise RobotDescriptionError(
            f"{source}: every link has a parent joint, so the joints form a cycle; expected one root link"
        )
    if len(roots) > 1:
        raise RobotDescriptionError(
            f"{source}: {len(roots)} root links {roots} (links that no joint has as child); "
            "expected exactly one"
        )
    children: dict[str, list[Any]] = {link: [] for link in links}
    for j in joints:
        children[j.parent].append(j)

    specs: list[JointSpec] = []
    root_link = roots[0]
    top = children[root_link]
    # More than one joint on the root link: a fixed node for the root link joins them into one tree.
    base_index = -1
    if len(top) > 1:
        # URDF keeps link and joint names apart; the graph's frames share one namespace.
        base = unique_name(root_link, [j.name for j in joints])
        specs.append(JointSpec(base, "base", -1, np.eye(4), np.zeros(3)))
        base_index = 0
    stack: list[tuple[Any, int]] = [(j, base_index) for j in reversed(top)]
    seen: set[str] = set()
    while stack:
        j, parent = stack.pop()
        if j.name in seen:
            raise RobotDescriptionError(f"{source}: joint {j.name!r} reached twice; the joints form a cycle")
        seen.add(j.name)
        origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=np.float64)
        jtype = "revolute" if j.type == "continuous" else j.type
        if jtype in MOVABLE_TYPES:
            norm = float(np.linalg.norm(axis))
            if not np.isfinite(norm) or norm < 1e-12:
                raise RobotDescriptionError(
                    f"{source}: joint {j.name!r} has a zero or invalid axis {axis.tolist()}"
                )
            axis = axis / norm
        specs.append(
            JointSpec(j.name, jtype, parent, origin, axis, _has_body(links_by_name[j.child]), _urdf_limits(j))
        )
        index = len(specs) - 1
        stack.extend((c, index) for c in reversed(children[j.child]))
    if len(seen) != len(joints):
        unreached = sorted({j.name for j in joints} - seen)
        raise RobotDescriptionError(
            f"{source}: joints {unreached} are not connected to the root link {root_link!r}"
        )
    return specs, root_link


def _has_body(link: Any) -> bool:
    """A URDF link with mass or geometry (not a bare frame)."""
    inertial = getattr(link, "inertial", None)
    mass = getattr(inertial, "mass", None) if inertial is not None else None
    return bool(
        (mass is not None and float(mass) > 0)
        or getattr(link, "visuals", None)
        or getattr(link, "collisions", None)
    )


def _urdf_limits(joint: Any) -> tuple[float, float] | None:
    """A revolute or prismatic URDF joint's (lower, upper), None where it has none or they are not
    a range (a continuous joint, lower >= upper, a value that is not finite)."""
    limit = getattr(joint, "limit", None)
    if joint.type not in ("revolute", "prismatic") or limit is None:
        return None
    lower, upper = getattr(limit, "lower", None), getattr(limit, "upper", None)
    if lower is None or upper is None:
        return None
    lo, hi = float(lower), float(upper)
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) and lo < hi else None


def _mjcf_limits(model: Any, j: int) -> tuple[float, float] | None:
    """An MJCF hinge or slide joint's range where it is ``limited``, else None."""
    if not bool(model.jnt_limited[j]):
        return None
    lo, hi = (float(v) for v in model.jnt_range[j])
    return (lo, hi) if lo < hi else None


# -------------------------------------------------------------------- MJCF
def mujoco_joint_specs(model: Any) -> list[JointSpec]:
    """A compiled ``mujoco.MjModel``'s frames (its joints, joint-less bodies and sites, parents first)."""
    import mujoco

    def obj_name(kind: Any, i: int) -> str:
        return mujoco.mj_id2name(model, kind, i) or ""

    joint_names = {obj_name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)}
    taken: set[str] = set(joint_names)

    def frame_name(name: str, suffix: str) -> str:
        # MJCF names are unique per kind: a body or site may share a joint's (or another's) name
        out = name if name not in taken else f"{name}{suffix}"
        i = 1
        while out in taken:
            out, i = f"{name}{suffix}_{i}", i + 1
        taken.add(out)
        return out

    specs: list[JointSpec] = []
    # per body: (index of its last node, transform from that node's post-motion frame to the body frame)
    frame_of_body: dict[int, tuple[int, FloatArray]] = {0: (-1, np.eye(4))}
    children: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[b]), []).append(b)

    # Several bodies on the world: a fixed root node joins them into one tree.
    if len(children.get(0, [])) > 1:
        specs.append(JointSpec(frame_name("world", "_body"), "base", -1, np.eye(4), np.zeros(3)))
        frame_of_body[0] = (0, np.eye(4))

    for b in range(1, model.nbody):  # MuJoCo numbers bodies parents-first
        parent_node, to_parent_body = frame_of_body[int(model.body_parentid[b])]
        body_tf = to_parent_body @ _pose(model.body_pos[b], model.body_quat[b])
        bname = obj_name(mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}"
        jadr, jnum = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        if jnum == 0:
            specs.append(JointSpec(frame_name(bname, "_body"), "fixed", parent_node, body_tf, np.zeros(3)))
            frame_of_body[b] = (len(specs) - 1, np.eye(4))
        else:
            offset = body_tf  # from the previous node's post frame to the body frame
            for j in range(jadr, jadr + jnum):
                jname = obj_name(mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint_{j}"
                jtype = int(model.jnt_type[j])
                anchor = _translation(model.jnt_pos[j])
                if jtype == mujoco.mjtJoint.mjJNT_HINGE:
                    kind = "revolute"
                elif jtype == mujoco.mjtJoint.mjJNT_SLIDE:
                    kind = "prismatic"
                elif jtype == mujoco.mjtJoint.mjJNT_FREE:
                    kind = "floating"
                else:
                    raise RobotDescriptionError(
                        f"MJCF joint {jname!r} is a ball joint, which the correspondence core does not "
                        "support; expected hinge, slide or free"
                    )
                axis = np.asarray(model.jnt_axis[j], dtype=np.float64)
                axis = axis / np.linalg.norm(axis)
                specs.append(
                    JointSpec(jname, kind, parent_node, offset @ anchor, axis, limits=_mjcf_limits(model, j))
                )
                parent_node = len(specs) - 1
                # MuJoCo rotates about the anchor inside the body frame: step back to the body frame.
                offset = _translation(-np.asarray(model.jnt_pos[j]))
                ref = 0.0 if kind == "floating" else float(model.qpos0[int(model.jnt_qposadr[j])])
                if ref:
                    # MuJoCo moves a hinge or slide by q - ref (ref: its value in the model's own
                    # pose), a URDF joint by q: undo ref below the joint, so that the values MuJoCo
                    # reports give MuJoCo's poses (Walker2d's and Hopper's rootz: ref 1.25).
                    offset = _joint_motion(kind, axis, -ref) @ offset
            frame_of_body[b] = (parent_node, offset)

        body_node, to_body = frame_of_body[b]
        sites = [s for s in range(model.nsite) if int(model.site_bodyid[s]) == b]
        for s in sites:
            sname = frame_name(obj_name(mujoco.mjtObj.mjOBJ_SITE, s) or f"{bname}_site_{s}", "_site")
            specs.append(
                JointSpec(
                    sname,
                    "fixed",
                    body_node,
                    to_body @ _pose(model.site_pos[s], model.site_quat[s]),
                    np.zeros(3),
                )
            )
        if b not in children and not sites:
            end = _geom_far_end(model, b)
            if end is not None:
                specs.append(
                    JointSpec(
                        frame_name(f"{bname}_end", ""),
                        "fixed",
                        body_node,
                        to_body @ _translation(end),
                        np.zeros(3),
                    )
                )
    return specs


def _geom_far_end(model: Any, body: int) -> FloatArray | None:
    """The end of the body's longest capsule or cylinder farthest from the body origin (body frame)."""
    import mujoco

    best: FloatArray | None = None
    best_len = 0.0
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) != body:
            continue
        if int(model.geom_type[g]) not in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            continue
        half = float(model.geom_size[g][1])
        axis = _quat_to_matrix(model.geom_quat[g])[:, 2]
        ends = [np.asarray(model.geom_pos[g]) + sgn * half * axis for sgn in (1.0, -1.0)]
        far = max(ends, key=lambda e: float(np.linalg.norm(e)))
        if half > best_len:
            best, best_len = far, half
    return best


def _joint_motion(kind: str, axis: FloatArray, value: float) -> FloatArray:
    """The transform of a prismatic or revolute joint at ``value`` about the unit ``axis``."""
    if kind == "prismatic":
        return _translation(axis * value)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    t = np.eye(4)
    t[:3, :3] = np.eye(3) + math.sin(value) * k + (1.0 - math.cos(value)) * (k @ k)
    return t


def _translation(xyz: ArrayLike) -> FloatArray:
    t = np.eye(4)
    t[:3, 3] = xyz
    return t


def _quat_to_matrix(quat: Sequence[float]) -> FloatArray:
    """(w, x, y, z) unit quaternion -> (3, 3) rotation matrix."""
    w, x, y, z = (float(v) for v in quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(pos: Sequence[float], quat: Sequence[float]) -> FloatArray:
    t = np.eye(4)
    t[:3, :3] = _quat_to_matrix(quat)
    t[:3, 3] = pos
    return t
