"""A compiled kinematic tree: forward kinematics for many configurations with a few numpy calls.

The chain is compiled once from the embodiment graph into constant arrays (joint origins, motion
generators, parent indices grouped by depth), so a call costs one batched matrix product per tree
level and never touches networkx or a URDF library.

Conventions (see :mod:`c4il_matcher.graph`): node k's pose is its joint frame as mounted on the
parent link, ``T_k = T_post[parent(k)] @ O_k``; the joint's own motion acts on what hangs below it,
``T_post[k] = T_k @ M_k(q_k)``. Every pose is in the robot's base frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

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
    """

    name: str
    type: str
    parent: int
    origin: FloatArray
    axis: FloatArray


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
        self._origin_movable = self.origins[self.movable_nodes]

        depth = np.zeros(n, dtype=np.intp)
        for k in range(n):
            if self.parents[k] >= n or (self.parents[k] >= k and self.parents[k] != -1):
                raise ValueError(f"node {self.node_names[k]!r}: parent must come before its child")
            depth[k] = 0 if self.parents[k] < 0 else depth[self.parents[k]] + 1
        self.depth: IntArray = depth
        self._levels: list[tuple[IntArray, IntArray]] = []
        for d in range(int(depth.max()) + 1 if n else 0):
            idx = np.flatnonzero(depth == d).astype(np.intp)
            # Root(s) read the base frame, stored in slot n of the working array.
            par = np.where(self.parents[idx] < 0, n, self.parents[idx]).astype(np.intp)
            self._levels.append((idx, par))
        self._parent_slot: IntArray = np.where(self.parents < 0, n, self.parents).astype(np.intp)

    @property
    def n_nodes(self) -> int:
        return len(self.node_names)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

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
    def _post_frames(self, q: FloatArray) -> FloatArray:
        """Post-motion frames of every node for a validated batch q (B, n_joints) -> (B, n+1, 4, 4).

        Slot n is the base frame (identity), the parent of the root(s).
        """
        b = q.shape[0]
        n = self.n_nodes
        om = np.broadcast_to(self.origins, (b, n, 4, 4)).copy()
        if self.n_joints:
            s = np.sin(q)[:, :, None, None]
            c1 = 1.0 - np.cos(q)[:, :, None, None]
            motion = np.eye(4) + s * self._gen_a + c1 * self._gen_a2 + q[:, :, None, None] * self._gen_p
            om[:, self.movable_nodes] = self._origin_movable @ motion
        post = np.empty((b, n + 1, 4, 4))
        post[:, n] = np.eye(4)
        for idx, par in self._levels:
            post[:, idx] = post[:, par] @ om[:, idx]
        return post

    def poses(self, q: Configuration) -> FloatArray:
        """Node poses (joint frames in the base frame).

        :param q: see :meth:`as_array`.
        :returns: (n_nodes, 4, 4) for a single configuration, (B, n_nodes, 4, 4) for a batch.
        """
        arr = self.as_array(q)
        single = arr.ndim == 1
        batch = arr[None] if single else arr
        post = self._post_frames(batch)
        out = post[:, self._parent_slot] @ self.origins
        return out[0] if single else out

    def poses_unchecked(self, q: FloatArray, nodes: IntArray | None = None) -> FloatArray:
        """Poses for an already validated batch (B, n_joints) -> (B, len(nodes), 4, 4).

        The hot path of the reward: no validation, and only the requested nodes are composed.
        """
        post = self._post_frames(q)
        if nodes is None:
            return post[:, self._parent_slot] @ self.origins
        return post[:, self._parent_slot[nodes]] @ self.origins[nodes]
