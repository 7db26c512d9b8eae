"""SB3 callbacks of a training run, one job each, combined in `train` with SB3's ``CallbackList``.

- `EpisodeLogCallback`: one ``episodes.csv`` row (and TensorBoard means) per finished episode;
- `EvaluationCallback`: an evaluation every ``eval_every`` steps (``evaluations.csv``, a line);
- `ProgressCallback`: a progress line every ``progress_every`` steps;
- `CheckpointCallback`: a checkpoint every ``checkpoint_every`` steps (not SB3's: this one can be
  resumed from, see below).

``CallbackList`` calls them in list order at each step and rollout start; `train` lists them in the
order above, which is the order in which the single callback they came from did these things. They
share a `Run` (the settings, the logs, the evaluations so far and a `RunClock` of wall and training
time over all sessions); the progress line reads the episode logger's `RecentEpisodes`.

Checkpoints are taken at the start of a rollout, right after a PPO update: the saved policy then
holds every step counted in ``num_timesteps``, so a resumed run neither skips nor repeats an update.
The rows of the CSV logs at that moment are recorded with it; a resumed run cuts the logs back to
them (`c4il_learner.training.run_folder`).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from c4il_learner.cli import interrupted
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.evaluation import EvalRecord, evaluate, fmt
from c4il_learner.training.rewards import INFO_R_CORR, INFO_R_ENV
from c4il_learner.training.run_folder import CsvLog, save_checkpoint


class RunClock:
    """Wall time and training time (wall time less evaluations) of a run, over all its sessions.

    :param state: the checkpoint state this session resumes from (``wall_s``, ``train_s`` and
        ``num_timesteps`` of the sessions before; zeros for a fresh run).
    """

    def __init__(self, state: dict[str, Any]) -> None:
        self.wall_before = float(state.get("wall_s", 0.0))
        self.train_before = float(state.get("train_s", 0.0))
        self.steps_before = int(state["num_timesteps"])
        self.session_start = time.perf_counter()
        self.eval_time = 0.0
        """Seconds this session spent evaluating (added by `EvaluationCallback`)."""

    def wall_total(self) -> float:
        return self.wall_before + time.perf_counter() - self.session_start

    def train_total(self) -> float:
        return self.train_before + time.perf_counter() - self.session_start - self.eval_time

    def session_rate(self, num_timesteps: int) -> float:
        elapsed = time.perf_counter() - self.session_start - self.eval_time
        return (num_timesteps - self.steps_before) / max(elapsed, 1e-9)

    def train_rate(self, num_timesteps: int) -> float:
        return num_timesteps / max(self.train_total(), 1e-9)


@dataclass
class RecentEpisodes:
    """The returns and lengths of the last 20 finished episodes (for the progress line)."""

    env: deque[float] = field(default_factory=lambda: deque(maxlen=20))
    train: deque[float] = field(default_factory=lambda: deque(maxlen=20))
    corr: deque[float] = field(default_factory=lambda: deque(maxlen=20))
    length: deque[int] = field(default_factory=lambda: deque(maxlen=20))


@dataclass
class Run:
    """What the callbacks of one session share: settings, run folder, logs, clock, where lines go."""

    config: TrainConfig
    out: Path
    episodes_log: CsvLog
    evals_log: CsvLog
    evaluations: list[EvalRecord]
    """The run's evaluations so far (those of earlier sessions too); `EvaluationCallback` appends."""
    clock: RunClock
    say: Callable[[str], None]


class EpisodeLogCallback(BaseCallback):
    """Adds up each environment's returns (env, corr, train) and writes a row when its episode ends."""

    def __init__(self, run: Run, recent: RecentEpisodes) -> None:
        super().__init__(verbose=0)
        self.run = run
        self.recent = recent
        self.acc: np.ndarray | None = None  # (n_envs, 4): env, corr, train return, length
        self.has_corr: np.ndarray | None = None

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self.acc = np.zeros((n, 4))
        self.has_corr = np.zeros(n, dtype=bool)

    def _on_step(self) -> bool:
        assert self.acc is not None and self.has_corr is not None
        infos: list[dict[str, Any]] = self.locals["infos"]
        dones: np.ndarray = self.locals["dones"]
        vecnorm = self.model.get_vec_normalize_env()
        train_r = vecnorm.get_original_reward() if vecnorm is not None else self.locals["rewards"]
        for i, info in enumerate(infos):
            r_train = float(train_r[i])
            self.acc[i, 0] += float(info.get(INFO_R_ENV, r_train))
            if INFO_R_CORR in info:
                self.acc[i, 1] += float(info[INFO_R_CORR])
                self.has_corr[i] = True
            self.acc[i, 2] += r_train
            self.acc[i, 3] += 1
            if dones[i]:
                self._episode_done(i, bool(info.get("TimeLimit.truncated", False)))
        return True

    def _episode_done(self, i: int, truncated: bool) -> None:
        assert self.acc is not None and self.has_corr is not None
        env_ret, corr_ret, train_ret, length = self.acc[i]
        corr = corr_ret if self.has_corr[i] else float("nan")
        episodes_log = self.run.episodes_log
        episodes_log.append(
            [
                episodes_log.rows,
                self.num_timesteps,
                f"{env_ret:.6g}",
                "" if math.isnan(corr) else f"{corr:.6g}",
                f"{train_ret:.6g}",
                int(length),
                int(truncated),
                f"{self.run.clock.wall_total():.2f}",
            ]
        )
        self.recent.env.append(env_ret)
        self.recent.train.append(train_ret)
        self.recent.length.append(int(length))
        # Means over the episodes that ended since SB3's last dump (once per rollout).
        if not math.isnan(corr):
            self.recent.corr.append(corr)
            self.logger.record_mean("c4il/ep_corr_return", corr)
        self.logger.record_mean("c4il/ep_env_return", env_ret)
        self.logger.record_mean("c4il/ep_train_return", train_ret)
        self.logger.record_mean("c4il/ep_length", length)
        self.acc[i] = 0.0
        self.has_corr[i] = False


