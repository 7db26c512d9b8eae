"""The ``body`` node rule and the default preset on real robot descriptions (tests/data/robots):
helper frames dropped, co-located joints merged, every joint still driving the kinematics, and a
reward that does not vanish and falls as one robot leaves the other's posture."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.presets import DEFAULT_PRESET, PRESETS, preset_params
from c4il_matcher.reward.model import CorrespondenceModel

ROBOTS = Path(__file__).resolve().parent / "data" / "robots"


def _robot(name: str) -> EmbodimentGraph:
    return load_robot(ROBOTS / f"{name}.urdf")


def test_go1_graph_keeps_the_body_and_drops_cameras_rotors_and_imu() -> None:
    g = _robot("go1").with_rule("body")
    assert g.n_nodes == 17  # base, 4 x (hip, thigh, calf, foot)
    assert g.node_kinds.count("root") == 1 and g.node_kinds.count("end") == 4
    assert sorted(n for n in g.node_names if n.endswith("_foot_fixed")) == [
        f"{leg}_foot_fixed" for leg in ("FL", "FR", "RL", "RR")
    ]
    dropped = set(g.dropped)
    assert {"imu_joint", "camera_joint_face", "ultraSound_joint_left", "FR_calf_rotor_joint"} <= dropped
    # every movable joint stands in exactly one node
    members = [j for n in g.node_names for j in g.node_joints[n]]
    assert set(g.joint_names) <= set(members) and len(members) == len(set(members))
    # the thesis' rule keeps every frame
    assert _robot("go1").with_rule("joint").n_nodes == 45


def test_co_located_joints_become_one_node_at_the_deepest_frame() -> None:
    g = _robot("erd_human").with_rule("body")
    hip = "left_hip_Z+left_hip_X+left_hip_Y"
    assert g.node_joints[hip] == ["left_hip_Z", "left_hip_X", "left_hip_Y"]
    k = g.node_names.index(hip)
    assert g.chain.node_names[int(g.pose_index[k])] == "left_hip_Y"
    # the merged node moves with the hip's first two axes (it is mounted after them)
    q = dict.fromkeys(g.joint_names, 0.0)
    rotated = g.poses({**q, "left_hip_Z": 0.5})[k][:3, :3]
    assert not np.allclose(rotated, g.reference_poses[k][:3, :3])


def test_every_joint_still_drives_the_reward() -> None:
    model = CorrespondenceModel.build(_robot("go1"), _robot("a1"))
    q_e = dict.fromkeys(model.expert.joint_names, 0.0)
    base = model.reward(dict.fromkeys(model.learner.joint_names, 0.0), q_e)
    for joint in ("FR_calf_joint", "RL_thigh_joint"):
        q = dict.fromkeys(model.learner.joint_names, 0.0)
        q[joint] = 0.8
        assert model.reward(q, q_e) < base


def test_mjcf_body_and_joint_may_share_a_name() -> None:
    g = EmbodimentGraph.from_mjcf_string(
        """<mujoco><worldbody><body name="arm"><joint name="arm" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.05"/>
        <body name="hand" pos="0 0 0.5"><site name="hand"/></body></body></worldbody></mujoco>"""
    )
    assert g.joint_names == ["arm"]
    assert "hand" in g.node_names and "hand_site" in g.node_names


@pytest.mark.parametrize(
    ("learner", "expert"), [("a1", "go1"), ("go2", "go1"), ("ur5", "ur10"), ("anymal_b", "anymal_c")]
)
def test_one_family_in_the_same_posture_gets_a_reward_near_one(learner: str, expert: str) -> None:
    model = CorrespondenceModel.build(_robot(learner), _robot(expert))
    r = model.reward(np.zeros(model.learner.chain.n_joints), np.zeros(model.expert.chain.n_joints))
    assert r >= 0.9
    # the thesis' sum over pairs is far lower on the same pair (1e-21 on the quadrupeds)
    thesis = CorrespondenceModel.build(_robot(learner), _robot(expert), PRESETS["thesis"])
    assert (
        thesis.reward(np.zeros(thesis.learner.chain.n_joints), np.zeros(thesis.expert.chain.n_joints)) < 0.2
    )


@pytest.mark.parametrize("joint", ["FL_thigh_joint", "RR_calf_joint", "FR_hip_joint"])
def test_reward_falls_monotonically_as_the_learner_leaves_the_posture(joint: str) -> None:
    model = CorrespondenceModel.build(_robot("a1"), _robot("go1"))
    q_e = np.zeros(model.expert.chain.n_joints)
    i = model.learner.joint_names.index(joint)
    rewards = []
    for angle in np.linspace(0.0, 1.5, 7):
        q = np.zeros(model.learner.chain.n_joints)
        q[i] = angle
        rewards.append(model.reward(q, q_e))
    assert all(b < a for a, b in itertools.pairwise(rewards))
    assert rewards[-1] > 1e-3  # falls, does not vanish


def test_pendulum_pair_pairs_tip_with_tip_and_upright_is_best() -> None:
    model = CorrespondenceModel.build(load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"))
    assert ("tip", "tip") in model.correspondence.named_pairs()
    upright = model.reward(np.zeros(3), np.zeros(2))
    tilted = [model.reward(np.array([0.0, a, -a / 2]), np.zeros(2)) for a in (0.1, 0.3, 0.6)]
    assert all(upright > t for t in tilted) and all(b < a for a, b in itertools.pairwise(tilted))


def test_presets_and_overrides() -> None:
    assert DEFAULT_PRESET in PRESETS
    thesis = PRESETS["thesis"]
    assert (thesis.graph, thesis.solver, thesis.tau, thesis.normalise) == ("joint", "spectral", 1.0, False)
    assert preset_params("thesis", tau=0.3).tau == 0.3
    from c4il_matcher.errors import ParameterError

    with pytest.raises(ParameterError, match="unknown preset 'fast'"):
        preset_params("fast")
    with pytest.raises(ParameterError, match="unknown matching parameters"):
        preset_params("body", temperature=2.0)
    with pytest.raises(ParameterError, match="learner_axes"):
        preset_params("body", learner_axes="forward,up")


def test_base_axes_turn_a_y_up_robot_into_rep103() -> None:
    go1 = _robot("go1")
    # the same go1 described with y up (x forward): rotate the base by +90 deg about x
    from c4il_matcher.body.kinematics import JointSpec

    turn = np.eye(4)
    turn[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # z (up) becomes y
    joints = [
        JointSpec(j.name, j.type, j.parent, turn @ j.origin if j.parent < 0 else j.origin, j.axis, j.body)
        for j in go1.joints
    ]
    y_up = EmbodimentGraph("go1_y_up", joints)
    as_the_file_says = CorrespondenceModel.build(y_up, go1, preset_params("body", learner_axes="x,z"))
    right = CorrespondenceModel.build(y_up, go1, preset_params("body", learner_axes="x,y"))
    found = CorrespondenceModel.build(y_up, go1)  # the default finds the body's own frame
    zeros = (np.zeros(go1.chain.n_joints), np.zeros(go1.chain.n_joints))
    assert right.reward(*zeros) == pytest.approx(1.0)
    assert found.reward(*zeros) == pytest.approx(1.0)
    assert as_the_file_says.reward(*zeros) < right.reward(*zeros)


def test_every_matching_field_is_a_matcher_node_parameter() -> None:
    """A MatchParams field the node does not declare could not be set there, and would silently
    stay at the preset's value while c4il train's in-process path uses another."""
    import dataclasses

    from c4il_matcher.matching.params import MatchParams
    from c4il_matcher.node.matcher_node import MATCH_PARAMETERS

    fields = {f.name for f in dataclasses.fields(MatchParams)} - {"max_iter", "tol"}
    assert set(MATCH_PARAMETERS) == fields


@pytest.mark.parametrize("axes", ["x,z", "-y,z", "x,y"])
def test_fast_batched_and_explicit_distances_agree(axes: str) -> None:
    """The per-step path (one mj_kinematics call) equals the batched numpy path and d computed
    from the common-frame poses by hand (mean over M*'s pairs of position + w_rot x angle)."""
    from c4il_matcher.body.se3 import d_r

    model = CorrespondenceModel.build(
        _robot("go1"), _robot("anymal_c"), preset_params("body", learner_axes=axes)
    )
    rng = np.random.default_rng(7)
    for _ in range(5):
        ql = rng.uniform(-1, 1, model.learner.chain.n_joints)
        qe = rng.uniform(-1, 1, model.expert.chain.n_joints)
        pl, pe = model.common_poses("learner", ql), model.common_poses("expert", qe)
        pairs = model.correspondence.pairs
        by_hand = float(np.mean([d_r(pl[i], pe[a], model.params.w_rot) for i, a in pairs]))
        assert model.distance(ql, qe) == pytest.approx(by_hand, rel=1e-9)
        assert float(model.distance_batch(ql, qe)[0]) == pytest.approx(by_hand, rel=1e-9)
        assert model.reward(ql, qe) == pytest.approx(np.exp(-by_hand / model.params.tau), rel=1e-9)


def test_thesis_preset_compares_the_descriptions_poses_as_they_are() -> None:
    """The thesis' setting: no axes turned, no scale, no root offset, absolute rotations."""
    model = CorrespondenceModel.build(load_robot("human"), load_robot("dolphin"), PRESETS["thesis"])
    q = np.random.default_rng(3).uniform(-1, 1, model.learner.chain.n_joints)
    np.testing.assert_array_equal(model.common_poses("learner", q), model.learner.poses(q))
    assert model.learner.node_names == load_robot("human").node_names  # a node per frame


def _thesis_model_and_configurations(learner: str, expert: str) -> tuple[CorrespondenceModel, Any, Any]:
    def robot(name: str) -> EmbodimentGraph:
        return _robot(name) if (ROBOTS / f"{name}.urdf").exists() else load_robot(name)

    a, g = robot(learner), robot(expert)
    model = CorrespondenceModel.build(a, g, PRESETS["thesis"])
    rng = np.random.default_rng(0)
    return model, rng.uniform(-1, 1, (20, a.chain.n_joints)), rng.uniform(-1, 1, (20, g.chain.n_joints))


def test_thesis_preset_reproduces_the_setting_before_presets() -> None:
    """d_C of the first two of 20 seeded configurations, computed by the code before the presets
    existed (commit 4ee19ca, MatchParams()): the thesis preset reproduces it exactly. The pendulums
    have no tie, so the tie rule leaves their pairs as they were."""
    model, ql, qe = _thesis_model_and_configurations("inverted_double_pendulum", "inverted_pendulum")
    assert len(model.correspondence.pairs) == 4
    np.testing.assert_allclose(
        model.distance_batch(ql, qe)[:2], [3.285476173571634, 3.1907719346807553], rtol=1e-12
    )


@pytest.mark.parametrize(
    ("learner", "expert", "n_pairs", "tie_pairs"),
    [
        # The human's left and right rows of the scores are equal: the pairs were chosen by rounding
        # noise (d_C 30.58 on one CPU, 30.08 on another). The rule pairs them uncrossed.
        ("human", "dolphin", 20, [("left_elbow", "left_fluke_tip"), ("right_elbow", "right_fluke_tip")]),
        # The base's scores against go1's four hips tie; so do fixed frames whose affinities
        # underflow (ultraSound_joint_left and _right score the same to the last bit).
        ("a1", "go1", 45, [("floating_base", "FR_hip_joint")]),
    ],
)
def test_thesis_preset_on_symmetric_bodies_is_pinned_by_its_tie_rule(
    learner: str, expert: str, n_pairs: int, tie_pairs: list[tuple[str, str]]
) -> None:
    """Where the bodies tie, pin what is stable by construction: the pairs the tie rule chooses, and
    d_C as the thesis' sum of d_R over those pairs, computed from the poses by hand."""
    from c4il_matcher.body.se3 import d_r

    model, ql, qe = _thesis_model_and_configurations(learner, expert)
    pairs = model.correspondence.pairs
    assert len(pairs) == n_pairs
    assert set(tie_pairs) <= set(model.correspondence.named_pairs())
    for k in range(2):
        pl, pe = model.common_poses("learner", ql[k]), model.common_poses("expert", qe[k])
        by_hand = sum(d_r(pl[i], pe[a], 1.0) for i, a in pairs)
        assert float(model.distance_batch(ql, qe)[k]) == pytest.approx(by_hand, rel=1e-12)
