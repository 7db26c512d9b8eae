"""A compiled kinematic tree: forward kinematics for many configurations with a few numpy calls.

The chain is compiled once from the embodiment graph into constant arrays (joint origins, motion
generators, parent indices grouped by depth), so a call costs one batched matrix product per tree
level and never touches networkx or a URDF library.

Conventions (see :mod:`c4il_matcher.body.graph`): node k's pose is its joint frame as mounted on the
parent link, ``T_k = T_post[parent(k)] @ O_k``; the joint's own motion acts on what hangs below it,
``T_post[k] = T_k @ M_k(q_k)``. Every pose is in the robot's base frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from c4il_matcher.errors import ConfigurationError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Joint types that carry one configuration variable.
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
#: Joint types that are nodes without a configuration variable. A floating base is the robot's base
#: frame: poses are egocentric, so its 6 DoF do not enter the correspondence.
STATIC_TYPES = ("fixed", "floating", "base")
JOINT_TYPES = MOVABLE_TYPES + STATIC_TYPES

Configuration = ArrayLike | Mapping[str, float]


def _skew(a: FloatArray) -> FloatArray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class JointSpec:
    """One node of the tree as read from a description.

    :param name: joint (node) name, unique in the robot.
    :param type: one of :data:`JOINT_TYPES`.
    :param parent: index of the parent node, -1 for the root.
    :param origin: (4, 4) transform from the parent's post-motion frame to this joint's frame.
    :param axis: (3,) unit axis in the joint frame (ignored for static joints).
    :param body: whether the link this joint carries has mass or geometry (False for a bare frame,
        such as a sensor's or an optical frame); only such frames are end points of the ``body``
        node rule.
    :param limits: (lower, upper) of a revolute or prismatic joint's range where the description
        gives one, else None (a continuous joint, an MJCF joint without ``limited``). Only the body
        frame's knee cue reads it (:mod:`c4il_matcher.body.body_frame`).
    """

    name: str
    type: str
    parent: int
    origin: FloatArray
    axis: FloatArray
    body: bool = True
    limits: tuple[float, float] | None = None


class KinematicChain:
    """Batched forward kinematics of a kinematic tree.

    :param joints: nodes in topological order (every parent before its children).
    """

    def __init__(self, joints: Sequence[JointSpec]) -> None:
        n = len(joints)
        self.node_names: list[str] = [j.name for j in joints]
        self.parents: IntArray = np.array([j.parent for j in joints], dtype=np.intp)
        self.types: list[str] = [j.type for j in joints]
        self.joint_names: list[str] = [j.name for j in joints if j.type in MOVABLE_TYPES]
        # A chain never changes after construction: its sizes are plain attributes.
        self.n_nodes: int = n
        self.n_joints: int = len(self.joint_names)
        self.joint_index: dict[str, int] = {name: i for i, name in enumerate(self.joint_names)}
        #: node index of each configuration variable, shape (n_joints,)
        self.movable_nodes: IntArray = np.array(
            [k for k, j in enumerate(joints) if j.type in MOVABLE_TYPES], dtype=np.intp
        )
        self.origins: FloatArray = np.stack([np.asarray(j.origin, dtype=np.float64) for j in joints])

        # Motion of a movable joint: M(q) = I + sin(q) A + (1 - cos(q)) A2 + q P (Rodrigues for
        # revolute joints, a translation along the axis for prismatic ones).
        nj = len(self.movable_nodes)
        self._gen_a = np.zeros((nj, 4, 4))
        self._gen_a2 = np.zeros((nj, 4, 4))
        self._gen_p = np.zeros((nj, 4, 4))
        for i, k in enumerate(self.movable_nodes):
            axis = np.asarray(joints[k].axis, dtype=np.float64)
            if joints[k].type == "prismatic":
                self._gen_p[i, :3, 3] = axis
            else:
                kx = _skew(axis)
                self._gen_a[i, :3, :3] = kx
                self._gen_a2[i, :3, :3] = kx @ kx
        self._is_prismatic = [joints[k].type == "prismatic" for k in self.movable_nodes]
        self._var_of: IntArray = np.full(n, -1, dtype=np.intp)
        self._var_of[self.movable_nodes] = np.arange(nj)
        self._closure_cache: dict[tuple[int, ...], list[int]] = {}
        self.axes: FloatArray = np.stack([np.asarray(j.axis, dtype=np.float64) for j in joints])
        #: per frame: whether its link has a body, and its joint's range (JointSpec's ``body``, ``limits``)
        self.bodies: list[bool] = [bool(j.body) for j in joints]
        self.limits: list[tuple[float, float] | None] = [j.limits for j in joints]

        depth = np.zeros(n, dtype=np.intp)
        for k in range(n):
            if self.parents[k] >= k or self.parents[k] < -1:
                raise ValueError(f"node {self.node_names[k]!r}: its parent must come before it")
            depth[k] = 0 if self.parents[k] < 0 else depth[self.parents[k]] + 1
        self.depth: IntArray = depth

    def axis_of(self, k: int) -> FloatArray:
        """Unit axis (3,) of node k's joint, in its joint frame."""
        return self.axes[k]

    # ---------------------------------------------------------------- configurations
    def as_array(self, q: Configuration, *, where: str = "configuration") -> FloatArray:
        """Validate a configuration and return it as a float array.

        :param q: a Mapping joint name -> value (exactly the movable joints), an array of shape
            (n_joints,) in :attr:`joint_names` order, or a batch of shape (B, n_joints).
        :param where: what the configuration is, for error messages.
        :returns: array of shape (n_joints,) or (B, n_joints).
        :raises ConfigurationError: wrong names, wrong length or shape, NaN or infinite values.
        """
        if isinstance(q, Mapping):
            names = set(q)
            missing = [n for n in self.joint_names if n not in names]
            extra = sorted(n for n in names if n not in self.joint_index)
            if missing or extra:
                parts = []
                if missing:
                    parts.append(f"missing joints {missing}")
                if extra:
                    parts.append(f"unknown joints {extra}")
                raise ConfigurationError(
                    f"{where}: {' and '.join(parts)}; expected exactly {self.joint_names}"
                )
            try:
                arr = np.array([float(q[n]) for n in self.joint_names], dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ConfigurationError(f"{where}: joint values must be numbers ({exc})") from exc
        else:
            try:
                arr = np.asarray(q, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ConfigurationError(
                    f"{where}: expected numbers, got {type(q).__name__} ({exc})"
                ) from exc
            if arr.ndim not in (1, 2) or arr.shape[-1] != self.n_joints:
                raise ConfigurationError(
                    f"{where}: expected shape ({self.n_joints},) or (B, {self.n_joints}) for joints "
                    f"{self.joint_names}; got shape {arr.shape}"
                )
        if not np.isfinite(arr).all():
            bad = np.unique(np.nonzero(~np.isfinite(arr))[-1])
            raise ConfigurationError(
                f"{where}: non-finite value (NaN or inf) for joints {[self.joint_names[i] for i in bad]}"
            )
        return arr

    # ---------------------------------------------------------------- forward kinematics
    def _forward(self, q: FloatArray, needed: IntArray | None = None) -> FloatArray:
        """Node poses for a validated batch q (B, n_joints) -> (n_nodes, B, 4, 4) (node-major).

        Node-major storage keeps each node's (B, 4, 4) block contiguous, so every product with a
        constant matrix is one (4B, 4) x (4, k) BLAS call instead of B tiny matrix products:
        ``T_k = T_post[parent] @ O_k`` and, with M(q) = I + sin(q) A + (1 - cos(q)) A2 + q P,
        ``T_post[k] = T_k + sin(q) T_k A + (1 - cos(q)) T_k A2 + q T_k P``.

        :param needed: nodes whose pose is wanted (all if None); their ancestors are computed too.
        """
        b = q.shape[0]
        n = self.n_nodes
        todo = self._closure(needed)
        pre = np.empty((n, b, 4, 4))
        post = np.empty((n, b, 4, 4))
        s = np.sin(q).T
        c1 = 1.0 - np.cos(q).T
        qt = q.T
        tmp = np.empty((b, 4, 4))
        for k in todo:
            p = self.parents[k]
            if p < 0:
                pre[k] = self.origins[k]
            else:
                np.matmul(post[p].reshape(4 * b, 4), self.origins[k], out=pre[k].reshape(4 * b, 4))
            i = self._var_of[k]
            if i < 0:
                post[k] = pre[k]
                continue
            flat = pre[k].reshape(4 * b, 4)
            if self._is_prismatic[i]:
                # only the translation moves: t += q * (T A_p), one (4B, 4) x (4, 4) product
                np.matmul(flat, self._gen_p[i], out=tmp.reshape(4 * b, 4))
                np.multiply(qt[i][:, None, None], tmp, out=tmp)
                np.add(pre[k], tmp, out=post[k])
            else:
                np.matmul(flat, self._gen_a[i], out=tmp.reshape(4 * b, 4))
                np.multiply(s[i][:, None, None], tmp, out=tmp)
                np.add(pre[k], tmp, out=post[k])
                np.matmul(flat, self._gen_a2[i], out=tmp.reshape(4 * b, 4))
                np.multiply(c1[i][:, None, None], tmp, out=tmp)
                np.add(post[k], tmp, out=post[k])
        return pre

    def _closure(self, needed: IntArray | None) -> list[int]:
        """Nodes to compute, parents first: ``needed`` and all their ancestors."""
        if needed is None:
            return list(range(self.n_nodes))
        key = tuple(int(k) for k in needed)
        hit = self._closure_cache.get(key)
        if hit is None:
            mark = np.zeros(self.n_nodes, dtype=bool)
            for k in key:
                while k >= 0 and not mark[k]:
                    mark[k] = True
                    k = int(self.parents[k])
            hit = [int(k) for k in np.flatnonzero(mark)]
            self._closure_cache[key] = hit
        return hit

    def poses(self, q: Configuration) -> FloatArray:
        """Node poses (joint frames in the base frame).

        :param q: see :meth:`as_array`.
        :returns: (n_nodes, 4, 4) for a single configuration, (B, n_nodes, 4, 4) for a batch.
        """
        arr = self.as_array(q)
        single = arr.ndim == 1
        pre = self._forward(arr[None] if single else arr)
        return pre[:, 0].copy() if single else np.ascontiguousarray(pre.transpose(1, 0, 2, 3))

    def poses_unchecked(self, q: FloatArray, nodes: IntArray | None = None) -> FloatArray:
        """Poses of ``nodes`` for a validated batch (B, n_joints) -> (len(nodes), B, 4, 4), node-major.

        No validation, and only the requested nodes and their ancestors are composed.
        """
        pre = self._forward(q, nodes)
        return pre if nodes is None else pre[nodes]


# -------------------------------------------------------------------- MuJoCo-compiled hot path
def _matrix_to_quat(r: FloatArray) -> FloatArray:
    """(3, 3) rotation matrix -> (w, x, y, z) unit quaternion (Shepperd's method, stable for every angle)."""
    tr = float(np.trace(r))
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    out = np.array(q)
    return out / np.linalg.norm(out)


def _fmt(v: ArrayLike) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64).ravel())


class MujocoKinematics:
    """Several kinematic chains compiled into one MuJoCo model, for single-configuration calls.

    Each node k becomes a body (pose ``origin_k`` in its parent's body, one hinge or slide joint at
    its origin) and a site on the parent body at ``origin_k``: the site frame is then exactly the
    node pose of :class:`KinematicChain` (the joint frame as mounted on the parent link), and one
    ``mj_kinematics`` call (well under a microsecond for small robots) updates every robot at once.

    :param chains: the chains, each ``(chain, scale, offset)`` or ``(chain, scale, offset, rotation,
        corrections)``: a ``scale`` for its translations, an ``offset`` (3,) and a ``rotation``
        (3, 3) for its root, and optional per-node ``corrections`` (n_nodes, 3, 3) that multiply
        each site's rotation on the right (so the poses come out of MuJoCo in the frame in which
        they are compared).
    """

    def __init__(self, chains: Sequence[tuple[Any, ...]]) -> None:
        import mujoco

        parts = ['<mujoco model="c4il_pair"><compiler angle="radian"/><worldbody>']
        scales: list[float] = []
        for c, (chain, scale, offset, *turn) in enumerate(chains):
            scales.append(scale)
            children: dict[int, list[int]] = {}
            for k in range(chain.n_nodes):
                children.setdefault(int(chain.parents[k]), []).append(k)
            off = np.asarray(offset, dtype=np.float64)
            rotation = np.eye(3) if not turn or turn[0] is None else np.asarray(turn[0], dtype=np.float64)
            corrections = turn[1] if len(turn) > 1 else None
            parts.append(f'<body name="c{c}" pos="{_fmt(off)}" quat="{_fmt(_matrix_to_quat(rotation))}">')
            parts.append(self._subtree(chain, c, -1, children, scale, corrections))
            parts.append("</body>")
        parts.append("</worldbody></mujoco>")
        self.model = mujoco.MjModel.from_xml_string("".join(parts))
        self.data = mujoco.MjData(self.model)
        # sites were emitted parent-first; map (chain, node) -> site id by name
        self.site_ids: list[NDArray[np.intp]] = [
            np.array(
                [
                    mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"c{c}s{k}")
                    for k in range(ch.n_nodes)
                ],
                dtype=np.intp,
            )
            for c, (ch, *_rest) in enumerate(chains)
        ]
        # MuJoCo numbers joints depth-first through the XML, which need not be the chain's order:
        # qpos_index[c][i] is where chain c's i-th configuration variable goes.
        self.qpos_index: list[NDArray[np.intp]] = []
        self.qscale: FloatArray = np.ones(self.model.nq)
        for c, (ch, *_rest) in enumerate(chains):
            jid = [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"c{c}j{k}")
                for k in ch.movable_nodes
            ]
            adr = np.array([self.model.jnt_qposadr[j] for j in jid], dtype=np.intp)
            self.qpos_index.append(adr)
            for i, k in enumerate(ch.movable_nodes):
                if ch.types[k] == "prismatic":
                    self.qscale[adr[i]] = scales[c]
        self.needs_qscale = bool(np.any(self.qscale != 1.0))
        self._kinematics = mujoco.mj_kinematics

    @staticmethod
    def _subtree(
        chain: KinematicChain,
        c: int,
        parent: int,
        children: dict[int, list[int]],
        scale: float,
        corrections: FloatArray | None,
    ) -> str:
        out = []
        for k in children.get(parent, []):
            o = chain.origins[k]
            pos, quat = o[:3, 3] * scale, _matrix_to_quat(o[:3, :3])
            site_rot = o[:3, :3] if corrections is None else o[:3, :3] @ corrections[k]
            out.append(f'<site name="c{c}s{k}" pos="{_fmt(pos)}" quat="{_fmt(_matrix_to_quat(site_rot))}"/>')
            out.append(f'<body name="c{c}b{k}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">')
            out.append('<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>')
            jtype = chain.types[k]
            if jtype in MOVABLE_TYPES:
                kind = "slide" if jtype == "prismatic" else "hinge"
                axis = chain.axis_of(k)
                out.append(f'<joint name="c{c}j{k}" type="{kind}" axis="{_fmt(axis)}" limited="false"/>')
            out.append(MujocoKinematics._subtree(chain, c, k, children, scale, corrections))
            out.append("</body>")
        return "".join(out)

    def update(self, *qs: FloatArray) -> None:
        """Set each chain's configuration (n_joints,), in chain order, and run forward kinematics."""
        d = self.data
        for index, q in zip(self.qpos_index, qs, strict=True):
            d.qpos[index] = q
        if self.needs_qscale:
            d.qpos[:] *= self.qscale
        self._kinematics(self.model, d)
