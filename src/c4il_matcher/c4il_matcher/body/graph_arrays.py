"""What the matcher sees of a graph (:class:`GraphArrays`): node names, poses, edges, structural
features; from :meth:`EmbodimentGraph.arrays <c4il_matcher.body.graph.EmbodimentGraph.arrays>`, or made
directly (tests, benchmarks), so the solvers never need the graph itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class GraphArrays:
    """What the matcher sees of a graph: node names, poses, edges, structural features.

    :param names: node names (n).
    :param poses: (n, 4, 4) node poses l_v.
    :param edges: (m, 2) node indices of the edges.
    :param features: (n, f) structural features l_s (columns :data:`c4il_matcher.body.graph.FEATURE_NAMES`).
    :param kinds: node kinds (:data:`c4il_matcher.body.graph.NODE_KINDS`), or None where unknown.
    :param serial_arm: the robot is a fixed-base serial chain
        (:attr:`EmbodimentGraph.is_serial_arm <c4il_matcher.body.graph.EmbodimentGraph.is_serial_arm>`).
    """

    names: list[str]
    poses: FloatArray
    edges: IntArray
    features: FloatArray
    kinds: list[str] | None = None
    serial_arm: bool = False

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
            kinds=None if self.kinds is None else [self.kinds[k] for k in order],
            serial_arm=self.serial_arm,
        )
