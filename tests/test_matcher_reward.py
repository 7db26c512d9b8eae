"""The correspondence distance and reward (Eq. 3.6 - 3.8), on the thesis' pendulum pair and beyond."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from c4il_matcher.body.robots import load_robot, random_robot
from c4il_matcher.errors import ConfigurationError, ParameterError
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.matching.presets import PRESETS, preset_params
from c4il_matcher.reward.model import CorrespondenceModel

# The thesis' setting (node per joint, sum, tau = 1, spectral): what most tests below pin down.
THESIS = PRESETS["thesis"]


@pytest.fixture(scope="module")
def pendulums() -> CorrespondenceModel:
    return CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), THESIS
    )


def test_pendulum_pair_base_joints_and_pivots_correspond(pendulums: CorrespondenceModel) -> None:
    c = pendulums.correspondence
    pairs = set(c.named_pairs())
    assert ("slider", "slider") in pairs  # base joints
    assert ("hinge", "hinge") in pairs  # pivots
    # every node of both graphs has a partner (the bidirectional rule)
    assert {i for i, _ in c.pairs} == set(range(4))
    assert {a for _, a in c.pairs} == set(range(3))
    assert c.M.shape == (4, 3) and set(np.unique(c.M)) <= {0.0, 1.0}
    assert len(c.pairs) == int(c.M.sum()) == 4
    assert c.scores.shape == (4, 3) and c.scores.max() == pytest.approx(1.0)
    assert c.solver == "spectral" and c.solve_seconds > 0
    assert c.learner_nodes == ["slider", "hinge", "hinge2", "tip"]
    # the pendulum's end point is matched (Hungarian) to the learner node at the same place
    assert ("hinge2", "tip") in pairs


def test_base_joints_are_always_at_distance_zero(pendulums: CorrespondenceModel) -> None:
    b = pendulums.distance_matrix(
        {"slider": 0.7, "hinge": 0.2, "hinge2": -0.4}, {"slider": -0.3, "hinge": 0.5}
    )
    assert b[0, 0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", ["inverted_pendulum", "inverted_double_pendulum", "ant", "human"])
def test_robot_against_itself_has_distance_zero_at_any_configuration(name: str) -> None:
    g = load_robot(name)
    model = CorrespondenceModel.build(g, g)
    assert sorted(model.correspondence.pairs) == [(k, k) for k in range(g.n_nodes)]
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (16, g.chain.n_joints))
    assert np.allclose(model.distance_batch(q, q), 0.0, atol=1e-6)
    assert model.distance(q[3], q[3]) == pytest.approx(0.0, abs=1e-6)
    assert model.reward(q[3], q[3]) == pytest.approx(1.0)


def test_distance_grows_as_the_learner_leaves_the_experts_pose(pendulums: CorrespondenceModel) -> None:
    expert = {"slider": 0.1, "hinge": 0.2}
    # learner aligned with the expert: its lower pole does what the expert's pole does
    base = {"slider": 0.1, "hinge": 0.2, "hinge2": 0.0}
    distances = []
    for step in np.linspace(0.0, 1.2, 7):
        q = dict(base, hinge=0.2 + step)
        distances.append(pendulums.distance(q, expert))
    assert all(b > a for a, b in itertools.pairwise(distances))
    cart = [pendulums.distance(dict(base, slider=0.1 + s), expert) for s in (0.0, 0.2, 0.4, 0.8)]
    assert all(b > a for a, b in itertools.pairwise(cart))


def test_reward_is_in_unit_interval_and_matches_distance(pendulums: CorrespondenceModel) -> None:
    rng = np.random.default_rng(1)
    ql = rng.uniform(-3, 3, (200, 3))
    qe = rng.uniform(-3, 3, (200, 2))
    r = pendulums.reward_batch(ql, qe)
    assert np.all(r > 0) and np.all(r <= 1)
    d = pendulums.distance_batch(ql, qe)
    assert np.allclose(r, np.exp(-d))
    for i in range(0, 200, 37):
        assert pendulums.distance(ql[i], qe[i]) == pytest.approx(d[i], abs=1e-9)
        assert pendulums.reward(ql[i], qe[i]) == pytest.approx(r[i])


def test_distance_is_trace_of_m_times_b(pendulums: CorrespondenceModel) -> None:
    ql = {"slider": 0.3, "hinge": -0.4, "hinge2": 0.9}
    qe = {"slider": -0.2, "hinge": 0.6}
    b = pendulums.distance_matrix(ql, qe)
    assert pendulums.distance(ql, qe) == pytest.approx(float(np.trace(pendulums.correspondence.M @ b.T)))


def test_options_normalise_tau_offset_scale() -> None:
    learner, expert = load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum")
    ql, qe = np.array([0.2, 0.3, -0.1]), np.array([0.0, 0.1])
    plain = CorrespondenceModel.build(learner, expert, THESIS)
    d = plain.distance(ql, qe)
    norm = CorrespondenceModel.build(learner, expert, preset_params("thesis", normalise=True, tau=0.5))
    assert norm.distance(ql, qe) == pytest.approx(d / 4)
    assert norm.reward(ql, qe) == pytest.approx(math.exp(-d / 4 / 0.5))
    # a base offset moves every expert node: the base joints are then offset apart
    off = CorrespondenceModel.build(learner, expert, preset_params("thesis", base_offset=(0.0, 0.5, 0.0)))
    assert off.distance_matrix(ql, qe)[0, 0] == pytest.approx(0.5)
    assert off.distance(ql, qe) > d
    assert off.distance(ql, qe) == pytest.approx(float(off.distance_batch(ql[None], qe[None])[0]))
    # scale by reach: both pendulums become unit tall, so the two tips coincide when upright
    scaled = CorrespondenceModel.build(
        learner, expert, preset_params("thesis", scale_by_reach=True, w_rot=0.0)
    )
    b = scaled.distance_matrix(np.zeros(3), np.zeros(2))
    assert b[3, 2] == pytest.approx(0.001 / 0.6, abs=1e-6)
    assert scaled.distance([0.5, 0.1, 0.0], [0.2, 0.0]) == pytest.approx(
        float(scaled.distance_batch(np.array([[0.5, 0.1, 0.0]]), np.array([[0.2, 0.0]]))[0])
    )


def test_positions_only_metric_ignores_rotation() -> None:
    g = load_robot("inverted_pendulum")
    model = CorrespondenceModel.build(g, g, MatchParams(w_rot=0.0))
    # a full turn of the hinge puts every node back: zero distance with or without rotation
    assert model.distance([0.0, 2 * np.pi], [0.0, 0.0]) == pytest.approx(0.0, abs=1e-9)
    rot = CorrespondenceModel.build(g, g)
    assert rot.distance([0.0, 0.3], [0.0, 0.0]) > model.distance([0.0, 0.3], [0.0, 0.0])


def test_default_sigmas_follow_the_robots_scale() -> None:
    small = CorrespondenceModel.build(
        load_robot("inverted_pendulum"), load_robot("inverted_double_pendulum"), THESIS
    )
    assert small.sigma_e == pytest.approx((0.5 * 0.6) ** 2, rel=1e-3)
    big = random_robot(10, seed=0)
    model = CorrespondenceModel.build(big, big, THESIS)
    lengths = big.edge_lengths()
    assert model.sigma_v == pytest.approx((0.5 * lengths[lengths > 0].mean()) ** 2)
    fixed = CorrespondenceModel.build(big, big, preset_params("thesis", sigma_e=0.5, sigma_v=0.25))
    assert (fixed.sigma_e, fixed.sigma_v) == (0.5, 0.25)


def test_reference_configuration_is_used_for_matching() -> None:
    g = load_robot("inverted_pendulum")
    model = CorrespondenceModel.build(g, g, MatchParams(learner_reference={"slider": 0.0, "hinge": 0.3}))
    assert len(model.correspondence.pairs) == 3


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        (MatchParams(sigma_e=0.0), "sigma_e must be a finite number > 0"),
        (MatchParams(sigma_v=float("nan")), "sigma_v must be a finite number > 0"),
        (MatchParams(tau=-1.0), "tau must be a finite number > 0"),
        (MatchParams(w_rot=-0.1), "w_rot must be a finite number >= 0"),
        (MatchParams(base_offset=(0.0, 1.0)), "base_offset must be three finite numbers"),  # type: ignore[arg-type]
        (MatchParams(solver="magic"), "unknown solver 'magic'"),
        (MatchParams(max_iter=0), "max_iter must be an integer >= 1"),
    ],
)
def test_bad_parameters_are_named(params: MatchParams, expected: str) -> None:
    with pytest.raises(ParameterError, match=expected):
        params.validate()


def test_bad_configurations_are_named(pendulums: CorrespondenceModel) -> None:
    with pytest.raises(ConfigurationError, match=r"learner configuration: missing joints \['hinge2'\]"):
        pendulums.distance({"slider": 0.0, "hinge": 0.0}, [0.0, 0.0])
    with pytest.raises(ConfigurationError, match=r"expert configuration: expected shape \(2,\)"):
        pendulums.reward([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ConfigurationError, match=r"non-finite.*\['hinge'\]"):
        pendulums.distance(np.array([0.0, np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ConfigurationError, match="use distance_batch"):
        pendulums.distance(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ConfigurationError, match="batch of 3 and expert batch of 2"):
        pendulums.distance_batch(np.zeros((3, 3)), np.zeros((2, 2)))
    with pytest.raises(ConfigurationError, match="learner reference configuration"):
        CorrespondenceModel.build(
            load_robot("inverted_pendulum"),
            load_robot("inverted_pendulum"),
            MatchParams(learner_reference=[0.0]),
        )


def test_a_held_expert_joint_does_not_change_the_reward_on_any_path() -> None:
    """HalfCheetah's rootx (its travel along x) held at 0: r is the same wherever the cheetah is."""
    ant, cheetah = load_robot("ant"), load_robot("half_cheetah")
    held = CorrespondenceModel.build(ant, cheetah, preset_params("body", expert_held=("rootx",)))
    free = CorrespondenceModel.build(ant, cheetah, preset_params("body"))
    rng = np.random.default_rng(0)
    ql = rng.uniform(-0.5, 0.5, size=ant.with_rule("body").chain.n_joints)
    qe = rng.uniform(-0.3, 0.3, size=(6, cheetah.with_rule("body").chain.n_joints))
    qe[:, 0] = [0.0, 0.5, 3.0, 10.0, 50.0, -7.0]  # rootx
    rewards = [held.reward(ql, q) for q in qe]
    at_origin = qe.copy()
    at_origin[:, 0] = 0.0
    np.testing.assert_allclose(rewards, [held.reward(ql, q) for q in at_origin], rtol=1e-12)
    np.testing.assert_allclose(held.reward_batch(ql, qe), rewards, rtol=1e-9)
    np.testing.assert_allclose(rewards, free.reward_batch(ql, at_origin), rtol=1e-9)  # what it is at x = 0
    assert free.reward(ql, qe[4]) < 1e-6 < held.reward(ql, qe[4])  # 50 m away: nothing left without it
    with pytest.raises(ParameterError, match="expert_held names joints"):
        CorrespondenceModel.build(ant, cheetah, preset_params("body", expert_held=("tail",)))


def test_solve_seconds_starts_after_the_solvers_import() -> None:
    """``solve_seconds`` times the solve: POT (the srfgw solver's library, seconds to import on a
    first call) is imported before the clock is read. Checked by order, in a fresh interpreter,
    not by a duration."""
    import subprocess
    import sys

    probe = """
import sys, time
import c4il_matcher.reward.model as reward
from c4il_matcher.matching.presets import preset_params
from c4il_matcher.body.robots import load_robot
assert "ot" not in sys.modules, "POT imported before the first solve"
seen = []
clock = time.perf_counter
def watched():
    seen.append("ot" in sys.modules)
    return clock()
reward.time.perf_counter = watched
reward.CorrespondenceModel.build(load_robot("inverted_pendulum"), load_robot("inverted_double_pendulum"),
                                 preset_params("body"))
assert seen and seen[0], seen
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]
