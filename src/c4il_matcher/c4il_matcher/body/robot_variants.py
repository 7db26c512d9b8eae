"""The same robot, described differently: transforms of a URDF document that keep its body.

A correspondence method should pair the joints of two descriptions of one robot however the
description is written: whatever the joints are called, in whatever order the file lists them, in
whatever unit of length, with whatever extra sensor frames, and whichever way each joint frame is
turned about its own axis. Each function here makes one such change to URDF text and returns URDF
text (parsed and written with :mod:`xml.etree.ElementTree`, so comments are dropped), for the
correspondence benchmark (``c4il bench-correspondence``) and its tests. None of them needs ROS.

Only the kinematic description is changed: joint origins, prismatic limits and the origins of the
inertial, visual and collision elements where a frame turns. Geometry and meshes are left alone.
"""

from __future__ import annotations

import math
import random
import string
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.descriptions import urdf_root
from c4il_matcher.errors import RobotDescriptionError

FloatArray = NDArray[np.float64]

#: Joint types that move about (or along) an axis: the ones whose frame can turn about that axis.
AXIS_TYPES = ("revolute", "continuous", "prismatic")
#: Name stems of the sensor frames :func:`add_sensor_frames` adds.
SENSOR_KINDS = ("camera", "imu", "lidar", "depth_camera", "ft_sensor")


@dataclass(frozen=True)
class Renamed:
    """URDF text with renamed joints and links, and the maps old name -> new name that did it."""

    text: str
    joints: dict[str, str]
    links: dict[str, str]

    def inverse(self) -> dict[str, str]:
        """New name -> old name, joints and links together (what an embodiment graph's nodes name).

        Raises :class:`RobotDescriptionError` where a new joint name and a new link name coincide but
        stand for different old names: then a node name could not be traced back.
        """
        out: dict[str, str] = {}
        for old, new in (*self.joints.items(), *self.links.items()):
            if out.setdefault(new, old) != old:
                raise RobotDescriptionError(
                    f"renamed joint and link {new!r} stand for {out[new]!r} and {old!r}"
                )
        return out


@dataclass(frozen=True)
class Variant:
    """A robot described differently (:func:`describe_differently`), with what was done to it.

    :param text: the URDF text.
    :param renamed: the rename maps (old -> new) of joints and links.
    :param scale: the length factor.
    :param rotations: joint (old name) -> angle its frame was turned about its axis, radians.
    :param sensors: names of the fixed joints and links that were added (new names).
    """

    text: str
    renamed: Renamed
    scale: float
    rotations: dict[str, float] = field(default_factory=dict)
    sensors: list[str] = field(default_factory=list)

    def original_name(self, name: str) -> str | None:
        """The original joint or link name behind a name of the variant; None for an added frame."""
        return self.renamed.inverse().get(name)


# -------------------------------------------------------------------- parsing helpers
def _parse(text: str) -> ET.Element:
    return urdf_root(text, "URDF")


def _write(root: ET.Element) -> str:
    return ET.tostring(root, encoding="unicode")


def _vector(text: str | None, default: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> FloatArray:
    if text is None or not text.split():
        return np.array(default, dtype=np.float64)
    values = [float(v) for v in text.split()]
    if len(values) != 3:
        raise RobotDescriptionError(f"expected three numbers, got {text!r}")
    return np.array(values, dtype=np.float64)


def _format(values: Iterable[float]) -> str:
    """Shortest text that reads back as the same floats (repr round-trips exactly)."""
    return " ".join(repr(float(v)) for v in values)


def _joints(root: ET.Element) -> list[ET.Element]:
    """The kinematic joints: direct children only (``<transmission>`` also holds ``<joint>`` elements)."""
    return root.findall("joint")


def _link_of(joint: ET.Element, role: str) -> str:
    el = joint.find(role)
    link = None if el is None else el.get("link")
    if link is None:
        raise RobotDescriptionError(f"joint {joint.get('name')!r} has no <{role} link=...>")
    return link


def rpy_matrix(rpy: Iterable[float]) -> FloatArray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) -> rotation matrix Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rot: FloatArray) -> FloatArray:
    """Rotation matrix -> URDF roll-pitch-yaw (the inverse of :func:`rpy_matrix`, yaw 0 at gimbal lock)."""
    pitch = math.atan2(-rot[2, 0], math.hypot(rot[0, 0], rot[1, 0]))
    if math.hypot(rot[0, 0], rot[1, 0]) < 1e-12:  # pitch = +-90 deg: only roll -+ yaw is defined
        return np.array([math.atan2(-rot[1, 2], rot[1, 1]), pitch, 0.0])
    return np.array([math.atan2(rot[2, 1], rot[2, 2]), pitch, math.atan2(rot[1, 0], rot[0, 0])])


