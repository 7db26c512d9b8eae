"""GWIL's reward inside PPO: each rollout's rewards rewritten from Gromov-Wasserstein couplings.

GWIL's reward of a learner state depends on the whole learner trajectory (`c4il_learner.training.gw_reward`),
so no step can be scored when it is taken. GWIL trains SAC and relabels its replay buffer when an
episode ends; PPO trains on each rollout once, right after collecting it. So `GWRelabel`, an SB3
callback, rewrites the rollout buffer at the end of every rollout, before PPO's update:

- every learner episode with steps in the rollout is coupled with its expert trajectory (learner
  episode k with expert episode k mod E, as the ``time`` alignment pairs them), over the episode's
  states from its first step: the whole episode if it ended in this rollout, the part so far if it
  runs on (its later steps are scored again, with the longer trajectory, in the next rollout);
- a step's training reward becomes its step-time part (``w_env * r_env`` in ``gw_combined``, 0 in
  ``gw``) plus ``w * (r_GW + offset)`` of the state it reached (``w`` = ``w_corr`` in
  ``gw_combined``, 1 in ``gw``; ``offset`` is ``gw_offset``, 0 as GWIL defines the reward);
- the rewards are then scaled as VecNormalize scales rewards (running variance of the discounted
  return, clipped at 10), which the training env leaves to this callback in these modes;
  SB3's bootstrap of time-limit truncations, already in the buffer, is kept;
- returns and advantages are computed again (``compute_returns_and_advantage``).

The learner's state is the environment's observation after each step, which both training paths
put in ``info`` (`c4il_learner.training.rewards.INFO_GW_STATE`): the learner's own state space, as in GWIL.
The expert's states are the demonstration's joint positions and velocities (`expert_states`).
Each coupling is logged to ``gw_episodes.csv`` (with its wall time: the cost of this reward).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.running_mean_std import RunningMeanStd

from c4il_learner.errors import ExpertDataError
from c4il_learner.training.gw_reward import GWResult, gw_rewards
from c4il_learner.training.rewards import INFO_GW_STATE

FloatArray = NDArray[np.float64]

GW_EPISODES_HEADER = (
    "step",
    "expert_episode",
    "length",
    "gw_distance",
    "gw_return",
    "solve_ms",
)

# VecNormalize's reward scaling constants (SB3's defaults).
_CLIP_REWARD = 10.0
_EPSILON = 1e-8


def expert_states(
    bag: str,
    *,
    topic: str | None = None,
    bag_joint_names: Sequence[str] | None = None,
    drop_positions: Sequence[str] = (),
) -> list[FloatArray]:
    """The expert's state in every sample of each demonstration episode: every joint's position
    (but ``drop_positions``) and, when the bag has them, every joint's velocity.

    :param drop_positions: joints whose position is left out: unbounded root translations, which
        Gymnasium's observations leave out too (HalfCheetah's ``rootx``); names not in the bag are
        ignored.
    :raises ExpertDataError: the bag cannot be read, or holds non-finite states.
    """
    from c4il_sim.demonstrations.bags import read_demonstration
    from c4il_sim.errors import SimError

    try:
        demo = read_demonstration(bag, topic=topic, joint_names=bag_joint_names)
    except SimError as exc:
        raise ExpertDataError(f"cannot read the expert demonstration {bag}: {exc}") from exc
    keep = [k for k, name in enumerate(demo.joint_names) if name not in set(drop_positions)]
    out = []
    for episode in demo.episodes:
        parts = [np.asarray(episode.positions, dtype=np.float64)[:, keep]]
        if episode.velocities is not None:
            parts.append(np.asarray(episode.velocities, dtype=np.float64))
        states = np.concatenate(parts, axis=1)
        if not np.isfinite(states).all():
            raise ExpertDataError(f"expert episode {episode.index} of {bag} holds non-finite states")
        out.append(states)
    return out


class GWRelabel(BaseCallback):
    """Rewrites each rollout's rewards with GWIL's reward (module docstring).

    :param expert: the expert's states, one (T_e, d_X) array per episode (`expert_states`).
    :param weight: weight of r_GW in the training reward.
    :param offset: added to every r_GW before weighting (GWIL: 0).
    :param gamma: the discount of the reward scaling (PPO's gamma).
    :param normalise: scale rewards as VecNormalize does (the run's ``normalize`` setting).
    :param solver: GW solver (`c4il_learner.training.gw_reward.GW_SOLVERS`).
    :param max_states: most states per trajectory in a coupling (0: all).
    :param log_path: ``gw_episodes.csv``; rows past ``keep_rows`` are cut (a resumed run).
    :param state: what `state` returned at the checkpoint being resumed (None: a new run).
    """

    def __init__(
        self,
        expert: Sequence[FloatArray],
        *,
        weight: float,
        offset: float = 0.0,
        gamma: float,
        normalise: bool,
        solver: str,
        max_states: int,
        log_path: Path,
        state: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(verbose=0)
        if not expert:
            raise ExpertDataError("GWIL's reward needs at least one expert episode; got none")
        self.expert = list(expert)
        self.weight = float(weight)
        self.offset = float(offset)
        self.gamma = float(gamma)
        self.normalise = normalise
        self.solver = solver
        self.max_states = int(max_states)
        self.ret_rms = RunningMeanStd(shape=())
        self.returns: FloatArray | None = None
        self.episode_count: NDArray[np.int64] | None = None  # per env, episodes begun
        self.rows = 0
        self.solve_s = 0.0
        self.couplings = 0
        if state:
            self.ret_rms.mean = float(state["ret_mean"])
            self.ret_rms.var = float(state["ret_var"])
            self.ret_rms.count = float(state["ret_count"])
            self.rows = int(state["rows"])
            self.solve_s = float(state.get("solve_s", 0.0))
            self.couplings = int(state.get("couplings", 0))
        self._log_path = log_path
        self._trim_log(log_path, self.rows if state else 0)
        self._log = log_path.open("a", encoding="utf-8")
        # Per env: the current episode's states, its expert episode, the rollout positions of its
        # steps in this rollout (position, index in the episode).
        self._states: list[list[FloatArray]] = []
        self._expert_of: list[int] = []
        self._positions: list[list[tuple[int, int]]] = []
        self._finished: list[tuple[int, int, list[FloatArray], list[tuple[int, int]]]] = []
        self._seen: list[FloatArray] = []
        self._dones: list[NDArray[np.bool_]] = []

    @staticmethod
    def _trim_log(path: Path, keep: int) -> None:
        lines = path.read_text(encoding="utf-8").splitlines()[1 : keep + 1] if path.exists() else []
        path.write_text("\n".join([",".join(GW_EPISODES_HEADER), *lines]) + "\n", encoding="utf-8")

    def state(self) -> dict[str, Any]:
        """What a checkpoint keeps of this callback (the reward scaling and the log's length)."""
        return {
            "ret_mean": float(self.ret_rms.mean),
            "ret_var": float(self.ret_rms.var),
            "ret_count": float(self.ret_rms.count),
            "rows": self.rows,
            "solve_s": self.solve_s,
            "couplings": self.couplings,
        }

    def close(self) -> None:
        self._log.close()

    # -- SB3 hooks ---------------------------------------------------------------------------
    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self.returns = np.zeros(n)
        self.episode_count = np.zeros(n, dtype=np.int64)
        self._states = [[] for _ in range(n)]
        self._expert_of = [-1] * n
        self._positions = [[] for _ in range(n)]

    def _on_rollout_start(self) -> None:
        self._seen, self._dones = [], []
        self._finished = []
        self._positions = [[] for _ in self._states]

    def _on_step(self) -> bool:
        assert self.episode_count is not None
        infos: list[dict[str, Any]] = self.locals["infos"]
        dones = np.asarray(self.locals["dones"], dtype=bool)
        position = len(self._seen)
        # A copy: SB3 adds the bootstrap of truncated episodes to this array after this call.
        self._seen.append(np.array(self.locals["rewards"], dtype=np.float64))
        self._dones.append(dones.copy())
        for i, info in enumerate(infos):
            if not self._states[i]:
                self._expert_of[i] = int(self.episode_count[i]) % len(self.expert)
                self.episode_count[i] += 1
            state = info.get(INFO_GW_STATE)
            if state is None:
                raise ExpertDataError(
                    f"GWIL's reward needs the learner's state in info[{INFO_GW_STATE!r}]; the training "
                    "environment gives none"
                )
            self._positions[i].append((position, len(self._states[i])))
            self._states[i].append(np.asarray(state, dtype=np.float64).ravel())
            if dones[i]:
                self._finished.append((i, self._expert_of[i], self._states[i], self._positions[i]))
                self._states[i], self._positions[i] = [], []
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.locals["rollout_buffer"]
        n = len(self._seen)
        if n == 0:
            return
        seen = np.stack(self._seen)
        bootstrap = np.asarray(buffer.rewards[:n], dtype=np.float64) - seen
        raw = seen.copy()
        episodes = [(*f, True) for f in self._finished] + [
            (i, self._expert_of[i], self._states[i], self._positions[i], False)
            for i in range(len(self._states))
            if self._positions[i]
        ]
        for env, expert_episode, states, positions, complete in episodes:
            result = gw_rewards(
                self.expert[expert_episode], np.stack(states), solver=self.solver, max_states=self.max_states
            )
            self.solve_s += result.seconds
            self.couplings += 1
            for pos, index in positions:
                raw[pos, env] += self.weight * (float(result.rewards[index]) + self.offset)
            if complete:
                self._write_row(expert_episode, len(states), result)
        buffer.rewards[:n] = self._scale(raw, np.stack(self._dones)) + bootstrap
        buffer.compute_returns_and_advantage(last_values=self.locals["values"], dones=self.locals["dones"])
        self.logger.record("c4il/gw_solve_ms_per_step", 1000.0 * self.solve_s / max(self.num_timesteps, 1))

    # -- pieces ------------------------------------------------------------------------------
    def _scale(self, raw: FloatArray, dones: NDArray[np.bool_]) -> FloatArray:
        """VecNormalize's reward scaling, step by step in the order the steps were taken."""
        if not self.normalise:
            return raw
        assert self.returns is not None
        out = np.empty_like(raw)
        for t in range(len(raw)):
            self.returns = self.returns * self.gamma + raw[t]
            self.ret_rms.update(self.returns)
            scale = math.sqrt(float(self.ret_rms.var) + _EPSILON)
            out[t] = np.clip(raw[t] / scale, -_CLIP_REWARD, _CLIP_REWARD)
            self.returns[dones[t]] = 0.0
        return out

    def _write_row(self, expert_episode: int, length: int, result: GWResult) -> None:
        row = [
            self.num_timesteps,
            expert_episode,
            length,
            f"{result.distance:.6g}",
            f"{float(np.sum(result.rewards)):.6g}",
            f"{1000.0 * result.seconds:.2f}",
        ]
        self._log.write(",".join(str(v) for v in row) + "\n")
        self._log.flush()
        self.rows += 1
        self.logger.record_mean("c4il/ep_gw_distance", result.distance)

    @property
    def solve_ms_per_coupling(self) -> float:
        """Mean wall time of one coupling so far (ms)."""
        return 1000.0 * self.solve_s / self.couplings if self.couplings else float("nan")
