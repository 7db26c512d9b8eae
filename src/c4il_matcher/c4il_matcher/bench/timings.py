"""`c4il bench`: timings of the correspondence core, all measured in one run.

Prints forward kinematics, the per-step reward (one call and batched) for the pendulum pair and a
30-node pair, and the 30-node matching solve with the factorised product against a power iteration
on the explicitly built K. Figures are the best of several repeats (the least disturbed by other
load), in microseconds unless marked.
"""

from __future__ import annotations

import argparse
import functools
import os
import time
from collections.abc import Callable

# One BLAS thread: the figures are per-core costs, and threads fighting over a shared machine
# would slow the dense reference most. (Only effective when numpy is not imported yet.)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from c4il_matcher.body.graph import EmbodimentGraph  # noqa: E402


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--batch", type=int, default=1000, help="batch size of the batched figures (default 1000)"
    )
    parser.add_argument(
        "--repeat", type=int, default=5, help="repeats per figure; the best is shown (default 5)"
    )
    parser.add_argument("--nodes", type=int, default=30, help="nodes of the large random pair (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random graphs (default 0)")


def _best(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Best mean seconds per call over ``repeat`` runs of ``number`` calls."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def run(args: argparse.Namespace) -> int:
    from c4il_matcher.body.body_frame import find_body_frame
    from c4il_matcher.body.robots import load_robot, random_robot
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.matching.affinity import FactorisedAffinity
    from c4il_matcher.matching.correspond import correspond
    from c4il_matcher.matching.presets import DEFAULT_PRESET, PRESETS
    from c4il_matcher.matching.solvers import SolverOptions, power_iteration, power_iteration_dense
    from c4il_matcher.reward.model import CorrespondenceModel

    if args.batch < 1 or args.repeat < 1 or args.nodes < 2:
        print("c4il bench: --batch and --repeat must be >= 1 and --nodes >= 2")
        return 2
    rng = np.random.default_rng(args.seed)
    rep, b = args.repeat, args.batch
    us = 1e6
    try:
        learner, expert = load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum")
        big_l = random_robot(args.nodes, seed=args.seed, name="random_l")
        big_e = random_robot(args.nodes, seed=args.seed + 1, name="random_e")
        default, thesis = PRESETS[DEFAULT_PRESET], PRESETS["thesis"]
        models = {
            name: (
                CorrespondenceModel.build(learner, expert, params),
                CorrespondenceModel.build(big_l, big_e, params),
            )
            for name, params in ((DEFAULT_PRESET, default), ("thesis", thesis))
        }
        pend = models[DEFAULT_PRESET][0]
    except MatcherError as exc:
        print(f"c4il bench: {exc}")
        return 1

    print(f"c4il bench  (best of {args.repeat}; batch {b}; numpy {np.__version__})")
    print()
    print("forward kinematics (inverted_double_pendulum, all 4 nodes)")
    q1 = rng.uniform(-1, 1, learner.chain.n_joints)
    qb = rng.uniform(-1, 1, (b, learner.chain.n_joints))
    t_fk1 = _best(lambda: learner.poses(q1), 2000, rep)
    t_fkb = _best(lambda: learner.poses(qb), 20, rep) / b
    mj = pend._fast
    t_mj = _best(functools.partial(mj.mj.update, q1, np.zeros(expert.chain.n_joints)), 20000, rep)
    print(f"  numpy chain, one configuration   {t_fk1 * us:9.2f} us")
    print(f"  numpy chain, batched             {t_fkb * us:9.3f} us per configuration")
    print(f"  mj_kinematics, both robots       {t_mj * us:9.2f} us")
    print()

    rows = []
    cases = [
        (f"{name}: {label}", model)
        for name, (p_model, b_model) in models.items()
        for label, model in (("pendulum pair", p_model), (f"{args.nodes}-node pair", b_model))
    ]
    for label, model in cases:
        ql = rng.uniform(-1, 1, model.learner.chain.n_joints)
        qe = rng.uniform(-1, 1, model.expert.chain.n_joints)
        qlb = rng.uniform(-1, 1, (b, model.learner.chain.n_joints))
        qeb = rng.uniform(-1, 1, (b, model.expert.chain.n_joints))
        t1 = _best(functools.partial(model.reward, ql, qe), 5000, rep)
        tb = _best(functools.partial(model.reward_batch, qlb, qeb), 10, rep) / b
        rows.append((label, len(model.correspondence.pairs), t1, tb))
    print("per-step reward r = exp(-d_C / tau)")
    for label, pairs, t1, tb in rows:
        print(f"  {label:28s} one call {t1 * us:8.2f} us   batched {tb * us:7.3f} us/step   ({pairs} pairs)")
    print("  targets: pendulum <= 10 us a call, 30-node <= 60 us; batched much less")
    print()

    # The default preset's whole solve (affinities, solver, Hungarian, rule) at the sizes.
    print(f"correspondence solve, preset {DEFAULT_PRESET} ({default.solver}): a random tree against itself")
    for want in sorted({args.nodes, 60}):
        tree = _tree_of_graph_size(want, args.seed + 2, default.graph)
        model = CorrespondenceModel.build(tree, tree, default)
        arrays = tree.with_rule(default.graph).arrays(
            model.common_poses("learner", np.zeros(tree.chain.n_joints))
        )
        n = arrays.n_nodes
        t_solve = _best(functools.partial(correspond, arrays, arrays, default), 5, rep)
        t_build = _best(functools.partial(CorrespondenceModel.build, tree, tree, default), 3, rep)
        # The model finds the frame from the reference pose's frames, which it computes anyway.
        body = tree.with_rule(default.graph)
        frames = body.chain.poses(np.zeros(body.chain.n_joints))
        t_frame = _best(functools.partial(find_body_frame, body, frames=frames), 5, rep)
        print(
            f"  {n:3d} x {n:3d} graph nodes  solve {t_solve * 1e3:7.3f} ms   "
            f"body frame {t_frame * 1e3:6.3f} ms a robot   "
            f"solve with both frames {(t_solve + 2 * t_frame) * 1e3:7.3f} ms   "
            f"whole model {t_build * 1e3:7.3f} ms (graphs, frames, solve, the MuJoCo model of the reward)"
        )
    print("  targets: solve <= 20 ms for 60 x 60 nodes; the solve with both robots' frames < 5 ms at 61")
    print()

    # The matching solve: a 30-node robot against a noisy, permuted copy of itself (the job the
    # matcher does: the same structure seen through another description), factorised against
    # dense K, same start, same number of iterations.
    from c4il_matcher.body.graph_arrays import GraphArrays
    from c4il_matcher.matching.affinity import edge_affinity, node_affinity

    al = big_l.arrays()
    perm = rng.permutation(al.n_nodes)
    noisy = al.poses.copy()
    noisy[:, :3, 3] += rng.normal(scale=0.02, size=(al.n_nodes, 3))
    ae = GraphArrays(al.names, noisy, al.edges, al.features).permuted(perm)
    params = thesis  # the thesis' spectral matching: what the factorised product is for
    corr, sigma_e, sigma_v = correspond(al, ae, params)
    recovered = all(int(perm[a]) == i for i, a in corr.pairs)
    ke = edge_affinity(al.edge_lengths(), ae.edge_lengths(), sigma_e)
    kv = node_affinity(al.poses, ae.poses, sigma_v, params.w_rot, al.features[:, :2], ae.features[:, :2], 2.0)
    aff = FactorisedAffinity.build(al.incidence(), ae.incidence(), ke, kv)
    opts = SolverOptions(max_iter=params.max_iter, tol=params.tol)
    n1, n2 = aff.shape
    iters = _iterations(aff, opts)
    fixed = SolverOptions(max_iter=iters, tol=0.0)
    t_fact = _best(lambda: power_iteration(aff, fixed), 20, rep)
    t_build_k = _best(lambda: aff.dense(), 3, rep)
    k = aff.dense()
    t_dense = _best(lambda: power_iteration_dense(k, n1, n2, fixed), 3, rep)
    gap = np.abs(power_iteration(aff, fixed) - power_iteration_dense(k, n1, n2, fixed)).max()
    t_full = _best(lambda: correspond(al, ae, params), 10, rep)
    t_pend = _best(lambda: CorrespondenceModel.build(learner, expert, params), 20, rep)
    unrelated = big_e.arrays()
    t_unrel = _best(lambda: correspond(al, unrelated, params), 3, rep)
    _c, se_u, sv_u = correspond(al, unrelated, params)
    aff_u = FactorisedAffinity.build(
        al.incidence(),
        unrelated.incidence(),
        edge_affinity(al.edge_lengths(), unrelated.edge_lengths(), se_u),
        node_affinity(
            al.poses, unrelated.poses, sv_u, 1.0, al.features[:, :2], unrelated.features[:, :2], 2.0
        ),
    )
    iters_u = _iterations(aff_u, opts)

    print(
        f"matching solve (thesis preset, spectral), {n1} x {n2} nodes: "
        "a random tree against a noisy (2 cm), permuted copy"
    )
    print(f"  power iterations to tol {opts.tol:g}     {iters}   (permutation recovered: {recovered})")
    print(f"  factorised power iteration       {t_fact * 1e3:9.3f} ms")
    print(
        f"  dense-K power iteration          {t_dense * 1e3:9.3f} ms   "
        f"(+ {t_build_k * 1e3:.1f} ms to build K)"
    )
    print(f"  speed-up factorised / dense      {t_dense / t_fact:9.1f} x   (target >= 10 x)")
    print(f"  same iterates                    max |x_f - x_d| = {gap:.1e}")
    print(
        f"  whole correspondence             {t_full * 1e3:9.3f} ms   "
        "(affinities, solve, Hungarian, rule; target <= 5 ms)"
    )
    print(f"  pendulum pair, model build       {t_pend * 1e3:9.3f} ms")
    print(
        f"  two unrelated random trees       {t_unrel * 1e3:9.3f} ms   ({iters_u} iterations: with weak node "
        "affinities K's spectrum is nearly symmetric, lambda_min ~ -lambda_max, and power iteration is slow)"
    )
    return 0


def _tree_of_graph_size(nodes: int, seed: int, rule: str) -> EmbodimentGraph:
    """A random tree whose graph under ``rule`` has at least ``nodes`` nodes (the body rule keeps one
    end point per chain end, so it drops some of a random tree's fixed leaves)."""
    from c4il_matcher.body.robots import random_robot

    frames = nodes
    while True:
        tree = random_robot(frames, seed=seed, name=f"random_{nodes}")
        if tree.with_rule(rule).n_nodes >= nodes:
            return tree
        frames += 1


def _iterations(aff: object, opts: object) -> int:
    """Power iterations the thesis' solver takes to converge on ``aff`` (capped at max_iter)."""
    from c4il_matcher.matching.affinity import FactorisedAffinity
    from c4il_matcher.matching.solvers import SolverOptions

    assert isinstance(aff, FactorisedAffinity) and isinstance(opts, SolverOptions)
    n1, n2 = aff.shape
    x = np.full((n1, n2), 1.0 / np.sqrt(n1 * n2))
    for i in range(1, opts.max_iter + 1):
        y = aff.matmat(x)
        y /= np.linalg.norm(y)
        if np.linalg.norm(y - x) < opts.tol:
            return i
        x = y
    return opts.max_iter
