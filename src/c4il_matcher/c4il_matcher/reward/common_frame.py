"""The common frame in which a learner's and an expert's poses are compared (:class:`MatchParams`).

Each robot's poses are put in it before matching and before every reward: base axes turned to
x-forward, z-up (REP 103; the axes named, or found from the body by :mod:`c4il_matcher.body.body_frame`),
positions divided by the robot's reach (``scale_by_reach``) and taken
from its root node (``from_root``), the expert's shifted by ``base_offset``, and with
``rotation="relative"`` each node's rotation taken relative to its reference posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.body_frame import BodyFrame, find_body_frame
from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.matching.params import FOUND_AXES, MatchParams, axes_rotation

FloatArray = NDArray[np.float64]


@dataclass
class Frame:
    """How one robot's poses enter the common frame: p -> A p s + o, R -> A R C_k."""

    scale: float
    offset: FloatArray  # (3,)
    rotation: FloatArray  # A (3, 3)
    corrections: FloatArray | None  # C (n_frames, 3, 3) per frame of the chain, or None
    found: BodyFrame | None = None  # the body's frame that gave A, where the axes are "found"

    def apply(self, poses: FloatArray, frames: NDArray[np.intp]) -> FloatArray:
        """Poses (..., n, 4, 4) of the chain frames ``frames`` (n,) in the common frame."""
        out = np.array(poses, dtype=np.float64, copy=True)
        a = self.rotation
        out[..., :3, 3] = (poses[..., :3, 3] @ a.T) * self.scale + self.offset
        rot = a @ poses[..., :3, :3]
        if self.corrections is not None:
            rot = rot @ self.corrections[frames]
        out[..., :3, :3] = rot
        return out


@dataclass
class Side:
    """Precomputed per-robot data of the hot path."""

    graph: EmbodimentGraph
    nodes: NDArray[np.intp]  # chain frame of each pair, (P,)
    frame: Frame


def frame_of(
    graph: EmbodimentGraph, q_ref: FloatArray, p: MatchParams, axes: str, offset: FloatArray
) -> Frame:
    """The common frame of one robot: axes, reach scale, offset and reference rotations.

    With ``from_root``, positions are taken from the root node, then ``offset`` added.
    """
    frames = graph.chain.poses(q_ref)
    found = find_body_frame(graph, q_ref, frames=frames) if axes == FOUND_AXES else None
    a = found.rotation if found is not None else axes_rotation(axes)
    poses = graph.poses(q_ref)
    scale = 1.0 / max(graph.reach(poses), 1e-9) if p.scale_by_reach else 1.0
    if p.from_root:
        root = int(np.flatnonzero(graph.node_parents < 0)[0])
        offset = offset - (a @ poses[root, :3, 3]) * scale
    corrections = None
    if p.rotation == "relative":
        # R(q) R_ref^T expressed in the turned frame: A R(q) (R_ref^T A^T), a constant per frame
        ref = frames[:, :3, :3]
        corrections = np.swapaxes(ref, -1, -2) @ a.T
    return Frame(scale, offset, a, corrections, found)
