"""The pair sets of `c4il bench-correspondence`, their ground truth, and its scoring rules.

The ground truth comes from robot descriptions nobody here wrote (the URDFs of example-robot-data
in ``tests/data/robots``, the built-in robots, Gymnasium's MJCF models) and from names alone, never
from the matcher's view of the robots:

* ``identity``: each robot against itself described differently (renamed, reordered, rescaled by
  0.5x - 2x, with extra sensor frames and every joint frame turned about its axis, see
  :mod:`c4il_matcher.body.robot_variants`). A learner node is right when its partners are exactly the
  variant's node standing for the same (renamed) joints.
* ``same-family``: robots of one family (go1/go2/a1/b1, ur3/ur5/ur10, anymal_b/anymal_c,
  talos/talos_reduced) share joint names: a learner movable joint is right when it is paired with
  the expert's joint of the same name (over the movable joints of both).
* ``quadruped-families``: solo12, anymal_c and go1 by a rename table (legs FL/FR/HL/HR = LF/RF/LH/RH
  = FL/FR/RL/RR; HAA = hip, HFE = thigh, KFE = calf).
* ``limbs``: humanoids (talos, g1, erd_human, the built-in human): each joint is labelled
  left_arm/right_arm/left_leg/right_leg/torso_head by name rules; a learner joint is right when all
  partners of its node carry its label.
* ``frames``: the same-family, quadruped-families and limbs pairs with the learner's base frame
  turned (:data:`FRAME_TURNS`, by :func:`c4il_matcher.body.robot_variants.turn_base`), scored by their
  own rules: a description's choice of base axes is not a property of the body. With them, real
  descriptions that break REP 103 (iCub, x backward; example-robot-data's y-forward quadruped)
  against REP 103 ones, scored as limbs and as quadruped families.
* ``pendulums``: the thesis' pendulum pairs: are the tips paired?
* ``human-dolphin``: the thesis' figure 4.4 pair: the pairs and the reward, no ground truth.
* ``loads``: every description loads into an embodiment graph (failures are rows, not crashes).

A joint j with ground truth g(j) is paired right when some pair (i, a) of M* has j among the joints
learner node i stands for and g(j) among those of expert node a (``node_joints``; a node stands
for its own name where the graph does not say). Accuracies pool all joints (or nodes) of a set.
The reward is r at the reference poses (zero configurations).
"""

from __future__ import annotations

import importlib.util
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SETS = (
    "identity",
    "same-family",
    "quadruped-families",
    "limbs",
    "frames",
    "serial-arms",
    "pendulums",
    "human-dolphin",
    "loads",
)

#: The vendored example-robot-data URDFs (file stems in the robots directory).
DATA_ROBOTS = (
    "a1",
    "go1",
    "go2",
    "b1",
    "anymal_b",
    "anymal_c",
    "solo12",
    "ur3",
    "ur5",
    "ur10",
    "talos",
    "talos_reduced",
    "g1",
    "erd_human",
    "panda",
    "icub",
    "quadruped",
    "xarm7",
    "kinova",
    "z1",
    "baxter",
)
#: The identity set of ``--quick``: a pendulum, an arm, two quadrupeds and a humanoid.
QUICK_IDENTITY = ("inverted_double_pendulum", "ur5", "solo12", "go1", "g1")


def _ordered_pairs(names: Sequence[str]) -> list[tuple[str, str]]:
    return [(a, b) for a in names for b in names if a != b]


SAME_FAMILY = [
    *_ordered_pairs(("go1", "go2", "a1")),
    ("b1", "go1"),
    *_ordered_pairs(("ur3", "ur5", "ur10")),
    *_ordered_pairs(("anymal_b", "anymal_c")),
    *_ordered_pairs(("talos", "talos_reduced")),
]

#: Leg names, in the order FL FR HL HR, and joint names hip/thigh/calf order, per quadruped.
QUADRUPED_LEGS = {
    "solo12": ("FL", "FR", "HL", "HR"),
    "anymal_c": ("LF", "RF", "LH", "RH"),
    "go1": ("FL", "FR", "RL", "RR"),
    "quadruped": ("FL", "FR", "BL", "BR"),
}
#: None: the robot has no such joint (example-robot-data's ``quadruped`` has no hip abduction).
QUADRUPED_PARTS: dict[str, tuple[str | None, ...]] = {
    "solo12": ("HAA", "HFE", "KFE"),
    "anymal_c": ("HAA", "HFE", "KFE"),
    "go1": ("hip", "thigh", "calf"),
    "quadruped": (None, "HFE", "KFE"),
}
QUADRUPED_FORMAT = {
    "solo12": "{leg}_{part}",
    "anymal_c": "{leg}_{part}",
    "go1": "{leg}_{part}_joint",
    "quadruped": "{leg}_{part}",
}
QUADRUPED_FAMILIES = _ordered_pairs(("solo12", "anymal_c", "go1"))

