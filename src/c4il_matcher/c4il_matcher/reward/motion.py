"""The motion reward: DeepMimic's terms between two bodies, compared by dynamic similarity.

ROS-free. The thesis' reward compares poses, one step at a time; it cannot ask a body to move
(METHOD.md section 7). This reward compares motion, with the terms of DeepMimic (Peng et al. 2018):

    r = sum_k w_k exp(-e_k / tau_k) / sum_k w_k,   k in MOTION_TERMS

or, with ``combine="product"``, their weighted geometric mean r = exp(-sum_k w_k e_k / tau_k /
sum_k w_k): each term then scales r by the same factor per unit of its error however far it is from
its target, where a sum's kernel has gone flat (a walker standing still against a running expert
gains almost nothing from a first step forward under the sum). With ``kernel="linear"`` each term
of the sum is max(0, 1 - e_k / tau_k) instead: the same gain for each unit of error, as Gymnasium's
locomotion rewards pay forward speed.

- ``pose``: d over the matched pairs (the correspondence model's distance: positions in units of
  reach from the root, plus ``w_rot`` times the rotation angle), each body seen from its own base;
- ``base_velocity``: the base's velocity in its heading frame (forward, sideways, up) and its yaw
  rate, in Froude units: velocities over sqrt(g * reach), rates over sqrt(g / reach). With
  ``base_velocity_frame="world"`` the velocity is in the world's axes instead;
- ``base_pose``: the base's height above its standing height (on its lowest point in its
  reference pose), in units of reach, plus its tilt (the distance between the two bases' up axes,
  each in its heading frame);
- ``end``: the matched end points relative to the base, in the heading frame, units of reach;
- ``node_velocity``: the matched nodes' velocities relative to the base, Froude units;
- ``heading``: where the base faces in the world, (cos yaw, sin yaw) of its forward axis. Every
  other term is seen from the body's own heading, so without this one a free base (the ant) that
  runs in circles or turns off the expert's line scores as well as one that runs straight. A
  planar base heads along +x (its plane's forward axis), so between two planar bases the term is
  always 1.

Each e_k is a mean distance between the learner's and the expert's features. Two bodies of
different size moving alike in Froude units (a copy scaled by s, at sqrt(s) times the speed) have
the same features, so r = 1; so does a demonstration replayed into its own body.

Each robot's state is its joint positions and velocities by name: the limb joints of the
correspondence graph, and the base (:attr:`~c4il_matcher.body.graph.EmbodimentGraph.base`): a free
joint ``J`` as c4il_sim publishes it (``J_x, J_y, J_z`` world position and linear velocity,
``J_rx, J_ry, J_rz`` rotation vector and body-frame angular velocity), a planar base's two slides
and hinge. The heading frame turns with a free base's yaw; a planar base cannot turn, so its
heading is fixed. Velocities of the base and of the nodes come from the joint velocities (a central
difference of forward kinematics along them), so one sample carries its own motion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.errors import MatcherError
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.reward.common_frame import Side
from c4il_matcher.reward.model import CorrespondenceModel

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: The reward's terms, in the order of :meth:`MotionModel.terms`.
MOTION_TERMS: Final = ("pose", "base_velocity", "base_pose", "end", "node_velocity", "heading")
#: The terms before ``heading`` came: a reward that does not weight it is summed over these alone,
#: in the same order, so that it stays the same to the last bit.
_TERMS_BEFORE_HEADING: Final = 5
#: Terms that need the joint velocities.
VELOCITY_TERMS: Final = ("base_velocity", "node_velocity")
#: Terms that need the base's state.
BASE_TERMS: Final = ("base_velocity", "base_pose", "end", "heading")
#: The feature blocks of a packed row, in order (`MotionModel._slices` gives their widths).
_FEATURES: Final = ("position", "rotation", "base_velocity", "base_pose", "end", "node_velocity", "heading")
#: Components of a free joint ``J`` in a joint state (c4il_sim's naming).
FREE_COMPONENTS: Final = ("x", "y", "z", "rx", "ry", "rz")

# Step of the central difference that turns joint velocities into frame velocities (exact for a
# slide; 1e-10 relative for a hinge, far below any reward's resolution).
_H = 1e-5
_HALF_CHORD = 1.0 / (2.0 * math.sqrt(2.0))


class MotionDataError(MatcherError, ValueError):
    """A state or a demonstration lacks what a weighted term needs (velocities, the base)."""


def _rotvec_matrix(v: FloatArray) -> FloatArray:
    """Rotation matrices (B, 3, 3) of rotation vectors (B, 3) (Rodrigues)."""
    theta = np.linalg.norm(v, axis=-1)
    safe = np.where(theta > 1e-12, theta, 1.0)
    k = v / safe[:, None]
    kx = np.zeros((len(v), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s = np.where(theta > 1e-12, np.sin(theta), 0.0)[:, None, None]
    c = np.where(theta > 1e-12, 1.0 - np.cos(theta), 0.0)[:, None, None]
    return np.eye(3) + s * kx + c * (kx @ kx)


def _vee_log(r: FloatArray) -> FloatArray:
    """Rotation vectors (B, 3) of small rotations (B, 3, 3) (first order: the skew part)."""
    return 0.5 * np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1)


@dataclass
class BodyMotion:
    """How one robot's joint states become the reward's features.

    :param graph: the robot's graph in the model (a planar base's joints held).
    :param full: the same robot with its base joints (the planar base's pose comes from it).
    :param state_names: the joint-state names a sample must carry, limbs first, then the base's.
    """

    graph: EmbodimentGraph
    full: EmbodimentGraph
    nodes: IntArray  # chain frames of the pairs, (P,)
    root_frame: int  # chain frame of the root node
    ends: IntArray  # rows of the pairs that are end points, (E,)
    frame_scale: float
    frame_offset: FloatArray
    frame_rotation: FloatArray  # A (3, 3): base frame -> x forward, z up
    corrections: FloatArray | None
    reach: float
    gravity: float
    rest_height: float  # the base's standing height (`_standing_height`)
    rest_rotation: FloatArray  # the base's world rotation at q = 0, (3, 3)
    state_names: tuple[str, ...]
    n_limbs: int
    needs_base: bool
    world_velocity: bool = False  # the base velocity in the world's axes, not the heading frame

    @classmethod
    def build(
        cls, graph: EmbodimentGraph, full: EmbodimentGraph, side: Side, p: MatchParams, which: str
    ) -> BodyMotion:
        """The features of ``graph``'s side ``side`` of a correspondence model (``which``: learner
        or expert, for messages)."""
        frame = side.frame
        nodes = np.asarray(side.nodes, dtype=np.intp)
        kinds = {int(graph.pose_index[k]): graph.node_kinds[k] for k in range(graph.n_nodes)}
        ends = np.asarray([i for i, f in enumerate(nodes) if kinds.get(int(f)) == "end"], dtype=np.intp)
        root = int(graph.pose_index[int(np.flatnonzero(graph.node_parents < 0)[0])])
        weights = p.term_weights
        needs_base = any(weights[t] > 0 for t in BASE_TERMS)
        base = graph.base
        names = list(graph.joint_names)
        if needs_base and base.kind == "free":
            names += [f"{base.joints[0]}_{c}" for c in FREE_COMPONENTS]
        elif needs_base and base.kind == "planar":
            names += list(base.joints)
        if weights["end"] > 0 and not len(ends):
            raise MotionDataError(
                f"the end term (w_end) needs matched end points; the {which} {graph.name!r} has none "
                f"among its pairs (its nodes: {graph.node_names})"
            )
        reach = 1.0 / frame.scale if p.scale_by_reach else graph.reach()
        rest = _rest_pose(full)
        reference = p.learner_reference if which == "learner" else p.expert_reference
        standing = _standing_height(full, graph, reference, rest, which)
        return cls(
            graph=graph,
            full=full,
            nodes=nodes,
            root_frame=root,
            ends=ends,
            frame_scale=float(frame.scale),
            frame_offset=np.asarray(frame.offset, dtype=np.float64),
            frame_rotation=np.asarray(frame.rotation, dtype=np.float64),
            corrections=frame.corrections,
            reach=float(reach),
            gravity=float(p.gravity),
            rest_height=standing,
            rest_rotation=rest[:3, :3].copy(),
            state_names=tuple(names),
            n_limbs=len(graph.joint_names),
            needs_base=needs_base,
            world_velocity=p.base_velocity_frame == "world",
        )

    # ------------------------------------------------------------------ base
    def base_state(
        self, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """World position (B, 3), rotation (B, 3, 3), linear and angular velocity (B, 3) of the base,
        from the base columns of positions ``q`` and velocities ``v`` (B, n_state)."""
        b = len(q)
        qb, vb = q[:, self.n_limbs :], v[:, self.n_limbs :]
        kind = self.graph.base.kind
        if not self.needs_base or kind == "fixed":
            zero = np.zeros((b, 3))
            return zero, np.broadcast_to(np.eye(3), (b, 3, 3)), zero, zero
        if kind == "free":
            rot = _rotvec_matrix(qb[:, 3:6])
            return qb[:, 0:3], rot, vb[:, 0:3], np.einsum("bij,bj->bi", rot, vb[:, 3:6])
        # one forward-kinematics call for the pose and both sides of the difference
        t0, tp, tm = np.split(self._planar_pose(np.concatenate([qb, qb + _H * vb, qb - _H * vb])), 3)
        lin = (tp[:, :3, 3] - tm[:, :3, 3]) / (2 * _H)
        ang = _vee_log(tp[:, :3, :3] @ np.swapaxes(tm[:, :3, :3], 1, 2)) / (2 * _H)
        return t0[:, :3, 3], t0[:, :3, :3], lin, ang

    def _planar_pose(self, qb: FloatArray) -> FloatArray:
        """The torso's world pose (B, 4, 4) from the planar base's three joint values (B, 3)."""
        chain = self.full.chain
        q = np.zeros((len(qb), chain.n_joints))
        idx = [chain.joint_names.index(n) for n in self.graph.base.joints]
        q[:, idx] = qb
        last = chain.node_names.index(self.graph.base.joints[-1])
        child = next(k for k in range(chain.n_nodes) if chain.parents[k] == last)
        pre = chain.poses_unchecked(q, np.array([child], dtype=np.intp))[0]  # (B, 4, 4)
        return pre @ np.linalg.inv(chain.origins[child])

    # ------------------------------------------------------------------ features
    def _common(self, q_limbs: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Pair poses (B, P, 4, 4) and the root's position (B, 3) in the common frame."""
        frames = np.concatenate([self.nodes, [self.root_frame]]).astype(np.intp)
        poses = self.graph.chain.poses_unchecked(q_limbs, frames)  # (P + 1, B, 4, 4)
        a = self.frame_rotation
        pos = (poses[..., :3, 3] @ a.T) * self.frame_scale + self.frame_offset
        rot = a @ poses[:-1, ..., :3, :3]
        if self.corrections is not None:
            rot = rot @ self.corrections[self.nodes][:, None]
        return (
            np.concatenate([np.swapaxes(pos[:-1], 0, 1)[..., None], np.swapaxes(rot, 0, 1)], axis=-1),
            pos[-1],
        )

    def features(self, q: FloatArray, v: FloatArray | None) -> dict[str, FloatArray]:
        """The features of a batch of states: positions ``q`` and velocities ``v`` (B, n_state) in
        :attr:`state_names` order (``v`` may be None when no velocity term is weighted)."""
        b = len(q)
        vel = np.zeros_like(q) if v is None else v
        ql, vl = q[:, : self.n_limbs], vel[:, : self.n_limbs]
        if v is not None:  # one forward-kinematics call for the pose and both sides of the difference
            packed3, root3 = self._common(np.concatenate([ql, ql + _H * vl, ql - _H * vl]))
            packed, plus, minus = np.split(packed3, 3)
            root = root3[:b]
        else:
            packed, root = self._common(ql)
        pos, rot = packed[..., 0], packed[..., 1:]  # (B, P, 3), (B, P, 3, 3)
        out: dict[str, FloatArray] = {"position": pos, "rotation": rot.reshape(b, -1, 9)}
        p_base, r_torso, v_lin, v_ang = self.base_state(q, vel)
        # description base frame -> world, carried by the torso: R(q) R(0)^T
        r_base = r_torso @ self.rest_rotation.T
        a = self.frame_rotation
        forward = r_base @ a[0]
        # A planar base cannot turn: its heading is its plane's forward axis, so a body that
        # pitches over (a cheetah on its back) still heads where it travels.
        yaw = np.zeros(b) if self.graph.base.kind == "planar" else np.arctan2(forward[:, 1], forward[:, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        heading_t = np.zeros((b, 3, 3))  # H^T: world -> heading frame
        heading_t[:, 0, 0], heading_t[:, 0, 1], heading_t[:, 1, 0], heading_t[:, 1, 1] = c, s, -s, c
        heading_t[:, 2, 2] = 1.0
        froude_v = math.sqrt(self.gravity * self.reach)
        froude_t = math.sqrt(self.reach / self.gravity)
        # in the world's axes, a free base's travel counts along the expert's line whichever way
        # its torso faces (MatchParams.base_velocity_frame); the yaw rate is the same in both
        v_frame = v_lin if self.world_velocity else np.einsum("bij,bj->bi", heading_t, v_lin)
        v_h = v_frame / froude_v
        out["base_velocity"] = np.concatenate([v_h, (v_ang[:, 2] * froude_t)[:, None]], axis=1)
        out["heading"] = np.stack([c, s], axis=1)
        up = np.einsum("bij,bj->bi", heading_t, r_base @ a[2])
        height = (p_base[:, 2] - self.rest_height) / self.reach
        out["base_pose"] = np.concatenate([height[:, None], up], axis=1)
        # end points relative to the root, from the common frame back to the base frame, then into
        # the heading frame: H^T R_base A^T (p - p_root)
        rel = pos[:, self.ends] - root[:, None]
        body = rel @ a  # A^T applied to row vectors
        out["end"] = np.einsum("bij,bej->bei", heading_t @ r_base, body)
        if v is not None:
            out["node_velocity"] = (plus[..., 0] - minus[..., 0]) / (2 * _H) * froude_t
        else:
            out["node_velocity"] = np.zeros_like(pos)
        return out


def _standing_height(
    full: EmbodimentGraph, graph: EmbodimentGraph, reference: object, rest: FloatArray, which: str
) -> float:
    """The base's height when the body stands on its lowest point in its reference pose: the base's
    height at q = 0 above the lowest frame of the body there (0 for a fixed base).

    Not the base's height at q = 0: that depends on where a description puts its slides (Walker2d's
    start at the ground, the cheetah's at its torso) and on how its legs hang at q = 0, so two
    bodies at their own standing height would read as one higher than the other. The frames are
    joints and end points, so a foot's radius below its end point is not counted (about 0.06 m on
    the walker, 0.05 reach).
    """
    if full.base.kind == "fixed":
        return 0.0
    from c4il_matcher.reward.model import _reference

    q = _reference(full, graph, reference, f"{which} reference configuration")  # type: ignore[arg-type]
    lowest = float(graph.chain.poses(q)[:, 2, 3].min())
    return float(rest[2, 3]) - lowest


def _rest_pose(full: EmbodimentGraph) -> FloatArray:
    """World pose (4, 4) of the base at q = 0: a free base's frame, a planar base's torso."""
    chain = full.chain
    base = full.base
    if base.kind == "fixed":
        return np.eye(4)
    last = chain.node_names.index(base.joints[-1])
    child = next((k for k in range(chain.n_nodes) if chain.parents[k] == last), None)
    poses = chain.poses(np.zeros(chain.n_joints))
    if base.kind == "free" or child is None:
        return poses[last].copy()
    return poses[child] @ np.linalg.inv(chain.origins[child])


@dataclass
class MotionModel:
    """The motion reward between a learner and an expert (module docstring).

    Build with :meth:`build`; the pairs are those of :attr:`correspondence` (its ``separate_base``
    graphs). Features of a state come from :meth:`learner_features` / :meth:`expert_features`, and
    :meth:`rewards` scores one learner state against many expert states at once (the alignment's
    candidates).
    """

    correspondence: CorrespondenceModel
    learner: BodyMotion
    expert: BodyMotion
    params: MatchParams

    @classmethod
    def build(cls, learner: EmbodimentGraph, expert: EmbodimentGraph, params: MatchParams) -> MotionModel:
        p = params.validate()
        model = CorrespondenceModel.build(learner, expert, p)
        full_l = learner.with_rule(p.graph)
        full_e = expert.with_rule(p.graph)
        return cls(
            correspondence=model,
            learner=BodyMotion.build(model.learner, full_l, model._l, p, "learner"),
            expert=BodyMotion.build(model.expert, full_e, model._e, p, "expert"),
            params=p,
        )

    @property
    def needs_velocities(self) -> bool:
        w = self.params.term_weights
        return any(w[t] > 0 for t in VELOCITY_TERMS)

    def time_scale(self) -> float:
        """Expert seconds per learner second under dynamic similarity: sqrt(reach_e / reach_l)."""
        return math.sqrt(self.expert.reach / self.learner.reach)

    # ------------------------------------------------------------------ features
    def learner_features(self, positions: FloatArray, velocities: FloatArray | None) -> FloatArray:
        """Feature rows (B, F) of learner states in :attr:`BodyMotion.state_names` order."""
        return self._pack(self.learner, positions, velocities, "learner")

    def expert_features(self, positions: FloatArray, velocities: FloatArray | None) -> FloatArray:
        """Feature rows (B, F) of expert states."""
        return self._pack(self.expert, positions, velocities, "expert")

    def _pack(self, body: BodyMotion, q: FloatArray, v: FloatArray | None, which: str) -> FloatArray:
        q2 = np.atleast_2d(np.asarray(q, dtype=np.float64))
        n = len(body.state_names)
        if q2.shape[-1] != n:
            raise MotionDataError(
                f"{which} state has {q2.shape[-1]} positions; expected {n}: {list(body.state_names)}"
            )
        if self.needs_velocities:
            if v is None:
                raise MotionDataError(
                    f"the {which}'s state carries no joint velocities; the terms "
                    f"{[t for t in VELOCITY_TERMS if self.params.term_weights[t] > 0]} need them"
                )
            v2 = np.atleast_2d(np.asarray(v, dtype=np.float64))
            if v2.shape != q2.shape:
                raise MotionDataError(f"{which} velocities have shape {v2.shape}; expected {q2.shape}")
        else:
            v2 = None
        if not np.isfinite(q2).all() or (v2 is not None and not np.isfinite(v2).all()):
            raise MotionDataError(f"{which} state holds non-finite positions or velocities")
        f = body.features(q2, v2)
        return np.concatenate([f[k].reshape(len(q2), -1) for k in _FEATURES], axis=1)

    # ------------------------------------------------------------------ reward
    def _slices(self) -> dict[str, slice]:
        p, e = len(self.learner.nodes), len(self.learner.ends)
        sizes = {
            "position": 3 * p,
            "rotation": 9 * p,
            "base_velocity": 4,
            "base_pose": 4,
            "end": 3 * e,
            "node_velocity": 3 * p,
            "heading": 2,
        }
        out, start = {}, 0
        for k, size in sizes.items():
            out[k] = slice(start, start + size)
            start += size
        return out

    def errors(self, learner: FloatArray, expert: FloatArray) -> FloatArray:
        """Each term's error e_k (N, 6) of one learner feature row (F,) (or N rows) against N
        expert rows (N, F); columns in :data:`MOTION_TERMS` order."""
        s = self._slices()
        fl = np.atleast_2d(learner)
        fe = np.atleast_2d(expert)
        n = max(len(fl), len(fe))
        p = len(self.learner.nodes)

        def rows(x: FloatArray, key: str, width: int) -> FloatArray:
            return x[:, s[key]].reshape(len(x), -1, width)

        dpos = np.linalg.norm(rows(fl, "position", 3) - rows(fe, "position", 3), axis=-1)
        d = dpos
        if self.params.w_rot != 0.0:
            chord = np.linalg.norm(rows(fl, "rotation", 9) - rows(fe, "rotation", 9), axis=-1) * _HALF_CHORD
            d = d + self.params.w_rot * 2.0 * np.arcsin(np.minimum(chord, 1.0))
        pose = d.sum(axis=1) / (p if self.params.normalise else 1)
        out = np.empty((n, len(MOTION_TERMS)))
        out[:, 0] = pose
        out[:, 1] = np.linalg.norm(fl[:, s["base_velocity"]] - fe[:, s["base_velocity"]], axis=1)
        bp = fl[:, s["base_pose"]] - fe[:, s["base_pose"]]
        out[:, 2] = np.abs(bp[:, 0]) + np.linalg.norm(bp[:, 1:], axis=1)
        if len(self.learner.ends):
            out[:, 3] = np.linalg.norm(rows(fl, "end", 3) - rows(fe, "end", 3), axis=-1).mean(axis=1)
        else:
            out[:, 3] = 0.0
        out[:, 4] = np.linalg.norm(rows(fl, "node_velocity", 3) - rows(fe, "node_velocity", 3), axis=-1).mean(
            axis=1
        )
        out[:, 5] = np.linalg.norm(fl[:, s["heading"]] - fe[:, s["heading"]], axis=1)
        return out

    def _scaled_errors(self, learner: FloatArray, expert: FloatArray) -> FloatArray:
        """e_k / tau_k of each term, (N, 6)."""
        p = self.params
        scales = np.array(
            [p.tau, p.tau_base_velocity, p.tau_base_pose, p.tau_end, p.tau_node_velocity, p.tau_heading]
        )
        return self.errors(learner, expert) / scales

    def term_rewards(self, learner: FloatArray, expert: FloatArray) -> FloatArray:
        """Each term's kernel, exp(-e_k / tau_k) or max(0, 1 - e_k / tau_k) (``params.kernel``), (N, 6)."""
        scaled = self._scaled_errors(learner, expert)
        if self.params.kernel == "linear":
            return np.maximum(1.0 - scaled, 0.0)
        return np.exp(-scaled)

    def rewards(self, learner: FloatArray, expert: FloatArray) -> FloatArray:
        """r (N,) in [0, 1] of learner feature row(s) against N expert rows (``params.combine``,
        ``params.kernel``); 1 where every error is 0."""
        w = np.array([self.params.term_weights[t] for t in MOTION_TERMS])
        used = len(MOTION_TERMS) if self.params.w_heading > 0 else _TERMS_BEFORE_HEADING
        w = w[:used]
        if self.params.combine == "product":
            return np.exp(-(self._scaled_errors(learner, expert)[:, :used] @ w) / w.sum())
        return (self.term_rewards(learner, expert)[:, :used] @ w) / w.sum()


def state_columns(names: Sequence[str], wanted: Sequence[str], where: str, terms: Sequence[str]) -> IntArray:
    """Indices of ``wanted`` in ``names``; a clear error naming what is missing and which terms need it."""
    have = list(names)
    missing = [n for n in wanted if n not in have]
    if missing:
        raise MotionDataError(
            f"{where} lacks {missing}: the motion reward's terms {list(terms)} need the joints "
            f"{list(wanted)} (limbs and base); it has {have}"
        )
    return np.asarray([have.index(n) for n in wanted], dtype=np.intp)


__all__ = ["MOTION_TERMS", "BodyMotion", "MotionDataError", "MotionModel", "state_columns"]
