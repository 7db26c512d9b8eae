"""`c4il bench-correspondence`: how often the correspondence pairs the right joints, on real robots.

The ground truth comes from robot descriptions nobody here wrote (the URDFs of example-robot-data
in ``tests/data/robots``, the built-in robots, Gymnasium's MJCF models) and from names alone, never
from the matcher's view of the robots:

* ``identity``: each robot against itself described differently (renamed, reordered, rescaled by
  0.5x - 2x, with extra sensor frames and every joint frame turned about its axis, see
  :mod:`c4il_matcher.robot_variants`). A learner node is right when its partners are exactly the
  variant's node standing for the same (renamed) joints.
* ``same-family``: robots of one family (go1/go2/a1/b1, ur3/ur5/ur10, anymal_b/anymal_c,
  talos/talos_reduced) share joint names: a learner movable joint is right when it is paired with
  the expert's joint of the same name (over the movable joints of both).
* ``quadruped-families``: solo12, anymal_c and go1 by a rename table (legs FL/FR/HL/HR = LF/RF/LH/RH
  = FL/FR/RL/RR; HAA = hip, HFE = thigh, KFE = calf).
* ``limbs``: humanoids (talos, g1, erd_human, the built-in human): each joint is labelled
  left_arm/right_arm/left_leg/right_leg/torso_head by name rules; a learner joint is right when all
  partners of its node carry its label.
* ``pendulums``: the thesis' pendulum pairs: are the tips paired?
* ``human-dolphin``: the thesis' figure 4.4 pair: the pairs and the reward, no ground truth.
* ``loads``: every description loads into an embodiment graph (failures are rows, not crashes).

A joint j with ground truth g(j) is paired right when some pair (i, a) of M* has j among the joints
learner node i stands for and g(j) among those of expert node a (``node_joints``; a node stands
for its own name where the graph does not say). Accuracies pool all joints (or nodes) of a set.
The reward is r at the reference poses (zero configurations).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib
import importlib.util
import json
import re
import statistics
import sys
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SETS = ("identity", "same-family", "quadruped-families", "limbs", "pendulums", "human-dolphin", "loads")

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
}
QUADRUPED_PARTS = {
    "solo12": ("HAA", "HFE", "KFE"),
    "anymal_c": ("HAA", "HFE", "KFE"),
    "go1": ("hip", "thigh", "calf"),
}
QUADRUPED_FORMAT = {"solo12": "{leg}_{part}", "anymal_c": "{leg}_{part}", "go1": "{leg}_{part}_joint"}
QUADRUPED_FAMILIES = _ordered_pairs(tuple(QUADRUPED_LEGS))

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
    "human": [
        (r"^left_(shoulder|elbow|wrist|hand)", "left_arm"),
        (r"^right_(shoulder|elbow|wrist|hand)", "right_arm"),
        (r"^left_(hip|knee|ankle|toe)", "left_leg"),
        (r"^right_(hip|knee|ankle|toe)", "right_leg"),
        (r"^(spine|neck|head|pelvis|base)", "torso_head"),
    ],
}
LIMB_PAIRS = _ordered_pairs(tuple(LIMB_RULES))

#: Forward and up axes of a robot's base frame where its description does not follow REP 103 (x
#: forward, z up): erd_human is an ISB model, y up with z to the right (its left hip sits at -z).
#: These are facts about the descriptions, handed to the matcher as a user would (``*_axes``).
ROBOT_AXES = {"erd_human": "x,y"}

#: (learner, expert, learner tip frame, expert tip frame)
PENDULUMS = (
    ("inverted_double_pendulum", "inverted_pendulum", "tip", "tip"),
    ("cartpole", "inverted_pendulum", "pole_tip", "tip"),
    ("inverted_pendulum", "cartpole", "tip", "pole_tip"),
)
HUMAN_DOLPHIN = (("human", "dolphin"),)

#: Mistakes listed per failing pair (the rest are counted).
MAX_MISTAKES = 4


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object (a rows list) instead")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"only the default preset and its solver, identity on {', '.join(QUICK_IDENTITY)}",
    )
    parser.add_argument(
        "--preset", action="append", metavar="NAME", help="preset to run (repeatable; default: all)"
    )
    parser.add_argument(
        "--solver",
        action="append",
        metavar="NAME",
        help="solver to run (repeatable; default: every solver, or the preset's own with --quick)",
    )
    parser.add_argument(
        "--set", action="append", choices=SETS, dest="sets", help="pair set to run (repeatable; default all)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the identity variants (default 0)")
    parser.add_argument(
        "--robots-dir",
        type=Path,
        default=None,
        help="directory of the vendored URDFs (default: tests/data/robots of this checkout)",
    )


# -------------------------------------------------------------------- presets and solvers
def available_presets() -> tuple[list[str], str, Callable[[str], Any]]:
    """(preset names, the default preset, name -> MatchParams), falling back to 'thesis' = MatchParams()."""
    from c4il_matcher.match_params import MatchParams

    try:
        presets = importlib.import_module("c4il_matcher.presets")
    except ImportError:
        presets = None
    params_of = getattr(presets, "preset_params", None)
    if presets is None or params_of is None:
        return ["thesis"], "thesis", lambda _name: MatchParams()
    names = list(getattr(presets, "PRESETS", ["thesis"]))
    return names, str(getattr(presets, "DEFAULT_PRESET", names[0])), params_of


def available_solvers() -> list[str]:
    from c4il_matcher.matching import SOLVERS

    return list(SOLVERS)


# -------------------------------------------------------------------- graphs' views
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


# -------------------------------------------------------------------- jobs and results
@dataclass
class Job:
    """One learner-expert pair of a set: how to get both graphs and how to score the model."""

    learner: str
    expert: str
    make: Callable[[], tuple[Any, Any]]
    score: Callable[[Any], Score]
    #: the robots behind the pair (for :data:`ROBOT_AXES`) where the labels are not their names
    robots: tuple[str, str] | None = None

    def params(self, params: Any) -> Any:
        """``params`` with the pair's base axes (where the matcher takes them)."""
        fields = {f.name for f in dataclasses.fields(params)}
        axes = {
            f"{side}_axes": ROBOT_AXES[robot]
            for side, robot in zip(
                ("learner", "expert"), self.robots or (self.learner, self.expert), strict=True
            )
            if robot in ROBOT_AXES and f"{side}_axes" in fields
        }
        return dataclasses.replace(params, **axes) if axes else params


