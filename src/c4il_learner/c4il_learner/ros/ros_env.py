"""The learner's environment is the ROS graph: Gymnasium and SB3 VecEnv adapters over topics.

`RosEnv` (one simulator, a `gymnasium.Env`, passes SB3's ``check_env``) and `RosVecEnv` (several
simulators stepped concurrently: all actions go out before any result is awaited) share the links.
The training reward is made by `c4il_learner.training.rewards.RewardMix`, as in process, and ``info``
carries ``r_env`` and ``r_corr`` apart.

How one step, a reset and an outage travel over the topics is `c4il_learner.ros.sim_link`.
"""

from __future__ import annotations

import time
from array import array
from collections.abc import Sequence
from typing import Any, Final

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from rclpy.executors import Executor
from rclpy.node import Node
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn

from c4il_learner.ros.sim_batch_link import flush_links, make_links
from c4il_learner.ros.sim_link import (
    FloatArray,
    LinkConfig,
    RosGraph,
    SimLink,
    StepData,
    handshake,
    reset_links,
    run_step,
)
from c4il_learner.training.rewards import INFO_GW_STATE, INFO_R_CORR, INFO_R_ENV, RewardMix
from c4il_sim.env.ids import contact_force_kwargs


def _spaces(env_id: str, contact_forces: bool = True) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    env = gym.make(env_id, **contact_force_kwargs(env_id, contact_forces))
    try:
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        env.close()
    assert isinstance(obs_space, gym.spaces.Box) and isinstance(act_space, gym.spaces.Box)
    return obs_space, act_space


#: ``info`` key of a step's (episode_id, step_id, episode_index).
INFO_STEP: Final = "step_ids"


def _info(step: StepData) -> dict[str, Any]:
    info: dict[str, Any] = {INFO_R_ENV: step.r_env, INFO_STEP: step.ids, INFO_GW_STATE: step.observation}
    if step.r_corr is not None:
        info[INFO_R_CORR] = step.r_corr
    return info


