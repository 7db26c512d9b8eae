"""``c4il score-reward``: what a correspondence reward pays for, measured on behaviours before PPO
spends an hour on it.

ROS-free. A locomotion reward fails in one of two ways: it prefers the wrong behaviour (standing
over walking), or it prefers the right one by too little for PPO to find. This plays saved
policies (a ``c4il train`` run's ``policy.zip``, a checkpoint's ``model.zip``, or ``zero``: no
action at all) through the in-process training environment of a run's settings, one episode each,
and reports the mean per-step correspondence reward of every policy under every variant of the
matching parameters, beside its speed and the steps it lasted::

    c4il score-reward --config runs/a/config.json --policy walk=runs/env/policy.zip \\
        --policy stand=runs/b/policy.zip --policy zero \\
        --variant sum='{}' --variant product='{"combine": "product"}' --out probe.md

The variants are applied on top of the run's ``match_overrides``. A variant that pays a walking
policy little more than a standing one (the ratio column) will not teach a walker to walk.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from c4il_learner.errors import ConfigError, LearnerError
from c4il_learner.training.config import TrainConfig, read_config_file
from c4il_matcher.errors import MatcherError
from c4il_matcher.reward.motion import MOTION_TERMS
from c4il_sim.errors import SimError

#: The built-in policy that sends zero actions (a body left to gravity and its joints' springs).
ZERO_POLICY = "zero"


@dataclass(frozen=True)
class ProbeRow:
    """One policy's episode under one variant."""

    policy: str
    variant: str
    steps: int
    mean_reward: float
    mean_forward_velocity: float
    ratio_to_first: float  # mean_reward over the first policy's under the same variant
    #: mean exp(-e_k / tau_k) of each motion term at the expert sample the alignment picks (empty
    #: for the pose reward): which terms hold r down
    terms: dict[str, float] = dataclasses.field(default_factory=dict)


def parse_named(text: str, what: str) -> tuple[str, str]:
    """``NAME=VALUE`` -> (NAME, VALUE); a bare ``zero`` names the zero policy."""
    if what == "policy" and text == ZERO_POLICY:
        return ZERO_POLICY, ZERO_POLICY
    name, sep, value = text.partition("=")
    if not sep or not name or not value:
        raise ConfigError(
            f"--{what} must be NAME=VALUE{' (or zero)' if what == 'policy' else ''}; got {text!r}"
        )
    return name, value


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    name, value = parse_named(text, "variant")
    try:
        match = json.loads(value)
    except ValueError as exc:
        raise ConfigError(
            f"--variant {name}: expected a JSON object of matching parameters, got {value!r} ({exc})"
        ) from None
    if not isinstance(match, dict):
        raise ConfigError(f"--variant {name}: expected a JSON object of matching parameters, got {value!r}")
    return name, match


