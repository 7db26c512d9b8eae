"""The per-step hot path of the reward: d_C for one configuration pair, through MuJoCo.

:class:`~c4il_matcher.reward.model.CorrespondenceModel` builds one :class:`FastPath` per model; the
batched path (numpy forward kinematics) is the model's own and gives the same distances.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.kinematics import MujocoKinematics
from c4il_matcher.reward.common_frame import Side

FloatArray = NDArray[np.float64]


def _as_slice(index: NDArray[np.intp]) -> slice | NDArray[np.intp]:
    """A contiguous ascending index as a slice (cheaper to assign through), else the index itself."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


# ||R_l - R_e||_F = 2 sqrt(2) sin(theta / 2): the angle from nine differences (well conditioned
# near 0, where rewards are decided; within 1e-8 rad near pi).
_HALF_CHORD = 1.0 / (2.0 * math.sqrt(2.0))


class FastPath:
    """d_C for one configuration pair through a shared MuJoCo model of both robots.

    Every array it touches is a view into MuJoCo's memory or precomputed, so a call is one
    ``mj_kinematics`` and about a dozen small numpy operations (``take`` on flat views; the
    rotation angle from the Frobenius distance of the two rotation matrices, the same angle as
    the trace form of the batched path).
    """

    def __init__(self, learner: Side, expert: Side, w_rot: float) -> None:
        self.mj = MujocoKinematics(
            [
                (
                    side.graph.chain,
                    side.frame.scale,
                    side.frame.offset,
                    side.frame.rotation,
                    side.frame.corrections,
                )
                for side in (learner, expert)
            ]
        )
        data = self.mj.data
        sites_l = self.mj.site_ids[0][learner.nodes]
        sites_e = self.mj.site_ids[1][expert.nodes]
        self.index_l, self.index_e = (_as_slice(i) for i in self.mj.qpos_index)
        self.qpos = data.qpos  # a view: writing it writes MuJoCo's qpos
        self.xpos = data.site_xpos.ravel()
        self.xmat = data.site_xmat.ravel()
        for view, source in ((self.xpos, data.site_xpos), (self.xmat, data.site_xmat)):
            if not np.shares_memory(view, source):  # pragma: no cover - MuJoCo arrays are contiguous
                raise RuntimeError("MuJoCo site arrays are not contiguous")
        # One take per array: row 0 the learner's entries, row 1 the expert's.
        xyz = np.arange(3)
        self.pos_idx = np.stack([sites_l[:, None] * 3 + xyz, sites_e[:, None] * 3 + xyz])
        nine = np.arange(9)
        self.rot_idx = np.stack([sites_l[:, None] * 9 + nine, sites_e[:, None] * 9 + nine])
        self.w_rot = w_rot
        self.qscale = self.mj.qscale if self.mj.needs_qscale else None
        # Scales per side, written with the configuration in one multiply when both are slices.
        self.scale_l: FloatArray | None = None
        self.scale_e: FloatArray = np.ones(0)
        if self.qscale is not None and isinstance(self.index_l, slice) and isinstance(self.index_e, slice):
            self.scale_l, self.scale_e = self.qscale[self.index_l].copy(), self.qscale[self.index_e].copy()
            self.view_l, self.view_e = self.qpos[self.index_l], self.qpos[self.index_e]
        self.model = self.mj.model
        self.data = data
        self.kinematics = self.mj._kinematics

    def _load(self, ql: FloatArray, qe: FloatArray) -> None:
        """Both configurations into MuJoCo's qpos (scaled where joints need it), then the kinematics."""
        if self.scale_l is not None:
            np.multiply(ql, self.scale_l, out=self.view_l)
            np.multiply(qe, self.scale_e, out=self.view_e)
        else:
            qpos = self.qpos
            qpos[self.index_l] = ql
            qpos[self.index_e] = qe
            if self.qscale is not None:
                np.multiply(qpos, self.qscale, out=qpos)
        self.kinematics(self.model, self.data)

    # The two paths below do the same arithmetic, element by element: squares summed along the
    # last axis (the same reduction for one row and for many), the pairs summed in order from 0
    # (Python's sum for one, a running sum for many). So row k of distances() is distance() of
    # row k, to the last bit, on any machine: a batch of environments gets what each gets alone.

    def distance(self, ql: FloatArray, qe: FloatArray) -> float:
        self._load(ql, qe)
        p = self.xpos.take(self.pos_idx)
        dp = p[0] - p[1]
        total = sum(np.sqrt((dp * dp).sum(axis=-1)).tolist())
        if self.w_rot != 0.0:
            r = self.xmat.take(self.rot_idx)
            dr = r[0] - r[1]
            half_sin = np.minimum(np.sqrt((dr * dr).sum(axis=-1)) * _HALF_CHORD, 1.0)
            total += 2.0 * self.w_rot * sum(np.arcsin(half_sin).tolist())
        return total

    def distances(self, ql: FloatArray, qe: FloatArray) -> FloatArray:
        """``distance`` of each row of ``ql`` (R, n_l) and ``qe`` (R, n_e), in one call: the
        kinematics per row (MuJoCo's, as for one), the rest once for all rows."""
        rows = len(ql)
        p = np.empty((rows, *self.pos_idx.shape))
        r = np.empty((rows, *self.rot_idx.shape)) if self.w_rot != 0.0 else None
        for k in range(rows):
            self._load(ql[k], qe[k])
            p[k] = self.xpos.take(self.pos_idx)
            if r is not None:
                r[k] = self.xmat.take(self.rot_idx)
        dp = p[:, 0] - p[:, 1]
        total = _running_sum(np.sqrt((dp * dp).sum(axis=-1)))
        if r is not None:
            dr = r[:, 0] - r[:, 1]
            half_sin = np.minimum(np.sqrt((dr * dr).sum(axis=-1)) * _HALF_CHORD, 1.0)
            total = total + 2.0 * self.w_rot * _running_sum(np.arcsin(half_sin))
        return total


def _running_sum(values: FloatArray) -> FloatArray:
    """The sum of each row of ``values`` (R, n), in order from 0, as Python's ``sum`` of the row."""
    total = np.zeros(len(values))
    for k in range(values.shape[1]):
        total += values[:, k]
    return total
