"""The body's own frame (``*_axes: found``, c4il_matcher.body.body_frame): found from the limbs, so it
turns with the body whatever axes a description gives its base (tests/data/robots)."""

from __future__ import annotations

import itertools
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from c4il_matcher.body.body_frame import find_body_frame
from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.robot_variants import turn_base
from c4il_matcher.body.robots import load_robot
from c4il_matcher.errors import ParameterError, RobotDescriptionError
from c4il_matcher.matching.params import MatchParams, axes_rotation
from c4il_matcher.reward.model import CorrespondenceModel

ROBOTS = Path(__file__).resolve().parent / "data" / "robots"


def _axis_rotations() -> list[np.ndarray]:
    """The 24 proper rotations that map the axes onto the axes."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            for row, (col, sign) in enumerate(zip(perm, signs, strict=True)):
                m[row, col] = sign
            if np.linalg.det(m) > 0:
                out.append(m)
    return out


ROTATIONS = _axis_rotations() + [Rotation.random(random_state=k).as_matrix() for k in range(2)]


@cache
def _text(name: str) -> str:
    return (ROBOTS / f"{name}.urdf").read_text()


def _found(text: str) -> np.ndarray:
    return find_body_frame(EmbodimentGraph.from_urdf_string(text)).rotation


def test_there_are_24_axis_rotations() -> None:
    assert len(_axis_rotations()) == 24
    assert len({tuple(m.ravel()) for m in _axis_rotations()}) == 24


@pytest.mark.parametrize(
    "robot",
    ["g1", "talos_reduced", "erd_human", "ur5", "panda", "xarm7", "kinova", "z1", "go1", "b1", "baxter"],
)
def test_the_frame_turns_with_the_body(robot: str) -> None:
    """Turn the base frame by each axis rotation and by random ones: the found frame of the turned
    description, seen from the original, is the original's found frame (A' R = A)."""
    a = _found(_text(robot))
    for m in ROTATIONS:
        turned = _found(turn_base(_text(robot), m))
        np.testing.assert_allclose(turned @ m, a, atol=1e-6, err_msg=f"{robot} turned by {m.tolist()}")


@pytest.mark.parametrize("robot", ["go1", "a1", "go2", "b1"])
def test_a_quadruped_whose_knees_all_point_back_has_its_front_found(robot: str) -> None:
    """Unitree's knees all point backward: flexed to the middle of their range, they move the feet
    forward, and that side is the front."""
    graph = EmbodimentGraph.from_urdf_string(_text(robot))
    assert find_body_frame(graph).cues == {"up": "legs", "forward": "trunk long axis", "front": "knees"}
    assert find_body_frame(graph).decided


@pytest.mark.parametrize("robot", ["anymal_c", "anymal_b", "solo12"])
def test_a_quadrupeds_up_and_long_axis_turn_with_it_its_front_is_the_files(robot: str) -> None:
    """ANYmal's front and hind knees point at each other, solo12's have no range: the legs look the
    same from either end. Up and the forward line are found under every turn; front or back is not
    decided by the body, and the cue says so."""
    a = _found(_text(robot))
    graph = EmbodimentGraph.from_urdf_string(_text(robot))
    assert find_body_frame(graph).cues == {"up": "legs", "forward": "trunk long axis", "front": "file"}
    assert not find_body_frame(graph).decided
    for m in ROTATIONS:
        turned = _found(turn_base(_text(robot), m)) @ m
        np.testing.assert_allclose(turned[2], a[2], atol=1e-6)  # up
        assert abs(float(turned[0] @ a[0])) == pytest.approx(1.0, abs=1e-6)  # the forward line


@pytest.mark.parametrize("robot", ["a1", "go1", "anymal_c", "solo12", "talos", "g1", "baxter"])
def test_rep_103_descriptions_are_found_as_they_are(robot: str) -> None:
    np.testing.assert_allclose(_found(_text(robot)), np.eye(3), atol=0.03)


def test_a_y_up_description_is_found_as_its_axes_say() -> None:
    """ERD's human model is an ISB model: y up, z to the right. Found from its legs and its mirror
    plane, with its knees for the front: the axes the benchmark hands it by hand ("x,y")."""
    frame = find_body_frame(EmbodimentGraph.from_urdf_string(_text("erd_human")))
    np.testing.assert_allclose(frame.rotation, axes_rotation("x,y"), atol=0.03)
    assert frame.cues == {"up": "legs", "forward": "mirror plane", "front": "knees"}
    assert frame.decided


def test_two_arms_on_a_mount_are_arms_not_legs() -> None:
    """Baxter's arms are its far ends and alike, as legs are, but no joint of theirs hinges about
    the left line: up comes from their first joints (both upright), away from the pedestal, not
    along the arms; forward is where they reach."""
    frame = find_body_frame(EmbodimentGraph.from_urdf_string(_text("baxter")))
    assert frame.cues == {"up": "first joints", "forward": "mirror plane", "front": "reach"}
    np.testing.assert_allclose(frame.rotation, np.eye(3), atol=0.03)


def _upper_body(fingers: int) -> str:
    """An upper body on a waist joint at its root: a neck and two arms that hang down, each hand
    with ``fingers`` one-joint fingers below it."""
    links, joints = ['<link name="pelvis"/>'], []

    def joint(name: str, parent: str, xyz: str, axis: str) -> None:
        links.append(f'<link name="{name}_link"/>')
        joints.append(
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{name}_link"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )

    joint("waist", "pelvis", "0 0 0", "0 0 1")
    joint("neck", "waist_link", "0 0 0.5", "0 0 1")
    for side, y in (("left", 0.2), ("right", -0.2)):
        joint(f"{side}_shoulder", "waist_link", f"0 {y} 0.4", "0 1 0")
        joint(f"{side}_elbow", f"{side}_shoulder_link", "0 0 -0.3", "0 1 0")
        joint(f"{side}_wrist", f"{side}_elbow_link", "0 0 -0.3", "1 0 0")
        for f in range(fingers):
            joint(f"{side}_finger{f}", f"{side}_wrist_link", f"{0.01 * f} 0 -0.1", "0 1 0")
    return f'<robot name="upper_body">{"".join(links)}{"".join(joints)}</robot>'


def test_an_upper_body_on_a_waist_keeps_up_whatever_its_hands_hold() -> None:
    """A waist joint on the root gives up its axis but not its sign; the joints next down the
    chain (neck and shoulders, above it) give the sign, so many finger joints at hands that hang
    below do not turn the body upside down. Forward lies across the arms' mirror plane."""
    for fingers in (1, 12):
        frame = find_body_frame(EmbodimentGraph.from_urdf_string(_upper_body(fingers)))
        np.testing.assert_allclose(frame.rotation[2], [0.0, 0.0, 1.0], atol=1e-9, err_msg=f"{fingers}")
        assert abs(frame.rotation[1][1]) == pytest.approx(1.0), fingers  # left along the shoulders
        assert frame.cues["forward"] == "mirror plane"


