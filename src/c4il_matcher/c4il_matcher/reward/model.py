"""The correspondence distance and reward (thesis Eq. 3.6 - 3.8, METHOD.md section 4).

    B_kl = d_R(T^learner_k(q_learner), T^expert_l(q_expert))
    d_C  = tr(M* B^T) = sum_kl M*_kl B_kl            (thesis; / number of pairs with ``normalise``)
    r    = exp(-d_C / tau)

Each robot's poses are first put in a common frame (:mod:`c4il_matcher.reward.common_frame`, set by
:class:`~c4il_matcher.matching.params.MatchParams`): base axes turned to x-forward, z-up (REP 103),
positions divided by the robot's reach (``scale_by_reach``), and with ``rotation="relative"`` each
node's rotation taken relative to its reference posture, R(q) R(q_ref)^T: a joint frame's
orientation is a modelling convention, its change is not. Under
the default preset, d is therefore the mean over pairs of (distance in units of reach +
w_rot x angle in radians between the two rotations away from the reference), and ``tau`` is the
value of that mean at which r = 1/e.

:class:`CorrespondenceModel` solves the correspondence once, at the reference configurations, and
caches it (the solve: :mod:`c4il_matcher.matching.correspond`); afterwards a reward needs the poses of the
matched nodes only, from the two compiled kinematic chains (no networkx, no URDF library on the hot
path, :mod:`c4il_matcher.reward.fast_path`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.kinematics import Configuration, KinematicChain
from c4il_matcher.errors import ConfigurationError, ParameterError
from c4il_matcher.matching.correspond import correspond
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.matching.solvers import Correspondence, prepare_solver
from c4il_matcher.reward.common_frame import Side, frame_of
from c4il_matcher.reward.fast_path import FastPath

FloatArray = NDArray[np.float64]
_ONES3 = np.ones(3)


@dataclass
class CorrespondenceModel:
    """A cached correspondence between a learner and an expert, and the reward it defines.

    Build with :meth:`build`. Configurations are arrays in each graph's ``joint_names`` order (or
    Mappings joint name -> value with exactly those names).
    """

    learner: EmbodimentGraph
    expert: EmbodimentGraph
    params: MatchParams
    correspondence: Correspondence
    sigma_e: float
    sigma_v: float
    _l: Side = field(repr=False)
    _e: Side = field(repr=False)
    _fast: FastPath = field(repr=False)
    _held: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp), repr=False)
    _held_values: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)

    # ---------------------------------------------------------------- building
    @classmethod
    def build(
        cls, learner: EmbodimentGraph, expert: EmbodimentGraph, params: MatchParams | None = None
    ) -> CorrespondenceModel:
        """Solve the correspondence at the reference configurations and cache it.

        ``learner`` and ``expert`` are taken under the node rule ``params.graph``
        (:meth:`EmbodimentGraph.with_rule`); the model's :attr:`learner` and :attr:`expert` are
        those graphs.
        """
        p = (params or MatchParams()).validate()
        prepare_solver(p.solver)  # the solver's imports are not the solve
        started = time.perf_counter()
        full_l, full_e = learner.with_rule(p.graph), expert.with_rule(p.graph)
        learner, expert = (
            (full_l.without_base(), full_e.without_base()) if p.separate_base else (full_l, full_e)
        )
        ql = _reference(full_l, learner, p.learner_reference, "learner reference configuration")
        qe = _reference(full_e, expert, p.expert_reference, "expert reference configuration")
        if ql.ndim != 1 or qe.ndim != 1:
            raise ConfigurationError("reference configurations must be single configurations, not batches")
        frame_l = frame_of(learner, ql, p, p.learner_axes, np.zeros(3))
        frame_e = frame_of(expert, qe, p, p.expert_axes, np.asarray(p.base_offset, dtype=np.float64))
        pl = frame_l.apply(learner.poses(ql), learner.pose_index)
        pe = frame_e.apply(expert.poses(qe), expert.pose_index)
        corr, sigma_e, sigma_v = correspond(learner.arrays(pl), expert.arrays(pe), p, started=started)
        li = learner.pose_index[np.array([i for i, _ in corr.pairs], dtype=np.intp)]
        ei = expert.pose_index[np.array([a for _, a in corr.pairs], dtype=np.intp)]
        side_l = Side(learner, li, frame_l)
        side_e = Side(expert, ei, frame_e)
        names = list(expert.chain.joint_names)
        unknown = [n for n in p.expert_held if n not in names]
        if unknown:
            raise ParameterError(
                f"expert_held names joints {unknown} the expert does not have; it has {names}"
            )
        held = np.asarray([names.index(n) for n in p.expert_held], dtype=np.intp)
        return cls(
            learner=learner,
            expert=expert,
            params=p,
            correspondence=corr,
            sigma_e=sigma_e,
            sigma_v=sigma_v,
            _l=side_l,
            _e=side_e,
            _fast=FastPath(side_l, side_e, p.w_rot),
            _held=held,
            _held_values=qe[held].copy(),
        )

    # ---------------------------------------------------------------- distance and reward
    def pair_distances_batch(self, q_learner: Configuration, q_expert: Configuration) -> FloatArray:
        """B at the matched pairs, (B, P), for QL (B, n_l) and QE (B, n_e); one configuration broadcasts."""
        ql = self.learner.chain.as_array(q_learner, where="learner configuration")
        qe = self._hold(self.expert.chain.as_array(q_expert, where="expert configuration"))
        ql2 = ql[None] if ql.ndim == 1 else ql
        qe2 = qe[None] if qe.ndim == 1 else qe
        if ql2.shape[0] != qe2.shape[0] and 1 not in (ql2.shape[0], qe2.shape[0]):
            raise ConfigurationError(
                f"learner batch of {ql2.shape[0]} and expert batch of {qe2.shape[0]} configurations differ; "
                "expected equal sizes (or one single configuration)"
            )
        return self._pair_distances(ql2, qe2)

    def _pair_distances(self, ql: FloatArray, qe: FloatArray) -> FloatArray:
        """B at the pairs for validated batches (B, n_l), (B, n_e) (one may have B = 1) -> (B, P)."""
        sl, se = self._l, self._e
        tl = sl.frame.apply(
            self.learner.chain.poses_unchecked(ql, sl.nodes), sl.nodes[:, None]
        )  # (P, B, 4, 4)
        te = se.frame.apply(self.expert.chain.poses_unchecked(qe, se.nodes), se.nodes[:, None])
        dp = tl[..., :3, 3] - te[..., :3, 3]
        d = np.sqrt((dp * dp) @ _ONES3)
        w = self.params.w_rot
        if w != 0.0:
            r = np.swapaxes(tl[..., :3, :3], -1, -2) @ te[..., :3, :3]  # R_l^T R_e, (P, B, 3, 3)
            cos2 = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2] - 1.0
            sx = r[..., 2, 1] - r[..., 1, 2]
            sy = r[..., 0, 2] - r[..., 2, 0]
            sz = r[..., 1, 0] - r[..., 0, 1]
            d = d + w * np.arctan2(np.sqrt(sx * sx + sy * sy + sz * sz), cos2)
        return d.T

    def distance_batch(self, q_learner: Configuration, q_expert: Configuration) -> FloatArray:
        """d_C for batches of configurations: (B, n_l) and (B, n_e) -> (B,)."""
        d = self.pair_distances_batch(q_learner, q_expert).sum(axis=-1)
        return d / len(self.correspondence.pairs) if self.params.normalise else d

    def reward_batch(self, q_learner: Configuration, q_expert: Configuration) -> FloatArray:
        """r = exp(-d_C / tau) for batches -> (B,), in (0, 1]."""
        return np.exp(-self.distance_batch(q_learner, q_expert) / self.params.tau)

    def distance(self, q_learner: Configuration, q_expert: Configuration) -> float:
        """d_C = tr(M* B^T) for one learner and one expert configuration.

        The per-step hot path: both robots' forward kinematics in one ``mj_kinematics`` call, then a
        handful of numpy operations on the matched pairs.
        """
        ql = _single(self.learner.chain, q_learner, "learner configuration")
        qe = self._hold(_single(self.expert.chain, q_expert, "expert configuration"))
        d = self._fast.distance(ql, qe)
        return d / len(self.correspondence.pairs) if self.params.normalise else d

    def distance_rows(self, q_learner: Configuration, q_expert: Configuration) -> FloatArray:
        """``distance`` of each row of QL (R, n_l) and QE (R, n_e), in one call, exactly the floats
        ``distance`` gives row by row (the hot path's arithmetic; `distance_batch`, numpy's
        kinematics, agrees to about 1e-15 and is faster from tens of rows on)."""
        ql = self.learner.chain.as_array(q_learner, where="learner configurations")
        qe = self._hold(self.expert.chain.as_array(q_expert, where="expert configurations"))
        if ql.ndim != 2 or qe.ndim != 2 or len(ql) != len(qe):
            raise ConfigurationError(
                "distance_rows() takes R learner and R expert configurations, "
                f"(R, {self.learner.chain.n_joints}) and (R, {self.expert.chain.n_joints}); "
                f"got shapes {ql.shape} and {qe.shape}"
            )
        d = self._fast.distances(ql, qe)
        return d / len(self.correspondence.pairs) if self.params.normalise else d

    def reward(self, q_learner: Configuration, q_expert: Configuration) -> float:
        """r = exp(-d_C / tau) in (0, 1] for one pair of configurations."""
        return math.exp(-self.distance(q_learner, q_expert) / self.params.tau)

    def distance_matrix(self, q_learner: Configuration, q_expert: Configuration) -> FloatArray:
        """The full B (n_l, n_e) of Eq. 3.6 for one pair of configurations (for inspection and tests)."""
        from c4il_matcher.body.se3 import pairwise_d_r

        pl = self.common_poses("learner", q_learner)
        pe = self.common_poses("expert", q_expert)
        if pl.ndim != 3 or pe.ndim != 3:
            raise ConfigurationError("distance_matrix() takes single configurations")
        return pairwise_d_r(pl, pe, self.params.w_rot)

    def common_poses(self, side: str, q: Configuration) -> FloatArray:
        """The node poses of ``side`` ("learner" or "expert") at ``q`` in the common frame in which
        they are compared (axes turned, scaled by reach, relative rotations): (n, 4, 4) or (B, n, 4, 4)."""
        if side == "learner":
            return self._l.frame.apply(self.learner.poses(q), self.learner.pose_index)
        qe = self._hold(self.expert.chain.as_array(q, where="expert configuration"))
        return self._e.frame.apply(self.expert.poses(qe), self.expert.pose_index)

    def base_frame(self, side: str) -> tuple[FloatArray, dict[str, str]]:
        """How ``side``'s base axes were turned into the common frame: A (3, 3; rows forward, left,
        up in the description's base frame) and the cue of each axis (``up``, ``forward``,
        ``front``; :mod:`c4il_matcher.body.body_frame`). Axes named by hand have the cue ``named``."""
        frame = self._l.frame if side == "learner" else self._e.frame
        if frame.found is not None:
            return frame.rotation.copy(), dict(frame.found.cues)
        return frame.rotation.copy(), {"up": "named", "forward": "named", "front": "named"}

    def _hold(self, qe: FloatArray) -> FloatArray:
        """``qe`` (one or a batch) with the ``expert_held`` joints at their reference values."""
        if not len(self._held):
            return qe
        out = np.array(qe, dtype=np.float64)
        out[..., self._held] = self._held_values
        return out


def _reference(
    full: EmbodimentGraph, graph: EmbodimentGraph, ref: Configuration | None, where: str
) -> FloatArray:
    """A reference configuration of ``graph``: zeros for None; where ``graph`` holds a base out of
    ``full`` (``separate_base``), one given for every joint of ``full`` keeps the limbs' values."""
    if ref is None:
        return np.zeros(graph.chain.n_joints)
    if graph is full:
        return full.chain.as_array(ref, where=where)
    if isinstance(ref, Mapping):
        if set(ref) <= set(graph.joint_names) | set(full.base.joints) and set(graph.joint_names) <= set(ref):
            return graph.chain.as_array({n: ref[n] for n in graph.joint_names}, where=where)
    elif np.shape(ref)[-1:] == (graph.chain.n_joints,):
        return graph.chain.as_array(ref, where=where)
    arr = full.chain.as_array(ref, where=where)
    return arr[..., [full.joint_names.index(n) for n in graph.joint_names]]


