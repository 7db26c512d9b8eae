"""`c4il bench-correspondence`: the scoring rules on hand-made correspondences, the ground-truth tables
against the vendored descriptions, and the quick run's figures for the default preset."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from c4il_learner.cli import main
from c4il_matcher.bench import correspondence as bench
from c4il_matcher.bench import truth as bc
from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.presets import preset_params

ROBOTS_DIR = Path(__file__).parent / "data" / "robots"


def _graph(nodes: list[str], joints: dict[str, list[str]] | None = None) -> SimpleNamespace:
    return SimpleNamespace(node_names=nodes, node_joints=joints, joint_names=nodes)


def _model(
    learner: SimpleNamespace, expert: SimpleNamespace, pairs: list[tuple[int, int]]
) -> SimpleNamespace:
    corr = SimpleNamespace(learner_nodes=learner.node_names, expert_nodes=expert.node_names, pairs=pairs)
    return SimpleNamespace(learner=learner, expert=expert, correspondence=corr)


# -------------------------------------------------------------------- scoring rules
def test_by_name_score_uses_the_joints_nodes_stand_for() -> None:
    learner = _graph(["root", "a+b", "c"], {"root": [], "a+b": ["a", "b"], "c": ["c"]})
    expert = _graph(["R", "A", "B+C"], {"R": ["R"], "A": ["A"], "B+C": ["B", "C"]})
    model = _model(learner, expert, [(0, 0), (1, 1), (2, 2)])
    score = bc.score_by_name(model, {"a": "A", "b": "B", "c": "C", "root": "R"})
    assert (score.correct, score.total) == (3, 4)  # b's node is paired with A's node, not B's
    assert len(score.mistakes) == 1 and score.mistakes[0].startswith("b -> ['A']")
    # a node that stands for nothing stands for its own name
    assert bc.node_joints(learner)["root"] == ["root"]
    missing = bc.score_by_name(model, {"zzz": "A", "a": "nope"})
    assert (
        missing.correct == 0
        and "no learner node" in missing.mistakes[0]
        and "no expert node" in missing.mistakes[1]
    )


def test_by_name_score_without_node_joints_falls_back_to_names() -> None:
    learner, expert = _graph(["x", "y"]), _graph(["y", "x"])
    assert bc.score_by_name(_model(learner, expert, [(0, 1), (1, 0)]), {"x": "x", "y": "y"}).correct == 2


def test_identity_score_wants_exactly_the_same_node() -> None:
    learner = _graph(["base", "j1", "tip"])
    expert = _graph(["p_base", "cam", "p_tip", "p_j1"])
    original = {"p_base": "base", "p_j1": "j1", "p_tip": "tip"}.get
    exact = _model(learner, expert, [(0, 0), (1, 3), (2, 2), (2, 1)])
    score = bc.score_identity(exact, original)
    # tip is also paired with the added camera frame: not exactly its counterpart
    assert (score.correct, score.total) == (2, 3)
    assert "tip -> ['cam', 'p_tip'] (expected p_tip)" in score.mistakes[0]
    swapped = bc.score_identity(_model(learner, expert, [(0, 0), (1, 2), (2, 3), (0, 1)]), original)
    assert swapped.correct == 0  # base is paired with the camera too; j1 and tip are swapped


def test_limb_score_wants_every_partner_on_the_same_limb() -> None:
    learner = _graph(["left_hip", "left_shoulder", "neck"])
    expert = _graph(["left_hip_pitch_joint", "left_elbow_joint", "waist_yaw_joint", "right_elbow_joint"])
    model = _model(learner, expert, [(0, 0), (1, 1), (1, 3), (2, 2)])
    score = bc.score_limbs(model, "human", "g1", ["left_hip", "left_shoulder", "neck"])
    assert (score.correct, score.total) == (2, 3)
    assert score.mistakes[0].startswith("left_shoulder (left_arm)")


# -------------------------------------------------------------------- ground-truth tables
@pytest.mark.parametrize("robot", sorted(bc.LIMB_RULES))
def test_every_humanoid_joint_has_a_limb(robot: str) -> None:
    spec = robot if robot == "human" else ROBOTS_DIR / f"{robot}.urdf"
    graph = load_robot(spec)
    labels = {j: bc.limb_label(robot, j) for j in graph.joint_names}
    assert None not in labels.values(), [j for j, label in labels.items() if label is None]
    assert set(labels.values()) == set(bc.LIMB_LABELS)


@pytest.mark.parametrize(
    ("robot", "name", "label"),
    [
        ("talos", "gripper_left_fingertip_3_joint", "left_arm"),
        ("talos", "arm_right_4_joint", "right_arm"),
        ("talos", "leg_left_sole_fix_joint", "left_leg"),
        ("talos", "head_2_joint", "torso_head"),
        ("talos", "torso_1_joint", "torso_head"),
        ("g1", "left_wrist_yaw_joint", "left_arm"),
        ("g1", "right_rubber_hand", "right_arm"),
        ("g1", "right_ankle_roll_joint", "right_leg"),
        ("g1", "waist_pitch_joint", "torso_head"),
        ("erd_human", "left_clavicle_joint_X", "left_arm"),
        ("erd_human", "right_hip_Y", "right_leg"),
        ("erd_human", "middle_cervical_Y", "torso_head"),
        ("human", "left_hand_tip", "left_arm"),
        ("human", "right_toe_tip", "right_leg"),
        ("human", "spine", "torso_head"),
        ("icub", "l_knee", "left_leg"),
        ("icub", "r_wrist_prosup", "right_arm"),
        ("icub", "neck_yaw", "torso_head"),
    ],
)
def test_limb_rules(robot: str, name: str, label: str) -> None:
    assert bc.limb_label(robot, name) == label


def test_quadruped_rename_table_names_real_joints() -> None:
    for robot in bc.QUADRUPED_LEGS:
        joints = set(load_robot(ROBOTS_DIR / f"{robot}.urdf").joint_names)
        assert set(bc.quadruped_names(robot)) - {None} == joints
    truth = bc.quadruped_truth("solo12", "go1")
    assert truth["HL_HAA"] == "RL_hip_joint" and truth["FR_KFE"] == "FR_calf_joint"
    assert bc.quadruped_truth("anymal_c", "solo12")["RH_HFE"] == "HR_HFE"
    # example-robot-data's quadruped has no hip abduction: only the joints both have are scored
    assert bc.quadruped_truth("solo12", "quadruped") == {
        f"{a}_{part}": f"{b}_{part}"
        for a, b in zip(("FL", "FR", "HL", "HR"), ("FL", "FR", "BL", "BR"), strict=True)
        for part in ("HFE", "KFE")
    }


def test_arm_truth_names_each_arms_joints_in_chain_order() -> None:
    """Every arm's listed joints are movable joints of its file, each the parent of the next."""
    for robot, joints in bc.ARM_JOINTS.items():
        graph = load_robot(ROBOTS_DIR / f"{robot}.urdf")
        chain = graph.chain
        index = {n: k for k, n in enumerate(chain.node_names)}
        assert set(joints) <= set(graph.joint_names), robot
        for upper, lower in itertools.pairwise(joints):
            k = index[lower]
            while chain.parents[k] >= 0 and chain.node_names[chain.parents[k]] != upper:
                k = chain.parents[k]
            assert chain.parents[k] >= 0, f"{robot}: {upper} is not above {lower}"
    assert bc.arm_truth("xarm7", "panda")["joint7"] == "panda_joint7"
    assert all(len(bc.ARM_JOINTS[a]) == len(bc.ARM_JOINTS[b]) for a, b in bc.SERIAL_ARMS)