def axis_angle_matrix(axis: Iterable[float], angle: float) -> FloatArray:
    """Rot(u, a): rotation by ``angle`` radians about the unit vector along ``axis`` (Rodrigues)."""
    u = np.asarray(list(axis), dtype=np.float64)
    norm = float(np.linalg.norm(u))
    if not math.isfinite(norm) or norm < 1e-12:
        raise RobotDescriptionError(f"cannot rotate about a zero or invalid axis {u.tolist()}")
    u = u / norm
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _origin(el: ET.Element) -> tuple[FloatArray, FloatArray]:
    """(xyz, rotation matrix) of an element's ``<origin>`` (identity where it has none)."""
    o = el.find("origin")
    if o is None:
        return np.zeros(3), np.eye(3)
    return _vector(o.get("xyz")), rpy_matrix(_vector(o.get("rpy")))


def _set_origin(el: ET.Element, xyz: FloatArray, rot: FloatArray) -> None:
    o = el.find("origin")
    if o is None:
        o = ET.Element("origin")
        el.insert(0, o)
    o.set("xyz", _format(xyz))
    o.set("rpy", _format(matrix_rpy(rot)))


# -------------------------------------------------------------------- the transforms
def rename(text: str, joints: Mapping[str, str], links: Mapping[str, str] | None = None) -> Renamed:
    """Rename joints and links by the given maps (old -> new); names not in a map are kept.

    Every reference follows: a joint's parent and child links, ``<mimic joint>``, the joints of a
    ``<transmission>`` and ``<gazebo reference>``. Returns the text and the complete maps (every
    joint and every link, unchanged ones mapping to themselves), so a node of the new robot's graph
    can be traced back to the original one.

    :raises RobotDescriptionError: two joints (or two links) would get the same name.
    """
    root = _parse(text)
    links = links or {}
    joint_names = [j.get("name", "") for j in _joints(root)]
    link_names = [el.get("name", "") for el in root.findall("link")]
    joint_map = {n: joints.get(n, n) for n in joint_names}
    link_map = {n: links.get(n, n) for n in link_names}
    for kind, mapping in (("joint", joint_map), ("link", link_map)):
        new = list(mapping.values())
        dupes = sorted({n for n in new if new.count(n) > 1})
        if dupes:
            raise RobotDescriptionError(f"renaming would give two {kind}s the same name: {dupes}")
    for j in _joints(root):
        j.set("name", joint_map[j.get("name", "")])
        for role in ("parent", "child"):
            el = j.find(role)
            if el is not None and el.get("link") in link_map:
                el.set("link", link_map[el.get("link", "")])
        mimic = j.find("mimic")
        if mimic is not None and mimic.get("joint") in joint_map:
            mimic.set("joint", joint_map[mimic.get("joint", "")])
    for el in root.findall("link"):
        el.set("name", link_map[el.get("name", "")])
    for tj in root.findall("transmission/joint"):
        if tj.get("name") in joint_map:
            tj.set("name", joint_map[tj.get("name", "")])
    for g in root.findall("gazebo"):
        ref = g.get("reference")
        if ref is not None:
            g.set("reference", link_map.get(ref, joint_map.get(ref, ref)))
    return Renamed(_write(root), joint_map, link_map)


def random_rename(text: str, seed: int) -> Renamed:
    """Rename every joint and link to ``prefix + name + suffix``, with a seeded random prefix and suffix.

    The same affix for joints and links keeps a joint and a link that shared a name sharing the
    new one, so names stay traceable (:meth:`Renamed.inverse`).
    """
    rng = random.Random(seed)
    alphabet = string.ascii_lowercase + string.digits

    def word(n: int) -> str:
        return rng.choice(string.ascii_lowercase) + "".join(rng.choice(alphabet) for _ in range(n - 1))

    prefix, suffix = f"{word(4)}_", f"_{word(3)}"
    root = _parse(text)
    joints = {n: f"{prefix}{n}{suffix}" for n in (j.get("name", "") for j in _joints(root))}
    links = {n: f"{prefix}{n}{suffix}" for n in (el.get("name", "") for el in root.findall("link"))}
    return rename(text, joints, links)