@dataclass
class PairResult:
    """One pair's outcome: its score, r at the reference poses, the solve time, M*'s pairs or an error."""

    learner: str
    expert: str
    score: Score
    reward: float | None = None
    solve_seconds: float | None = None
    n_pairs: int = 0
    error: str | None = None
    named_pairs: list[tuple[str, str]] = field(default_factory=list)

    def failed(self) -> bool:
        if self.error is not None or self.score.correct < self.score.total:
            return True
        return self.score.extra.get("tips_paired") is False

    def as_dict(self) -> dict[str, Any]:
        s = self.score
        return {
            "learner": self.learner,
            "expert": self.expert,
            "correct": s.correct,
            "total": s.total,
            "accuracy": 100.0 * s.correct / s.total if s.total else None,
            "solve_ms": None if self.solve_seconds is None else 1e3 * self.solve_seconds,
            "reward": self.reward,
            "n_pairs": self.n_pairs,
            "error": self.error,
            "mistakes": s.mistakes,
            "pairs": [list(p) for p in self.named_pairs],
            **s.extra,
        }


@dataclass
class Row:
    """One line of the table: a pair set under one preset and solver, with every pair's result."""

    set: str
    preset: str
    solver: str
    results: list[PairResult]

    def as_dict(self) -> dict[str, Any]:
        correct = sum(r.score.correct for r in self.results)
        total = sum(r.score.total for r in self.results)
        solve = [1e3 * r.solve_seconds for r in self.results if r.solve_seconds is not None]
        rewards = [r.reward for r in self.results if r.reward is not None]
        return {
            "set": self.set,
            "preset": self.preset,
            "solver": self.solver,
            "pairs": len(self.results),
            "correct": correct,
            "total": total,
            "accuracy": 100.0 * correct / total if total else None,
            "solve_ms_median": statistics.median(solve) if solve else None,
            "r_min": min(rewards) if rewards else None,
            "r_median": statistics.median(rewards) if rewards else None,
            "failed": sum(r.failed() for r in self.results),
            "errors": sum(r.error is not None for r in self.results),
            "results": [r.as_dict() for r in self.results],
        }