def _single(chain: KinematicChain, q: Configuration, where: str) -> FloatArray:
    """A validated single configuration (n_joints,), with a fast path for float arrays of the right shape."""
    # A sum is finite exactly when every term is (or it overflows: then the full check decides).
    if (
        type(q) is np.ndarray
        and q.dtype == np.float64
        and q.shape == (chain.n_joints,)
        and math.isfinite(sum(q.tolist()))
    ):
        return q
    arr = chain.as_array(q, where=where)
    if arr.ndim != 1:
        raise ConfigurationError(
            f"{where}: distance() and reward() take one configuration of shape ({chain.n_joints},); "
            f"got shape {arr.shape}: use distance_batch() / reward_batch() for batches"
        )
    return arr


def model_for(
    learner: EmbodimentGraph | str, expert: EmbodimentGraph | str, params: MatchParams | None = None
) -> CorrespondenceModel:
    """Convenience: build a model from graphs or robot specs (built-in names, URDF or MJCF paths)."""
    from c4il_matcher.body.robots import load_robot

    gl = learner if isinstance(learner, EmbodimentGraph) else load_robot(learner)
    ge = expert if isinstance(expert, EmbodimentGraph) else load_robot(expert)
    return CorrespondenceModel.build(gl, ge, params)


__all__ = ["CorrespondenceModel", "model_for"]
