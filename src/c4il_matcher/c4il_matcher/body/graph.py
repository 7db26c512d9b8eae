"""Embodiment graphs G = (V, E, l_v, l_s, l_e) (thesis section 3.3.1, METHOD.md section 1).

A description (URDF, MJCF) is parsed into a kinematic tree of *frames*: every joint, fixed ones
included. The tree always drives the forward kinematics, so every joint name of a ``JointState``
works whatever the graph keeps. Which frames become graph nodes is the node rule:

* ``joint`` (the thesis' rule, preset ``thesis``): a node per frame of the tree, fixed joints
  included, so end points (pendulum tips, feet, hands) are nodes; an edge per physical link from a
  parent joint to a child joint.
* ``body`` (the default): a node per place where the body bends and per end point, nothing else.
  Its rule, applied at the reference pose (q = 0):

  1. the *root* node: the robot's base (a fixed, floating or base frame at the root of the tree;
     for a tree whose root joint moves, such as a pendulum's slider, a root node named after the
     root link, at the base frame);
  2. a *joint* node per movable joint; a movable joint whose origin lies within
     ``MERGE_FRACTION`` x reach of its parent movable joint, and which is that joint's only movable
     child, is merged into it (a hip of 2-3 hinges, a wrist): the merged node keeps every joint
     name, is named ``a+b+c`` and sits at the frame of its deepest joint, which moves with all but
     the last of them;
  3. an *end* node per chain end (a movable joint with no movable joint below it): of the fixed
     frames below it that carry a body (a link with mass or geometry) and lie farther from it than
     the merge distance, the farthest (a foot, a sole, a tool flange, a pole tip);
  4. every other frame is dropped: sensors, cameras, IMUs, rotors, optical frames, bare fixed
     frames (no mass, no geometry) on or off the chains. :attr:`EmbodimentGraph.dropped` lists them.

  A description that gives no link a body (a bare skeleton, like the shipped robots) has every
  frame count as body; in MJCF, sites (points MuJoCo places on a body on purpose) count as body.

Node pose convention. ``l_v(k; q)`` is the frame of joint k *as mounted on its parent link*, in the
robot's base frame: ``T_k = T_parent_link(q) @ origin_k``. The joint's own motion shows in the
nodes below it. With this convention the root joint of a robot is fixed in the base frame, which
is what the thesis' pendulum example needs: its three nodes are

* the base joint: the ``slider``, whose frame sits on the rail (always at the origin: the base
  joints of two pendulums are always at distance 0),
* the pivot: the ``hinge``, mounted on the cart, so it moves with the cart,
* the end point: the fixed ``tip`` frame at the free end of the pole;

and the double pendulum's four are slider, hinge, hinge2, tip. (Under the ``body`` rule: the rail
root, ``slider+hinge`` (co-located at q = 0), ``hinge2`` for the double, and ``tip``.)

Descriptions (URDF, MJCF) are read into frames by :mod:`c4il_matcher.body.descriptions`.

Floating joints (URDF ``floating``, MJCF ``free``) are nodes with no configuration variable: poses
are in the robot's base frame, so a floating base's 6 DoF do not enter the correspondence.

The base. :attr:`EmbodimentGraph.base` says what carries the body (:func:`base_of`):

* ``free``: a floating joint above every movable joint (Ant, a humanoid, a quadruped's URDF);
* ``planar``: the robot's first three movable joints, on the unbranched chain from the root, are
  two slides spanning a plane and a hinge normal to it (Gymnasium's half_cheetah, walker2d and
  hopper, dm_control's cheetah and walker): a planar joint from the world to the torso;
* ``fixed``: anything else. A single slide under the body (the pendulums' cart, the cart-pole's)
  is a rail bolted to the world, driven by the policy: a limb joint of a fixed-base robot, not a
  base, which keeps the thesis' pendulum pairs under every preset.

:meth:`EmbodimentGraph.without_base` holds a planar base's joints fixed, so that its nodes are the
body seen from its own torso and base motion is never paired with a limb (the ``motion`` preset).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.descriptions import mujoco_joint_specs, unique_name, urdf_joint_specs
from c4il_matcher.body.graph_arrays import GraphArrays
from c4il_matcher.body.kinematics import JOINT_TYPES, MOVABLE_TYPES, Configuration, JointSpec, KinematicChain
from c4il_matcher.errors import RobotDescriptionError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Names of the structural features l_s, in column order of :attr:`EmbodimentGraph.features`.
FEATURE_NAMES = ("degree", "depth", "subtree_size", "height")


#: Node rules: ``joint`` (the thesis' node per frame) and ``body`` (see the module docstring).
NODE_RULES = ("joint", "body")

#: Co-located joints and end points: a distance below this fraction of the robot's reach counts as
#: "the same place" (3 cm on a 1.2 m humanoid; hips, shoulders and wrists of real descriptions put
#: their 2-3 axes within a few millimetres of each other).
MERGE_FRACTION = 0.025

#: Node kinds, in :attr:`EmbodimentGraph.node_kinds`.
NODE_KINDS = ("root", "joint", "end", "frame")

#: What carries a robot's body (:func:`base_of`).
BASE_KINDS = ("free", "planar", "fixed")


@dataclass(frozen=True)
class BaseInfo:
    """The base of a robot (:func:`base_of`).

    :param kind: one of :data:`BASE_KINDS`.
    :param joints: the description's joints that move the base: the floating joint (``free``), the
        two slides and the hinge (``planar``), none (``fixed``).
    """

    kind: str
    joints: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Node:
    name: str
    kind: str
    members: tuple[int, ...]  # frame (chain node) indices it stands for
    pose_index: int  # frame whose pose is the node's pose
    parent: int  # graph node index, -1 for the root


class EmbodimentGraph:
    """The embodiment graph of one robot, with its compiled kinematic chain.

    Build it with :meth:`from_urdf`, :meth:`from_urdf_string`, :meth:`from_mjcf`,
    :meth:`from_mjcf_string` or directly from a list of :class:`JointSpec` (topological order);
    :meth:`with_rule` gives the same robot under another node rule.

    :param name: robot name.
    :param joints: the frames of the kinematic tree, every parent before its children.
    :param var: per-node uncertainty (the thesis' ``var`` attribute), default 0.
    :param rule: which frames become nodes, one of :data:`NODE_RULES` (module docstring).
    :param root_name: name of the root node where the tree's root joint moves (``body`` rule):
        the root link's name; default ``base``.
    """

    def __init__(
        self,
        name: str,
        joints: Sequence[JointSpec],
        var: Sequence[float] | None = None,
        rule: str = "joint",
        root_name: str | None = None,
    ) -> None:
        if not joints:
            raise RobotDescriptionError(
                f"robot {name!r} has no joints: an embodiment graph needs at least one node"
            )
        if rule not in NODE_RULES:
            raise RobotDescriptionError(f"unknown node rule {rule!r}; expected one of {list(NODE_RULES)}")
        names = [j.name for j in joints]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise RobotDescriptionError(f"robot {name!r}: duplicate joint names {dupes}")
        for j in joints:
            if j.type not in JOINT_TYPES:
                raise RobotDescriptionError(
                    f"robot {name!r}: joint {j.name!r} has unknown type {j.type!r}; "
                    f"expected one of {list(JOINT_TYPES)}"
                )
        roots = [j.name for j in joints if j.parent < 0]
        if len(roots) != 1:
            raise RobotDescriptionError(f"robot {name!r}: expected one root node, got {roots}")
        self.name = name
        self.rule = rule
        self.root_name = root_name
        self.joints: list[JointSpec] = list(joints)
        if rule == "body" and joints[0].type in MOVABLE_TYPES:
            # The base frame itself is the root node (a pendulum's rail under its slider): a static
            # frame at the root link's origin, carrying no joint name.
            base = unique_name(root_name or "base", names)
            joints = [
                JointSpec(base, "base", -1, np.eye(4), np.zeros(3)),
                *(dataclasses.replace(j, parent=j.parent + 1) for j in joints),
            ]
        self.chain = KinematicChain(joints)
        frame_poses = self.chain.poses(np.zeros(self.chain.n_joints))
        nodes = (
            _joint_rule(self.chain)
            if rule == "joint"
            else _body_rule(self.chain, frame_poses, _bodies(joints), root_name)
        )
        n = len(nodes)
        self._var_given = var
        self.var: FloatArray = np.zeros(n) if var is None else np.asarray(var, dtype=np.float64)
        if self.var.shape != (n,):
            raise RobotDescriptionError(f"robot {name!r}: var has shape {self.var.shape}; expected ({n},)")
        self.node_names: list[str] = [nd.name for nd in nodes]
        #: kind of each node: ``root``, ``joint`` (movable), ``end`` (end point) or ``frame`` (other fixed)
        self.node_kinds: list[str] = [nd.kind for nd in nodes]
        #: node name -> the names of the description's joints (frames) it stands for
        self.node_joints: dict[str, list[str]] = {
            nd.name: [self.chain.node_names[k] for k in nd.members] for nd in nodes
        }
        if rule == "body" and root_name is not None and root_name not in self.node_joints[nodes[0].name]:
            # the base node stands for the root link too (named so whether or not a frame is)
            self.node_joints[nodes[0].name].insert(0, root_name)
        #: frame (chain node) index whose pose is each node's pose, shape (n,)
        self.pose_index: IntArray = np.array([nd.pose_index for nd in nodes], dtype=np.intp)
        #: graph parent of each node, -1 for the root, shape (n,)
        self.node_parents: IntArray = np.array([nd.parent for nd in nodes], dtype=np.intp)
        kept = {k for nd in nodes for k in nd.members}
        #: frames of the description that stand for no node (helper frames), in tree order
        self.dropped: list[str] = [nm for k, nm in enumerate(self.chain.node_names) if k not in kept]
        #: nodes that stand for more than one frame of the description (merged joints, the base)
        self.merged: dict[str, list[str]] = {nm: js for nm, js in self.node_joints.items() if len(js) > 1}

        #: (m, 2) parent, child node indices of the edges
        self.edges: IntArray = np.array(
            [(int(p), k) for k, p in enumerate(self.node_parents) if p >= 0], dtype=np.intp
        ).reshape(-1, 2)
        self.features: FloatArray = self._structural_features()
        self.reference_poses: FloatArray = frame_poses[self.pose_index]
        self.nx: nx.Graph = self._build_nx()
        #: what carries the body: a free, planar or fixed base (:func:`base_of`)
        self.base: BaseInfo = base_of(self.joints)
        self._rules: dict[str, EmbodimentGraph] = {rule: self}
        self._without_base: EmbodimentGraph | None = None

    def with_rule(self, rule: str) -> EmbodimentGraph:
        """The same robot (same kinematic tree, same joints) under node rule ``rule`` (cached)."""
        graph = self._rules.get(rule)
        if graph is None:
            graph = EmbodimentGraph(self.name, self.joints, rule=rule, root_name=self.root_name)
            graph._rules = self._rules
            self._rules[rule] = graph
        return graph

    def without_base(self) -> EmbodimentGraph:
        """The same robot with a planar base's joints held at 0 (made fixed), under the same node
        rule: its poses are the body's, seen from its torso, and its joints are the limbs' only.
        A free or fixed base is returned as it is (a floating joint has no variable already)."""
        if self.base.kind != "planar":
            return self
        if self._without_base is None:
            held = set(self.base.joints)
            joints = [
                dataclasses.replace(j, type="fixed", limits=None) if j.name in held else j
                for j in self.joints
            ]
            graph = EmbodimentGraph(self.name, joints, rule=self.rule, root_name=self.root_name)
            graph.base = self.base  # the base is still what it was; only its joints are held
            self._without_base = graph
        return self._without_base

    # ---------------------------------------------------------------- properties
    @property
    def joint_names(self) -> list[str]:
        """Movable joints in configuration order (the order of a q array)."""
        return self.chain.joint_names

    @property
    def n_nodes(self) -> int:
        return len(self.node_names)

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    @property
    def parents(self) -> IntArray:
        """Graph parent of each node (-1 for the root)."""
        return self.node_parents

    def incidence(self) -> FloatArray:
        """Undirected node-edge incidence G in {0,1}^(n x m): G[i, e] = G[j, e] = 1 for edge e = (i, j)."""
        g = np.zeros((self.n_nodes, self.n_edges))
        if self.n_edges:
            cols = np.arange(self.n_edges)
            g[self.edges[:, 0], cols] = 1.0
            g[self.edges[:, 1], cols] = 1.0
        return g

    def arrays(self, poses: FloatArray | None = None) -> GraphArrays:
        """The matcher's view of this graph, with the given (n, 4, 4) poses (default: reference)."""
        return GraphArrays(
            names=list(self.node_names),
            poses=self.reference_poses if poses is None else poses,
            edges=self.edges,
            features=self.features,
            kinds=list(self.node_kinds),
            serial_arm=self.is_serial_arm,
        )

    @property
    def is_serial_arm(self) -> bool:
        """A fixed base and one chain of nodes from it, of which only the last may branch, and then
        into end points only (a gripper's fingers): an arm, whose joints the chain order orders."""
        if self.base.kind != "fixed":
            return False
        parents = self.node_parents[self.node_parents >= 0]
        children = np.bincount(parents, minlength=self.n_nodes)
        branching = np.flatnonzero(children > 1)
        if len(branching) > 1:
            return False
        if len(branching) == 0:
            return True
        fan = np.flatnonzero(self.node_parents == branching[0])
        return bool(np.all(children[fan] == 0))

    def poses(self, q: Configuration | None = None) -> FloatArray:
        """l_v: node poses, (n, 4, 4) for one configuration or (B, n, 4, 4) for q of shape (B, n_joints).

        ``q`` is an array in :attr:`joint_names` order or a Mapping joint name -> value; None means
        the zero configuration.
        """
        if q is None:
            return self.reference_poses.copy()
        frames = self.chain.poses(q)
        return frames[..., self.pose_index, :, :]

    def edge_lengths(self, poses: FloatArray | None = None) -> FloatArray:
        """l_e: distance between the two joint origins of each edge, (m,), from (n, 4, 4) poses."""
        p = self.reference_poses if poses is None else poses
        if not self.n_edges:
            return np.zeros(0)
        return np.linalg.norm(p[self.edges[:, 0], :3, 3] - p[self.edges[:, 1], :3, 3], axis=-1)

    def reach(self, poses: FloatArray | None = None) -> float:
        """Largest distance of a node from the root node (the robot's size), from (n, 4, 4) poses."""
        p = self.reference_poses if poses is None else poses
        root = int(np.flatnonzero(self.node_parents < 0)[0])
        return float(np.max(np.linalg.norm(p[:, :3, 3] - p[root, :3, 3], axis=-1)))

    def _structural_features(self) -> FloatArray:
        n = self.n_nodes
        parents = self.node_parents
        degree = np.zeros(n)
        for a, b in self.edges:
            degree[a] += 1
            degree[b] += 1
        depth = np.zeros(n)
        for k in range(n):
            depth[k] = 0.0 if parents[k] < 0 else depth[parents[k]] + 1.0
        size = np.ones(n)
        height = np.zeros(n)
        for k in range(n - 1, -1, -1):  # children come after parents: accumulate bottom-up
            p = parents[k]
            if p >= 0:
                size[p] += size[k]
                height[p] = max(height[p], height[k] + 1)
        return np.stack([degree, depth, size, height], axis=1)

    def _build_nx(self) -> nx.Graph:
        g = nx.Graph(name=self.name)
        lengths = self.edge_lengths()
        for k, nm in enumerate(self.node_names):
            g.add_node(
                k,
                name=nm,
                var=float(self.var[k]),
                type=self.chain.types[int(self.pose_index[k])],
                kind=self.node_kinds[k],
                joints=list(self.node_joints[nm]),
                pose=self.reference_poses[k],
                **{f: float(self.features[k, i]) for i, f in enumerate(FEATURE_NAMES)},
            )
        for e, (a, b) in enumerate(self.edges):
            g.add_edge(int(a), int(b), length=float(lengths[e]))
        return g

    def __repr__(self) -> str:
        return f"EmbodimentGraph({self.name!r}, nodes={self.node_names}, joints={self.joint_names})"

    # ---------------------------------------------------------------- URDF
    @classmethod
    def from_urdf(cls, path: str | os.PathLike[str]) -> EmbodimentGraph:
        """Build the graph of a URDF file. Raises :class:`RobotDescriptionError` naming the problem."""
        p = Path(path)
        if not p.is_file():
            raise RobotDescriptionError(f"URDF file {str(p)!r} not found")
        return cls.from_urdf_string(p.read_text(encoding="utf-8", errors="replace"), source=str(p))

    @classmethod
    def from_urdf_string(cls, xml: str, source: str = "<string>") -> EmbodimentGraph:
        """Build the graph of a URDF document (for example a ``robot_description`` topic)."""
        name, specs, root_link = urdf_joint_specs(xml, source)
        return cls(name, specs, root_name=root_link)

    # ---------------------------------------------------------------- MJCF
    @classmethod
    def from_mjcf(cls, path: str | os.PathLike[str]) -> EmbodimentGraph:
        """Build the graph of an MJCF file, compiled by MuJoCo."""
        import mujoco

        p = Path(path)
        if not p.is_file():
            raise RobotDescriptionError(f"MJCF file {str(p)!r} not found")
        try:
            model = mujoco.MjModel.from_xml_path(str(p))
        except ValueError as exc:
            raise RobotDescriptionError(f"{p}: MuJoCo could not load the MJCF ({exc})") from exc
        return cls.from_mujoco_model(model, name=p.stem)

    @classmethod
    def from_mjcf_string(cls, xml: str, name: str = "robot") -> EmbodimentGraph:
        """Build the graph of an MJCF document given as a string."""
        import mujoco

        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise RobotDescriptionError(f"MuJoCo could not load the MJCF ({exc})") from exc
        return cls.from_mujoco_model(model, name=name)

    @classmethod
    def from_mujoco_model(cls, model: Any, name: str = "robot") -> EmbodimentGraph:
        """Build the graph of a compiled ``mujoco.MjModel``."""
        return cls(name, mujoco_joint_specs(model), root_name="world")


# -------------------------------------------------------------------- the base
def base_of(joints: Sequence[JointSpec]) -> BaseInfo:
    """What carries the body of the tree ``joints`` (topological order): see the module docstring.

    A floating joint with no movable joint above it is a free base. Otherwise the movable joints
    are taken down from the root while the tree does not branch; if the first three of them are two
    slides with non-parallel axes and a hinge whose axis is normal to both (axes compared in the
    base frame at q = 0), they are a planar base.
    """
    parents = [j.parent for j in joints]
    movable_above = [False] * len(joints)
    for k, j in enumerate(joints):
        p = parents[k]
        movable_above[k] = p >= 0 and (movable_above[p] or joints[p].type in MOVABLE_TYPES)
        if j.type == "floating" and not movable_above[k]:
            return BaseInfo("free", (j.name,))
    children: list[list[int]] = [[] for _ in joints]
    for k, p in enumerate(parents):
        if p >= 0:
            children[p].append(k)
    # world orientation of each frame at q = 0 (a movable joint at 0 is its origin)
    rot = [np.eye(3)] * len(joints)
    for k, j in enumerate(joints):
        r = np.asarray(j.origin, dtype=np.float64)[:3, :3]
        rot[k] = r if parents[k] < 0 else rot[parents[k]] @ r
    leading: list[int] = []
    k = next(i for i, p in enumerate(parents) if p < 0)
    while True:
        if joints[k].type in MOVABLE_TYPES:
            leading.append(k)
            if len(leading) == 3:
                break
        if len(children[k]) != 1:
            break
        k = children[k][0]
    if len(leading) == 3:
        slides = [i for i in leading if joints[i].type == "prismatic"]
        hinges = [i for i in leading if joints[i].type != "prismatic"]
        if len(slides) == 2 and len(hinges) == 1:
            a, b, h = (rot[i] @ np.asarray(joints[i].axis, dtype=np.float64) for i in (*slides, hinges[0]))
            normal = np.cross(a, b)
            size = float(np.linalg.norm(normal))
            if size > 1e-6 and abs(abs(float(normal @ h)) / size - 1.0) < 1e-6:
                return BaseInfo("planar", tuple(joints[i].name for i in leading))
    return BaseInfo("fixed")


# -------------------------------------------------------------------- node rules
def _joint_rule(chain: KinematicChain) -> list[_Node]:
    """The thesis' rule: a node per frame of the tree."""
    has_child = np.zeros(chain.n_nodes, dtype=bool)
    has_child[chain.parents[chain.parents >= 0]] = True
    nodes = []
    for k, nm in enumerate(chain.node_names):
        if chain.parents[k] < 0:
            kind = "root"
        elif chain.types[k] in MOVABLE_TYPES:
            kind = "joint"
        else:
            kind = "frame" if has_child[k] else "end"
        nodes.append(_Node(nm, kind, (k,), k, int(chain.parents[k])))
    return nodes


def _body_rule(
    chain: KinematicChain, frames: FloatArray, bodies: Sequence[bool], root_name: str | None
) -> list[_Node]:
    """The ``body`` rule of the module docstring, applied to the frames' reference poses (n, 4, 4);
    ``bodies[k]``: frame k carries a link with mass or geometry."""
    n = chain.n_nodes
    parents = chain.parents
    movable = np.array([t in MOVABLE_TYPES for t in chain.types])
    pos = frames[:, :3, 3]
    reach = float(np.max(np.linalg.norm(pos - pos[0], axis=-1)))
    tol = MERGE_FRACTION * reach if reach > 0 else 1e-9

    below_movable = np.zeros(n, dtype=bool)  # a movable joint somewhere below this frame
    movable_children = np.zeros(n, dtype=np.intp)  # movable joints whose nearest movable ancestor is k
    for k in range(n - 1, 0, -1):
        if movable[k] or below_movable[k]:
            below_movable[parents[k]] = True
    nearest_movable = np.full(n, -1, dtype=np.intp)  # nearest movable strict ancestor
    for k in range(1, n):
        p = parents[k]
        nearest_movable[k] = p if movable[p] else nearest_movable[p]
        if movable[k] and nearest_movable[k] >= 0:
            movable_children[nearest_movable[k]] += 1

    # chain ends and their end points
    ends = [k for k in range(n) if movable[k] and not below_movable[k]] or [0]
    end_point: dict[int, int] = {}
    for m in ends:
        best: tuple[float, ...] | None = None
        for k in range(m + 1, n):
            a = int(parents[k])
            while a > m:
                a = int(parents[a])
            if a != m:
                continue
            d = float(np.linalg.norm(pos[k] - pos[m]))
            if d <= tol:
                continue
            if not bodies[k]:
                continue
            # ties (a fork: the two tips of a fluke) go by position, not by the order in the file
            rank = (round(d / tol, 6), *np.round(pos[k] / tol, 6).tolist())
            if best is None or rank > best:
                best = rank
                end_point[m] = k

    # The root node stands for the base: the root link and the fixed frames that carry the rest of
    # the body (static frames above the first movable joints), so it does not depend on where a
    # description starts its tree (a world frame, a floating base joint, a sensor on the root link).
    nodes: list[_Node] = []
    node_of: dict[int, int] = {}  # frame -> graph node (root, joint groups)
    carrying = tuple(k for k in range(n) if not movable[k] and below_movable[k] and nearest_movable[k] < 0)
    carrying = carrying or (0,)
    name = chain.node_names[0]
    # A "base" frame was made for the root link and already named after it (made unique).
    if root_name is not None and name != root_name and chain.types[0] != "base":
        name = unique_name(root_name, chain.node_names)
    nodes.append(_Node(name, "root", carrying, _base_frame(chain, movable, nearest_movable), -1))
    node_of.update(dict.fromkeys(carrying, 0))
    for k in range(n):
        if movable[k]:
            p = int(nearest_movable[k])
            if (
                p >= 0
                and movable_children[p] == 1
                and float(np.linalg.norm(pos[k] - pos[nodes[node_of[p]].members[0]])) <= tol
            ):
                g = node_of[p]
                old = nodes[g]
                nodes[g] = _Node(
                    f"{old.name}+{chain.node_names[k]}", "joint", (*old.members, k), k, old.parent
                )
                node_of[k] = g
            else:
                nodes.append(_Node(chain.node_names[k], "joint", (k,), k, node_of[p] if p >= 0 else 0))
                node_of[k] = len(nodes) - 1
        if k in end_point.values():
            m = next(m for m, e in end_point.items() if e == k)
            parent = node_of.get(m, 0)
            nodes.append(_Node(chain.node_names[k], "end", (k,), k, parent))
    return nodes


def _base_frame(chain: KinematicChain, movable: NDArray[np.bool_], nearest_movable: IntArray) -> int:
    """The frame the body hangs from: the deepest frame above every top movable joint (their
    lowest common ancestor), whichever frames a description puts above it."""
    tops = [int(chain.parents[k]) for k in range(chain.n_nodes) if movable[k] and nearest_movable[k] < 0]
    if not tops:
        return 0

    def path(k: int) -> list[int]:
        out = []
        while k >= 0:
            out.append(k)
            k = int(chain.parents[k])
        return out[::-1]

    common = path(tops[0])
    for k in tops[1:]:
        other = path(k)
        n = 0
        while n < min(len(common), len(other)) and common[n] == other[n]:
            n += 1
        common = common[:n]
    return common[-1]


def _bodies(joints: Sequence[JointSpec]) -> list[bool]:
    """Which frames carry a body; all of them where none does (a bare skeleton description)."""
    flags = [j.body for j in joints]
    return flags if any(flags) else [True] * len(flags)