def test_same_family_truth_is_the_shared_movable_joints() -> None:
    robots = bc.Robots(ROBOTS_DIR)
    reduced = bc.same_family_truth(robots, "talos", "talos_reduced")
    assert len(reduced) == 32 and "gripper_left_fingertip_1_joint" not in reduced
    assert len(bc.same_family_truth(robots, "ur3", "ur10")) == 6
    assert len(bc.same_family_truth(robots, "b1", "go1")) == 12


def _positions(robot: str) -> dict[str, Any]:
    graph = load_robot(ROBOTS_DIR / f"{robot}.urdf")
    return {n: graph.reference_poses[k, :3, 3] for k, n in enumerate(graph.node_names)}


def test_the_base_axes_entries_are_facts_of_the_descriptions() -> None:
    """`--axes given` hands these as a user would; each is read off the file here, not off the matcher.
    erd_human (ISB): head up +y, left hip at -z. iCub: knee below the hip (z up) and left hip at -y,
    so forward is -x. quadruped: front legs at +y, its left legs at -x."""
    erd = _positions("erd_human")
    assert erd["middle_cervical_Z"][1] > 0.3 and erd["left_ankle_X"][1] < -0.8
    assert erd["left_hip_Z"][2] < 0 < erd["right_hip_Z"][2]
    icub = _positions("icub")
    assert icub["l_hip_pitch"][1] < 0 < icub["r_hip_pitch"][1] and icub["l_knee"][2] < icub["l_hip_pitch"][2]
    quad = _positions("quadruped")
    assert quad["FL_HFE"][1] > 0 > quad["BL_HFE"][1] and quad["FL_HFE"][0] < 0 < quad["FR_HFE"][0]
    assert bc.ROBOT_AXES == {"erd_human": "x,y", "icub": "-x,z", "quadruped": "y,z"}


