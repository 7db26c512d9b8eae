"""The correspondence of the default preset does not depend on how a robot is described
(issue: renamed or reordered joints, uniform scale 0.5x - 2x, added sensor frames, joint frames
turned about their own axes, URDF or MJCF). Property tests (hypothesis) on random trees and on
real robot descriptions (tests/data/robots)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.kinematics import JointSpec
from c4il_matcher.body.robot_variants import describe_differently
from c4il_matcher.body.robots import load_robot, load_robot_from_urdf_string, random_robot
from c4il_matcher.body.se3 import exp_so3
from c4il_matcher.reward.model import CorrespondenceModel

ROBOTS = Path(__file__).resolve().parent / "data" / "robots"
# C4IL_HYPOTHESIS_EXAMPLES=500 for a longer search than the test command's.
SETTINGS = settings(
    max_examples=int(os.environ.get("C4IL_HYPOTHESIS_EXAMPLES", "20")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _maps_back(model: CorrespondenceModel, original: Callable[[str], str | None]) -> None:
    """Every node of the learner (the original) is paired exactly with the node of the expert (the
    variant) that stands for the same joints, and nothing else."""
    learner, expert = model.learner, model.expert
    partners: dict[int, set[int]] = {}
    for i, a in model.correspondence.pairs:
        partners.setdefault(i, set()).add(a)
    assert set(partners) == set(range(learner.n_nodes))
    for i, found in partners.items():
        want = set(learner.node_joints[learner.node_names[i]])
        got = [{original(j) for j in expert.node_joints[expert.node_names[a]]} for a in found]
        assert got == [want], (learner.node_names[i], [expert.node_names[a] for a in found])
    zeros = (np.zeros(learner.chain.n_joints), np.zeros(expert.chain.n_joints))
    assert model.reward(*zeros) == pytest.approx(1.0, abs=1e-6)


# -- random trees, described differently at the level of the parsed joints ----------------------


def _described_differently(graph: EmbodimentGraph, seed: int, factor: float) -> EmbodimentGraph:
    """``graph``'s joints renamed, reordered (another topological order), scaled, with every
    movable joint's frame turned about its axis and bare sensor frames added."""
    rng = np.random.default_rng(seed)
    joints = graph.joints
    children: dict[int, list[int]] = {}
    for k, j in enumerate(joints):
        children.setdefault(j.parent, []).append(k)
    turn = {
        k: exp_so3(j.axis * rng.uniform(-np.pi, np.pi)) for k, j in enumerate(joints) if j.type == "revolute"
    }
    order: list[int] = []
    stack = [-1]
    while stack:
        k = stack.pop()
        if k >= 0:
            order.append(k)
        kids = list(children.get(k, []))
        rng.shuffle(kids)
        stack.extend(kids)
    new_index = {old: new for new, old in enumerate(order)}
    out: list[JointSpec] = []
    for old in order:
        j = joints[old]
        origin = np.array(j.origin, dtype=np.float64)
        origin[:3, 3] *= factor
        if j.parent in turn:  # undo the parent frame's turn, so the kinematics stay as they were
            origin[:3, :3] = turn[j.parent].T @ origin[:3, :3]
            origin[:3, 3] = turn[j.parent].T @ origin[:3, 3]
        if old in turn:
            origin[:3, :3] = origin[:3, :3] @ turn[old]
        parent = -1 if j.parent < 0 else new_index[j.parent]
        out.append(JointSpec(f"x_{j.name}", j.type, parent, origin, j.axis, j.body))
    for s in range(3):  # sensors: bare frames anywhere
        parent = int(rng.integers(0, len(out)))
        origin = np.eye(4)
        origin[:3, 3] = rng.uniform(-0.05, 0.05, 3) * factor
        out.append(JointSpec(f"sensor_{s}", "fixed", parent, origin, np.zeros(3), body=False))
    return EmbodimentGraph(f"{graph.name}_variant", out)


@SETTINGS
@given(
    n=st.integers(min_value=3, max_value=25),
    seed=st.integers(min_value=0, max_value=10_000),
    factor=st.floats(min_value=0.5, max_value=2.0),
)
def test_random_tree_described_differently_maps_back(n: int, seed: int, factor: float) -> None:
    graph = random_robot(n, seed=seed)
    variant = _described_differently(graph, seed + 1, factor)
    # kinematics unchanged: the same joint values put every frame where it was, scaled
    q = np.random.default_rng(seed).uniform(-1, 1, graph.chain.n_joints)
    # (a prismatic joint's travel scales with the robot)
    prismatic = [graph.chain.types[k] == "prismatic" for k in graph.chain.movable_nodes]
    qv = {
        f"x_{nm}": v * (factor if pr else 1.0)
        for nm, v, pr in zip(graph.joint_names, q, prismatic, strict=True)
    }
    p = graph.chain.poses(q)[:, :3, 3]
    pv = variant.chain.poses(qv)[:, :3, 3]
    by_name = {nm: k for k, nm in enumerate(variant.chain.node_names)}
    for k, nm in enumerate(graph.chain.node_names):
        np.testing.assert_allclose(pv[by_name[f"x_{nm}"]], p[k] * factor, atol=1e-9)
    model = CorrespondenceModel.build(graph, variant)
    _maps_back(model, lambda name: name.removeprefix("x_"))


# -- real robots, described differently in their URDF text ---------------------------------------

# panda is left out: its two fingers sit at one place at q = 0 and differ only by the sign of their
# axes, which no correspondence at the reference pose can see (docs/correspondence.md).
REAL = ["go1", "a1", "anymal_c", "solo12", "ur5", "talos", "g1", "erd_human"]


@SETTINGS
@given(robot=st.sampled_from(REAL), seed=st.integers(min_value=0, max_value=2**31 - 1))
def test_real_robot_described_differently_maps_back(robot: str, seed: int) -> None:
    text = (ROBOTS / f"{robot}.urdf").read_text()
    variant = describe_differently(text, seed)
    model = CorrespondenceModel.build(
        load_robot_from_urdf_string(text, source=robot),
        load_robot_from_urdf_string(variant.text, source=f"{robot} (variant)"),
    )
    _maps_back(model, variant.original_name)


# -- the same robot as URDF (shipped) and as MJCF (Gymnasium's model) -----------------------------


@pytest.mark.parametrize(
    ("urdf", "mjcf"),
    [
        ("half_cheetah", "half_cheetah.xml"),
        ("ant", "ant.xml"),
        ("inverted_pendulum", "inverted_pendulum.xml"),
        ("inverted_double_pendulum", "inverted_double_pendulum.xml"),
    ],
)
def test_urdf_and_mjcf_of_one_robot_correspond_by_joint_names(urdf: str, mjcf: str) -> None:
    import gymnasium

    assets = Path(os.path.dirname(gymnasium.__file__)) / "envs" / "mujoco" / "assets"
    u, m = load_robot(urdf), load_robot(assets / mjcf)
    model = CorrespondenceModel.build(u, m)
    learner, expert = model.learner, model.expert
    for joint in u.joint_names:
        i = next(k for k, nm in enumerate(learner.node_names) if joint in learner.node_joints[nm])
        partners = {a for k, a in model.correspondence.pairs if k == i}
        assert partners and all(joint in expert.node_joints[expert.node_names[a]] for a in partners), joint
