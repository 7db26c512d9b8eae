"""Graph matching: spectral matching, Hungarian discretisation, the bidirectional rule (METHOD.md section 3).

A solver maps a :class:`~c4il_matcher.affinity.FactorisedAffinity` to a relaxed score matrix
(n1, n2); :func:`discretise` turns scores into the thesis' bi-directional correspondence matrix M*.
Solvers are registered in :data:`SOLVERS` by name, so alternatives plug in behind one interface.

The bidirectional rule. The Hungarian step (maximising the scores) gives an injective map from the
smaller graph into the larger one: min(n1, n2) pairs. Every node of the larger graph that it leaves
unmatched is then paired with its best-scoring node of the smaller graph (argmax of its row or
column of the scores). So every node of both graphs is in at least one pair, a node of the smaller
graph can be in several, and with n1 == n2 M* is a permutation matrix.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from c4il_matcher.affinity import FactorisedAffinity
from c4il_matcher.errors import MatchingError, ParameterError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SolverOptions:
    """Iteration controls shared by the solvers.

    :param max_iter: most power-iteration (or fixed-point) steps.
    :param tol: stop when ||x_new - x_old|| falls below this.
    """

    max_iter: int = 1000
    tol: float = 1e-8


Solver = Callable[[FactorisedAffinity, SolverOptions], FloatArray]


def power_iteration(affinity: FactorisedAffinity, options: SolverOptions = SolverOptions()) -> FloatArray:
    """Spectral matching (the thesis' solver): x <- K x / ||K x|| from the uniform start.

    K has only non-negative entries and a positive diagonal (K^v > 0), so it is primitive and the
    iteration converges to its Perron vector. Returns x reshaped to (n1, n2).
    """
    n1, n2 = affinity.shape
    x = np.full((n1, n2), 1.0 / np.sqrt(n1 * n2))
    tol2 = options.tol**2
    for _ in range(options.max_iter):
        y = affinity.matmat(x)
        norm = math.sqrt(float(np.vdot(y, y)))
        if not math.isfinite(norm) or norm == 0.0:
            raise MatchingError(f"power iteration broke down (||K x|| = {norm}); the affinities are all zero")
        y /= norm
        d = y - x
        if float(np.vdot(d, d)) < tol2:
            return y
        x = y
    return x


def power_iteration_dense(
    k: FloatArray, n1: int, n2: int, options: SolverOptions = SolverOptions()
) -> FloatArray:
    """The same power iteration on an explicit K (n1 n2, n1 n2): the benchmark's reference. -> (n1, n2)."""
    x = np.full(n1 * n2, 1.0 / np.sqrt(n1 * n2))
    for _ in range(options.max_iter):
        y = k @ x
        y /= np.linalg.norm(y)
        if np.linalg.norm(y - x) < options.tol:
            x = y
            break
        x = y
    return x.reshape((n1, n2), order="F")


def ipfp(affinity: FactorisedAffinity, options: SolverOptions = SolverOptions()) -> FloatArray:
    """Integer projected fixed point (Leordeanu, Hebert, Sukthankar 2009), started from spectral matching.

    Climbs the QAP score vec(X)^T K vec(X) over discrete assignments; returns the best discrete X
    found plus a small multiple of the spectral scores (so ties and the bidirectional rule still
    see graded scores).
    """
    spectral = power_iteration(affinity, options)
    x = spectral.copy()
    best, best_score = x, -np.inf
    for _ in range(min(options.max_iter, 100)):
        kx = affinity.matmat(x)
        b = _assignment_matrix(kx)
        d = b - x
        kd = affinity.matmat(d)
        curvature = float(np.sum(d * kd))
        slope = float(np.sum(kx * d))
        t = 1.0 if curvature >= 0 else min(1.0, -slope / curvature)
        x_new = x + t * d
        score = float(np.sum(b * affinity.matmat(b)))
        if score > best_score:
            best, best_score = b, score
        converged = np.linalg.norm(x_new - x) < options.tol
        x = x_new
        if converged:
            break
    return best + 1e-3 * spectral / max(float(spectral.max()), 1e-300)


SOLVERS: dict[str, Solver] = {"spectral": power_iteration, "ipfp": ipfp}


def get_solver(name: str) -> Solver:
    """The registered solver called ``name``."""
    try:
        return SOLVERS[name]
    except KeyError:
        raise ParameterError(f"unknown solver {name!r}; expected one of {sorted(SOLVERS)}") from None


def _assignment_matrix(scores: FloatArray) -> FloatArray:
    rows, cols = linear_sum_assignment(scores, maximize=True)
    out = np.zeros_like(scores)
    out[rows, cols] = 1.0
    return out


def hungarian(scores: FloatArray) -> list[tuple[int, int]]:
    """Maximum-score injective assignment between rows and columns: min(n1, n2) pairs (i, a)."""
    rows, cols = linear_sum_assignment(scores, maximize=True)
    return [(int(i), int(a)) for i, a in zip(rows, cols, strict=True)]


def bidirectional(scores: FloatArray, assignment: list[tuple[int, int]]) -> FloatArray:
    """M* (n1, n2) in {0, 1}: the assignment plus each unmatched node of the larger graph with a partner."""
    n1, n2 = scores.shape
    m = np.zeros((n1, n2))
    for i, a in assignment:
        m[i, a] = 1.0
    for row in np.flatnonzero(m.sum(axis=1) == 0):
        m[row, int(np.argmax(scores[row]))] = 1.0
    for col in np.flatnonzero(m.sum(axis=0) == 0):
        m[int(np.argmax(scores[:, col])), col] = 1.0
    return m


@dataclass(frozen=True)
class Correspondence:
    """A solved correspondence between a learner graph (rows) and an expert graph (columns).

    :param learner_nodes: learner node names (n1).
    :param expert_nodes: expert node names (n2).
    :param pairs: (learner index, expert index) of every nonzero of M*, sorted; every node of both
        graphs is in at least one pair.
    :param pair_scores: the relaxed score of each pair, same order as ``pairs``.
    :param scores: (n1, n2) relaxed assignment from the solver, scaled so its maximum is 1.
    :param M: (n1, n2) binary bi-directional correspondence matrix M*.
    :param solver: the solver's name.
    :param solve_seconds: wall time of building the affinities and solving.
    """

    learner_nodes: list[str]
    expert_nodes: list[str]
    pairs: list[tuple[int, int]]
    pair_scores: list[float]
    scores: FloatArray
    M: FloatArray
    solver: str
    solve_seconds: float

    def named_pairs(self) -> list[tuple[str, str]]:
        """Pairs as (learner node name, expert node name)."""
        return [(self.learner_nodes[i], self.expert_nodes[a]) for i, a in self.pairs]


def solve(
    affinity: FactorisedAffinity,
    learner_nodes: list[str],
    expert_nodes: list[str],
    solver: str = "spectral",
    options: SolverOptions = SolverOptions(),
    started: float | None = None,
) -> Correspondence:
    """Relax with ``solver``, discretise with the Hungarian algorithm, extend with the bidirectional rule.

    :param started: ``time.perf_counter()`` when the caller began building the affinities, so
        ``solve_seconds`` covers them too.
    """
    t0 = time.perf_counter() if started is None else started
    n1, n2 = affinity.shape
    if n1 == 0 or n2 == 0:
        raise MatchingError(f"cannot match an empty graph (sizes {n1} and {n2})")
    raw = get_solver(solver)(affinity, options)
    if not np.all(np.isfinite(raw)):
        raise MatchingError(f"solver {solver!r} produced non-finite scores")
    raw = np.abs(raw)  # the Perron vector is defined up to sign
    scores = raw / max(float(raw.max()), 1e-300)
    m = bidirectional(scores, hungarian(scores))
    rows, cols = np.nonzero(m)
    pairs = [(int(i), int(a)) for i, a in zip(rows, cols, strict=True)]
    return Correspondence(
        learner_nodes=list(learner_nodes),
        expert_nodes=list(expert_nodes),
        pairs=pairs,
        pair_scores=[float(scores[i, a]) for i, a in pairs],
        scores=scores,
        M=m,
        solver=solver,
        solve_seconds=time.perf_counter() - t0,
    )
