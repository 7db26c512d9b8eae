"""Embodiment graphs G = (V, E, l_v, l_s, l_e) (thesis section 3.3.1, METHOD.md section 1).

A node per joint of the kinematic tree, fixed joints included, so end points (pendulum tips, feet,
hands) are nodes; an edge per physical link from a parent joint to a child joint.

Node pose convention. ``l_v(k; q)`` is the frame of joint k *as mounted on its parent link*, in the
robot's base frame: ``T_k = T_parent_link(q) @ origin_k``. The joint's own motion shows in the
nodes below it. With this convention the root joint of a robot is fixed in the base frame, which
is what the thesis' pendulum example needs: its three nodes are

* the base joint: the ``slider``, whose frame sits on the rail (always at the origin: the base
  joints of two pendulums are always at distance 0),
* the pivot: the ``hinge``, mounted on the cart, so it moves with the cart,
* the end point: the fixed ``tip`` frame at the free end of the pole;

and the double pendulum's four are slider, hinge, hinge2, tip.

Descriptions. URDF (parsed by yourdfpy, validated here: one root link, a tree, known joint types)
and MJCF (compiled by MuJoCo). In MJCF a body without joints is a fixed joint (a node named after
the body), sites are fixed nodes, and a leaf body without a site gets an end-point node
``<body>_end`` at the far end of its longest capsule/cylinder geom. Where the root link (URDF) or
the world (MJCF) carries more than one joint, a fixed root node named after it joins them, so the
graph is always one tree.

Floating joints (URDF ``floating``, MJCF ``free``) are nodes with no configuration variable: poses
are in the robot's base frame, so a floating base's 6 DoF do not enter the correspondence.
"""

from __future__ import annotations

import io
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray

from c4il_matcher.errors import RobotDescriptionError
from c4il_matcher.kinematics import JOINT_TYPES, MOVABLE_TYPES, Configuration, JointSpec, KinematicChain

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Names of the structural features l_s, in column order of :attr:`EmbodimentGraph.features`.
FEATURE_NAMES = ("degree", "depth", "subtree_size", "height")

_URDF_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}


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


@dataclass(frozen=True)
class GraphArrays:
    """What the matcher sees of a graph: node names, poses, edges, structural features.

    :param names: node names (n).
    :param poses: (n, 4, 4) node poses l_v.
    :param edges: (m, 2) node indices of the edges.
    :param features: (n, f) structural features l_s (columns :data:`FEATURE_NAMES`).
    """

    names: list[str]
    poses: FloatArray
    edges: IntArray
    features: FloatArray

    @property
    def n_nodes(self) -> int:
        return len(self.names)

    def incidence(self) -> FloatArray:
        """Undirected node-edge incidence G (n, m): G[i, e] = G[j, e] = 1 for edge e = (i, j)."""
        g = np.zeros((self.n_nodes, len(self.edges)))
        if len(self.edges):
            cols = np.arange(len(self.edges))
            g[self.edges[:, 0], cols] = 1.0
            g[self.edges[:, 1], cols] = 1.0
        return g

    def edge_lengths(self) -> FloatArray:
        """l_e (m,): distance between the joint origins of each edge."""
        if not len(self.edges):
            return np.zeros(0)
        p = self.poses[:, :3, 3]
        return np.linalg.norm(p[self.edges[:, 0]] - p[self.edges[:, 1]], axis=-1)

    def permuted(self, perm: Sequence[int] | NDArray[np.intp]) -> GraphArrays:
        """The same graph with its nodes reordered: new node j is old node ``perm[j]``."""
        order = np.asarray(perm, dtype=np.intp)
        inverse = np.empty_like(order)
        inverse[order] = np.arange(len(order))
        return GraphArrays(
            names=[self.names[k] for k in order],
            poses=self.poses[order],
            edges=inverse[self.edges] if len(self.edges) else self.edges,
            features=self.features[order],
        )