def run_job(job: Job, params: Any) -> PairResult:
    """Build the model of one pair and score it; any error becomes the result's error text."""
    from c4il_matcher.reward import CorrespondenceModel

    try:
        learner, expert = job.make()
        model = CorrespondenceModel.build(learner, expert, job.params(params))
        score = job.score(model)
        ql = np.zeros(len(model.learner.joint_names))
        qe = np.zeros(len(model.expert.joint_names))
        corr = model.correspondence
        return PairResult(
            job.learner,
            job.expert,
            score,
            reward=float(model.reward(ql, qe)),
            solve_seconds=float(corr.solve_seconds),
            n_pairs=len(corr.pairs),
            named_pairs=[(corr.learner_nodes[i], corr.expert_nodes[a]) for i, a in corr.pairs],
        )
    except Exception as exc:  # a benchmark reports every failure and goes on
        return PairResult(job.learner, job.expert, Score(), error=f"{type(exc).__name__}: {exc}")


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
        from c4il_matcher.robots import BUILTIN_ROBOTS, robot_description

        if name in BUILTIN_ROBOTS:
            return robot_description(name)
        return (self.dir / f"{name}.urdf").read_text(encoding="utf-8")

    def graph(self, name: str) -> Any:
        from c4il_matcher.robots import load_robot_from_urdf_string

        if name not in self._graphs:
            self._graphs[name] = load_robot_from_urdf_string(self.text(name), source=name)
        return self._graphs[name]


def _seed(seed: int, name: str) -> int:
    return zlib.crc32(f"{seed}:{name}".encode())


def identity_jobs(robots: Robots, names: Sequence[str], seed: int) -> list[Job]:
    from c4il_matcher.robot_variants import describe_differently
    from c4il_matcher.robots import load_robot_from_urdf_string

    jobs = []
    for name in names:
        variants: dict[str, Any] = {}

        def make(name: str = name, variants: dict[str, Any] = variants) -> tuple[Any, Any]:
            if "graph" not in variants:
                variant = describe_differently(robots.text(name), _seed(seed, name))
                variants["inverse"] = variant.renamed.inverse()
                variants["graph"] = load_robot_from_urdf_string(variant.text, source=f"{name} (variant)")
            return robots.graph(name), variants["graph"]

        def score(model: Any, variants: dict[str, Any] = variants) -> Score:
            return score_identity(model, variants["inverse"].get)

        jobs.append(Job(name, f"{name}'", make, score, robots=(name, name)))
    return jobs


def _pair_job(robots: Robots, learner: str, expert: str, score: Callable[[Any], Score]) -> Job:
    """A job on two robots as their descriptions stand."""
    return Job(learner, expert, functools.partial(_both, robots, learner, expert), score)


def _both(robots: Robots, learner: str, expert: str) -> tuple[Any, Any]:
    return robots.graph(learner), robots.graph(expert)


def _named_jobs(
    robots: Robots, pairs: Iterable[tuple[str, str]], truth: Callable[[str, str], dict[str, str]]
) -> list[Job]:
    """Jobs scored by name: ``truth(learner, expert)`` maps learner joints to expert joints."""
    return [_pair_job(robots, a, b, functools.partial(_name_score, truth, a, b)) for a, b in pairs]


def _name_score(truth: Callable[[str, str], dict[str, str]], learner: str, expert: str, model: Any) -> Score:
    return score_by_name(model, truth(learner, expert))


def same_family_truth(robots: Robots, learner: str, expert: str) -> dict[str, str]:
    """Each learner movable joint that the expert also has as a movable joint -> itself."""
    theirs = set(robots.graph(expert).joint_names)
    return {j: j for j in robots.graph(learner).joint_names if j in theirs}


def quadruped_names(robot: str) -> list[str]:
    """The 12 leg joints of a quadruped in the canonical order (leg FL FR HL HR, then hip thigh calf)."""
    fmt = QUADRUPED_FORMAT[robot]
    return [
        fmt.format(leg=leg, part=part) for leg in QUADRUPED_LEGS[robot] for part in QUADRUPED_PARTS[robot]
    ]


