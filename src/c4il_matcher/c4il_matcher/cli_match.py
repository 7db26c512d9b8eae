"""`c4il match LEARNER EXPERT`: solve and print the correspondence between two robots.

LEARNER and EXPERT are built-in robot names, URDF paths or MJCF paths. Prints a table (learner
node, expert node, score) and the distance and reward at the reference configurations; ``--json``
prints one object instead; ``--plot FILE.png`` draws both skeletons with the matched joints joined.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np


def _sigma(text: str) -> float | None:
    return None if text.lower() in ("auto", "none") else float(text)


def _sigma_s(text: str) -> float | None:
    return None if text.lower() in ("off", "none") else float(text)


def configure(parser: argparse.ArgumentParser) -> None:
    from c4il_matcher.body.robots import BUILTIN_ROBOTS
    from c4il_matcher.matching.presets import DEFAULT_PRESET, PRESETS
    from c4il_matcher.matching.solvers import SOLVERS

    parser.add_argument(
        "learner", help=f"learner robot: one of {', '.join(BUILTIN_ROBOTS)}, a URDF or an MJCF path"
    )
    parser.add_argument("expert", help="expert robot (same forms as LEARNER)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument(
        "--plot", metavar="FILE.png", help="draw both skeletons and the correspondence to a PNG"
    )
    parser.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default=DEFAULT_PRESET,
        help=f"graph rule, matching and reward (default {DEFAULT_PRESET}); the flags below override it",
    )
    parser.add_argument(
        "--show-graph",
        action="store_true",
        help="also list each graph's nodes, merged joints and dropped frames",
    )
    parser.add_argument(
        "--learner-q",
        metavar="Q",
        help="learner reference configuration: 'name=value,...' or a JSON list/object (default zeros)",
    )
    parser.add_argument("--expert-q", metavar="Q", help="expert reference configuration (same forms)")
    parser.add_argument("--graph", choices=["body", "joint"], default=argparse.SUPPRESS, help="node rule")
    parser.add_argument(
        "--w-rot", type=float, default=argparse.SUPPRESS, help="rotation weight of d_R, length/rad"
    )
    parser.add_argument("--sigma-e", type=_sigma, default=argparse.SUPPRESS, help="K^e width, m^2, or 'auto'")
    parser.add_argument("--sigma-v", type=_sigma, default=argparse.SUPPRESS, help="K^v width, m^2, or 'auto'")
    parser.add_argument(
        "--sigma-s", type=_sigma_s, default=argparse.SUPPRESS, help="structural width, or 'off'"
    )
    parser.add_argument("--tau", type=float, default=argparse.SUPPRESS, help="reward temperature")
    parser.add_argument(
        "--normalise",
        action=argparse.BooleanOptionalAction,
        default=argparse.SUPPRESS,
        help="d_C as a mean over pairs",
    )
    parser.add_argument(
        "--scale-by-reach",
        action=argparse.BooleanOptionalAction,
        default=argparse.SUPPRESS,
        help="compare shapes: divide positions by reach",
    )
    parser.add_argument(
        "--base-offset",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        default=argparse.SUPPRESS,
        help="expert base position in the learner's base frame",
    )
    parser.add_argument(
        "--learner-axes",
        default=argparse.SUPPRESS,
        help="learner base forward,up axes, like x,z or -y,z (default: the preset's; "
        "body and motion find them from the body)",
    )
    parser.add_argument(
        "--expert-axes", default=argparse.SUPPRESS, help="expert base forward,up axes (as --learner-axes)"
    )
    parser.add_argument(
        "--solver", choices=sorted(SOLVERS), default=argparse.SUPPRESS, help="matching solver"
    )
    parser.add_argument(
        "--expert-held",
        type=lambda text: tuple(n.strip() for n in text.split(",") if n.strip()),
        default=argparse.SUPPRESS,
        metavar="JOINTS",
        help="expert joints held at their reference value, comma-separated (e.g. rootx)",
    )


#: flags (absent unless given: argparse.SUPPRESS) that override the MatchParams field of their name
_OVERRIDES = (
    "graph",
    "w_rot",
    "sigma_e",
    "sigma_v",
    "sigma_s",
    "tau",
    "normalise",
    "scale_by_reach",
    "base_offset",
    "learner_axes",
    "expert_axes",
    "solver",
    "expert_held",
)


def parse_configuration(text: str | None, where: str) -> dict[str, float] | list[float] | None:
    """'a=1,b=2', a JSON object or a JSON list -> a Mapping or a list (None stays None)."""
    from c4il_matcher.errors import ConfigurationError

    if text is None:
        return None
    text = text.strip()
    if text.startswith(("[", "{")):
        try:
            value = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigurationError(f"{where}: not valid JSON ({exc}); got {text!r}") from exc
        if isinstance(value, dict):
            return {str(k): float(v) for k, v in value.items()}
        if isinstance(value, list):
            return [float(v) for v in value]
        raise ConfigurationError(f"{where}: expected a JSON list or object; got {text!r}")
    out: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigurationError(
                f"{where}: expected 'name=value' items separated by commas; got {item!r}"
            )
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ConfigurationError(
                f"{where}: value of {name.strip()!r} is not a number: {value!r}"
            ) from None
    return out


def run(args: argparse.Namespace) -> int:
    from c4il_matcher.body.body_frame import axes_text, cues_text
    from c4il_matcher.body.robots import load_robot
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.matching.presets import preset_params
    from c4il_matcher.reward.model import CorrespondenceModel

    try:
        overrides: dict[str, Any] = {k: getattr(args, k) for k in _OVERRIDES if hasattr(args, k)}
        if "base_offset" in overrides:
            overrides["base_offset"] = tuple(overrides["base_offset"])
        params = preset_params(
            args.preset,
            learner_reference=parse_configuration(args.learner_q, "--learner-q"),
            expert_reference=parse_configuration(args.expert_q, "--expert-q"),
            **overrides,
        )
        model = CorrespondenceModel.build(load_robot(args.learner), load_robot(args.expert), params)
        learner, expert = model.learner, model.expert
        ql = learner.chain.as_array(
            np.zeros(learner.chain.n_joints) if params.learner_reference is None else params.learner_reference
        )
        qe = expert.chain.as_array(
            np.zeros(expert.chain.n_joints) if params.expert_reference is None else params.expert_reference
        )
        distance = model.distance(ql, qe)
        reward = math.exp(-distance / params.tau)
        if args.plot:
            from c4il_matcher.plot import draw_correspondence

            draw_correspondence(model, args.plot)
    except (MatcherError, OSError) as exc:
        print(f"c4il match: error: {exc}", file=sys.stderr)
        return 2

    corr = model.correspondence
    if args.json:
        out: dict[str, Any] = {
            "learner": learner.name,
            "expert": expert.name,
            "learner_nodes": corr.learner_nodes,
            "expert_nodes": corr.expert_nodes,
            "pairs": [[corr.learner_nodes[i], corr.expert_nodes[a]] for i, a in corr.pairs],
            "pair_scores": [round(s, 6) for s in corr.pair_scores],
            "distance": distance,
            "reward": reward,
            "solve_seconds": corr.solve_seconds,
            "solver": corr.solver,
            "sigma_e": model.sigma_e,
            "sigma_v": model.sigma_v,
            "preset": args.preset,
            "node_joints": {"learner": learner.node_joints, "expert": expert.node_joints},
            "node_kinds": {"learner": learner.node_kinds, "expert": expert.node_kinds},
            "dropped": {"learner": learner.dropped, "expert": expert.dropped},
            "base_frames": {
                side: {"rotation": rotation.round(6).tolist(), "cues": cues}
                for side in ("learner", "expert")
                for rotation, cues in [model.base_frame(side)]
            },
        }
        if args.plot:
            out["plot"] = args.plot
        print(json.dumps(out))
        return 0
    wl = max(len("learner node"), *(len(n) for n in corr.learner_nodes))
    we = max(len("expert node"), *(len(n) for n in corr.expert_nodes))
    print(
        f"correspondence {learner.name} (learner, {learner.n_nodes} nodes) -> "
        f"{expert.name} (expert, {expert.n_nodes} nodes), preset {args.preset}"
    )
    if args.show_graph:
        for role, graph in (("learner", learner), ("expert", expert)):
            print(f"{role} {graph.name}: {graph.n_nodes} nodes ({graph.rule} rule)")
            for name, kind in zip(graph.node_names, graph.node_kinds, strict=True):
                joints = graph.node_joints[name]
                merged = f"  stands for {', '.join(joints)}" if len(joints) > 1 else ""
                print(f"  {kind:<5} {name}{merged}")
            if graph.dropped:
                print(f"  dropped ({len(graph.dropped)}): {', '.join(graph.dropped)}")
    print(f"  {'learner node':<{wl}}  {'expert node':<{we}}  score")
    for (i, a), s in zip(corr.pairs, corr.pair_scores, strict=True):
        print(f"  {corr.learner_nodes[i]:<{wl}}  {corr.expert_nodes[a]:<{we}}  {s:5.3f}")
    print(
        f"solver {corr.solver}, sigma_e {model.sigma_e:.4g}, sigma_v {model.sigma_v:.4g}, "
        f"solved in {corr.solve_seconds * 1e3:.2f} ms"
    )
    for side, graph in (("learner", learner), ("expert", expert)):
        rotation, cues = model.base_frame(side)
        print(f"{side} {graph.name} base frame: {axes_text(rotation)} ({cues_text(cues)})")
    print(f"at the reference configurations: distance d_C = {distance:.6g}, reward r = {reward:.6g}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
