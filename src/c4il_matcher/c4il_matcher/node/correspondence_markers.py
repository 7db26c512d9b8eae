"""The correspondence as RViz2 / Foxglove markers: both skeletons side by side, a line per pair.

:func:`correspondence_geometry` is the ROS-free part (numpy in, numpy out: which points and
segments to draw, in which colour); :func:`correspondence_markers` turns it into a
visualization_msgs/MarkerArray. Layout (every marker ADD, lifetime 0 = until replaced; namespaces
and ids are fixed, so each new array replaces the previous one instead of piling up):

- ns ``learner_skeleton``: id 0 SPHERE_LIST, one sphere per graph node at its position; id 1
  LINE_LIST, one segment (two points) per graph edge.
- ns ``expert_skeleton``: the same for the expert, every point shifted by ``offset``.
- ns ``pairs``: id 0 LINE_LIST, one segment per matched pair (learner node -> expert node), both
  vertices coloured by the pair's score in [0, 1], red (0) to green (1).
- ns ``learner_labels`` / ``expert_labels`` (with node names): a TEXT_VIEW_FACING per node, id =
  node index (DELETE for a node that is not drawn).
- with ``delete_all``, a DELETEALL marker first (a new layout: stale ids of an old one go).

Non-finite input never reaches a message: a node with a non-finite position is not drawn, nor
are its edges, pairs and label; a non-finite score is drawn as 0 (NaN, -inf) or 1 (+inf).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from numpy.typing import ArrayLike, NDArray
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

LEARNER_NS = "learner_skeleton"
EXPERT_NS = "expert_skeleton"
PAIRS_NS = "pairs"
LEARNER_LABELS_NS = "learner_labels"
EXPERT_LABELS_NS = "expert_labels"
#: Marker ids inside a skeleton's namespace.
NODES_ID = 0
EDGES_ID = 1

#: RGBA of each skeleton (nodes; edges a little transparent).
LEARNER_RGBA = (0.2, 0.5, 1.0, 1.0)
EXPERT_RGBA = (1.0, 0.55, 0.1, 1.0)
EDGE_ALPHA = 0.8
PAIR_ALPHA = 0.9


@dataclass(frozen=True)
class SkeletonGeometry:
    """What is drawn of one graph.

    :param points: (k, 3) positions of the drawn nodes (offset applied), all finite.
    :param nodes: (k,) graph index of each drawn node.
    :param segments: (m, 2, 3) both ends of each drawn edge.
    """

    points: FloatArray
    nodes: IntArray
    segments: FloatArray


@dataclass(frozen=True)
class CorrespondenceGeometry:
    """What is drawn of a correspondence.

    :param learner: the learner's skeleton.
    :param expert: the expert's skeleton, shifted by the offset.
    :param pair_segments: (p, 2, 3) learner node -> expert node of each drawn pair.
    :param pairs: (p,) index into the given pairs of each drawn one.
    :param pair_rgba: (p, 4) colour of each drawn pair, in [0, 1].
    :param size: sphere diameter (lines are a third of it), from the skeletons' extent.
    """

    learner: SkeletonGeometry
    expert: SkeletonGeometry
    pair_segments: FloatArray
    pairs: IntArray
    pair_rgba: FloatArray
    size: float


def score_rgba(scores: ArrayLike) -> FloatArray:
    """(p, 4) colours red (score 0) -> green (1); scores are clamped to [0, 1], NaN counts as 0."""
    s = np.clip(np.nan_to_num(np.asarray(scores, dtype=np.float64).reshape(-1), nan=0.0), 0.0, 1.0)
    return np.stack([1.0 - s, s, np.zeros_like(s), np.full_like(s, PAIR_ALPHA)], axis=1)


def _edges(edges: ArrayLike, n: int, where: str) -> IntArray:
    e = np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    if e.size and (e.min() < 0 or e.max() >= n):
        raise ValueError(f"{where}: index out of range for {n} nodes")
    return e


def _skeleton(positions: ArrayLike, edges: ArrayLike, offset: FloatArray, where: str) -> SkeletonGeometry:
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3) + offset
    finite = np.asarray(np.isfinite(p).all(axis=1))
    e = _edges(edges, len(p), f"{where} edges")
    e = e[finite[e[:, 0]] & finite[e[:, 1]]]
    return SkeletonGeometry(points=p[finite], nodes=np.flatnonzero(finite), segments=p[e])


def correspondence_geometry(
    learner_positions: ArrayLike,
    learner_edges: ArrayLike,
    expert_positions: ArrayLike,
    expert_edges: ArrayLike,
    pairs: ArrayLike,
    scores: ArrayLike,
    offset: ArrayLike = (0.0, 1.0, 0.0),
) -> CorrespondenceGeometry:
    """The points, segments and colours of the markers (ROS-free).

    :param learner_positions: (n_l, 3) learner node positions.
    :param learner_edges: (m_l, 2) node indices of the learner's edges.
    :param expert_positions: (n_e, 3) expert node positions (before ``offset``).
    :param expert_edges: (m_e, 2) node indices of the expert's edges.
    :param pairs: (p, 2) matched (learner index, expert index).
    :param scores: (p,) score of each pair, drawn red (0) to green (1).
    :param offset: (3,) added to every expert position, so the skeletons stand side by side.
    :raises ValueError: an index out of range, mismatched lengths, a non-finite offset.
    """
    shift = np.asarray(offset, dtype=np.float64).reshape(3)
    if not np.isfinite(shift).all():
        raise ValueError(f"offset must be finite; got {shift.tolist()}")
    learner = _skeleton(learner_positions, learner_edges, np.zeros(3), "learner")
    expert = _skeleton(expert_positions, expert_edges, shift, "expert")
    pl = np.asarray(learner_positions, dtype=np.float64).reshape(-1, 3)
    pe = np.asarray(expert_positions, dtype=np.float64).reshape(-1, 3) + shift
    pr = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    rgba = score_rgba(scores)
    if len(rgba) != len(pr):
        raise ValueError(f"{len(rgba)} scores for {len(pr)} pairs")
    if pr.size and (pr.min() < 0 or pr[:, 0].max() >= len(pl) or pr[:, 1].max() >= len(pe)):
        raise ValueError(f"pairs: index out of range for {len(pl)} learner and {len(pe)} expert nodes")
    keep = np.flatnonzero(np.isfinite(pl[pr[:, 0]]).all(axis=1) & np.isfinite(pe[pr[:, 1]]).all(axis=1))
    segments = np.stack([pl[pr[keep, 0]], pe[pr[keep, 1]]], axis=1)
    # Spheres sized to the robots (a few percent of the drawn extent), within 5 mm .. 5 cm.
    drawn = np.concatenate([learner.points, expert.points - shift])
    extent = float(np.ptp(drawn, axis=0).max()) if len(drawn) else 0.0
    size = float(np.clip(0.04 * extent, 0.005, 0.05))
    return CorrespondenceGeometry(learner, expert, segments, keep, rgba[keep], size)


def _rgba(values: Sequence[float]) -> ColorRGBA:
    r, g, b, a = (float(v) for v in values)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _points(xyz: FloatArray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in xyz.reshape(-1, 3).tolist()]


def _marker(ns: str, marker_id: int, kind: int, frame_id: str, stamp: Time) -> Marker:
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp = stamp
    m.ns = ns
    m.id = marker_id
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0  # points are in frame_id itself
    return m


def _skeleton_markers(
    skeleton: SkeletonGeometry,
    ns: str,
    rgba: tuple[float, float, float, float],
    size: float,
    frame_id: str,
    stamp: Time,
) -> list[Marker]:
    nodes = _marker(ns, NODES_ID, Marker.SPHERE_LIST, frame_id, stamp)
    nodes.scale.x = nodes.scale.y = nodes.scale.z = size
    nodes.color = _rgba(rgba)
    nodes.points = _points(skeleton.points)
    edges = _marker(ns, EDGES_ID, Marker.LINE_LIST, frame_id, stamp)
    edges.scale.x = size / 3.0
    edges.color = _rgba((*rgba[:3], EDGE_ALPHA))
    edges.points = _points(skeleton.segments)
    return [nodes, edges]


def _label_markers(
    skeleton: SkeletonGeometry, names: Sequence[str], ns: str, size: float, frame_id: str, stamp: Time
) -> list[Marker]:
    drawn = dict(zip(skeleton.nodes.tolist(), skeleton.points.tolist(), strict=True))
    out = []
    for k, name in enumerate(names):
        m = _marker(ns, k, Marker.TEXT_VIEW_FACING, frame_id, stamp)
        if k not in drawn:
            m.action = Marker.DELETE  # no position: its label of an earlier array must not stay
        else:
            x, y, z = drawn[k]
            m.pose.position = Point(x=x, y=y, z=z + size)  # just above the sphere
            m.scale.z = size
            m.color = _rgba((1.0, 1.0, 1.0, 1.0))
            m.text = str(name)
        out.append(m)
    return out


def correspondence_markers(
    learner_positions: ArrayLike,
    learner_edges: ArrayLike,
    expert_positions: ArrayLike,
    expert_edges: ArrayLike,
    pairs: ArrayLike,
    scores: ArrayLike,
    *,
    frame_id: str = "world",
    stamp: Time | None = None,
    offset: ArrayLike = (0.0, 1.0, 0.0),
    learner_names: Sequence[str] | None = None,
    expert_names: Sequence[str] | None = None,
    delete_all: bool = False,
) -> MarkerArray:
    """The MarkerArray of a correspondence (layout in the module docstring).

    Arguments as :func:`correspondence_geometry`, and:

    :param frame_id: frame of every marker (positions are in it).
    :param stamp: header stamp (default zero: "latest" for RViz's transforms).
    :param learner_names: node names, drawn as labels (None: no learner labels).
    :param expert_names: the same for the expert.
    :param delete_all: start with a DELETEALL marker.
    """
    g = correspondence_geometry(
        learner_positions, learner_edges, expert_positions, expert_edges, pairs, scores, offset
    )
    for names, positions, side in (
        (learner_names, learner_positions, "learner"),
        (expert_names, expert_positions, "expert"),
    ):
        n = np.asarray(positions).reshape(-1, 3).shape[0]
        if names is not None and len(names) != n:
            raise ValueError(f"{len(names)} {side} names for {n} nodes")
    stamp = Time() if stamp is None else stamp
    markers: list[Marker] = []
    if delete_all:
        clear = Marker()
        clear.header.frame_id = frame_id
        clear.header.stamp = stamp
        clear.action = Marker.DELETEALL
        markers.append(clear)
    markers += _skeleton_markers(g.learner, LEARNER_NS, LEARNER_RGBA, g.size, frame_id, stamp)
    markers += _skeleton_markers(g.expert, EXPERT_NS, EXPERT_RGBA, g.size, frame_id, stamp)
    lines = _marker(PAIRS_NS, 0, Marker.LINE_LIST, frame_id, stamp)
    lines.scale.x = g.size / 4.0
    lines.color = _rgba((1.0, 1.0, 1.0, PAIR_ALPHA))  # per-vertex colours below take precedence
    lines.points = _points(g.pair_segments)
    lines.colors = [_rgba(c) for c in np.repeat(g.pair_rgba, 2, axis=0).tolist()]
    markers.append(lines)
    if learner_names is not None:
        markers += _label_markers(g.learner, learner_names, LEARNER_LABELS_NS, g.size, frame_id, stamp)
    if expert_names is not None:
        markers += _label_markers(g.expert, expert_names, EXPERT_LABELS_NS, g.size, frame_id, stamp)
    return MarkerArray(markers=markers)


__all__ = [
    "EXPERT_LABELS_NS",
    "EXPERT_NS",
    "LEARNER_LABELS_NS",
    "LEARNER_NS",
    "PAIRS_NS",
    "CorrespondenceGeometry",
    "SkeletonGeometry",
    "correspondence_geometry",
    "correspondence_markers",
    "score_rgba",
]
