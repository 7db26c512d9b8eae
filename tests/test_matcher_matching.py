"""Spectral matching, Hungarian and the bidirectional rule: exact recovery of permuted copies."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4il_matcher.body.graph_arrays import GraphArrays
from c4il_matcher.body.robots import load_robot, random_robot
from c4il_matcher.errors import ParameterError
from c4il_matcher.matching.affinity import FactorisedAffinity
from c4il_matcher.matching.correspond import correspond
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.matching.solvers import (
    SOLVERS,
    SolverOptions,
    bidirectional,
    get_solver,
    hungarian,
    power_iteration,
    power_iteration_dense,
)


def _recovers(a: GraphArrays, seed: int, solver: str = "spectral") -> bool:
    perm = np.random.default_rng(seed).permutation(a.n_nodes)
    b = a.permuted(perm)
    corr, _se, _sv = correspond(a, b, MatchParams(solver=solver))
    # node i of a must be paired with the node of b that is old node i, and nothing else
    return sorted(corr.pairs) == sorted((int(perm[j]), j) for j in range(a.n_nodes))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("n", [4, 9, 20])
def test_chain_matched_to_permuted_copy_recovers_permutation(n: int, seed: int) -> None:
    assert _recovers(random_robot(n, seed=seed, chain=True).arrays(), seed)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("n", [5, 12, 30])
def test_tree_matched_to_permuted_copy_recovers_permutation(n: int, seed: int) -> None:
    assert _recovers(random_robot(n, seed=seed).arrays(), seed)


@pytest.mark.parametrize("robot", ["ant", "half_cheetah", "human", "dolphin", "inverted_double_pendulum"])
@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_shipped_robot_matched_to_permuted_copy(robot: str, solver: str) -> None:
    # The ant's four legs are alike in structure; only their geometry tells them apart.
    assert _recovers(load_robot(robot).arrays(), seed=11, solver=solver)


def test_power_iteration_matches_dense_and_is_deterministic() -> None:
    a = random_robot(8, seed=1).arrays()
    b = random_robot(7, seed=2).arrays()
    rng = np.random.default_rng(0)
    aff = FactorisedAffinity.build(a.incidence(), b.incidence(), rng.random((7, 6)), rng.random((8, 7)))
    opts = SolverOptions(max_iter=50, tol=0.0)
    x = power_iteration(aff, opts)
    assert np.allclose(x, power_iteration_dense(aff.dense(), 8, 7, opts), atol=1e-12)
    assert np.array_equal(x, power_iteration(aff, opts))
    # converged: the leading eigenvector of K
    xc = power_iteration(aff, SolverOptions(max_iter=5000, tol=1e-13)).reshape(-1, order="F")
    _w, v = np.linalg.eigh(aff.dense())
    assert abs(abs(float(xc @ v[:, -1])) - 1.0) < 1e-6


def test_bidirectional_rule_covers_both_graphs() -> None:
    scores = np.array([[0.9, 0.1, 0.0], [0.2, 0.8, 0.1], [0.1, 0.3, 0.7], [0.0, 0.6, 0.4]])
    pairs = hungarian(scores)
    assert sorted(pairs) == [(0, 0), (1, 1), (2, 2)]
    m = bidirectional(scores, pairs)
    assert m[3, 1] == 1 and m.sum() == 4  # the unmatched row takes its best column
    assert np.all(m.sum(axis=1) >= 1) and np.all(m.sum(axis=0) >= 1)
    mt = bidirectional(scores.T, hungarian(scores.T))
    assert np.array_equal(mt, m.T)


def test_unknown_solver_is_named() -> None:
    with pytest.raises(ParameterError, match="unknown solver 'magic'"):
        get_solver("magic")


# -------------------------------------------------------------------- chain order of two arms
ROBOTS_DIR = Path(__file__).parent / "data" / "robots"


def _arm_pairs(learner: str, expert: str, chain_order_weight: float | None = None) -> dict[str, set[str]]:
    from c4il_matcher.reward.model import model_for

    model = model_for(str(ROBOTS_DIR / f"{learner}.urdf"), str(ROBOTS_DIR / f"{expert}.urdf"))
    if chain_order_weight is not None:
        params = dataclasses.replace(model.params, chain_order_weight=chain_order_weight)
        model = model_for(model.learner, model.expert, params)
    corr = model.correspondence
    out: dict[str, set[str]] = {}
    for i, a in corr.pairs:
        out.setdefault(corr.learner_nodes[i], set()).add(corr.expert_nodes[a])
    return out


def test_two_arms_pair_joint_i_with_joint_i_by_chain_order() -> None:
    """xArm7's zero pose folds its forearm down, Panda's stands straight up: by pose and tree
    distances alone joint 7 pairs with Panda's fingers and joints 5-6 with joint 7."""
    ordered = _arm_pairs("xarm7", "panda")
    assert "panda_joint7" in ordered["joint7"]
    assert ordered["joint5+joint6"] == {"panda_joint5+panda_joint6"}
    assert ordered["joint4"] == {"panda_joint4"}
    unordered = _arm_pairs("xarm7", "panda", chain_order_weight=0.0)
    assert "panda_joint7" not in unordered["joint7"]


