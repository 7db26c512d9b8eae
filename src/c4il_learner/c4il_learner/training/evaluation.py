"""Evaluation: deterministic episodes scored on the environment's own return, and their records.

`evaluate` runs the episodes; `EvalRecord` is one evaluation (one row of ``evaluations.csv``,
`EVALUATIONS_HEADER`); `read_evaluations` reads that file back; `steps_to_solved` is the first
evaluation step that reached `SOLVED_RETURN`.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from c4il_learner.training.config import SOLVED_RETURN
from c4il_learner.training.rewards import INFO_R_ENV

EVALUATIONS_HEADER = (
    "step",
    "mean_return",
    "std_return",
    "min_return",
    "max_return",
    "mean_length",
    "mean_time_balanced_s",
    "std_time_balanced_s",
    "full_episodes",
    "episodes",
    "wall_s",
    "mean_forward_velocity",
)


@dataclass(frozen=True)
class EvalRecord:
    """One evaluation: ``episodes`` deterministic episodes on the environment's own return."""

    step: int
    mean_return: float
    std_return: float
    min_return: float
    max_return: float
    mean_length: float
    mean_time_balanced_s: float
    std_time_balanced_s: float
    full_episodes: int
    episodes: int
    wall_s: float
    mean_forward_velocity: float = float("nan")
    """Mean of the environment's ``x_velocity`` over each episode's steps, averaged over the
    episodes (m/s; NaN for environments that do not report it, such as the pendulums)."""

    def row(self) -> list[Any]:
        return [getattr(self, name) for name in EVALUATIONS_HEADER]

    @classmethod
    def from_row(cls, row: dict[str, str]) -> EvalRecord:
        ints = {"step", "full_episodes", "episodes"}
        values: dict[str, Any] = {
            k: int(float(row[k])) if k in ints else float(row[k])
            for k in EVALUATIONS_HEADER
            if row.get(k) not in (None, "")  # files written before a column was added
        }
        return cls(**values)


def fmt(x: float) -> str:
    """A return in a printed line: one decimal, ``nan`` when not finite."""
    return "nan" if not math.isfinite(x) else f"{x:.1f}"


def evaluate(
    policy_predict: Callable[[np.ndarray], np.ndarray],
    env: gym.Env,
    n_episodes: int,
    seed: int,
    step: int,
) -> EvalRecord:
    """Run ``n_episodes`` deterministic episodes; score them on the environment's own return.

    :param policy_predict: maps one raw observation (obs_dim,) to one action (act_dim,);
        observation normalisation, if any, is the caller's business.
    :param env: one Gymnasium env; its reward is used unless ``info["r_env"]`` is present.
    :param seed: episode i is reset with ``seed + i`` (the same episodes at every evaluation).
    :param step: the training step this evaluation belongs to (stored in the record).
    """
    started = time.perf_counter()
    dt = float(getattr(env.unwrapped, "dt", float("nan")))
    limit = env.spec.max_episode_steps if env.spec is not None else None
    limit = limit or getattr(env.unwrapped, "max_episode_steps", None)
    returns: list[float] = []
    lengths: list[int] = []
    velocities: list[float] = []
    full = 0
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        total, length, done, truncated, speed = 0.0, 0, False, False, 0.0
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy_predict(np.asarray(obs)))
            total += float(info.get(INFO_R_ENV, reward))
            speed += float(info.get("x_velocity", float("nan")))
            length += 1
            done = bool(terminated or truncated)
        returns.append(total)
        lengths.append(length)
        velocities.append(speed / max(length, 1))
        # A full episode: it ran into the time limit without falling.
        if truncated and not terminated and (limit is None or length >= limit):
            full += 1
    r = np.asarray(returns, dtype=float)
    t = np.asarray(lengths, dtype=float) * dt
    return EvalRecord(
        step=step,
        mean_return=float(r.mean()) if n_episodes else float("nan"),
        std_return=float(r.std()) if n_episodes else float("nan"),
        min_return=float(r.min()) if n_episodes else float("nan"),
        max_return=float(r.max()) if n_episodes else float("nan"),
        mean_length=float(np.mean(lengths)) if n_episodes else float("nan"),
        mean_time_balanced_s=float(t.mean()) if n_episodes else float("nan"),
        std_time_balanced_s=float(t.std()) if n_episodes else float("nan"),
        full_episodes=full,
        episodes=n_episodes,
        wall_s=time.perf_counter() - started,
        mean_forward_velocity=float(np.mean(velocities)) if n_episodes else float("nan"),
    )


def read_evaluations(path: Path) -> list[EvalRecord]:
    """All rows of an ``evaluations.csv`` (an absent file reads as no evaluations)."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [EvalRecord.from_row(r) for r in csv.DictReader(f) if None not in r.values()]


def steps_to_solved(evals: Sequence[EvalRecord]) -> int | None:
    """The first evaluation step whose mean return reached `SOLVED_RETURN` (None: never)."""
    return next((e.step for e in evals if e.mean_return >= SOLVED_RETURN), None)
