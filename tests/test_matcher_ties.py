"""The tie rule (c4il_matcher.matching.ties): the correspondence does not depend on rounding noise.

The property: the pairs do not change when both reference poses move by 1e-12 rad, for every
preset and solver, on the built-in robots, the vendored descriptions and mirror-symmetric random
trees. Before the rule, human -> dolphin under ``thesis`` changed its pairs in 8 of 10 such draws,
and ant -> half_cheetah under ``body`` in 10 of 10.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from c4il_matcher.bench.truth import LIMB_PAIRS, PENDULUMS, QUADRUPED_FAMILIES, ROBOT_AXES, SAME_FAMILY
from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.kinematics import JointSpec
from c4il_matcher.body.robots import load_robot, random_robot
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.matching.presets import PRESETS
from c4il_matcher.matching.solvers import SOLVERS, bidirectional, hungarian
from c4il_matcher.matching.ties import TIE_BITS, assignment_key, best_index, order_preference, rounded
from c4il_matcher.reward.model import CorrespondenceModel

ROBOTS = Path(__file__).resolve().parent / "data" / "robots"
NOISE_RAD = 1e-12

#: Every ordered pair of the correspondence benchmark, and the built-in pairs of the experiments.
PAIRS = list(
    dict.fromkeys(
        [
            ("human", "dolphin"),
            ("ant", "half_cheetah"),
            ("half_cheetah", "ant"),
            *[(a, b) for a, b, *_ in PENDULUMS],
            *SAME_FAMILY,
            *QUADRUPED_FAMILIES,
            *LIMB_PAIRS,
        ]
    )
)


@functools.cache
def _robot(name: str) -> EmbodimentGraph:
    path = ROBOTS / f"{name}.urdf"
    return load_robot(path) if path.exists() else load_robot(name)


def _params(preset: str, solver: str, learner: str, expert: str) -> MatchParams:
    params = dataclasses.replace(PRESETS[preset], solver=solver)
    if preset == "thesis":
        return params
    if learner in ROBOT_AXES:
        params = dataclasses.replace(params, learner_axes=ROBOT_AXES[learner])
    if expert in ROBOT_AXES:
        params = dataclasses.replace(params, expert_axes=ROBOT_AXES[expert])
    return params


def _pairs_under_noise(
    learner: EmbodimentGraph, expert: EmbodimentGraph, params: MatchParams, seed: int
) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """The named pairs at the reference poses, and with both moved by 1e-12 rad of normal noise."""
    rng = np.random.default_rng(seed)
    moved = dataclasses.replace(
        params,
        learner_reference=rng.normal(0.0, NOISE_RAD, learner.chain.n_joints),
        expert_reference=rng.normal(0.0, NOISE_RAD, expert.chain.n_joints),
    )
    before = CorrespondenceModel.build(learner, expert, params).correspondence.named_pairs()
    after = CorrespondenceModel.build(learner, expert, moved).correspondence.named_pairs()
    return before, after


# ------------------------------------------------------------------ the rule itself
def test_rounding_is_exact_and_keeps_the_stated_bits() -> None:
    x = np.array([1.0, 0.3, 1e-20, -0.7, 0.0])
    r = rounded(x)
    np.testing.assert_array_equal(rounded(r), r)  # on the grid already
    assert np.all(np.abs(r - x) <= np.abs(x) * 2.0**-TIE_BITS)
    assert rounded(np.array(0.3 + 1e-12)) == rounded(np.array(0.3))
    assert rounded(np.array(0.3 + 1e-6)) != rounded(np.array(0.3))


def test_equal_scores_pair_in_node_order_and_a_real_difference_wins() -> None:
    # Two learner legs against two expert legs that score the same: uncrossed, left with left.
    tied = np.array([[0.8, 0.8], [0.8, 0.8]])
    assert hungarian(tied) == [(0, 0), (1, 1)]
    assert hungarian(tied + np.array([[0.0, 1e-13], [0.0, 0.0]])) == [(0, 0), (1, 1)]
    # A difference of a thousandth decides, whatever the order prefers.
    assert hungarian(np.array([[0.8, 0.801], [0.801, 0.8]])) == [(0, 1), (1, 0)]
    # The whole preference of an assignment is worth less than one grid step.
    key = assignment_key(np.random.default_rng(0).random((9, 7)))
    assert float(np.ptp(key - np.round(key))) < 1.0


def test_a_nodes_best_partner_is_the_nearest_in_order_of_the_equal_ones() -> None:
    pref = order_preference(1, 5)[0]
    assert best_index(np.array([0.5, 0.9, 0.2, 0.9, 0.9]), pref) == 1  # nearest to the start of the order
    assert best_index(np.array([1e-22, 1e-20, 0.0, 0.0, 0.0]), pref) == 1  # tiny scores still compare
    scores = np.array([[0.9, 0.9, 0.9, 0.9]])
    m = bidirectional(scores, hungarian(scores))
    assert m.sum() == 4 and m[0].tolist() == [1.0, 1.0, 1.0, 1.0]


def test_the_preference_prefers_uncrossed_pairs() -> None:
    p = order_preference(4, 6)
    for i, j in [(0, 1), (1, 3), (0, 3)]:
        for a, b in [(0, 2), (1, 5), (3, 4)]:
            assert p[i, a] + p[j, b] < p[i, b] + p[j, a]


# ------------------------------------------------------------------ the property
@pytest.mark.parametrize("solver", sorted(SOLVERS))
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_pairs_do_not_move_with_the_reference_poses(preset: str, solver: str) -> None:
    """Every pair of robots the project ships or vendors, under every preset and solver."""
    moved: list[str] = []
    for k, (learner, expert) in enumerate(PAIRS):
        before, after = _pairs_under_noise(
            _robot(learner), _robot(expert), _params(preset, solver, learner, expert), seed=k
        )
        if before != after:
            moved.append(f"{learner} -> {expert}: {sorted(set(before) ^ set(after))}")
    assert not moved, f"{preset}/{solver}: pairs moved with 1e-12 rad of noise:\n" + "\n".join(moved)


def _symmetric_tree(n_limb: int, seed: int) -> EmbodimentGraph:
    """A random body of two limbs that are mirror images (y -> -y) on one root: exact left/right
    ties. Each limb is a random tree of ``n_limb`` revolute joints with fixed end points."""
    from c4il_matcher.body.se3 import exp_so3

    rng = np.random.default_rng(seed)
    limb = []  # (parent within the limb or -1 for the root, origin, axis, kind)
    for k in range(n_limb):
        parent = -1 if k == 0 else int(rng.integers(0, k))
        origin = np.eye(4)
        direction = rng.normal(size=3)
        origin[:3, 3] = direction / np.linalg.norm(direction) * rng.uniform(0.1, 0.5)
        origin[:3, :3] = exp_so3(rng.normal(scale=0.5, size=3))
        axis = rng.normal(size=3)
        limb.append((parent, origin, axis / np.linalg.norm(axis)))
    has_child = {p for p, _, _ in limb}
    mirror = np.diag([1.0, -1.0, 1.0])
    specs = [JointSpec("root", "fixed", -1, np.eye(4), np.array([0.0, 0.0, 1.0]))]
    for side, flip in (("left", False), ("right", True)):
        first = len(specs)
        for k, (parent, origin, axis) in enumerate(limb):
            if flip:
                origin = origin.copy()
                origin[:3, 3] = mirror @ origin[:3, 3]
                origin[:3, :3] = mirror @ origin[:3, :3] @ mirror
                axis = -(mirror @ axis)  # a rotation axis is a pseudo-vector
            kind = "revolute" if k in has_child else "fixed"
            specs.append(JointSpec(f"{side}_j{k}", kind, 0 if parent < 0 else first + parent, origin, axis))
    return EmbodimentGraph(f"symmetric_{n_limb}_{seed}", specs)


SETTINGS = settings(max_examples=int(os.environ.get("C4IL_HYPOTHESIS_EXAMPLES", "8")), deadline=None)


@SETTINGS
@given(
    n=st.integers(3, 8),
    m=st.integers(3, 12),
    seed=st.integers(0, 10_000),
    preset=st.sampled_from(sorted(PRESETS)),
    solver=st.sampled_from(sorted(SOLVERS)),
)
def test_pairs_of_symmetric_random_trees_do_not_move(
    n: int, m: int, seed: int, preset: str, solver: str
) -> None:
    learner = _symmetric_tree(n, seed)
    expert = random_robot(m, seed=seed + 1)
    params = dataclasses.replace(PRESETS[preset], solver=solver)
    before, after = _pairs_under_noise(learner, expert, params, seed)
    assert before == after


# ------------------------------------------------------------------ which answer a true symmetry gets
def test_the_ants_legs_against_the_cheetahs_go_by_node_order() -> None:
    """The ant's legs tie in pairs against the cheetah's front and back legs. Node order gives the
    later front leg (hip_4, front right) the cheetah's later leg (fthigh, front) and the earlier
    back leg (hip_2, back left) its earlier one (bthigh, back): a diagonal pair."""
    model = CorrespondenceModel.build(_robot("ant"), _robot("half_cheetah"), PRESETS["body"])
    pairs = set(model.correspondence.named_pairs())
    assert {("hip_4", "fthigh"), ("hip_2", "bthigh")} <= pairs
    assert not {("hip_1", "fthigh"), ("hip_3", "bthigh")} & pairs


# ------------------------------------------------------------------ another CPU's arithmetic
#: The pairs whose answer moved between SIMD and BLAS kernels before the rule.
KERNEL_PAIRS = [
    ("human", "dolphin"),
    ("ant", "half_cheetah"),
    ("talos", "g1"),
    ("g1", "talos"),
    ("go2", "a1"),
    ("anymal_c", "go1"),
]
_PAIRS_SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1])
from test_matcher_ties import all_named_pairs
print(json.dumps(all_named_pairs()))
"""


