"""Graph matching: the solvers, Hungarian discretisation, the bidirectional rule (METHOD.md section 3).

A solver maps a :class:`MatchingProblem` to a relaxed score matrix (n1, n2); :func:`solve` turns
scores into the thesis' bi-directional correspondence matrix M*. Solvers are registered in
:data:`SOLVERS` by name, behind one interface:

* ``spectral`` (the thesis'): the Perron vector of the affinity K (Leordeanu and Hebert 2005);
* ``ipfp``: integer projected fixed point on the QAP score (Leordeanu, Hebert, Sukthankar 2009);
* ``rrwm``: reweighted random walks with Sinkhorn reweighting jumps (Cho, Lee, Lee, ECCV 2010);
* ``fgw``: fused Gromov-Wasserstein (Vayer et al. 2019, POT's ``fused_gromov_wasserstein``), the
  optimal-transport matching of GWIL (Fickinger et al. 2022): a coupling between the nodes that
  trades a node cost (positions, kinds) against the mismatch of intra-graph distances.

The first three climb vec(X)^T K vec(X) through the factorised product (never the dense K). They
are written here rather than taken from pygmtools, whose solvers take the dense (n1 n2)^2 K: 170 MB
and far over the time budget for 60-node graphs.

Node kinds. Where the problem carries an ``allowed`` mask (a root to a root, a joint to a joint,
an end point to an end point), every solver sees only allowed assignments, and the Hungarian step
and the bidirectional rule never pair nodes of different kinds while an allowed partner exists.

The bidirectional rule. The Hungarian step (maximising the scores) gives an injective map from the
smaller graph into the larger one: min(n1, n2) pairs. Every node of the larger graph that it leaves
unmatched is then paired with its best-scoring node of the smaller graph (argmax of its row or
column of the scores). So every node of both graphs is in at least one pair, a node of the smaller
graph can be in several, and with n1 == n2 M* is a permutation matrix.

Ties. Symmetric bodies give equal scores, and every decision here (the Hungarian step, a node's
best partner, IPFP's inner assignments) follows the tie rule of :mod:`c4il_matcher.matching.ties`, so the
correspondence is the same on every machine: scores compared at a tolerance, node order between
equal ones, and the same preference as a tiny bias inside the solvers that amplify asymmetry.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from c4il_matcher.errors import MatchingError, ParameterError
from c4il_matcher.matching.affinity import DirectedAffinity, FactorisedAffinity
from c4il_matcher.matching.ties import (
    SOLVER_BIAS,
    assignment_key,
    best_indices,
    order_preference,
    strictly_better,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SolverOptions:
    """Iteration controls shared by the solvers.

    :param max_iter: most power-iteration (or fixed-point) steps.
    :param tol: stop when ||x_new - x_old|| falls below this.
    """

    max_iter: int = 1000
    tol: float = 1e-8


@dataclass(frozen=True)
class MatchingProblem:
    """What a solver sees of two graphs.

    :param affinity: the factorised K, undirected (Eq. 3.4) or directed (already restricted to
        ``allowed`` assignments).
    :param node_cost: (n1, n2) cost of each assignment on its own (fgw), same scale as the structures.
    :param structure1: (n1, n1) intra-graph distances of graph 1 (fgw), scaled to a maximum of 1.
    :param structure2: (n2, n2) intra-graph distances of graph 2.
    :param allowed: (n1, n2) bool, assignments that may be made; None = all.
    :param fgw_alpha: weight of the structure term in fgw, in [0, 1] (0: node costs only).
    """

    affinity: FactorisedAffinity | DirectedAffinity
    node_cost: FloatArray
    structure1: FloatArray
    structure2: FloatArray
    allowed: NDArray[np.bool_] | None = None
    fgw_alpha: float = 0.5

    @property
    def shape(self) -> tuple[int, int]:
        return self.affinity.shape


Solver = Callable[[MatchingProblem, SolverOptions], FloatArray]

#: Scores (relative to the largest) at or below this count as no support for a pair (the coupling
#: of a transport solver moved no mass there).
UNSUPPORTED = 1e-6


def spectral(problem: MatchingProblem, options: SolverOptions = SolverOptions()) -> FloatArray:
    """Spectral matching, the thesis' solver: :func:`power_iteration` on the problem's K."""
    return power_iteration(problem.affinity, options)


def power_iteration(
    affinity: FactorisedAffinity | DirectedAffinity, options: SolverOptions = SolverOptions()
) -> FloatArray:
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


def ipfp(problem: MatchingProblem, options: SolverOptions = SolverOptions()) -> FloatArray:
    """Integer projected fixed point (Leordeanu, Hebert, Sukthankar 2009), started from spectral matching.

    Climbs the QAP score vec(X)^T K vec(X) over discrete assignments; returns the best discrete X
    found plus a small multiple of the spectral scores (so ties and the bidirectional rule still
    see graded scores).
    """
    affinity = problem.affinity
    spectral = power_iteration(affinity, options)
    x = spectral.copy()
    best, best_score = x, -np.inf
    for _ in range(min(options.max_iter, 100)):
        kx = affinity.matmat(x)
        b = _assignment_matrix(kx, problem.allowed)
        d = b - x
        kd = affinity.matmat(d)
        curvature = float(np.sum(d * kd))
        slope = float(np.sum(kx * d))
        t = 1.0 if curvature >= 0 else min(1.0, -slope / curvature)
        x_new = x + t * d
        score = float(np.sum(b * affinity.matmat(b)))
        if best_score == -np.inf or strictly_better(score, best_score):  # a tie keeps the first
            best, best_score = b, score
        converged = np.linalg.norm(x_new - x) < options.tol
        x = x_new
        if converged:
            break
    return best + 1e-3 * spectral / max(float(spectral.max()), 1e-300)


def rrwm(
    problem: MatchingProblem,
    options: SolverOptions = SolverOptions(),
    alpha: float = 0.2,
    beta: float = 30.0,
) -> FloatArray:
    """Reweighted random walks (Cho, Lee, Lee 2010) on the factorised K.

    x <- alpha P x + (1 - alpha) y, with P = K / max row sum of K and y the reweighting jump:
    exp(beta P x / max(P x)) made doubly stochastic by Sinkhorn (the one-to-one constraint), then
    x normalised to sum 1. alpha and beta are the paper's (and pygmtools') defaults.
    """
    affinity = problem.affinity
    n1, n2 = affinity.shape
    d_max = float(affinity.matmat(np.ones((n1, n2))).max())
    if not math.isfinite(d_max) or d_max <= 0.0:
        raise MatchingError(f"rrwm: the affinity has no positive entry (max row sum {d_max})")
    mask = None if problem.allowed is None else problem.allowed.astype(np.float64)
    x = np.full((n1, n2), 1.0 / (n1 * n2)) if mask is None else mask / mask.sum()
    # A symmetric start is a fixed point the jumps leave along whatever asymmetry there is: give
    # them node order's (ties.py), so rounding noise never picks the direction.
    order_bias = 1.0 - SOLVER_BIAS * order_preference(n1, n2)
    for _ in range(min(options.max_iter, 200)):
        px = affinity.matmat(x) / d_max
        top = float(px.max())
        if top <= 0.0:
            break
        y = np.exp(beta * (px / top - 1.0)) * order_bias
        if mask is not None:
            y *= mask
        y = _sinkhorn(y)
        x_new = alpha * px + (1.0 - alpha) * y / max(float(y.sum()), 1e-300)
        x_new /= float(x_new.sum())
        converged = float(np.abs(x_new - x).sum()) < options.tol
        x = x_new
        if converged:
            break
    return x


def _sinkhorn(y: FloatArray, iters: int = 30) -> FloatArray:
    """Alternate row and column normalisation of a non-negative (n1, n2) matrix (rectangular: the
    smaller side sums to 1, the larger to n_small / n_large)."""
    n1, n2 = y.shape
    y = y + 1e-30
    for _ in range(iters):
        if n1 <= n2:
            y /= y.sum(axis=1, keepdims=True)
            y /= np.maximum(y.sum(axis=0, keepdims=True), 1.0)
        else:
            y /= y.sum(axis=0, keepdims=True)
            y /= np.maximum(y.sum(axis=1, keepdims=True), 1.0)
    return y


def fgw(problem: MatchingProblem, options: SolverOptions = SolverOptions()) -> FloatArray:
    """Fused Gromov-Wasserstein coupling (POT), uniform node weights -> (n1, n2).

    Minimises (1 - alpha) <C_node, T> + alpha sum |C1_ik - C2_jl|^2 T_ij T_kl over couplings T with
    uniform marginals, by POT's conditional gradient from the product coupling. Disallowed
    assignments get a node cost high enough that no coupling spends mass on them.
    """
    ot = _pot()

    n1, n2 = problem.shape
    cost = _fgw_cost(problem)
    p = np.full(n1, 1.0 / n1)
    q = np.full(n2, 1.0 / n2)
    coupling = ot.gromov.fused_gromov_wasserstein(
        cost,
        problem.structure1,
        problem.structure2,
        p,
        q,
        loss_fun="square_loss",
        alpha=problem.fgw_alpha,
        max_iter=min(options.max_iter, 500),
        tol_rel=1e-9,
        tol_abs=1e-9,
    )
    return _with_fgw_cost(np.asarray(coupling, dtype=np.float64), problem)


def srfgw(problem: MatchingProblem, options: SolverOptions = SolverOptions()) -> FloatArray:
    """Semi-relaxed fused Gromov-Wasserstein (Vincent-Cuaz et al. 2022, POT) -> (n1, n2).

    The smaller graph's nodes each send their (uniform) mass; the larger graph's nodes receive
    whatever the objective gives them. Balanced fgw must push every node's equal share of mass
    somewhere, so where one graph has more nodes in one region (a hand of seven finger joints
    against a hand of one) it drags neighbouring nodes (wrist, elbow) into that region; the
    semi-relaxed coupling lets them stay. Graphs of equal size get the balanced coupling (:func:`fgw`):
    there the relaxation would only let two nodes share one partner.
    """
    ot = _pot()

    n1, n2 = problem.shape
    if n1 == n2:
        return fgw(problem, options)
    cost = _fgw_cost(problem)
    c1, c2 = problem.structure1, problem.structure2
    flip = n1 > n2
    if flip:
        cost, c1, c2 = cost.T, c2, c1
    p = np.full(cost.shape[0], 1.0 / cost.shape[0])
    coupling = ot.gromov.semirelaxed_fused_gromov_wasserstein(
        cost,
        c1,
        c2,
        p,
        loss_fun="square_loss",
        alpha=problem.fgw_alpha,
        max_iter=min(options.max_iter, 500),
        tol_rel=1e-9,
        tol_abs=1e-9,
    )
    out = np.asarray(coupling, dtype=np.float64)
    return _with_fgw_cost(out.T if flip else out, problem)


def _with_fgw_cost(coupling: FloatArray, problem: MatchingProblem) -> FloatArray:
    """A coupling plus a tie-breaker far below its smallest mass: the negated FGW cost of each
    single assignment given the coupling, (1 - alpha) C_node + alpha sum_kl (C1_ik - C2_jl)^2 T_kl.

    Nodes that receive no mass (the semi-relaxed coupling leaves some; the bidirectional rule then
    pairs them by score) so get the partner that fits the matched rest of the graph best: the
    fingers of one hand go to the other robot's hand, not to the hip that hangs beside it.
    """
    t = coupling
    c1, c2 = problem.structure1, problem.structure2
    structure = (c1**2 @ t.sum(axis=1))[:, None] + (c2**2 @ t.sum(axis=0))[None, :] - 2.0 * (c1 @ t @ c2.T)
    alpha = problem.fgw_alpha
    cost = (1.0 - alpha) * problem.node_cost + alpha * structure
    span = float(cost.max(initial=0.0) - cost.min(initial=0.0)) or 1.0
    return t + 1e-9 * float(t.max(initial=0.0)) * (1.0 - (cost - cost.min()) / span)


def _pot() -> Any:
    """POT, with its array backends other than numpy left out: registering its torch backend
    imports torch, 2 of the 3 s POT's import takes here, and the solvers run on numpy arrays."""
    for key in ("POT_BACKEND_DISABLE_PYTORCH", "POT_BACKEND_DISABLE_JAX", "POT_BACKEND_DISABLE_TENSORFLOW"):
        os.environ.setdefault(key, "1")
    import ot

    return ot


