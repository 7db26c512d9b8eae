"""Solving the correspondence of two graphs: affinities (Eq. 3.5), the factorised K (Eq. 3.4),
the solver, Hungarian and the bidirectional rule (thesis section 3.3, METHOD.md sections 2-3).

ROS-free and model-free: graph arrays (poses already in the common frame) in, a
:class:`~c4il_matcher.matching.solvers.Correspondence` out.
:class:`~c4il_matcher.reward.model.CorrespondenceModel` calls it once, at the reference configurations.
"""

from __future__ import annotations

import functools
import time

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.graph_arrays import GraphArrays
from c4il_matcher.matching.affinity import DirectedAffinity, FactorisedAffinity, edge_affinity, node_affinity
from c4il_matcher.matching.params import SIGMA_LENGTH_FRACTION, MatchParams
from c4il_matcher.matching.solvers import (
    Correspondence,
    MatchingProblem,
    SolverOptions,
    prepare_solver,
    solve,
)

FloatArray = NDArray[np.float64]


def correspond(
    learner: GraphArrays, expert: GraphArrays, params: MatchParams, started: float | None = None
) -> tuple[Correspondence, float, float]:
    """Affinities (Eq. 3.5), the factorised K (Eq. 3.4), the solver, Hungarian and the bidirectional rule.

    :param learner: the learner graph's arrays (poses already in the common frame).
    :param expert: the expert graph's arrays.
    :returns: the correspondence and the sigma_e, sigma_v used.
    """
    from c4il_matcher.body.se3 import pairwise_d_r

    p = params.validate()
    prepare_solver(p.solver)
    started = time.perf_counter() if started is None else started
    len_l, len_e = learner.edge_lengths(), expert.edge_lengths()
    sigma_e, sigma_v = _default_sigmas(p, len_l, len_e)
    allowed = None
    if p.type_mask and learner.kinds is not None and expert.kinds is not None:
        allowed = _kind_mask(learner.kinds, expert.kinds)
    ke = edge_affinity(len_l, len_e, sigma_e)
    pose_distances = pairwise_d_r(learner.poses, expert.poses, p.w_rot)
    kv = node_affinity(
        learner.poses,
        expert.poses,
        sigma_v,
        p.w_rot,
        learner.features[:, :2],
        expert.features[:, :2],
        p.sigma_s,
        distances=pose_distances,
    )
    mask = None if allowed is None else allowed.astype(np.float64)
    affinity: FactorisedAffinity | DirectedAffinity
    if p.directed_edges:
        affinity = DirectedAffinity(learner.edges, expert.edges, ke, kv, mask)
    else:
        affinity = FactorisedAffinity.build(learner.incidence(), expert.incidence(), ke, kv, mask)
    g1, g2 = _tree_distances(learner, len_l), _tree_distances(expert, len_e)
    size = max(float(g1.max(initial=0.0)), float(g2.max(initial=0.0)), 1e-12)
    problem = MatchingProblem(
        affinity=affinity,
        node_cost=pose_distances / size
        + p.shape_weight * _shape_cost(learner, expert)
        + p.chain_order_weight * _chain_order_cost(learner, expert),
        structure1=g1 / max(float(g1.max(initial=0.0)), 1e-12),
        structure2=g2 / max(float(g2.max(initial=0.0)), 1e-12),
        allowed=allowed,
        fgw_alpha=p.fgw_alpha,
    )
    corr = solve(
        problem,
        learner.names,
        expert.names,
        p.solver,
        SolverOptions(max_iter=p.max_iter, tol=p.tol),
        started=started,
    )
    return corr, sigma_e, sigma_v


def _shape_cost(g1: GraphArrays, g2: GraphArrays) -> FloatArray:
    """How differently each pair of nodes sits in its tree: subtree size and height below, each
    as a fraction of its graph's."""

    def shape(g: GraphArrays) -> FloatArray:
        f = g.features
        size, height = f[:, 2] / max(float(f[:, 2].max()), 1.0), f[:, 3] / max(float(f[:, 3].max()), 1.0)
        return np.stack([size, height], axis=1)

    a, b = shape(g1), shape(g2)
    return np.abs(a[:, None, :] - b[None, :, :]).sum(axis=-1)


