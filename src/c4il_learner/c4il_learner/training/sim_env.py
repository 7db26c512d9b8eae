"""The in-process learner environment: c4il_sim's `SimCore` as a Gymnasium env, plus the factories
that `c4il train` hands to `c4il_learner.training.core.train`.

ROS-free. `SimCoreEnv` is what ``sim_node`` is to the ROS graph: the same core, the same episode
and step ids, the same divergence handling (a diverged step ends the episode as truncated), so
in-process training and training through the node graph see the same environment.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import DummyVecEnv

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.core import EnvFactory, EvalEnvFactory
from c4il_learner.training.rewards import (
    CorrespondenceRewardWrapper,
    ExpertTrajectories,
    MotionRewardWrapper,
    RewardMix,
)


class SimCoreEnv(gym.Env[NDArray[np.float64], NDArray[np.float64]]):
    """A Gymnasium env over one `c4il_sim.env.core.SimCore`.

    Observations (observation_dim,) float64; actions (action_dim,) within the env's bounds.
    ``info`` carries ``episode_id`` and ``step_id`` (SimCore's ids) and ``diverged`` on a diverged
    step. ``joint_names`` / ``joint_positions()`` give name-keyed joint access.

    :param env_id: one of c4il_sim's supported environments.
    :param max_episode_steps: time limit (None: the environment's own).
    :param early_termination: False: a body that falls runs on to the time limit.
    :param start_speed: episodes start moving forward at up to this speed (`SimCore`).
    :param contact_forces: False: Ant's observation leaves out its contact forces (`SimCore`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        env_id: str,
        max_episode_steps: int | None = None,
        early_termination: bool = True,
        start_speed: float = 0.0,
        contact_forces: bool = True,
    ) -> None:
        from c4il_sim.env.core import SimCore
        from c4il_sim.errors import SimError

        try:
            self.core = SimCore(
                env_id,
                max_episode_steps=max_episode_steps,
                early_termination=early_termination,
                start_speed=start_speed,
                contact_forces=contact_forces,
            )
        except SimError as exc:
            raise ConfigError(str(exc)) from exc
        space = self.core.env.observation_space
        assert isinstance(space, gym.spaces.Box)
        self.observation_space = gym.spaces.Box(space.low, space.high, space.shape, np.float64)
        self.action_space = self.core.action_space
        self.joint_names: list[str] = list(self.core.joint_names)
        self.dt: float = self.core.dt
        self.max_episode_steps = self.core.max_episode_steps

    def joint_positions(self) -> NDArray[np.float64]:
        """Joint positions aligned with `joint_names`, shape (n_joints,)."""
        return self.core.joint_positions()

    def joint_velocities(self) -> NDArray[np.float64]:
        """Joint velocities aligned with `joint_names`, shape (n_joints,)."""
        return self.core.joint_velocities()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        super().reset(seed=seed)
        obs = self.core.reset(seed=seed)
        return obs, {
            "episode_id": self.core.episode_id,
            "episode_index": self.core.episode_index,
            "step_id": 0,
        }

    def step(self, action: Any) -> tuple[NDArray[np.float64], SupportsFloat, bool, bool, dict[str, Any]]:
        out = self.core.step(np.asarray(action, dtype=np.float64).reshape(self.core.action_dim))
        info = {
            **out.info,
            "episode_id": self.core.episode_id,
            "episode_index": self.core.episode_index,
            "step_id": self.core.step_id,
        }
        return out.observation, out.reward, out.terminated, out.truncated, info

    def close(self) -> None:
        self.core.close()


def build_correspondence(config: TrainConfig) -> tuple[Any, ExpertTrajectories, list[str]]:
    """The correspondence model of the two robots, the expert's trajectories and the learner joint
    order the model expects, from ``config`` (``expert_robot``, ``learner_robot``, ``expert_bag``,
    ``preset``, ``match_overrides``, ``tau``).

    :raises ExpertDataError: no or unreadable demonstration, or one missing the expert's joints.
    :raises ConfigError: a robot cannot be loaded or matched (c4il_matcher's message included).
    """
    from c4il_matcher.body.robots import load_robot
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.matching.presets import preset_params
    from c4il_matcher.reward.model import CorrespondenceModel

    if not config.expert_bag:
        raise ExpertDataError("no expert demonstration given (expert_bag)")
    try:
        learner_graph = load_robot(config.learner_robot)
        expert_graph = load_robot(config.expert_robot)
        overrides = {**config.match_overrides, **({} if config.tau is None else {"tau": config.tau})}
        params = preset_params(config.preset, **overrides)
        model = CorrespondenceModel.build(learner_graph, expert_graph, params)
    except MatcherError as exc:
        raise ConfigError(
            f"no correspondence between learner {config.learner_robot!r} and expert "
            f"{config.expert_robot!r}: {exc}"
        ) from exc
    expert = ExpertTrajectories.load(
        config.expert_bag,
        list(expert_graph.joint_names),
        topic=config.expert_topic,
        bag_joint_names=config.expert_joint_names,
    )
    return model, expert, list(learner_graph.joint_names)


def build_motion_scorer(config: TrainConfig, learner_dt: float) -> Any:
    """The motion reward's scorer (`c4il_matcher.reward.motion_expert.MotionScorer`) of ``config``, for a
    preset whose weights go beyond the pose (``MatchParams.uses_motion``).

    :raises ExpertDataError: no or unreadable demonstration, or one without what the terms need.
    :raises ConfigError: a robot cannot be loaded or matched.
    """
    from c4il_matcher.body.robots import load_robot
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.reward.motion import MotionDataError, MotionModel
    from c4il_matcher.reward.motion_expert import ExpertMotion, MotionScorer
    from c4il_sim.demonstrations.bags import read_demonstration
    from c4il_sim.errors import SimError

    if not config.expert_bag:
        raise ExpertDataError("no expert demonstration given (expert_bag)")
    try:
        model = MotionModel.build(
            load_robot(config.learner_robot), load_robot(config.expert_robot), match_params(config)
        )
    except MotionDataError as exc:
        raise ExpertDataError(str(exc)) from exc
    except MatcherError as exc:
        raise ConfigError(
            f"no motion reward between learner {config.learner_robot!r} and expert "
            f"{config.expert_robot!r}: {exc}"
        ) from exc
    try:
        demo = read_demonstration(
            config.expert_bag, topic=config.expert_topic, joint_names=config.expert_joint_names
        )
        expert = ExpertMotion.from_demonstration(demo, model, learner_dt)
        return MotionScorer(model, expert, config.alignment, config.alignment_window, config.expert_start)
    except SimError as exc:
        raise ExpertDataError(f"cannot read the expert demonstration {config.expert_bag}: {exc}") from exc
    except MotionDataError as exc:
        raise ExpertDataError(str(exc)) from exc


def match_params(config: TrainConfig) -> Any:
    """The `c4il_matcher.matching.params.MatchParams` of ``config`` (preset, overrides, tau)."""
    from c4il_matcher.matching.presets import preset_params

    overrides = {**config.match_overrides, **({} if config.tau is None else {"tau": config.tau})}
    return preset_params(config.preset, **overrides)


def uses_motion(config: TrainConfig) -> bool:
    """True when ``config``'s correspondence is the motion reward (weights beyond the pose)."""
    from c4il_matcher.errors import MatcherError

    try:
        return bool(match_params(config).uses_motion)
    except MatcherError as exc:
        raise ConfigError(f"invalid correspondence settings (preset {config.preset!r}): {exc}") from exc


def make_env_factory(config: TrainConfig, subproc: bool = False) -> EnvFactory:
    """The in-process training environments of ``config``: ``n_envs`` `SimCoreEnv`s in a
    DummyVecEnv, each wrapped in `CorrespondenceRewardWrapper` (the pose reward) or
    `MotionRewardWrapper` (the motion reward) when an expert is given (in ``env`` mode too: r_corr
    is then logged but not trained on).

    ``subproc``: a SubprocVecEnv instead, each environment in a worker process of its own that
    builds its own correspondence (the baseline `c4il bench-graph` measures beside DummyVecEnv).
    """
    config.validate()
    if subproc:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        one_config = dataclasses.replace(config, n_envs=1)

        def build_workers() -> SubprocVecEnv:
            make_env_factory(one_config)().close()  # a bad setting fails here, not in n workers
            return SubprocVecEnv([functools.partial(_worker_env, one_config)] * config.n_envs)

        return build_workers
    mix = RewardMix(config.reward_mode, config.w_env, config.w_corr)
    motion = bool(config.expert_bag) and uses_motion(config)
    if not motion and config.alignment == "window":
        raise ConfigError(
            "alignment 'window' needs the motion reward (preset 'motion'); the pose reward has 'time' "
            "and 'nearest'"
        )
    if not motion and config.expert_start > 0:
        raise ConfigError(
            f"expert_start {config.expert_start} needs the motion reward (preset 'motion'); the pose "
            "reward aligns each learner step with the expert's from the start"
        )

    def build() -> DummyVecEnv:
        def plain() -> SimCoreEnv:
            return SimCoreEnv(
                config.env_id,
                early_termination=config.early_termination,
                start_speed=config.start_speed,
                contact_forces=config.contact_forces,
            )

        if motion:
            scorer = build_motion_scorer(config, plain().dt)
            return DummyVecEnv(
                [lambda: MotionRewardWrapper(plain(), scorer, mix) for _ in range(config.n_envs)]
            )
        corr = build_correspondence(config) if config.expert_bag else None

        def one() -> gym.Env[Any, Any]:
            env: gym.Env[Any, Any] = plain()
            if corr is not None:
                model, expert, joints = corr
                env = CorrespondenceRewardWrapper(
                    env, model, expert, mix, alignment=config.alignment, learner_joints=joints
                )
            return env

        return DummyVecEnv([one for _ in range(config.n_envs)])

    return build


def _worker_env(config: TrainConfig) -> gym.Env[Any, Any]:
    """One training environment of ``config`` (``n_envs`` 1), built inside a SubprocVecEnv worker."""
    env: gym.Env[Any, Any] = make_env_factory(config)().envs[0]
    return env


def make_eval_env_factory(config: TrainConfig) -> EvalEnvFactory:
    """The evaluation environment: a plain `SimCoreEnv` (the environment's own reward)."""
    return lambda: SimCoreEnv(config.env_id, contact_forces=config.contact_forces)
