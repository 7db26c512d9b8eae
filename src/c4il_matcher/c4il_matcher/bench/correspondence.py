"""`c4il bench-correspondence`: how often the correspondence pairs the right joints, on real robots.

This module is the command: its options, the jobs of each pair set (both graphs and the scoring
rule of each learner-expert pair) and the run over presets and solvers. The pair sets, their
ground truth and the scoring rules are :mod:`c4il_matcher.bench.truth`; the results, the table
and the failure lines are :mod:`c4il_matcher.bench.report`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib
import json
import sys
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from c4il_matcher.bench.report import PairResult, Row, failure_lines, print_table
from c4il_matcher.bench.truth import (
    DATA_ROBOTS,
    FRAME_TURNS,
    HUMAN_DOLPHIN,
    LIMB_PAIRS,
    PENDULUMS,
    QUADRUPED_FAMILIES,
    QUICK_IDENTITY,
    REAL_FRAME_LIMB_PAIRS,
    REAL_FRAME_QUADRUPED_PAIRS,
    ROBOT_AXES,
    SAME_FAMILY,
    SERIAL_ARMS,
    SETS,
    Robots,
    Score,
    arm_truth,
    default_robots_dir,
    gymnasium_models,
    limb_label,
    quadruped_truth,
    same_family_truth,
    score_by_name,
    score_identity,
    score_limbs,
)

#: How ``--axes`` sets each side's base axes (:meth:`Job.params`).
AXES_MODES = ("preset", "given", "rep103")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object (a rows list) instead")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"only the default preset and its solver, identity on {', '.join(QUICK_IDENTITY)}, no frames",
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
    parser.add_argument(
        "--axes",
        choices=AXES_MODES,
        default="preset",
        help="base axes: the preset's (default; body and motion find each body's frame), 'given': REP 103 "
        "with the axes the benchmark knows a description breaks it with, as a user would hand them, "
        "'rep103': x forward and z up for every description",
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
    from c4il_matcher.matching.params import MatchParams

    try:
        presets = importlib.import_module("c4il_matcher.matching.presets")
    except ImportError:
        presets = None
    params_of = getattr(presets, "preset_params", None)
    if presets is None or params_of is None:
        return ["thesis"], "thesis", lambda _name: MatchParams()
    names = list(getattr(presets, "PRESETS", ["thesis"]))
    return names, str(getattr(presets, "DEFAULT_PRESET", names[0])), params_of


def available_solvers() -> list[str]:
    from c4il_matcher.matching.solvers import SOLVERS

    return list(SOLVERS)


# -------------------------------------------------------------------- jobs
@dataclass
class Job:
    """One learner-expert pair of a set: how to get both graphs and how to score the model."""

    learner: str
    expert: str
    make: Callable[[], tuple[Any, Any]]
    score: Callable[[Any], Score]
    #: the robots behind the pair (for :data:`ROBOT_AXES`) where the labels are not their names
    robots: tuple[str, str] | None = None

    def params(self, params: Any, axes: str = "preset") -> Any:
        """``params`` with the pair's base axes (where the matcher takes them), by ``axes`` (one of
        :data:`AXES_MODES`): the preset's; REP 103 with :data:`ROBOT_AXES`; REP 103 alone."""
        if axes == "preset" or "learner_axes" not in {f.name for f in dataclasses.fields(params)}:
            return params
        robots = self.robots or (self.learner, self.expert)
        return dataclasses.replace(
            params,
            **{
                f"{side}_axes": ROBOT_AXES.get(robot, "x,z") if axes == "given" else "x,z"
                for side, robot in zip(("learner", "expert"), robots, strict=True)
            },
        )


def run_job(job: Job, params: Any, axes: str = "preset") -> PairResult:
    """Build the model of one pair and score it; any error becomes the result's error text."""
    from c4il_matcher.reward.model import CorrespondenceModel

    try:
        learner, expert = job.make()
        model = CorrespondenceModel.build(learner, expert, job.params(params, axes))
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


def _seed(seed: int, name: str) -> int:
    return zlib.crc32(f"{seed}:{name}".encode())