class EvaluationCallback(BaseCallback):
    """Evaluates the policy every ``config.eval_every`` steps into ``run.evaluations`` and its log.

    :param predict: one raw observation to one deterministic action (see `evaluate`).
    """

    def __init__(self, run: Run, eval_env: gym.Env, predict: Callable[[np.ndarray], np.ndarray]) -> None:
        super().__init__(verbose=0)
        self.run = run
        self.eval_env = eval_env
        self.predict = predict
        self.last_eval = run.evaluations[-1].step if run.evaluations else 0

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last_eval >= self.run.config.eval_every:
            self.evaluate_now()
        return True

    def evaluate_now(self) -> None:
        run, step = self.run, int(self.model.num_timesteps)
        self.last_eval = step
        if run.config.eval_episodes == 0:
            return
        record = evaluate(self.predict, self.eval_env, run.config.eval_episodes, run.config.eval_seed, step)
        run.clock.eval_time += record.wall_s
        run.evaluations.append(record)
        run.evals_log.append(record.row())
        self.logger.record("eval/mean_return", record.mean_return)
        self.logger.record("eval/mean_time_balanced_s", record.mean_time_balanced_s)
        self.logger.record("eval/full_episodes", record.full_episodes)
        run.say(
            f"[eval]  step {step:>8d}  env return {fmt(record.mean_return)} "
            f"± {fmt(record.std_return)}  balanced {record.mean_time_balanced_s:.1f} s  "
            f"full episodes {record.full_episodes}/{record.episodes}"
        )


class StopWhenInterrupted(BaseCallback):
    """Raise KeyboardInterrupt at the next step once the process has been sent SIGINT, in case the
    one the signal raised was swallowed before it reached the training loop (see c4il_learner.cli)."""

    def _on_step(self) -> bool:
        if interrupted():
            raise KeyboardInterrupt
        return True


class ProgressCallback(BaseCallback):
    """Says every ``config.progress_every`` steps (0: never) how fast and how well training goes."""

    def __init__(self, run: Run, recent: RecentEpisodes) -> None:
        super().__init__(verbose=0)
        self.run = run
        self.recent = recent
        self.last_progress = run.clock.steps_before

    def _on_step(self) -> bool:
        every = self.run.config.progress_every
        if every and self.num_timesteps - self.last_progress >= every:
            self._progress()
        return True

    def _progress(self) -> None:
        self.last_progress = self.num_timesteps

        def mean(values: deque[float] | deque[int]) -> float:
            return float(np.mean(values)) if values else float("nan")

        run, recent = self.run, self.recent
        corr = f"  corr {fmt(mean(recent.corr))}" if recent.corr else ""
        run.say(
            f"[train] step {self.num_timesteps:>8d}/{run.config.total_timesteps}  "
            f"{run.clock.session_rate(self.model.num_timesteps):.0f} steps/s  "
            f"last {len(recent.env)} episodes: "
            f"env return {fmt(mean(recent.env))}{corr}  train {fmt(mean(recent.train))}  "
            f"length {fmt(mean(recent.length))}"
        )


class CheckpointCallback(BaseCallback):
    """Takes a checkpoint at the first rollout start ``config.checkpoint_every`` steps after the last.

    Its state records the logs' row counts and the clocks, and what ``extra_state()`` adds (the
    GWIL relabelling's, when there is one).
    """

    def __init__(self, run: Run, extra_state: Callable[[], dict[str, Any]] | None = None) -> None:
        super().__init__(verbose=0)
        self.run = run
        self.extra_state = extra_state
        self.last_checkpoint = run.clock.steps_before

    def _on_rollout_start(self) -> None:
        # BaseCallback refreshes num_timesteps only in on_step: read the model's counter here.
        if self.model.num_timesteps - self.last_checkpoint >= self.run.config.checkpoint_every:
            self.save()

    def _on_step(self) -> bool:
        return True

    def save(self) -> None:
        self.last_checkpoint = save_checkpoint(self.run.out, self.model, self._state)

    def _state(self) -> dict[str, Any]:
        run = self.run
        return {
            "episodes_rows": run.episodes_log.rows,
            "evaluations_rows": run.evals_log.rows,
            "wall_s": run.clock.wall_total(),
            "train_s": run.clock.train_total(),
            **(self.extra_state() if self.extra_state is not None else {}),
        }