class RosEnv(gym.Env[FloatArray, FloatArray]):
    """One lock-step simulator (and its matcher) as a Gymnasium environment.

    :param node: the rclpy node to create publishers and subscriptions on.
    :param env_id: the simulator's environment id (gives the observation and action spaces).
    :param reward: how the training reward is made (`RewardMix`).
    :param link: where the simulator and its matcher are.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
        node: Node,
        env_id: str,
        reward: RewardMix,
        link: LinkConfig | None = None,
        executor: Executor | None = None,
    ) -> None:
        super().__init__()
        self.reward_mix = reward
        self.observation_space, self.action_space = _spaces(env_id)
        self.graph = RosGraph(node, executor)
        self.link = SimLink(node, link or LinkConfig(), needs_reward=reward.needs_correspondence)
        self.graph.wait_for_subscribers([self.link], self.link.config.service_timeout)
        zero = np.zeros(self.action_space.shape, dtype=np.float64)
        handshake(self.graph, [self.link], zero, self.link.config.service_timeout)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        super().reset(seed=seed)
        (first,) = reset_links(self.graph, [self.link], [seed])
        obs = first.astype(self.observation_space.dtype)
        return obs, {}

    def step(self, action: FloatArray) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        self.link.send_action(np.asarray(action))
        (step,) = run_step(self.graph, [self.link])
        reward = self.reward_mix.combine(step.r_env, step.r_corr)
        obs = step.observation.astype(self.observation_space.dtype)
        return obs, reward, step.terminated, step.truncated, _info(step)

    def close(self) -> None:
        self.graph.close()
        super().close()


class RosVecEnv(VecEnv):
    """Several lock-step simulators stepped concurrently, as an SB3 VecEnv (auto-reset on done).

    :param node: the rclpy node to create publishers and subscriptions on.
    :param env_id: the simulators' environment id.
    :param reward: how the training reward is made.
    :param links: one `LinkConfig` per simulator; one with ``num_envs`` n gives n environments.
    :param seed: base seed; simulator i is reset first with ``seed + i``.
    :param executor: the executor to spin while waiting (default: a new one for ``node``).
    :param contact_forces: whether the simulators' observations hold Ant's contact forces (their
        ``contact_forces`` parameter).
    """

    def __init__(
        self,
        node: Node,
        env_id: str,
        reward: RewardMix,
        links: Sequence[LinkConfig],
        seed: int | None = None,
        executor: Executor | None = None,
        contact_forces: bool = True,
    ) -> None:
        if not links:
            raise ValueError("RosVecEnv needs at least one simulator link")
        obs_space, act_space = _spaces(env_id, contact_forces)
        super().__init__(sum(cfg.num_envs if cfg.batched else 1 for cfg in links), obs_space, act_space)
        self.reward_mix = reward
        self.graph = RosGraph(node, executor)
        # One link per environment: a simulator of n environments gives n (`sim_batch_link`).
        self.links = make_links(node, links, needs_reward=reward.needs_correspondence)
        timeout = max(cfg.service_timeout for cfg in links)
        self.graph.wait_for_subscribers(self.links, timeout)
        handshake(self.graph, self.links, np.zeros(act_space.shape, dtype=np.float64), timeout)
        self._seeds: list[int | None] = [None if seed is None else seed + i for i in range(self.num_envs)]
        self._actions: NDArray[Any] | None = None
        self._sent_ns = 0
        #: Seconds from sending a vector step's actions to having every result (and reward).
        self.latencies_s = array("d")

    def _reset_links(self, indices: Sequence[int]) -> dict[int, FloatArray]:
        indices = list(indices)
        links = [self.links[i] for i in indices]
        firsts = reset_links(self.graph, links, [self._seeds[i] for i in indices], patient=True)
        for i in indices:
            self._seeds[i] = None  # seed the first reset only; later episodes continue the stream
        return dict(zip(indices, firsts, strict=True))

    def reset(self) -> VecEnvObs:
        obs = self._reset_links(range(self.num_envs))
        return np.stack([obs[i] for i in range(self.num_envs)]).astype(np.float32)

    def step_async(self, actions: NDArray[Any]) -> None:
        self._actions = np.asarray(actions)
        self._sent_ns = time.perf_counter_ns()
        for link, action in zip(self.links, self._actions, strict=True):
            link.send_action(action)
        flush_links(self.links)  # a simulator of batches gets its environments' actions at once

    def step_wait(self) -> VecEnvStepReturn:
        steps = run_step(self.graph, self.links)
        self.latencies_s.append((time.perf_counter_ns() - self._sent_ns) * 1e-9)
        obs = np.stack([s.observation for s in steps]).astype(np.float32)
        rewards = np.array([self.reward_mix.combine(s.r_env, s.r_corr) for s in steps], dtype=np.float32)
        dones = np.array([s.terminated or s.truncated for s in steps])
        infos = [_info(s) for s in steps]
        finished = [i for i, done in enumerate(dones) if done]
        for i in finished:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = steps[i].truncated and not steps[i].terminated
        # Simulators that started their next episode themselves (auto reset) only need its step 0;
        # the others, and a first reset still to be seeded, are reset through the service.
        automatic = [i for i in finished if self.links[i].config.auto_reset and self._seeds[i] is None]
        if automatic:
            late = self._await_next_episodes([self.links[i] for i in automatic])
            automatic = [i for i in automatic if self.links[i] not in late]
            for i in automatic:
                obs[i] = self.links[i].take_next_episode()
        called = [i for i in finished if i not in automatic]
        if called:
            for i, first in self._reset_links(called).items():
                obs[i] = first
        return obs, rewards, dones, infos

    def _await_next_episodes(self, links: Sequence[SimLink]) -> list[SimLink]:
        """Wait for the episodes the simulators start by themselves; those still missing after a
        re-sent final action (lost, or the simulator restarted) are returned, to be reset."""
        timeout = max(link.config.step_timeout for link in links)

        def ready() -> bool:
            return all(link.next_episode_ready() for link in links)

        if not self.graph.spin_until(ready, timeout):
            for link in links:
                if not link.next_episode_ready():
                    link.resend()  # a simulator that has the new episode publishes it again
            self.graph.spin_until(ready, timeout)
        late = [link for link in links if not link.next_episode_ready()]
        if late:
            self.graph.node.get_logger().warning(
                "no first step of a new episode on "
                + ", ".join(link.step_topic for link in late)
                + f" within 2 x {timeout:.1f} s after an episode ended (a simulator restarted, or runs "
                "without auto_reset:=true): resetting it through its service"
            )
        return late

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return list(self._seeds)

    def latency_summary(self) -> dict[str, float | int]:
        """Step latency over the run: count, median and 99th percentile in milliseconds."""
        lat = np.frombuffer(self.latencies_s, dtype=np.float64) if self.latencies_s else np.zeros(1)
        return {
            "steps": len(self.latencies_s),
            "median_ms": float(np.median(lat) * 1e3),
            "p99_ms": float(np.percentile(lat, 99) * 1e3),
        }

    def close(self) -> None:
        self.graph.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"RosVecEnv has no per-simulator attribute {attr_name!r} to set")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        raise AttributeError(f"RosVecEnv's simulators run in other processes; no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