def reorder(text: str, seed: int) -> str:
    """Shuffle the ``<link>`` and ``<joint>`` elements of the file among their places (seeded).

    The order of a description carries no meaning, but it decides the order of the graph's nodes
    and of the configuration vector: a matcher must not lean on it.
    """
    root = _parse(text)
    children = list(root)
    slots = [k for k, el in enumerate(children) if el.tag in ("link", "joint")]
    moved = [children[k] for k in slots]
    random.Random(seed).shuffle(moved)
    for k, el in zip(slots, moved, strict=True):
        children[k] = el
    for el in list(root):
        root.remove(el)
    root.extend(children)
    return _write(root)


def scale(text: str, factor: float) -> str:
    """Scale the robot's kinematics by ``factor``: every joint origin's xyz, and prismatic limits.

    Every frame's position (for any configuration, prismatic values scaled alike) is then exactly
    ``factor`` times the original. Prismatic ``<limit lower upper velocity>`` and ``<mimic offset>``
    scale with it; geometry, meshes and inertias are left as they are (the matcher does not see them).
    """
    if not math.isfinite(factor) or factor <= 0:
        raise RobotDescriptionError(f"scale factor must be a finite number > 0; got {factor!r}")
    root = _parse(text)
    for j in _joints(root):
        o = j.find("origin")
        if o is not None and o.get("xyz") is not None:
            o.set("xyz", _format(_vector(o.get("xyz")) * factor))
        if j.get("type") != "prismatic":
            continue
        limit = j.find("limit")
        if limit is not None:
            for key in ("lower", "upper", "velocity"):
                if limit.get(key) is not None:
                    limit.set(key, repr(float(limit.get(key, "0")) * factor))
        mimic = j.find("mimic")
        if mimic is not None and mimic.get("offset") is not None:
            mimic.set("offset", repr(float(mimic.get("offset", "0")) * factor))
    return _write(root)


def add_sensor_frames(text: str, n: int, seed: int, offset: float = 0.05) -> tuple[str, list[str]]:
    """Hang ``n`` sensor frames off random existing links: a fixed joint and a massless link each.

    Real descriptions are full of such frames (cameras, IMUs, force sensors, optical frames); they
    carry no body, so a matcher should not let them change which joints pair. Each frame sits at a
    random offset of up to ``offset`` (m) per axis, turned at random. Names are ``<kind>_<k>_joint``
    and ``<kind>_<k>_link`` with kind from :data:`SENSOR_KINDS`, made unique where taken.

    :returns: the text and the names of the added joints and links.
    """
    root = _parse(text)
    rng = random.Random(seed)
    links = [el.get("name", "") for el in root.findall("link")]
    if not links:
        raise RobotDescriptionError("a URDF without links has nowhere to hang a sensor frame")
    taken = set(links) | {j.get("name", "") for j in _joints(root)}

    def unique(name: str) -> str:
        candidate, k = name, 1
        while candidate in taken:
            candidate, k = f"{name}_{k}", k + 1
        taken.add(candidate)
        return candidate

    added: list[str] = []
    for k in range(n):
        kind = rng.choice(SENSOR_KINDS)
        parent = rng.choice(links)
        link_name = unique(f"{kind}_{k}_link")
        joint_name = unique(f"{kind}_{k}_joint")
        xyz = [rng.uniform(-offset, offset) for _ in range(3)]
        rpy = [rng.uniform(-math.pi, math.pi) for _ in range(3)]
        ET.SubElement(root, "link", name=link_name)
        joint = ET.SubElement(root, "joint", name=joint_name, type="fixed")
        ET.SubElement(joint, "origin", xyz=_format(xyz), rpy=_format(rpy))
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=link_name)
        added += [joint_name, link_name]
    return _write(root), added


def rotate_joint_frame(text: str, joint: str, angle: float) -> str:
    """Turn a joint's frame by ``angle`` about its own axis u, leaving the robot's body where it was.

    The joint origin's rotation becomes R @ Rot(u, a); u itself is unchanged (Rot(u, a) u = u) and
    Rot(u, a) commutes with the joint's motion, so the child link's frame turns by Rot(u, a) at
    every configuration. Everything described in that frame is turned back: each child joint's
    origin and the child link's inertial, visual and collision origins become Rot(u, a)^T @ origin.
    So every other link's pose, and every piece of the body, is unchanged for every configuration;
    only the child link's frame (and the joint's node orientation) is turned.

    :raises RobotDescriptionError: no such joint, or it has no axis (fixed, floating, planar).
    """
    return rotate_joint_frames(text, {joint: angle})