def identity_jobs(robots: Robots, names: Sequence[str], seed: int) -> list[Job]:
    from c4il_matcher.body.robot_variants import describe_differently
    from c4il_matcher.body.robots import load_robot_from_urdf_string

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


def _limb_score(robots: Robots, learner: str, expert: str, model: Any) -> Score:
    movable = robots.graph(learner).joint_names
    unlabelled = [j for j in movable if limb_label(learner, j) is None]
    if unlabelled:
        raise ValueError(f"no limb rule names the {learner} joints {unlabelled}")
    return score_limbs(model, learner, expert, movable)


def limb_jobs(robots: Robots) -> list[Job]:
    return [_pair_job(robots, a, b, functools.partial(_limb_score, robots, a, b)) for a, b in LIMB_PAIRS]


def frame_jobs(robots: Robots, pair_jobs: Sequence[Job]) -> list[Job]:
    """``pair_jobs`` again with the learner's base turned by each of :data:`FRAME_TURNS` (the turned
    learner gets no hand-given axes: :data:`ROBOT_AXES` describe the file as it was), then the real
    descriptions that break REP 103 against ones that follow it."""
    jobs = [
        *(
            _pair_job(robots, a, b, functools.partial(_limb_score, robots, a, b))
            for a, b in REAL_FRAME_LIMB_PAIRS
        ),
        *_named_jobs(robots, REAL_FRAME_QUADRUPED_PAIRS, quadruped_truth),
    ]
    for job in pair_jobs:
        for turn in FRAME_TURNS:
            make = functools.partial(_turned, robots, job.learner, job.expert, turn)
            label = f"{job.learner} ({turn})"
            jobs.append(Job(label, job.expert, make, job.score, robots=(label, job.expert)))
    return jobs


def frame_turn(turn: str) -> Any:
    """The rotation matrix of one of :data:`FRAME_TURNS`."""
    from c4il_matcher.body.robot_variants import axis_angle_matrix

    axis, degrees = FRAME_TURNS[turn]
    vector = [1.0 if c in axis else 0.0 for c in "xyz"]
    return axis_angle_matrix(vector, np.radians(degrees))


def _turned(robots: Robots, learner: str, expert: str, turn: str) -> tuple[Any, Any]:
    from c4il_matcher.body.robot_variants import turn_base
    from c4il_matcher.body.robots import load_robot_from_urdf_string

    text = turn_base(robots.text(learner), frame_turn(turn))
    return load_robot_from_urdf_string(text, source=f"{learner} ({turn})"), robots.graph(expert)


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
    from c4il_matcher.body.robots import BUILTIN_ROBOTS, load_robot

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
    from c4il_matcher.body.robots import BUILTIN_ROBOTS

    identity = QUICK_IDENTITY if args.quick else (*DATA_ROBOTS, *BUILTIN_ROBOTS)
    # --quick leaves out the turned copies (frames: some 180 pairs) unless asked for them by --set.
    default_sets = [s for s in SETS if s != "frames"] if args.quick else SETS
    sets = [s for s in SETS if s in (args.sets or default_sets)]
    jobs: dict[str, list[Job]] = {
        "identity": identity_jobs(robots, identity, args.seed),
        "same-family": _named_jobs(robots, SAME_FAMILY, lambda a, b: same_family_truth(robots, a, b)),
        "quadruped-families": _named_jobs(robots, QUADRUPED_FAMILIES, quadruped_truth),
        "limbs": limb_jobs(robots),
        "serial-arms": _named_jobs(robots, SERIAL_ARMS, arm_truth),
    }
    turned = ("same-family", "quadruped-families", "limbs", "serial-arms")
    jobs["frames"] = frame_jobs(robots, [job for s in turned for job in jobs[s]])
    jobs |= {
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
            results.append(run_job(job, params, args.axes))
        rows.append(Row(set_name, preset, solver, results).as_dict())
    if "loads" in sets:
        rows.append(Row("loads", "-", "-", load_results(robots)).as_dict())

    if args.json:
        out = {
            "presets": presets,
            "axes": args.axes,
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
        f"axes {args.axes}; seed {args.seed}{'; quick' if args.quick else ''})",
    )
    return 0