def test_bodies_with_no_cue_keep_the_files_axes_and_say_so() -> None:
    cheetah = find_body_frame(load_robot("half_cheetah"))  # a planar base: its slides are its frame
    assert cheetah.cues == {"up": "file", "forward": "file", "front": "file"}
    np.testing.assert_array_equal(cheetah.rotation, np.eye(3))
    ant = find_body_frame(load_robot("ant"))  # four alike legs at right angles: no front
    assert ant.cues["forward"] == "file" and ant.cues["up"] == "first joints"
    np.testing.assert_allclose(ant.rotation, np.eye(3), atol=1e-9)
    slider = find_body_frame(load_robot("cartpole"))
    assert slider.cues["up"] == "file"


@pytest.mark.parametrize("robot", ["g1", "talos", "ant", "human"])
def test_the_found_frame_is_a_proper_rotation(robot: str) -> None:
    graph = load_robot(robot) if robot in ("ant", "human") else EmbodimentGraph.from_urdf_string(_text(robot))
    a = find_body_frame(graph).rotation
    np.testing.assert_allclose(a @ a.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(a) == pytest.approx(1.0)


def _pairs_and_reward(
    learner: EmbodimentGraph, expert: EmbodimentGraph, learner_axes: str = "x,z", expert_axes: str = "x,z"
) -> tuple[list, float]:
    model = CorrespondenceModel.build(
        learner, expert, MatchParams(learner_axes=learner_axes, expert_axes=expert_axes)
    )
    c = model.correspondence
    pairs = sorted((c.learner_nodes[i], c.expert_nodes[a]) for i, a in c.pairs)
    ql, qe = np.zeros(len(model.learner.joint_names)), np.zeros(len(model.expert.joint_names))
    return pairs, float(model.reward(ql, qe))


def test_the_correspondence_holds_however_the_base_is_turned() -> None:
    """talos against g1 with both frames found: turning talos's base (a yaw of 90 degrees, a pitch,
    a random rotation) changes neither the pairs nor r at the reference poses. With the file's
    axes, each turn changes r."""
    g1 = EmbodimentGraph.from_urdf_string(_text("g1"))
    pairs, r = _pairs_and_reward(EmbodimentGraph.from_urdf_string(_text("talos")), g1, "found", "found")
    for m in (
        Rotation.from_euler("z", 90, degrees=True).as_matrix(),
        Rotation.from_euler("y", -90, degrees=True).as_matrix(),
        Rotation.random(random_state=5).as_matrix(),
    ):
        turned = EmbodimentGraph.from_urdf_string(turn_base(_text("talos"), m))
        turned_pairs, turned_r = _pairs_and_reward(turned, g1, "found", "found")
        assert turned_pairs == pairs
        assert turned_r == pytest.approx(r, abs=1e-9)
        assert abs(_pairs_and_reward(turned, g1)[1] - r) > 1e-3


def test_a_y_up_humanoid_pairs_as_with_the_axes_given_by_hand() -> None:
    erd, talos = (EmbodimentGraph.from_urdf_string(_text(n)) for n in ("erd_human", "talos"))
    by_hand = _pairs_and_reward(erd, talos, learner_axes="x,y")
    found = _pairs_and_reward(erd, talos, learner_axes="found", expert_axes="found")
    assert found[0] == by_hand[0]
    assert found[1] == pytest.approx(by_hand[1], abs=0.01)


def test_axes_take_found_and_refuse_other_words() -> None:
    assert MatchParams(learner_axes="found", expert_axes="found").validate().learner_axes == "found"
    with pytest.raises(ParameterError, match="'found'"):
        MatchParams(learner_axes="find").validate()


def test_turn_base_refuses_a_mirror() -> None:
    with pytest.raises(RobotDescriptionError, match="proper 3x3 rotation"):
        turn_base(_text("ur5"), np.diag([1.0, 1.0, -1.0]))


def test_joint_limits_are_read_from_urdf_and_mjcf() -> None:
    g1 = EmbodimentGraph.from_urdf_string(_text("g1"))
    knee = g1.joints[[j.name for j in g1.joints].index("left_knee_joint")]
    assert knee.limits == pytest.approx((-0.087267, 2.8798))
    human = load_robot("human")  # MJCF, limited hinges
    assert human.joints[[j.name for j in human.joints].index("left_knee")].limits == pytest.approx((0.0, 2.4))
    assert human.joints[0].limits is None  # the free joint