def quadruped_truth(learner: str, expert: str) -> dict[str, str]:
    return dict(zip(quadruped_names(learner), quadruped_names(expert), strict=True))


def _limb_score(robots: Robots, learner: str, expert: str, model: Any) -> Score:
    movable = robots.graph(learner).joint_names
    unlabelled = [j for j in movable if limb_label(learner, j) is None]
    if unlabelled:
        raise ValueError(f"no limb rule names the {learner} joints {unlabelled}")
    return score_limbs(model, learner, expert, movable)


def limb_jobs(robots: Robots) -> list[Job]:
    return [_pair_job(robots, a, b, functools.partial(_limb_score, robots, a, b)) for a, b in LIMB_PAIRS]


def _tip_score(tip_l: str, tip_e: str, model: Any) -> Score:
    score = score_by_name(model, {tip_l: tip_e})
    score.extra["tips_paired"] = score.correct == 1
    return score


def pendulum_jobs(robots: Robots) -> list[Job]:
    return [_pair_job(robots, a, b, functools.partial(_tip_score, ta, tb)) for a, b, ta, tb in PENDULUMS]


def _no_score(_model: Any) -> Score:
    return Score()


def human_dolphin_jobs(robots: Robots) -> list[Job]:
    """No ground truth: the pairs and the reward are reported as they come."""
    return [_pair_job(robots, a, b, _no_score) for a, b in HUMAN_DOLPHIN]


def load_results(robots: Robots) -> list[PairResult]:
    """Every vendored URDF, built-in robot and Gymnasium MJCF loaded into a graph."""
    from c4il_matcher.robots import BUILTIN_ROBOTS, load_robot

    specs: list[tuple[str, str | Path]] = [(p.name, p) for p in sorted(robots.dir.glob("*.urdf"))]
    specs += [(name, name) for name in BUILTIN_ROBOTS]
    specs += [(f"gymnasium/{p.name}", p) for p in gymnasium_models()]
    out = []
    for label, spec in specs:
        try:
            graph = load_robot(spec)
            extra = {"nodes": graph.n_nodes, "joints": len(graph.joint_names)}
            out.append(PairResult(label, "-", Score(1, 1, extra=extra)))
        except Exception as exc:  # report it as a row: the benchmark goes on
            out.append(PairResult(label, "-", Score(0, 1), error=f"{type(exc).__name__}: {exc}"))
    return out