LIMB_LABELS = ("left_arm", "right_arm", "left_leg", "right_leg", "torso_head")
#: Per humanoid: (regex searched in a joint or link name, label), first match wins. Grippers, hands
#: and fingers count as the arm. A fixed frame no rule names (base, IMU, cameras) is the trunk's.
LIMB_RULES: dict[str, list[tuple[str, str]]] = {
    "talos": [
        (r"^(arm|gripper|wrist)_left_", "left_arm"),
        (r"^(arm|gripper|wrist)_right_", "right_arm"),
        (r"^(leg_left_|left_sole)", "left_leg"),
        (r"^(leg_right_|right_sole)", "right_leg"),
        (r"^(torso|head|base|imu|rgbd)", "torso_head"),
    ],
    "g1": [
        (r"^left_(shoulder|elbow|wrist|hand|rubber_hand)", "left_arm"),
        (r"^right_(shoulder|elbow|wrist|hand|rubber_hand)", "right_arm"),
        (r"^left_(hip|knee|ankle)", "left_leg"),
        (r"^right_(hip|knee|ankle)", "right_leg"),
        (r"^(waist|torso|head|pelvis|logo|imu|d435|mid360)", "torso_head"),
    ],
    "erd_human": [
        (r"^left_(clavicle|shoulder|upperarm|elbow|lowerarm|wrist|hand)", "left_arm"),
        (r"^right_(clavicle|shoulder|upperarm|elbow|lowerarm|wrist|hand)", "right_arm"),
        (r"^left_(hip|upperleg|knee|lowerleg|ankle|foot)", "left_leg"),
        (r"^right_(hip|upperleg|knee|lowerleg|ankle|foot)", "right_leg"),
        (r"^middle_", "torso_head"),
    ],
    "icub": [
        (r"^l_(shoulder|elbow|wrist|gripper|hand|forearm|upper_arm|arm)", "left_arm"),
        (r"^r_(shoulder|elbow|wrist|gripper|hand|forearm|upper_arm|arm)", "right_arm"),
        (r"^l_(hip|knee|ankle|leg|foot|sole|upper_leg|lower_leg)", "left_leg"),
        (r"^r_(hip|knee|ankle|leg|foot|sole|upper_leg|lower_leg)", "right_leg"),
        (r"^(torso|neck|head|chest|imu|base|root|codyco)", "torso_head"),
    ],
    "human": [
        (r"^left_(shoulder|elbow|wrist|hand)", "left_arm"),
        (r"^right_(shoulder|elbow|wrist|hand)", "right_arm"),
        (r"^left_(hip|knee|ankle|toe)", "left_leg"),
        (r"^right_(hip|knee|ankle|toe)", "right_leg"),
        (r"^(spine|neck|head|pelvis|base)", "torso_head"),
    ],
}
LIMB_PAIRS = _ordered_pairs(("talos", "g1", "erd_human", "human"))

#: Arms of the same joint count from different makers, and their joints in chain order from the
#: base (a gripper's joints are not the arm's: they are left out of the truth).
ARM_JOINTS = {
    **{
        ur: (
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        )
        for ur in ("ur3", "ur5", "ur10")
    },
    "kinova": tuple(f"j2s6s200_joint_{k}" for k in range(1, 7)),
    "z1": tuple(f"joint{k}" for k in range(1, 7)),
    "xarm7": tuple(f"joint{k}" for k in range(1, 8)),
    "panda": tuple(f"panda_joint{k}" for k in range(1, 8)),
}
SERIAL_ARMS = [
    *(
        (a, b)
        for ur in ("ur3", "ur5", "ur10")
        for other in ("kinova", "z1")
        for a, b in ((ur, other), (other, ur))
    ),
    *_ordered_pairs(("kinova", "z1")),
    *_ordered_pairs(("xarm7", "panda")),
]

#: Real descriptions whose base frames break REP 103 (the ``frames`` set, with the turned pairs):
#: iCub's base has x backward and y to the right; example-robot-data's ``quadruped`` is y forward.
REAL_FRAME_LIMB_PAIRS = [*_ordered_pairs(("icub", "talos")), *_ordered_pairs(("icub", "g1"))]
REAL_FRAME_QUADRUPED_PAIRS = [*_ordered_pairs(("quadruped", "solo12")), *_ordered_pairs(("quadruped", "go1"))]