def _fgw_cost(problem: MatchingProblem) -> FloatArray:
    """Node costs with disallowed assignments raised above every allowed one, plus node order's
    preference as a bias (ties.py): the conditional gradient's first step from the product coupling
    is a linear programme, and on a symmetric body its optimum is a tie that noise would break."""
    cost = np.array(problem.node_cost, dtype=np.float64)
    span = float(cost.max(initial=0.0) - cost.min(initial=0.0)) or 1.0
    cost = cost + SOLVER_BIAS * span * order_preference(*cost.shape)
    if problem.allowed is not None:
        cost = np.where(problem.allowed, cost, cost + cost.max(initial=0.0) + 10.0)
    return cost


SOLVERS: dict[str, Solver] = {"spectral": spectral, "ipfp": ipfp, "rrwm": rrwm, "fgw": fgw, "srfgw": srfgw}
#: Solvers whose scores are a transport coupling (zero: no mass moved, no support for a pair).
TRANSPORT_SOLVERS = frozenset({"fgw", "srfgw"})


def get_solver(name: str) -> Solver:
    """The registered solver called ``name``."""
    try:
        return SOLVERS[name]
    except KeyError:
        raise ParameterError(f"unknown solver {name!r}; expected one of {sorted(SOLVERS)}") from None


def prepare_solver(name: str) -> Solver:
    """:func:`get_solver`, with the library the solver runs on imported now (POT for the transport
    solvers, 0.7 s on a first call here), so that a first solve's ``solve_seconds`` times the solve
    and not an import."""
    solver = get_solver(name)
    if name in TRANSPORT_SOLVERS:
        _pot()
    return solver