def episode_rewards(
    config: TrainConfig, policy: str, steps: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-step correspondence reward, forward velocity (NaN where the environment gives none) and
    motion term kernels (steps, 5) (no columns for the pose reward) of one episode of ``policy`` (a
    path, or ``zero``) in ``config``'s training environment, at most ``steps`` steps."""
    from c4il_learner.training.rewards import INFO_R_CORR, MotionRewardWrapper
    from c4il_learner.training.sim_env import make_env_factory
    from c4il_sim.env.policy import load_policy

    vec = make_env_factory(config)()
    env = vec.envs[0]  # the reward wrapper itself: no auto-reset, its state readable after a step
    motion = env if isinstance(env, MotionRewardWrapper) else None
    try:
        obs, _ = env.reset(seed=seed)
        action_dim = int(np.prod(env.action_space.shape))
        act = (
            None
            if policy == ZERO_POLICY
            else load_policy(policy, observation_dim=len(obs), action_dim=action_dim)
        )
        rewards, speeds, terms = [], [], []
        for _ in range(steps):
            action = np.zeros(action_dim) if act is None else np.asarray(act(np.asarray(obs))).reshape(-1)
            obs, _, terminated, truncated, info = env.step(action)
            rewards.append(float(info[INFO_R_CORR]))
            speeds.append(float(info.get("x_velocity", math.nan)))
            if motion is not None:
                q, v = motion.scored_state()
                terms.append(motion.scorer.term_scores(max(motion.episode, 0), motion.step_in_episode, q, v))
            if terminated or truncated:
                break
        return np.asarray(rewards), np.asarray(speeds), np.asarray(terms).reshape(len(rewards), -1)
    finally:
        vec.close()


def probe(
    config: TrainConfig,
    policies: Sequence[tuple[str, str]],
    variants: Sequence[tuple[str, dict[str, Any]]],
    steps: int,
    seed: int,
    progress: bool = False,
) -> list[ProbeRow]:
    """Every policy under every variant (rows grouped by variant, policies in the given order).

    :raises ConfigError: the run has no expert, or a variant's parameters are invalid.
    """
    if not config.expert_bag:
        raise ConfigError("the run's settings name no expert_bag: there is no correspondence reward to score")
    rows: list[ProbeRow] = []
    for vname, match in variants:
        variant = dataclasses.replace(
            config, reward_mode="correspondence", match_overrides={**config.match_overrides, **match}
        )
        variant.validate()
        first = math.nan
        for pname, path in policies:
            r, v, kernels = episode_rewards(variant, path, steps, seed)
            mean = float(r.mean()) if len(r) else math.nan
            first = mean if math.isnan(first) else first
            rows.append(
                ProbeRow(
                    policy=pname,
                    variant=vname,
                    steps=len(r),
                    mean_reward=mean,
                    mean_forward_velocity=float(np.nanmean(v)) if np.isfinite(v).any() else math.nan,
                    ratio_to_first=mean / first if first > 0 else math.nan,
                    terms={t: float(k) for t, k in zip(MOTION_TERMS, kernels.mean(axis=0), strict=False)}
                    if kernels.size
                    else {},
                )
            )
            if progress:
                print(f"[score-reward] {vname}: {pname} r {mean:.3f} over {len(r)} steps", file=sys.stderr)
    return rows


def markdown(rows: Sequence[ProbeRow]) -> str:
    """The rows as a table; the motion terms' columns when any row has them."""
    first = rows[0].policy if rows else ""
    terms = [t for t in MOTION_TERMS if any(t in r.terms for r in rows)]
    head = ["variant", "policy", "steps", "mean r", f"r / r({first})", "forward velocity (m/s)"]
    head += [f"{t} kernel" for t in terms]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        cells = [r.variant, r.policy, str(r.steps), f"{r.mean_reward:.3f}", f"{r.ratio_to_first:.2f}"]
        cells += [f"{r.mean_forward_velocity:.2f}"] + [
            f"{r.terms[t]:.3f}" if t in r.terms else "" for t in terms
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", type=Path, required=True, help="a run's config.json (or any TrainConfig JSON)"
    )
    parser.add_argument(
        "--policy",
        action="append",
        required=True,
        metavar="NAME=PATH",
        help="a policy to play: policy.zip, a checkpoint's model.zip (statistics beside it are used), "
        "or 'zero'; repeat it. The first is the ratio column's reference",
    )
    parser.add_argument(
        "--variant",
        action="append",
        default=None,
        metavar="NAME=JSON",
        help="matching parameters on top of the run's (repeat it); default: the run's own, as 'run'",
    )
    parser.add_argument("--steps", type=int, default=1000, help="at most this many steps per episode")
    parser.add_argument("--seed", type=int, default=1_000_000, help="the episode's seed")
    parser.add_argument(
        "--out", type=Path, default=None, help="write the table here (and its .json beside it)"
    )


def run(args: argparse.Namespace) -> int:
    try:
        config = TrainConfig.from_dict(read_config_file(args.config))
        policies = [parse_named(p, "policy") for p in args.policy]
        variants = [parse_variant(v) for v in args.variant] if args.variant else [("run", {})]
        if args.steps < 1:
            raise ConfigError(f"--steps must be >= 1; got {args.steps}")
        for name, path in policies:
            if path != ZERO_POLICY and not Path(path).is_file():
                raise ConfigError(
                    f"--policy {name}: no file {path!r} (a policy.zip or a checkpoint's model.zip)"
                )
        rows = probe(config, policies, variants, args.steps, args.seed, progress=True)
    except (LearnerError, MatcherError, SimError) as exc:  # bad settings, bad policy file, bad demonstration
        print(f"c4il score-reward: error: {exc}", file=sys.stderr)
        return 2
    table = markdown(rows)
    print(table, end="")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(table)
        args.out.with_suffix(".json").write_text(
            json.dumps([dataclasses.asdict(r) for r in rows], indent=2, allow_nan=True) + "\n"
        )
    return 0


__all__ = ["ZERO_POLICY", "ProbeRow", "episode_rewards", "markdown", "probe"]