#: Forward and up axes of a robot's base frame where its description does not follow REP 103 (x
#: forward, z up): erd_human is an ISB model, y up with z to the right (its left hip sits at -z).
#: iCub's base has x backward; example-robot-data's quadruped walks along +y.
#: These are facts about the descriptions, handed to the matcher as a user would (``*_axes``).
ROBOT_AXES = {"erd_human": "x,y", "icub": "-x,z", "quadruped": "y,z"}

#: The turns of the ``frames`` set: name -> (axis, degrees), about the base's own axes.
FRAME_TURNS: dict[str, tuple[str, float]] = {
    "yaw 90": ("z", 90.0),
    "yaw 180": ("z", 180.0),
    "pitch 90": ("y", 90.0),
    "roll -90": ("x", -90.0),
    "tilt 37": ("xyz", 37.0),  # about the diagonal: no axis maps onto an axis
}

#: (learner, expert, learner tip frame, expert tip frame)
PENDULUMS = (
    ("inverted_double_pendulum", "inverted_pendulum", "tip", "tip"),
    ("cartpole", "inverted_pendulum", "pole_tip", "tip"),
    ("inverted_pendulum", "cartpole", "tip", "pole_tip"),
)
HUMAN_DOLPHIN = (("human", "dolphin"),)


# -------------------------------------------------------------------- scoring rules
def node_joints(graph: Any) -> dict[str, list[str]]:
    """Node name -> the description's joint and frame names it stands for (itself, where none are said:
    a root node made for a link carrying several joints stands for that link)."""
    mapping = getattr(graph, "node_joints", None) or {}
    return {n: [str(v) for v in mapping.get(n, ())] or [n] for n in graph.node_names}


def _nodes_of(joints: dict[str, list[str]], names: Sequence[str]) -> dict[str, list[int]]:
    """Description name -> indices (in ``names`` order) of the nodes standing for it."""
    out: dict[str, list[int]] = {}
    for k, node in enumerate(names):
        for j in joints.get(node, [node]):
            out.setdefault(j, []).append(k)
    return out


def _partners(pairs: Iterable[tuple[int, int]]) -> dict[int, set[int]]:
    out: dict[int, set[int]] = {}
    for i, a in pairs:
        out.setdefault(int(i), set()).add(int(a))
    return out


@dataclass
class Score:
    """What one pair scored: right out of counted, the mistakes (text) and extra facts for the report."""

    correct: int = 0
    total: int = 0
    mistakes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)


def score_by_name(model: Any, truth: dict[str, str]) -> Score:
    """Learner joint j is right iff some pair (i, a) has j in node i's joints and truth[j] in node a's."""
    corr = model.correspondence
    lnodes = _nodes_of(node_joints(model.learner), corr.learner_nodes)
    enodes = _nodes_of(node_joints(model.expert), corr.expert_nodes)
    partners = _partners(corr.pairs)
    score = Score(total=len(truth))
    for j, g in truth.items():
        mine = lnodes.get(j, [])
        wanted = set(enodes.get(g, []))
        got = sorted({a for i in mine for a in partners.get(i, ())})
        if wanted & set(got):
            score.correct += 1
        elif not mine:
            score.mistakes.append(f"{j}: no learner node stands for it")
        elif not wanted:
            score.mistakes.append(f"{j}: no expert node stands for {g}")
        else:
            score.mistakes.append(f"{j} -> {[corr.expert_nodes[a] for a in got]} (expected {g})")
    return score


def score_identity(model: Any, original: Callable[[str], str | None]) -> Score:
    """Learner node i is right iff its partners are exactly the expert node standing for the same joints.

    ``original`` maps an expert (variant) name back to the learner's; added frames map to None and are
    left out of what an expert node stands for.
    """
    corr = model.correspondence
    lj, ej = node_joints(model.learner), node_joints(model.expert)
    stands_for: dict[frozenset[str], list[int]] = {}
    for a, node in enumerate(corr.expert_nodes):
        names = frozenset(o for o in (original(x) for x in ej.get(node, [node])) if o is not None)
        stands_for.setdefault(names, []).append(a)
    partners = _partners(corr.pairs)
    score = Score(total=len(corr.learner_nodes))
    for i, node in enumerate(corr.learner_nodes):
        want = stands_for.get(frozenset(lj.get(node, [node])), [])
        got = partners.get(i, set())
        if len(want) == 1 and got == {want[0]}:
            score.correct += 1
            continue
        expected = corr.expert_nodes[want[0]] if len(want) == 1 else f"{len(want)} candidates"
        score.mistakes.append(f"{node} -> {sorted(corr.expert_nodes[a] for a in got)} (expected {expected})")
    return score