def _chain_order_cost(g1: GraphArrays, g2: GraphArrays) -> FloatArray:
    """How far apart two nodes sit in chain order, counted in joints from the base, as a fraction
    of the longer chain: for two arms only (both :attr:`GraphArrays.serial_arm`), zero otherwise.

    Counted from the base, not scaled to each chain's length: joint i pairs with joint i whether or
    not a description carries a gripper at its tip."""
    if not (g1.serial_arm and g2.serial_arm):
        return np.zeros((g1.n_nodes, g2.n_nodes))
    d1, d2 = g1.features[:, 1], g2.features[:, 1]
    longer = max(float(d1.max(initial=0.0)), float(d2.max(initial=0.0)), 1.0)
    return np.abs(d1[:, None] - d2[None, :]) / longer


def _kind_mask(kinds1: list[str], kinds2: list[str]) -> NDArray[np.bool_]:
    """allowed[i, a]: same kind, or a kind the other graph lacks (then any partner)."""
    k1, k2 = np.array(kinds1), np.array(kinds2)
    allowed = k1[:, None] == k2[None, :]
    allowed[~allowed.any(axis=1), :] = True
    allowed[:, ~allowed.any(axis=0)] = True
    return allowed


def _tree_distances(graph: GraphArrays, lengths: FloatArray) -> FloatArray:
    """(n, n) path lengths along the graph's edges (geodesic distances on the tree).

    On a tree, d(i, j) = D(i) + D(j) - 2 D(lca(i, j)), with D the path length from the first node
    and lca the lowest common ancestor, whose table depends on the edges alone and is cached: at 61
    nodes about a fourteenth of the time of a general shortest-path search. A graph that is not
    one tree (a forest, a loop) takes that search."""
    n = graph.n_nodes
    if not len(graph.edges):
        return np.zeros((n, n))
    w = np.maximum(lengths, 1e-12)  # a zero-length edge still connects
    tree = _tree_structure(n, graph.edges.tobytes(), graph.edges.dtype.str)
    if tree is None:
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import shortest_path

        adj = csr_matrix((w, (graph.edges[:, 0], graph.edges[:, 1])), shape=(n, n))
        return np.asarray(shortest_path(adj, directed=False))
    order, parent, parent_edge, lca = tree
    depth = np.zeros(n)
    for k in order[1:]:  # parents come first
        depth[k] = depth[parent[k]] + w[parent_edge[k]]
    return np.maximum(depth[:, None] + depth[None, :] - 2.0 * depth[lca], 0.0)


@functools.lru_cache(maxsize=64)
def _tree_structure(
    n: int, edges_bytes: bytes, dtype: str
) -> tuple[list[int], list[int], list[int], NDArray[np.intp]] | None:
    """Breadth-first order from node 0, each node's parent and the edge to it, and the (n, n) table
    of lowest common ancestors; None where the edges do not make one tree over the n nodes."""
    edges = np.frombuffer(edges_bytes, dtype=np.dtype(dtype)).reshape(-1, 2)
    if len(edges) != n - 1:
        return None
    neighbours: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for e, (i, j) in enumerate(edges.tolist()):
        neighbours[i].append((j, e))
        neighbours[j].append((i, e))
    parent, parent_edge = [-1] * n, [-1] * n
    seen = [False] * n
    seen[0] = True
    order = [0]
    for u in order:  # grows while it is walked: breadth first
        for v, e in neighbours[u]:
            if not seen[v]:
                seen[v], parent[v], parent_edge[v] = True, u, e
                order.append(v)
    if len(order) != n:
        return None
    # below[k]: the nodes of k's subtree; lca[k] = k on them, else the parent's row.
    below = np.eye(n, dtype=bool)
    for k in reversed(order[1:]):
        below[parent[k]] |= below[k]
    lca = np.zeros((n, n), dtype=np.intp)
    for k in order[1:]:
        lca[k] = np.where(below[k], k, lca[parent[k]])
    lca.setflags(write=False)  # cached: shared by every caller
    return order, parent, parent_edge, lca


def _default_sigmas(p: MatchParams, len_l: FloatArray, len_e: FloatArray) -> tuple[float, float]:
    lengths = np.concatenate([len_l, len_e])
    lengths = lengths[lengths > 1e-9]
    scale = float(lengths.mean()) if lengths.size else 1.0
    auto = (SIGMA_LENGTH_FRACTION * scale) ** 2
    return (p.sigma_e if p.sigma_e is not None else auto, p.sigma_v if p.sigma_v is not None else auto)