def _assignment_matrix(scores: FloatArray, allowed: NDArray[np.bool_] | None = None) -> FloatArray:
    rows, cols = _assignment(_masked(scores, allowed))
    out = np.zeros_like(scores)
    out[rows, cols] = 1.0
    return out


def _masked(scores: FloatArray, allowed: NDArray[np.bool_] | None) -> FloatArray:
    """Scores with disallowed assignments far below every allowed one (kept finite for scipy)."""
    if allowed is None:
        return scores
    return np.where(allowed, scores, -1.0 - float(np.abs(scores).max(initial=0.0)) * 2.0)


def _assignment(scores: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Maximum-score assignment (rows, cols) under the tie rule
    (:func:`c4il_matcher.matching.ties.assignment_key`)."""
    rows, cols = linear_sum_assignment(assignment_key(scores), maximize=True)
    return np.asarray(rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)


def hungarian(scores: FloatArray, allowed: NDArray[np.bool_] | None = None) -> list[tuple[int, int]]:
    """Maximum-score injective assignment between rows and columns: min(n1, n2) pairs (i, a).

    With ``allowed``, a disallowed pair is made only where the sizes force it, and then dropped:
    the bidirectional rule gives those nodes a partner of their own kind. Ties follow the rule of
    :mod:`c4il_matcher.matching.ties`: totals are compared on a grid of 2^-24 of the largest score, and of
    equal ones the assignment whose pairs agree best with the two graphs' node orders wins.
    """
    rows, cols = _assignment(_masked(scores, allowed))
    pairs = [(int(i), int(a)) for i, a in zip(rows, cols, strict=True)]
    return pairs if allowed is None else [(i, a) for i, a in pairs if allowed[i, a]]


def bidirectional(
    scores: FloatArray, assignment: list[tuple[int, int]], allowed: NDArray[np.bool_] | None = None
) -> FloatArray:
    """M* (n1, n2) in {0, 1}: the assignment plus every node left without a partner paired with its
    best-scoring allowed node of the other graph (any node where none is allowed).

    Scores are compared at 24 significant bits; of equal ones, the partner nearest in node order
    wins (:func:`c4il_matcher.matching.ties.best_indices`).
    """
    n1, n2 = scores.shape
    m = np.zeros((n1, n2))
    for i, a in assignment:
        m[i, a] = 1.0
    masked = _masked(scores, allowed)
    preference = order_preference(n1, n2)
    rows = np.flatnonzero(m.sum(axis=1) == 0)
    m[rows, best_indices(masked[rows], preference[rows])] = 1.0
    cols = np.flatnonzero(m.sum(axis=0) == 0)
    m[best_indices(masked[:, cols].T, preference[:, cols].T), cols] = 1.0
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
    problem: MatchingProblem,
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
    n1, n2 = problem.shape
    if n1 == 0 or n2 == 0:
        raise MatchingError(f"cannot match an empty graph (sizes {n1} and {n2})")
    raw = get_solver(solver)(problem, options)
    if not np.all(np.isfinite(raw)):
        raise MatchingError(f"solver {solver!r} produced non-finite scores")
    raw = np.abs(raw)  # the Perron vector is defined up to sign
    scores = raw / max(float(raw.max()), 1e-300)
    assignment = hungarian(scores, problem.allowed)
    if solver in TRANSPORT_SOLVERS:
        # A pair the coupling moved no mass to is only there because the Hungarian step must be
        # injective: drop it, and let the bidirectional rule give those nodes their best partner
        # instead (several nodes may share one).
        assignment = [(i, a) for i, a in assignment if scores[i, a] > UNSUPPORTED]
    m = bidirectional(scores, assignment, problem.allowed)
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