def limb_label(robot: str, name: str) -> str | None:
    """The limb a joint or frame of a humanoid belongs to by :data:`LIMB_RULES`; None if no rule says."""
    for pattern, label in LIMB_RULES[robot]:
        if re.search(pattern, name):
            return label
    return None


def score_limbs(model: Any, learner: str, expert: str, movable: Sequence[str]) -> Score:
    """Learner joint j is right iff every partner of its node carries j's label (and only that label)."""
    corr = model.correspondence
    lnodes = _nodes_of(node_joints(model.learner), corr.learner_nodes)
    ej = node_joints(model.expert)
    partners = _partners(corr.pairs)
    score = Score(total=len(movable))
    for j in movable:
        label = limb_label(learner, j)
        got = sorted({a for i in lnodes.get(j, []) for a in partners.get(i, ())})
        labels = {
            corr.expert_nodes[a]: {
                limb_label(expert, x) or "torso_head" for x in ej.get(corr.expert_nodes[a], [])
            }
            for a in got
        }
        if got and all(ls == {label} for ls in labels.values()):
            score.correct += 1
        else:
            shown = {n: sorted(ls) for n, ls in labels.items()}
            score.mistakes.append(
                f"{j} ({label}) -> {shown}" if got else f"{j}: no learner node stands for it"
            )
    return score


# -------------------------------------------------------------------- the robots
def default_robots_dir() -> Path | None:
    """tests/data/robots of this checkout: looked for from the working directory, then from this file."""
    starts = [Path.cwd(), *Path(__file__).resolve().parents]
    for start in starts:
        candidate = start / "tests" / "data" / "robots"
        if (candidate / "go1.urdf").is_file():
            return candidate
    return None


def gymnasium_models() -> list[Path]:
    """The MJCF files Gymnasium's MuJoCo environments ship (without importing gymnasium)."""
    spec = importlib.util.find_spec("gymnasium")
    if spec is None or not spec.submodule_search_locations:
        return []
    assets = Path(next(iter(spec.submodule_search_locations))) / "envs" / "mujoco" / "assets"
    return sorted(assets.glob("*.xml"))


class Robots:
    """Loads each robot once: a built-in name or a stem of the robots directory -> graph and text."""

    def __init__(self, robots_dir: Path) -> None:
        self.dir = robots_dir
        self._graphs: dict[str, Any] = {}

    def text(self, name: str) -> str:
        from c4il_matcher.body.robots import BUILTIN_ROBOTS, robot_description

        if name in BUILTIN_ROBOTS:
            return robot_description(name)
        return (self.dir / f"{name}.urdf").read_text(encoding="utf-8")

    def graph(self, name: str) -> Any:
        from c4il_matcher.body.robots import load_robot_from_urdf_string

        if name not in self._graphs:
            self._graphs[name] = load_robot_from_urdf_string(self.text(name), source=name)
        return self._graphs[name]


# -------------------------------------------------------------------- truth by name
def same_family_truth(robots: Robots, learner: str, expert: str) -> dict[str, str]:
    """Each learner movable joint that the expert also has as a movable joint -> itself."""
    theirs = set(robots.graph(expert).joint_names)
    return {j: j for j in robots.graph(learner).joint_names if j in theirs}


def arm_truth(learner: str, expert: str) -> dict[str, str]:
    """Joint i of the learner's arm -> joint i of the expert's, in chain order from the base."""
    return dict(zip(ARM_JOINTS[learner], ARM_JOINTS[expert], strict=True))


def quadruped_names(robot: str) -> list[str | None]:
    """The 12 leg joints of a quadruped in the canonical order (leg FL FR HL HR, then hip thigh
    calf); None where the robot has no such joint."""
    fmt = QUADRUPED_FORMAT[robot]
    return [
        None if part is None else fmt.format(leg=leg, part=part)
        for leg in QUADRUPED_LEGS[robot]
        for part in QUADRUPED_PARTS[robot]
    ]


def quadruped_truth(learner: str, expert: str) -> dict[str, str]:
    """Learner joint -> expert joint, over the joints both robots have."""
    pairs = zip(quadruped_names(learner), quadruped_names(expert), strict=True)
    return {a: b for a, b in pairs if a is not None and b is not None}