def rotate_joint_frames(text: str, angles: Mapping[str, float]) -> str:
    """:func:`rotate_joint_frame` for several joints at once (joint name -> angle), in one parse.

    The turns commute: a joint's own turn multiplies its origin on the right, its parent joint's
    compensation on the left.
    """
    root = _parse(text)
    joints = _joints(root)
    by_name = {j.get("name"): j for j in joints}
    links = {link.get("name"): link for link in root.findall("link")}

    def turned(holder: ET.Element, left: FloatArray, right: FloatArray) -> None:
        p, r = _origin(holder)
        _set_origin(holder, left @ p, left @ r @ right)

    for name, angle in angles.items():
        el = by_name.get(name)
        if el is None:
            raise RobotDescriptionError(f"no joint {name!r}; joints are {list(by_name)}")
        if el.get("type") not in AXIS_TYPES:
            raise RobotDescriptionError(
                f"joint {name!r} is {el.get('type')!r}; only {list(AXIS_TYPES)} joints turn about an axis"
            )
        axis_el = el.find("axis")
        turn = axis_angle_matrix(
            _vector(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0)), angle
        )
        turned(el, np.eye(3), turn)
        child = _link_of(el, "child")
        for other in joints:
            if _link_of(other, "parent") == child:
                turned(other, turn.T, np.eye(3))
        link = links.get(child)
        if link is not None:
            for tag in ("inertial", "visual", "collision"):
                for holder in link.findall(tag):
                    turned(holder, turn.T, np.eye(3))
    return _write(root)


def turn_base(text: str, rotation: FloatArray) -> str:
    """The same robot with its base frame turned: every position and axis below the root link is
    ``rotation`` (3, 3, proper) times what it was, as if the file's author had chosen other axes for
    the base. The joints on the root link (and its own inertial, visual and collision origins) are
    premultiplied by it; nothing else changes, and no frame is added.

    :raises RobotDescriptionError: ``rotation`` is not a proper rotation (a mirror is not one).
    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
        raise RobotDescriptionError(f"turn_base needs a proper 3x3 rotation; got {r.tolist()}")
    root = _parse(text)
    joints = _joints(root)
    children = {_link_of(j, "child") for j in joints}
    roots = [link for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise RobotDescriptionError(f"expected one root link, found {len(roots)}")
    base = roots[0].get("name")
    holders = [j for j in joints if _link_of(j, "parent") == base]
    holders += [el for tag in ("inertial", "visual", "collision") for el in roots[0].findall(tag)]
    for holder in holders:
        p, rot = _origin(holder)
        _set_origin(holder, r @ p, r @ rot)
    return _write(root)


def movable_joints(text: str) -> list[str]:
    """Names of the joints that turn about or slide along an axis (:data:`AXIS_TYPES`), in file order."""
    return [j.get("name", "") for j in _joints(_parse(text)) if j.get("type") in AXIS_TYPES]


def describe_differently(
    text: str, seed: int, scale_range: tuple[float, float] = (0.5, 2.0), n_sensors: int = 3
) -> Variant:
    """The same robot described differently: every transform of this module at once, seeded.

    Every movable joint's frame is turned about its axis by a random angle, the robot is scaled by a
    log-uniform factor in ``scale_range``, every joint and link renamed, ``n_sensors`` sensor frames
    added and the links and joints shuffled.
    """
    rng = random.Random(seed)
    rotations = {j: rng.uniform(-math.pi, math.pi) for j in movable_joints(text)}
    text = rotate_joint_frames(text, rotations)
    lo, hi = scale_range
    factor = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    text = scale(text, factor)
    renamed = random_rename(text, rng.randrange(2**31))
    text, sensors = add_sensor_frames(renamed.text, n_sensors, rng.randrange(2**31))
    text = reorder(text, rng.randrange(2**31))
    return Variant(text, renamed, factor, rotations, sensors)


__all__ = [
    "Renamed",
    "Variant",
    "add_sensor_frames",
    "axis_angle_matrix",
    "describe_differently",
    "matrix_rpy",
    "movable_joints",
    "random_rename",
    "rename",
    "reorder",
    "rotate_joint_frame",
    "rotate_joint_frames",
    "rpy_matrix",
    "scale",
]