def test_vendored_files_are_the_listed_ones() -> None:
    assert sorted(p.stem for p in ROBOTS_DIR.glob("*.urdf")) == sorted(bc.DATA_ROBOTS)
    for p in ROBOTS_DIR.glob("*.urdf"):
        assert ET.parse(p).getroot().tag == "robot"
    assert bc.gymnasium_models(), "Gymnasium's MJCF models were not found"


# -------------------------------------------------------------------- the command
def _run(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["bench-correspondence", *argv])
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def quick() -> dict[str, Any]:
    rc, out = _run(["--quick", "--json"])
    report: dict[str, Any] = json.loads(out)
    assert rc == 0
    return report


def _row(report: dict[str, Any], set_name: str) -> dict[str, Any]:
    rows = [r for r in report["rows"] if r["set"] == set_name]
    assert len(rows) == 1, [(r["set"], r["preset"], r["solver"]) for r in report["rows"]]
    return rows[0]


@pytest.mark.slow
def test_quick_run_covers_every_set_but_frames_with_the_default_preset(quick: dict[str, Any]) -> None:
    assert quick["presets"] == [quick["default_preset"]]
    # every set but the turned copies of frames (some 180 pairs), which --quick leaves to --set frames
    assert {r["set"] for r in quick["rows"]} == set(bc.SETS) - {"frames"}
    for r in quick["rows"]:
        if r["set"] != "loads":
            assert r["preset"] == quick["default_preset"]
            assert all(p["error"] is None for p in r["results"]), r["results"]
    assert _row(quick, "identity")["pairs"] == len(bc.QUICK_IDENTITY)
    assert _row(quick, "same-family")["pairs"] == len(bc.SAME_FAMILY)
    assert _row(quick, "limbs")["pairs"] == len(bc.LIMB_PAIRS) == 12


@pytest.mark.slow
def test_every_description_loads(quick: dict[str, Any]) -> None:
    loads = _row(quick, "loads")
    assert loads["pairs"] >= len(bc.DATA_ROBOTS) + 7 + 10
    assert loads["accuracy"] == 100.0, [p for p in loads["results"] if p["error"]]


@pytest.mark.slow
@pytest.mark.parametrize("set_name", ["identity", "same-family", "quadruped-families", "serial-arms"])
def test_default_preset_gets_every_joint_right(quick: dict[str, Any], set_name: str) -> None:
    row = _row(quick, set_name)
    assert row["accuracy"] == 100.0, [m for p in row["results"] for m in p["mistakes"]]


