"""The ROS-free core of a simulator that steps n environments in lock-step: `SimBatch`.

``sim_node -p num_envs:=n`` is a thin adapter over it. Each environment is a `SimCore` with its
own episode, ids, random stream, reset and restore, exactly as a simulator of one: environment i
is seeded with ``seed + i``, as a stable-baselines3 VecEnv seeds its environments. A vector step
takes one row per environment (its ids and its action) and gives one `StepRow` per result.

Why n Gymnasium environments and not one MuJoCo model with n datas: the observation, reward,
termination and reset noise are Gymnasium's code, which owns its model and data; sharing one
model would mean rewriting each environment's task. A model of these bodies is tens of kB, and
the time goes into stepping, which the n datas would take alike.

``threads`` > 1 steps the environments of a vector step on that many threads, each a contiguous
share of them: MuJoCo lets go of the GIL while it integrates, which is most of a step of these
bodies, so the physics of the shares runs on separate cores. Each environment is still stepped by
one thread at a time with its own model, data and random stream, so the results are the same
floats as on one thread.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from c4il_sim.env.core import SimCore, StepOutcome
from c4il_sim.errors import SimError

__all__ = ["ActionRow", "SimBatch", "StepRow"]

MAX_ENVS = 1024  # a sanity bound on num_envs: beyond it one node per machine core does better
MAX_THREADS = 64


@dataclass(frozen=True, slots=True)
class StepRow:
    """One environment's result: the fields of a StepResult, its index and its joint state."""

    env_index: int
    episode_id: int
    step_id: int
    episode_index: int
    observation: NDArray[np.float64]
    reward: float
    terminated: bool
    truncated: bool
    state: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ActionRow:
    """One environment's action, with the episode and step of the row the policy saw."""

    env_index: int
    episode_id: int
    step_id: int
    action: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why an action row was not applied: ``reason`` is a counter name (as sim_node's)."""

    env_index: int
    reason: str
    detail: str


class SimBatch:
    """n `SimCore` environments of one kind, stepped in lock-step, one row each.

    :param num_envs: how many (1 .. MAX_ENVS).
    :param seed: environment i's first seed is ``seed + i`` (None: random).
    :param auto_reset: an environment whose episode ends starts the next at once (unseeded), and
        its step 0 follows its last step in the same result.
    :param threads: step a vector step's environments on this many threads (1 .. MAX_THREADS).
    :param core_kwargs: `SimCore`'s other parameters, the same for all.
    :raises SimError: for a bad ``num_envs`` or ``threads``, or a bad `SimCore` parameter.
    """

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        seed: int | None = None,
        *,
        auto_reset: bool = False,
        max_episode_steps: int | None = None,
        early_termination: bool = True,
        start_speed: float = 0.0,
        contact_forces: bool = True,
        threads: int = 1,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or not 1 <= num_envs <= MAX_ENVS:
            raise SimError(f"num_envs must be an integer in [1, {MAX_ENVS}]; got {num_envs!r}")
        if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= MAX_THREADS:
            raise SimError(f"threads must be an integer in [1, {MAX_THREADS}]; got {threads!r}")
        self.threads = min(threads, num_envs)
        self._pool = ThreadPoolExecutor(self.threads, "sim_batch") if self.threads > 1 else None
        self.cores: list[SimCore] = []
        try:
            for i in range(num_envs):
                self.cores.append(
                    SimCore(
                        env_id,
                        None if seed is None else seed + i,
                        max_episode_steps,
                        early_termination=early_termination,
                        start_speed=start_speed,
                        contact_forces=contact_forces,
                    )
                )
        except BaseException:
            self.close()
            raise
        first = self.cores[0]
        self.env_id = env_id
        self.seed = seed
        self.auto_reset = auto_reset
        self.joint_names = first.joint_names
        self.action_dim = first.action_dim
        self.observation_dim = first.observation_dim
        self.state_dim = int(first.state().size)
        self.dt = first.dt
        self.counts: Counter[str] = Counter()
        # Each environment's last rows (its last step, and after an auto reset the step 0 that
        # followed), to give them again when their action is sent again (a learner that lost them).
        self._recent: list[deque[StepRow]] = [deque(maxlen=2) for _ in self.cores]

    @property
    def num_envs(self) -> int:
        return len(self.cores)

    def _row(
        self, i: int, observation: NDArray[np.float64], reward: float, term: bool, trunc: bool
    ) -> StepRow:
        core = self.cores[i]
        row = StepRow(
            i, core.episode_id, core.step_id, core.episode_index, observation, float(reward),
            bool(term), bool(trunc), core.state(), core.joint_positions(), core.joint_velocities(),
        )  # fmt: skip
        self._recent[i].append(row)
        return row

    def _check_index(self, env_index: int) -> SimCore:
        if not 0 <= env_index < self.num_envs:
            raise SimError(
                f"env_index {env_index} is out of range: this simulator has {self.num_envs} environment(s)"
            )
        return self.cores[env_index]

    def reset(self, env_index: int, seed: int | None = None) -> StepRow:
        """Start a new episode of one environment (seed None: continue its random stream)."""
        core = self._check_index(env_index)
        obs = core.reset(seed)
        self.counts["episodes"] += 1
        return self._row(env_index, obs, 0.0, False, False)

    def reset_all(self) -> list[StepRow]:
        """Start every environment's first episode, environment i with ``seed + i``."""
        return [self.reset(i, None if self.seed is None else self.seed + i) for i in range(self.num_envs)]

    def restore(
        self, env_index: int, state: Sequence[float], episode_id: int, step_id: int, episode_index: int
    ) -> StepRow:
        """Put one environment at a learner's step (see `SimCore.restore`)."""
        core = self._check_index(env_index)
        obs = core.restore(state, episode_id, step_id, episode_index)
        self.counts["restored"] += 1
        self._recent[env_index].clear()
        return self._row(env_index, obs, 0.0, False, False)

    def step(self, rows: Sequence[ActionRow]) -> tuple[list[StepRow], list[Refusal]]:
        """Apply each row that answers its environment's current step; give every result.

        A row that answers a step already taken gets that step's rows again (republished); any
        other row is refused, with the reason, and its environment does not move. Rows are taken
        in order; an environment named twice takes its first row only.
        """
        # What each row leads to, in row order: rows given again, or an environment to step.
        plan: list[list[StepRow] | tuple[int, NDArray[np.float64]]] = []
        refused: list[Refusal] = []
        seen: set[int] = set()
        for row in rows:
            i = row.env_index
            if not 0 <= i < self.num_envs:
                refused.append(
                    Refusal(i, "bad_env_index", f"env_index {i}; this simulator has {self.num_envs}")
                )
                continue
            if i in seen:
                refused.append(Refusal(i, "duplicate_env", f"environment {i} named twice in one batch"))
                continue
            seen.add(i)
            core = self.cores[i]
            action = row.action
            if action.shape != (self.action_dim,):
                refused.append(
                    Refusal(i, "wrong_length", f"expected {self.action_dim} component(s), got {action.size}")
                )
                continue
            if not np.isfinite(action).all():
                refused.append(Refusal(i, "non_finite", f"components must be finite, got {action.tolist()}"))
                continue
            ids = (row.episode_id, row.step_id)
            if ids != (core.episode_id, core.step_id):
                again = self._again(i, ids)
                if again:
                    plan.append(again)
                    self.counts["republished"] += 1
                else:
                    where = f"environment {i} is at episode {core.episode_id} step {core.step_id}"
                    refused.append(
                        Refusal(i, "stale_ids", f"answers episode {ids[0]} step {ids[1]}, {where}")
                    )
                continue
            if core.done:
                over = f"episode {core.episode_id} of environment {i} ended at step {core.step_id}"
                refused.append(Refusal(i, "episode_over", f"{over}; call reset"))
                continue
            plan.append((i, action))
        steps = [item for item in plan if isinstance(item, tuple)]
        results = dict(zip((i for i, _ in steps), self._step_cores(steps), strict=True))
        out: list[StepRow] = []
        for item in plan:
            if isinstance(item, list):
                out.extend(item)
                continue
            i = item[0]
            core, result = self.cores[i], results[i]
            self.counts["steps"] += 1
            if result.diverged:
                self.counts["diverged"] += 1
            out.append(self._row(i, result.observation, result.reward, result.terminated, result.truncated))
            if core.done and self.auto_reset:
                try:
                    out.append(self.reset(i, None))
                except SimError as exc:  # it waits for a reset call, as a simulator of one does
                    refused.append(Refusal(i, "auto_reset_failed", str(exc)))
        return out, refused

    def _step_cores(self, steps: Sequence[tuple[int, NDArray[np.float64]]]) -> list[StepOutcome]:
        """`SimCore.step` of each (environment, action), in order; on the pool's threads, a
        contiguous share each, when there is a pool and more than one step."""
        if self._pool is None or len(steps) < 2:
            return [self.cores[i].step(action) for i, action in steps]
        share = -(-len(steps) // self.threads)
        chunks = [steps[k : k + share] for k in range(0, len(steps), share)]

        def run(chunk: Sequence[tuple[int, NDArray[np.float64]]]) -> list[StepOutcome]:
            return [self.cores[i].step(action) for i, action in chunk]

        return [result for part in self._pool.map(run, chunks) for result in part]

    def _again(self, i: int, ids: tuple[int, int]) -> list[StepRow]:
        """The rows the action answering ``ids`` of environment i caused, if they are the last."""
        recent = list(self._recent[i])
        for k, row in enumerate(recent):
            if (row.episode_id, row.step_id) == (ids[0], ids[1] + 1):
                return recent[k:]
        return []

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        for core in self.cores:
            core.close()
