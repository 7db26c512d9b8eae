"""The factorised affinity (Eq. 3.4): equal to the explicit K, and to the familiar pairwise affinity."""

from __future__ import annotations

import numpy as np
import pytest

from c4il_matcher.body.robots import load_robot, random_robot
from c4il_matcher.matching.affinity import (
    FactorisedAffinity,
    assemble_l,
    dense_affinity,
    edge_affinity,
    node_affinity,
)


def _random_case(seed: int, n1: int, n2: int) -> tuple[FactorisedAffinity, np.ndarray, np.ndarray]:
    a = random_robot(n1, seed=seed).arrays()
    b = random_robot(n2, seed=seed + 100, chain=seed % 2 == 0).arrays()
    rng = np.random.default_rng(seed)
    ke = rng.random((len(a.edges), len(b.edges)))
    kv = rng.random((n1, n2))
    return FactorisedAffinity.build(a.incidence(), b.incidence(), ke, kv), a.edges, b.edges


@pytest.mark.parametrize("seed", range(6))
def test_factorised_product_equals_explicit_k(seed: int) -> None:
    n1, n2 = 3 + seed, 2 + 2 * seed
    aff, e1, e2 = _random_case(seed, n1, n2)
    k = aff.dense()
    assert k.shape == (n1 * n2, n1 * n2)
    assert np.allclose(k, k.T)
    # the entry-by-entry affinity: K^v on the diagonal, K^e for edge pairs in either orientation
    assert np.allclose(k, dense_affinity(e1, e2, aff.ke, aff.kv), atol=1e-12)
    rng = np.random.default_rng(seed + 7)
    for _ in range(3):
        x = rng.normal(size=(n1, n2))
        v = x.reshape(-1, order="F")
        assert np.allclose(aff.matvec(v), k @ v, atol=1e-12)
        assert np.allclose(aff.matmat(x), aff.matmat_h(x), atol=1e-12)


def test_l_blocks_cancel_the_incidence_diagonal() -> None:
    # On the pendulum pair: diag(K) is exactly K^v (the -K^e blocks of L cancel the rest).
    a, b = load_robot("inverted_double_pendulum").arrays(), load_robot("inverted_pendulum").arrays()
    ke = edge_affinity(a.edge_lengths(), b.edge_lengths(), 0.09)
    kv = node_affinity(a.poses, b.poses, 0.09, 1.0, a.features[:, :2], b.features[:, :2], 2.0)
    aff = FactorisedAffinity.build(a.incidence(), b.incidence(), ke, kv)
    assert np.allclose(np.diag(aff.dense()), kv.reshape(-1, order="F"))
    l_mat = assemble_l(ke, kv, a.incidence(), b.incidence())
    assert l_mat.shape == (len(a.edges) + a.n_nodes, len(b.edges) + b.n_nodes)


def test_affinities_are_gaussians_of_the_differences() -> None:
    ke = edge_affinity(np.array([0.0, 0.6]), np.array([0.6]), 0.09)
    assert ke[1, 0] == pytest.approx(1.0)
    assert ke[0, 0] == pytest.approx(np.exp(-0.36 / 0.09))
    t = np.tile(np.eye(4), (2, 1, 1))
    t[1, :3, 3] = [0.3, 0, 0]
    kv = node_affinity(t, t[:1], 0.09)
    assert kv[:, 0] == pytest.approx([1.0, np.exp(-1.0)])
    with pytest.raises(ValueError, match="do not fit"):
        FactorisedAffinity.build(np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 2)), np.zeros((2, 2)))


def test_directed_affinity_product_equals_its_dense_k_and_keeps_orientation() -> None:
    from c4il_matcher.matching.affinity import DirectedAffinity

    a, b = random_robot(7, seed=3).arrays(), random_robot(6, seed=4).arrays()
    rng = np.random.default_rng(0)
    ke, kv = rng.random((len(a.edges), len(b.edges))), rng.random((7, 6))
    mask = (rng.random((7, 6)) > 0.3).astype(float)
    for m in (None, mask):
        aff = DirectedAffinity(a.edges, b.edges, ke, kv, m)
        k = aff.dense()
        np.testing.assert_allclose(k, k.T)
        x = rng.random((7, 6))
        np.testing.assert_allclose(aff.matmat(x).reshape(-1, order="F"), k @ x.reshape(-1, order="F"))
    # an edge scores only against edges of its own orientation: parent with parent, child with child
    (i, j), (p, c) = a.edges[0], b.edges[0]
    k = DirectedAffinity(a.edges, b.edges, ke, kv).dense()
    assert k[i + 7 * p, j + 7 * c] == pytest.approx(ke[0, 0])
    assert k[i + 7 * c, j + 7 * p] == 0.0
    undirected = FactorisedAffinity.build(a.incidence(), b.incidence(), ke, kv).dense()
    assert undirected[i + 7 * c, j + 7 * p] == pytest.approx(ke[0, 0])


def test_directed_edges_fix_spectral_matching_of_two_unitree_quadrupeds() -> None:
    """The bug behind '0 of 12' (a1 -> go1, the thesis' graph and spectral matching): the undirected
    K of Eq. 3.4 scores a parent -> child link against a child -> parent one as well."""
    from pathlib import Path

    from c4il_matcher.body.robots import load_robot
    from c4il_matcher.matching.presets import preset_params
    from c4il_matcher.reward.model import CorrespondenceModel

    robots = Path(__file__).resolve().parent / "data" / "robots"
    a1, go1 = load_robot(robots / "a1.urdf"), load_robot(robots / "go1.urdf")

    def namesakes(directed: bool) -> int:
        params = preset_params("thesis", directed_edges=directed, max_iter=3000, tol=1e-10)
        pairs = CorrespondenceModel.build(a1, go1, params).correspondence.named_pairs()
        return sum(1 for lj, ej in pairs if lj == ej and lj in a1.joint_names)

    assert namesakes(directed=True) == 12
    assert namesakes(directed=False) < 6