class EmbodimentGraph:
    """The embodiment graph of one robot, with its compiled kinematic chain.

    Build it with :meth:`from_urdf`, :meth:`from_urdf_string`, :meth:`from_mjcf`,
    :meth:`from_mjcf_string` or directly from a list of :class:`JointSpec` (topological order).

    :param name: robot name.
    :param joints: the nodes, every parent before its children.
    :param var: per-node uncertainty (the thesis' ``var`` attribute), default 0.
    """

    def __init__(self, name: str, joints: Sequence[JointSpec], var: Sequence[float] | None = None) -> None:
        if not joints:
            raise RobotDescriptionError(
                f"robot {name!r} has no joints: an embodiment graph needs at least one node"
            )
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
        self.chain = KinematicChain(joints)
        self.joints: list[JointSpec] = list(joints)
        n = len(joints)
        self.var: FloatArray = np.zeros(n) if var is None else np.asarray(var, dtype=np.float64)

        #: (m, 2) parent, child node indices of the edges
        self.edges: IntArray = np.array(
            [(j.parent, k) for k, j in enumerate(joints) if j.parent >= 0], dtype=np.intp
        ).reshape(-1, 2)
        self.features: FloatArray = self._structural_features()
        self.reference_poses: FloatArray = self.chain.poses(np.zeros(self.chain.n_joints))
        self.nx: nx.Graph = self._build_nx()

    # ---------------------------------------------------------------- properties
    @property
    def node_names(self) -> list[str]:
        """Node names in graph order (the row order of every per-node array)."""
        return self.chain.node_names

    @property
    def joint_names(self) -> list[str]:
        """Movable joints in configuration order (the order of a q array)."""
        return self.chain.joint_names

    @property
    def n_nodes(self) -> int:
        return self.chain.n_nodes

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    @property
    def parents(self) -> IntArray:
        return self.chain.parents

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
        )

    def poses(self, q: Configuration | None = None) -> FloatArray:
        """l_v: node poses, (n, 4, 4) for one configuration or (B, n, 4, 4) for q of shape (B, n_joints).

        ``q`` is an array in :attr:`joint_names` order or a Mapping joint name -> value; None means
        the zero configuration.
        """
        if q is None:
            return self.reference_poses.copy()
        return self.chain.poses(q)

    def edge_lengths(self, poses: FloatArray | None = None) -> FloatArray:
        """l_e: distance between the two joint origins of each edge, (m,), from (n, 4, 4) poses."""
        p = self.reference_poses if poses is None else poses
        if not self.n_edges:
            return np.zeros(0)
        return np.linalg.norm(p[self.edges[:, 0], :3, 3] - p[self.edges[:, 1], :3, 3], axis=-1)

    def reach(self, poses: FloatArray | None = None) -> float:
        """Largest distance of a node from the root node (the robot's size), from (n, 4, 4) poses."""
        p = self.reference_poses if poses is None else poses
        root = int(np.flatnonzero(self.parents < 0)[0])
        return float(np.max(np.linalg.norm(p[:, :3, 3] - p[root, :3, 3], axis=-1)))

    def _structural_features(self) -> FloatArray:
        n = self.n_nodes
        parents = self.parents
        degree = np.zeros(n)
        for a, b in self.edges:
            degree[a] += 1
            degree[b] += 1
        depth = self.chain.depth.astype(np.float64)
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
        for k, j in enumerate(self.joints):
            g.add_node(
                k,
                name=j.name,
                var=float(self.var[k]),
                type=j.type,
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
        import yourdfpy

        try:
            root = ET.fromstring(xml)
        except ET.ParseError as exc:
            raise RobotDescriptionError(f"{source}: malformed XML ({exc}); expected a URDF document") from exc
        if root.tag != "robot":
            raise RobotDescriptionError(f"{source}: root element is <{root.tag}>; a URDF starts with <robot>")
        # yourdfpy accepts unknown joint types silently: check them first, by name.
        # (Direct children only: <transmission> also holds <joint> elements, without a type.)
        for j in root.findall("joint"):
            if j.get("type") not in _URDF_TYPES:
                raise RobotDescriptionError(
                    f"{source}: joint {j.get('name')!r} has unknown type {j.get('type')!r}; "
                    f"expected one of {sorted(_URDF_TYPES - {'planar'})}"
                )
        try:
            model = yourdfpy.URDF.load(
                io.BytesIO(xml.encode("utf-8")), build_scene_graph=False, load_meshes=False
            )
        except Exception as exc:  # yourdfpy raises many kinds; the message is what matters
            raise RobotDescriptionError(f"{source}: yourdfpy could not parse the URDF ({exc})") from exc
        robot = model.robot
        return cls(robot.name or "robot", _urdf_joints(robot, source))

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
        return cls(name, _mujoco_joints(model))


# -------------------------------------------------------------------- URDF helpers
def _urdf_joints(robot: Any, source: str) -> list[JointSpec]:
    links = [link.name for link in robot.links]
    link_set = set(links)
    joints = list(robot.joints)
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
        specs.append(JointSpec(root_link, "base", -1, np.eye(4), np.zeros(3)))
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
        specs.append(JointSpec(j.name, jtype, parent, origin, axis))
        index = len(specs) - 1
        stack.extend((c, index) for c in reversed(children[j.child]))
    if len(seen) != len(joints):
        unreached = sorted({j.name for j in joints} - seen)
        raise RobotDescriptionError(
            f"{source}: joints {unreached} are not connected to the root link {root_link!r}"
        )
    return specs


# -------------------------------------------------------------------- MJCF helpers
def _mujoco_joints(model: Any) -> list[JointSpec]:
    import mujoco

    def obj_name(kind: Any, i: int) -> str:
        return mujoco.mj_id2name(model, kind, i) or ""

    specs: list[JointSpec] = []
    # per body: (index of its last node, transform from that node's post-motion frame to the body frame)
    frame_of_body: dict[int, tuple[int, FloatArray]] = {0: (-1, np.eye(4))}
    children: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[b]), []).append(b)

    # Several bodies on the world: a fixed root node joins them into one tree.
    if len(children.get(0, [])) > 1:
        specs.append(JointSpec("world", "base", -1, np.eye(4), np.zeros(3)))
        frame_of_body[0] = (0, np.eye(4))

    for b in range(1, model.nbody):  # MuJoCo numbers bodies parents-first
        parent_node, to_parent_body = frame_of_body[int(model.body_parentid[b])]
        body_tf = to_parent_body @ _pose(model.body_pos[b], model.body_quat[b])
        bname = obj_name(mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}"
        jadr, jnum = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        if jnum == 0:
            specs.append(JointSpec(bname, "fixed", parent_node, body_tf, np.zeros(3)))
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
                specs.append(
                    JointSpec(jname, kind, parent_node, offset @ anchor, axis / np.linalg.norm(axis))
                )
                parent_node = len(specs) - 1
                # MuJoCo rotates about the anchor inside the body frame: step back to the body frame.
                offset = _translation(-np.asarray(model.jnt_pos[j]))
            frame_of_body[b] = (parent_node, offset)

        body_node, to_body = frame_of_body[b]
        sites = [s for s in range(model.nsite) if int(model.site_bodyid[s]) == b]
        for s in sites:
            sname = obj_name(mujoco.mjtObj.mjOBJ_SITE, s) or f"{bname}_site_{s}"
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
                    JointSpec(f"{bname}_end", "fixed", body_node, to_body @ _translation(end), np.zeros(3))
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