# -------------------------------------------------------------------- output
def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_table(rows: list[dict[str, Any]], header: str) -> None:
    print(header)
    print()
    head = (
        f"{'pair set':<19} {'preset':<8} {'solver':<9} {'pairs':>5} {'failing':>7} {'accuracy':>9} "
        f"{'solve ms':>9} {'r min':>8} {'r median':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        acc = "-" if r["accuracy"] is None else f"{r['accuracy']:7.1f} %"
        print(
            f"{r['set']:<19} {r['preset']:<8} {r['solver']:<9} {r['pairs']:>5} {r['failed']:>7} {acc:>9} "
            f"{_fmt(r['solve_ms_median'], '.2f'):>9} {_fmt(r['r_min'], '.3g'):>8} "
            f"{_fmt(r['r_median'], '.3g'):>9}"
        )
    shown = [
        (r, p)
        for r in rows
        if r["set"] in ("pendulums", "human-dolphin")
        for p in r["results"]
        if not p["error"]
    ]
    if shown:
        print()
        print("pairs of the thesis' examples (learner node=expert node)")
        for r, p in shown:
            tips = "" if "tips_paired" not in p else f", tips paired: {'yes' if p['tips_paired'] else 'NO'}"
            pairs = ", ".join(f"{a}={b}" for a, b in p["pairs"])
            print(
                f"  {p['learner']} -> {p['expert']} [{r['preset']}/{r['solver']}] "
                f"r = {p['reward']:.3g}{tips}: {pairs}"
            )
    failing = [line for r in rows for line in failure_lines(r)]
    print()
    if failing:
        print(f"failing pairs ({len(failing)})")
        for line in failing:
            print(f"  {line}")
    else:
        print("failing pairs: none")


def failure_lines(row: dict[str, Any]) -> list[str]:
    """One line per failing pair of a row: what was wrong."""
    out = []
    where = row["set"] if row["set"] == "loads" else f"{row['set']} [{row['preset']}/{row['solver']}]"
    for p in row["results"]:
        name = p["learner"] if row["set"] == "loads" else f"{p['learner']} -> {p['expert']}"
        if p["error"]:
            out.append(f"{where} {name}: {p['error']}")
        elif p.get("tips_paired") is False:
            out.append(f"{where} {name}: tips not paired; pairs {p['pairs']}")
        elif p["total"] and p["correct"] < p["total"]:
            wrong = p["total"] - p["correct"]
            listed = "; ".join(p["mistakes"][:MAX_MISTAKES])
            more = f"; and {wrong - MAX_MISTAKES} more" if wrong > MAX_MISTAKES else ""
            out.append(f"{where} {name}: {wrong}/{p['total']} wrong: {listed}{more}")
    return out


# -------------------------------------------------------------------- main
def run(args: argparse.Namespace) -> int:
    robots_dir = args.robots_dir or default_robots_dir()
    if robots_dir is None or not (Path(robots_dir) / "go1.urdf").is_file():
        print(
            "c4il bench-correspondence: no robots directory (tests/data/robots with the vendored URDFs); "
            "run from the checkout or pass --robots-dir",
            file=sys.stderr,
        )
        return 2
    preset_names, default_preset, params_of = available_presets()
    solver_names = available_solvers()
    presets = args.preset or ([default_preset] if args.quick else preset_names)
    bad_solvers = [s for s in args.solver or [] if s not in solver_names]
    problems = [
        f"unknown preset {p!r}; expected one of {preset_names}" for p in presets if p not in preset_names
    ]
    problems += [f"unknown solver {x!r}; expected one of {solver_names}" for x in bad_solvers]
    if problems:
        print(f"c4il bench-correspondence: {'; '.join(problems)}", file=sys.stderr)
        return 2
    robots = Robots(Path(robots_dir))
    from c4il_matcher.robots import BUILTIN_ROBOTS

    identity = QUICK_IDENTITY if args.quick else (*DATA_ROBOTS, *BUILTIN_ROBOTS)
    sets = [s for s in SETS if s in (args.sets or SETS)]
    jobs: dict[str, list[Job]] = {
        "identity": identity_jobs(robots, identity, args.seed),
        "same-family": _named_jobs(robots, SAME_FAMILY, lambda a, b: same_family_truth(robots, a, b)),
        "quadruped-families": _named_jobs(robots, QUADRUPED_FAMILIES, quadruped_truth),
        "limbs": limb_jobs(robots),
        "pendulums": pendulum_jobs(robots),
        "human-dolphin": human_dolphin_jobs(robots),
    }
    plan: list[tuple[str, str, str, Any]] = []
    for preset in presets:
        params = params_of(preset)
        for solver in args.solver or ([params.solver] if args.quick else solver_names):
            plan += [
                (s, preset, solver, dataclasses.replace(params, solver=solver)) for s in sets if s != "loads"
            ]
    n_jobs = sum(len(jobs[s]) for s, *_ in plan)
    rows: list[dict[str, Any]] = []
    done = 0
    for set_name, preset, solver, params in plan:
        results = []
        for job in jobs[set_name]:
            done += 1
            if not args.quick:
                print(
                    f"[{done}/{n_jobs}] {set_name} {preset}/{solver}: {job.learner} -> {job.expert}",
                    file=sys.stderr,
                )
            results.append(run_job(job, params))
        rows.append(Row(set_name, preset, solver, results).as_dict())
    if "loads" in sets:
        rows.append(Row("loads", "-", "-", load_results(robots)).as_dict())

    if args.json:
        out = {
            "presets": presets,
            "default_preset": default_preset,
            "solvers": solver_names,
            "quick": bool(args.quick),
            "seed": args.seed,
            "rows": rows,
            "failures": [line for r in rows for line in failure_lines(r)],
        }
        print(json.dumps(out))
        return 0
    print_table(
        rows,
        f"c4il bench-correspondence  (presets {', '.join(presets)}; default {default_preset}; "
        f"seed {args.seed}{'; quick' if args.quick else ''})",
    )
    return 0