def all_named_pairs() -> dict[str, list[list[str]]]:
    """Named pairs of every preset x solver on :data:`KERNEL_PAIRS`, keyed preset/solver/pair."""
    out = {}
    for preset in sorted(PRESETS):
        for solver in sorted(SOLVERS):
            for learner, expert in KERNEL_PAIRS:
                params = _params(preset, solver, learner, expert)
                corr = CorrespondenceModel.build(_robot(learner), _robot(expert), params).correspondence
                out[f"{preset}/{solver}/{learner}/{expert}"] = [list(p) for p in corr.named_pairs()]
    return out


def test_the_pairs_are_the_same_with_other_simd_and_blas_kernels() -> None:
    """Another CPU, emulated on this one: numpy without its SIMD kernels above the baseline
    (exp, log, sin in other roundings) and OpenBLAS on its SSE3 kernels. Before the rule, 70 of the
    410 preset x solver x pair combinations of the benchmark paired differently this way."""
    import importlib
    import platform
    import subprocess
    import sys

    umath = importlib.import_module("numpy._core._multiarray_umath")  # numpy's CPU dispatch tables
    simd = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    if simd:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(simd)
    if platform.machine() in ("x86_64", "AMD64"):
        env["OPENBLAS_CORETYPE"] = "Prescott"
    if not simd and "OPENBLAS_CORETYPE" not in env:
        pytest.skip("this CPU has no numpy SIMD kernels above the baseline and no OpenBLAS core to switch")
    here = str(Path(__file__).resolve().parent)
    done = subprocess.run(
        [sys.executable, "-c", _PAIRS_SCRIPT, here], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    other = json.loads(done.stdout.strip().splitlines()[-1])
    ours = all_named_pairs()
    moved = [key for key in ours if ours[key] != other[key]]
    assert not moved, f"pairs differ between kernels: {moved}"