@pytest.mark.slow
def test_default_preset_humanoid_limbs(quick: dict[str, Any]) -> None:
    row = _row(quick, "limbs")
    assert row["accuracy"] >= 97.0, [(p["learner"], p["expert"], p["accuracy"]) for p in row["results"]]


@pytest.mark.slow
def test_default_preset_pairs_the_pendulum_tips(quick: dict[str, Any]) -> None:
    results = {(p["learner"], p["expert"]): p for p in _row(quick, "pendulums")["results"]}
    thesis_pair = results["inverted_double_pendulum", "inverted_pendulum"]
    assert thesis_pair["tips_paired"], thesis_pair["pairs"]
    assert 0 < thesis_pair["reward"] <= 1
    dolphin = _row(quick, "human-dolphin")["results"][0]
    assert dolphin["pairs"] and 0 < dolphin["reward"] <= 1


def test_table_output_and_bad_names() -> None:
    rc, out = _run(["--quick", "--set", "pendulums", "--set", "loads"])
    assert rc == 0
    for text in ("pair set", "accuracy", "solve ms", "r median", "pendulums", "loads", "tips paired"):
        assert text in out
    assert "identity" not in out.split("pairs of the thesis")[0]
    assert _run(["--preset", "no-such-preset"])[0] == 2
    assert _run(["--solver", "no-such-solver"])[0] == 2


def test_real_descriptions_that_break_rep_103_pair_as_with_their_axes_given_by_hand() -> None:
    """The frames set's real pairs (iCub: x backward; the y-forward quadruped): with each body's
    frame found (the preset's), they pair exactly as with the axes handed by hand (``--axes given``),
    iCub limb for limb with talos and the quadruped joint for joint; with x forward and z up assumed
    for every file, they do not (iCub pairs its left limbs with the right ones)."""
    robots = bc.Robots(ROBOTS_DIR)
    params = preset_params("body")
    jobs = bench.frame_jobs(robots, [])
    assert {(j.learner, j.expert) for j in jobs} >= {("icub", "talos"), ("quadruped", "solo12")}
    for job in jobs:
        found, given, rep103 = (bench.run_job(job, params, axes) for axes in ("preset", "given", "rep103"))
        assert found.error is None and found.score.total > 0
        assert found.score.correct == given.score.correct, (job.learner, job.expert)
        assert rep103.score.correct < found.score.correct, (job.learner, job.expert)
        if "g1" not in (job.learner, job.expert):  # g1 holds its forearms forward: a matching miss
            assert found.score.correct == found.score.total, (job.learner, job.expert)


def test_unitree_quadrupeds_keep_every_pair_under_every_turn_anymal_half_a_turn_does_not() -> None:
    """The frames set on quadrupeds: Unitree's knees, which all point backward, say where its front
    is, so a turned go1 or a1 pairs every leg joint with its own leg. ANYmal looks the same from
    either end: turned half a turn, its front legs take the other's hind legs, as the docs say."""
    robots = bc.Robots(ROBOTS_DIR)
    params = preset_params("body")
    unitree = bench._named_jobs(
        robots, [("go1", "a1"), ("a1", "go2")], lambda a, b: bc.same_family_truth(robots, a, b)
    )
    anymal = bench._named_jobs(robots, [("anymal_c", "go1")], bc.quadruped_truth)
    jobs = [job for job in bench.frame_jobs(robots, [*unitree, *anymal]) if "(" in job.learner]
    scores = {job.learner: bench.run_job(job, params, "preset").score for job in jobs}
    assert len(scores) == 3 * len(bc.FRAME_TURNS)
    for label, score in scores.items():
        whole = score.total == 12 and score.correct == 12
        half_turned_anymal = label in ("anymal_c (yaw 180)", "anymal_c (pitch 90)")
        assert whole != half_turned_anymal, (label, score)
