"""The three training rewards of the thesis, and the in-process correspondence reward wrapper.

ROS-free. Two layers:

- `RewardMix`: how the training reward is made from the environment reward r_env and the
  correspondence reward r_corr (modes ``env``, ``correspondence``, ``combined``), or GWIL's
  baseline reward (``gw``, ``gw_combined``: its step-time part here, the Gromov-Wasserstein part
  written in at the end of each rollout by `c4il_learner.training.gw_relabel`). The ROS adapter
  gets r_corr from the matcher's topic and uses the same class, so both paths train on the same
  reward; both also put ``r_env`` and ``r_corr`` in ``info`` (`INFO_R_ENV`, `INFO_R_CORR`), which
  is how `c4il_learner.training.core` logs the returns apart.
- `CorrespondenceRewardWrapper`: a Gymnasium wrapper that computes r_corr in-process for each step,
  from the learner's joint positions and the expert demonstration (`ExpertTrajectories`), with
  c4il_matcher's `CorrespondenceModel`.

Scale. r_env of InvertedDoublePendulum-v5 is about 9.3 per step (alive bonus 10 minus distance and
velocity penalties) and r_corr = exp(-d_C / tau) lies in (0, 1]. The defaults follow the thesis'
reference code: ``combined = 0.5 * r_env + 0.5 * r_corr`` on these raw values, so r_corr moves the
per-step reward by at most 0.5, about the size of the environment's own penalties, while the alive
bonus dominates the sum. The weights are the scale option (``w_corr=10`` puts r_corr on the alive
bonus' scale). With PPO's reward normalisation (on by default in `TrainConfig`) the overall scale of
each mode does not matter, only the ratio inside ``combined``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final, Protocol, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_matcher.reward import expert_alignment as _alignment
from c4il_matcher.reward.expert_alignment import NEAREST_RESOLUTION, next_episode_index

REWARD_MODES: Final[tuple[str, ...]] = ("env", "correspondence", "combined", "gw", "gw_combined")
#: The modes of GWIL's reward (Fickinger et al. 2022), the baseline: `c4il_learner.training.gw_reward`.
GW_MODES: Final[tuple[str, ...]] = ("gw", "gw_combined")
ALIGNMENTS: Final[tuple[str, ...]] = ("time", "nearest", "window")

#: info key: the environment's own reward of the step.
INFO_R_ENV: Final = "r_env"
#: info key: the correspondence reward of the step, in (0, 1].
INFO_R_CORR: Final = "r_corr"
#: info keys: which expert sample the step was compared with (0-based episode and sample index).
INFO_EXPERT_EPISODE: Final = "expert_episode"
INFO_EXPERT_SAMPLE: Final = "expert_sample"
#: info key: the learner's state after the step (its observation), for GWIL's reward.
INFO_GW_STATE: Final = "gw_state"

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RewardMix:
    """The training reward of one mode (thesis section 4.2).

    :param mode: ``env`` (r_env, vanilla RL), ``correspondence`` (r_corr only), ``combined``
        (``w_env * r_env + w_corr * r_corr``; the thesis' reference code used 0.5 / 0.5), ``gw``
        (GWIL's reward r_GW only) or ``gw_combined`` (``w_env * r_env + w_corr * r_GW``). In the
        two ``gw`` modes `combine` gives the step-time part only (0, or ``w_env * r_env``): r_GW is
        known when the learner's trajectory is, and `c4il_learner.training.gw_relabel` adds it.
    :param w_env: weight of r_env in ``combined`` and ``gw_combined`` (ignored by the others).
    :param w_corr: weight of r_corr (r_GW) in ``combined`` (``gw_combined``).
    """

    mode: str = "env"
    w_env: float = 0.5
    w_corr: float = 0.5

    def __post_init__(self) -> None:
        if self.mode not in REWARD_MODES:
            raise ConfigError(f"reward mode {self.mode!r} is not one of {list(REWARD_MODES)}")
        if not (np.isfinite(self.w_env) and np.isfinite(self.w_corr)):
            raise ConfigError(f"reward weights must be finite; got w_env={self.w_env}, w_corr={self.w_corr}")

    @property
    def needs_correspondence(self) -> bool:
        """True when the training reward depends on r_corr."""
        return self.mode in ("correspondence", "combined")

    @property
    def uses_gw(self) -> bool:
        """True when the training reward holds GWIL's reward (added after the rollout)."""
        return self.mode in GW_MODES

    def combine(self, r_env: float, r_corr: float | None) -> float:
        """The training reward of one step.

        :param r_env: the environment's reward.
        :param r_corr: the correspondence reward (None only allowed in ``env`` mode).
        :raises ConfigError: r_corr missing in a mode that needs it.
        """
        if self.mode == "env":
            return float(r_env)
        if self.mode == "gw":
            return 0.0
        if self.mode == "gw_combined":
            return self.w_env * float(r_env)
        if r_corr is None:
            raise ConfigError(f"reward mode {self.mode!r} needs the correspondence reward; got none")
        if self.mode == "correspondence":
            return float(r_corr)
        return self.w_env * float(r_env) + self.w_corr * float(r_corr)


class RewardModel(Protocol):
    """What the wrapper needs of c4il_matcher's `CorrespondenceModel`."""

    def reward(self, q_learner: Any, q_expert: Any) -> float: ...

    def distance_batch(self, q_learner: Any, q_expert: Any) -> Any: ...


class ExpertTrajectories(_alignment.ExpertTrajectories):
    """c4il_matcher's `~c4il_matcher.reward.expert_alignment.ExpertTrajectories` (the one alignment both
    training paths use), raising c4il_learner's `ExpertDataError`."""

    error_type = ExpertDataError


JointReader = Callable[[], FloatArray]


def mujoco_joint_reader(env: gym.Env[Any, Any], joint_names: Sequence[str]) -> JointReader:
    """A function returning the positions of ``joint_names`` (scalar joints) of a MuJoCo env.

    :raises ConfigError: a joint is missing from the model or has more than one coordinate.
    """
    import mujoco

    unwrapped: Any = env.unwrapped
    model = getattr(unwrapped, "model", None)
    if not isinstance(model, mujoco.MjModel):
        raise ConfigError(f"{env} is not a MuJoCo environment: cannot read its joint positions")
    have = [model.joint(j).name for j in range(model.njnt)]
    addresses = []
    for name in joint_names:
        if name not in have:
            raise ConfigError(f"joint {name!r} missing from the learner environment's model; it has {have}")
        j = model.joint(name)
        if int(j.type[0]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ConfigError(f"joint {name!r} has more than one coordinate; expected a hinge or slide")
        addresses.append(int(j.qposadr[0]))
    idx = np.asarray(addresses, dtype=np.intp)
    data = unwrapped.data
    return lambda: np.asarray(data.qpos[idx], dtype=np.float64)


class _StepRewardWrapper(gym.Wrapper[Any, Any, Any, Any]):
    """What both reward wrappers share: the learner's episode index, counted as the simulator counts
    it (0 at a seeded reset, one more at every other), its step within the episode (1 after the
    first action), and the step's reward and ``info`` from (r_env, r_corr, expert sample)."""

    mix: RewardMix
    episode: int  # index of the current learner episode (0 after the first reset; -1 before)
    step_in_episode: int

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        # A seeded reset starts a new sequence: the expert cycle restarts at episode 0, so that
        # reset(seed=s) followed by the same actions gives the same rewards (Gymnasium's
        # determinism contract). SB3 seeds only the first reset, so training still cycles.
        self.episode = next_episode_index(self.episode, seeded=seed is not None)
        self.step_in_episode = 0
        return obs, info

    def _scored(
        self,
        obs: Any,
        r_env: SupportsFloat,
        terminated: bool,
        truncated: bool,
        info: dict[str, Any],
        scored: tuple[float, int, int],
    ) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        r_corr, e, t = scored
        info = dict(info)
        info[INFO_R_ENV] = float(r_env)
        info[INFO_R_CORR] = r_corr
        info[INFO_EXPERT_EPISODE] = e
        info[INFO_EXPERT_SAMPLE] = t
        info[INFO_GW_STATE] = np.array(obs, dtype=np.float64)
        return obs, self.mix.combine(float(r_env), r_corr), terminated, truncated, info


class CorrespondenceRewardWrapper(_StepRewardWrapper):
    """Adds the correspondence reward to each step of a learner environment (Eq. 3.6 - 3.8).

    Each step: the learner's joint positions q_L (after the action) are compared with one expert
    sample q_E, r_corr = model.reward(q_L, q_E), and the step's reward becomes
    ``mix.combine(r_env, r_corr)``. ``info`` gains `INFO_R_ENV`, `INFO_R_CORR`,
    `INFO_EXPERT_EPISODE` and `INFO_EXPERT_SAMPLE`.

    Alignment (``time`` or ``nearest``) is `c4il_matcher.reward.expert_alignment`, the same as the node
    graph's: the learner's episode index k is counted by this wrapper as the simulator counts it
    (0 at a seeded reset, one more at every other), step t is SimCore's step id (1 after the first
    action), and the reward of the chosen sample is computed by the same single-pair call.

    :param env: the learner environment (Gymnasium API).
    :param model: the correspondence model; its reward takes q_L in ``learner_joints`` order and
        q_E in ``expert.joint_names`` order.
    :param expert: the expert demonstration.
    :param mix: the reward mode and weights.
    :param alignment: ``time`` or ``nearest``.
    :param learner_joints: the learner robot's joint names, the order ``model`` expects.
    :param nearest_resolution: grid size of the ``nearest`` candidates (0: every sample; the
        default is the matcher's).
    :param joint_reader: returns q_L in ``learner_joints`` order; default: the env's own
        ``joint_positions()``/``joint_names`` when it has them (`c4il_learner.training.sim_env.SimCoreEnv`),
        else read from the MuJoCo model by name.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        model: RewardModel,
        expert: ExpertTrajectories,
        mix: RewardMix,
        *,
        alignment: str = "time",
        learner_joints: Sequence[str],
        nearest_resolution: float = NEAREST_RESOLUTION,
        joint_reader: JointReader | None = None,
    ) -> None:
        super().__init__(env)
        if alignment not in ("time", "nearest"):
            raise ConfigError(
                f"alignment {alignment!r} of the pose reward is not one of ['time', 'nearest'] (``window`` "
                "needs the motion reward: preset ``motion``)"
            )
        self.model = model
        self.expert = expert
        self.mix = mix
        self.alignment = alignment
        self.learner_joints = tuple(learner_joints)
        self._read = joint_reader or _default_reader(env, self.learner_joints)
        self.nearest_resolution = nearest_resolution
        self.episode = -1  # episode index of the current learner episode (0 after the first reset)
        self.step_in_episode = 0

    def correspondence(self, q_learner: FloatArray) -> tuple[float, int, int]:
        """r_corr of learner configuration ``q_learner`` at the current step, and the expert
        (episode, sample) it was compared with."""
        if self.alignment == "time":
            e, t = self.expert.time_index(max(self.episode, 0), self.step_in_episode)
        else:
            e, t = self.expert.nearest_index(q_learner, self.model.distance_batch, self.nearest_resolution)
        return float(self.model.reward(q_learner, self.expert.sample(e, t))), e, t

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, r_env, terminated, truncated, info = self.env.step(action)
        self.step_in_episode += 1
        return self._scored(obs, r_env, terminated, truncated, info, self.correspondence(self._read()))


def _default_reader(env: gym.Env[Any, Any], joints: Sequence[str]) -> JointReader:
    names = getattr(env.unwrapped, "joint_names", None)
    positions = getattr(env.unwrapped, "joint_positions", None)
    if names is not None and callable(positions):
        have = list(names)
        missing = [n for n in joints if n not in have]
        if missing:
            raise ConfigError(
                f"joints {missing} of the learner robot are missing from the environment; it has {have}"
            )
        idx = np.asarray([have.index(n) for n in joints], dtype=np.intp)
        return lambda: np.asarray(positions(), dtype=np.float64)[idx]
    return mujoco_joint_reader(env, joints)


class MotionRewardWrapper(_StepRewardWrapper):
    """Adds the motion reward (`c4il_matcher.reward.motion`) to each step of a learner environment.

    The same contract as `CorrespondenceRewardWrapper` (episode index, step id, ``info`` keys), with
    the learner's joint positions and velocities scored by a `c4il_matcher.reward.motion_expert.MotionScorer`
    (its alignment: ``time``, ``window`` or ``nearest``; the expert sample reported is on the
    learner's clock).

    :param env: the learner environment; it must have ``joint_names``, ``joint_positions()`` and
        ``joint_velocities()`` (`c4il_learner.training.sim_env.SimCoreEnv`).
    """

    def __init__(self, env: gym.Env[Any, Any], scorer: Any, mix: RewardMix) -> None:
        super().__init__(env)
        from c4il_matcher.reward.motion_expert import learner_state_columns

        unwrapped: Any = env.unwrapped
        for attr in ("joint_names", "joint_positions", "joint_velocities"):
            if not hasattr(unwrapped, attr):
                raise ConfigError(
                    f"{env} has no {attr}: the motion reward reads joint positions and velocities"
                )
        self.scorer = scorer
        self.mix = mix
        self._columns = learner_state_columns(unwrapped.joint_names, scorer, "the learner environment")
        self._positions = unwrapped.joint_positions
        self._velocities = unwrapped.joint_velocities
        self.episode = -1
        self.step_in_episode = 0

    def scored_state(self) -> tuple[FloatArray, FloatArray]:
        """The environment's joint positions and velocities now, in the scorer's columns."""
        q = np.asarray(self._positions(), dtype=np.float64)[self._columns]
        v = np.asarray(self._velocities(), dtype=np.float64)[self._columns]
        return q, v

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, r_env, terminated, truncated, info = self.env.step(action)
        self.step_in_episode += 1
        q, v = self.scored_state()
        scored = self.scorer.score(max(self.episode, 0), self.step_in_episode, q, v)
        return self._scored(obs, r_env, terminated, truncated, info, scored)