def test_chain_order_counts_only_between_two_arms() -> None:
    from c4il_matcher.matching.correspond import _chain_order_cost

    arm = load_robot(ROBOTS_DIR / "ur5.urdf").with_rule("body")
    dog = load_robot(ROBOTS_DIR / "go1.urdf").with_rule("body")
    assert arm.is_serial_arm and not dog.is_serial_arm
    # a fan of fingers at the tip is still an arm
    assert load_robot(ROBOTS_DIR / "panda.urdf").with_rule("body").is_serial_arm
    assert not load_robot("walker2d").with_rule("body").is_serial_arm  # a planar base
    same = _chain_order_cost(arm.arrays(), arm.arrays())
    assert np.all(np.diag(same) == 0) and same[0, -1] == 1.0
    assert not np.any(_chain_order_cost(arm.arrays(), dog.arrays()))
    with pytest.raises(ParameterError, match="chain_order_weight"):
        MatchParams(chain_order_weight=-1.0).validate()


def _graph_search_distances(graph: GraphArrays, lengths: np.ndarray) -> np.ndarray:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    n = graph.n_nodes
    adj = csr_matrix((np.maximum(lengths, 1e-12), (graph.edges[:, 0], graph.edges[:, 1])), shape=(n, n))
    return np.asarray(shortest_path(adj, directed=False))


@pytest.mark.parametrize("frames", [3, 17, 60])
def test_tree_distances_are_the_shortest_paths_however_the_nodes_are_numbered(frames: int) -> None:
    from c4il_matcher.matching.correspond import _tree_distances

    graph = random_robot(frames, seed=frames).arrays()
    for seed in range(3):
        g = graph.permuted(np.random.default_rng(seed).permutation(graph.n_nodes))
        lengths = g.edge_lengths()
        d = _tree_distances(g, lengths)
        assert np.allclose(d, _graph_search_distances(g, lengths), rtol=0.0, atol=1e-12)
        assert np.array_equal(d, d.T) and np.all(np.diag(d) == 0.0)


def test_tree_distances_of_a_forest_or_a_loop_fall_back_to_the_graph_search() -> None:
    from c4il_matcher.matching.correspond import _tree_distances

    poses = np.tile(np.eye(4), (4, 1, 1))
    for edges, lengths in (([[0, 1], [2, 3]], [1.0, 2.0]), ([[0, 1], [1, 2], [2, 0]], [1.0, 2.0, 4.0])):
        g = GraphArrays(names=list("abcd"), poses=poses, edges=np.array(edges), features=np.zeros((4, 4)))
        d = _tree_distances(g, np.array(lengths))
        assert np.array_equal(d, _graph_search_distances(g, np.array(lengths)))
    assert np.isinf(d[3, 0])  # the loop leaves node d unreached
