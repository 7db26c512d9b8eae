"""The ROS-free simulator core: one MuJoCo Gymnasium environment with episode/step bookkeeping,
named joint access, strict action checks and divergence handling.

``sim_node`` is a thin ROS adapter over :class:`SimCore`; the learner and the recorder use the same
class in-process. Nothing here imports rclpy.

Joint naming
------------
``SimCore.joint_names`` lists the MuJoCo model's joints in model order. Joints with one degree of
freedom (hinge, slide) keep their model name. Multi-dof joints are expanded into named components
so that positions and velocities stay aligned one-to-one with the names (what a
``sensor_msgs/JointState`` needs):

- a free joint ``J`` (for example Ant's ``root``) becomes ``J_x, J_y, J_z, J_rx, J_ry, J_rz``:
  positions are the world position followed by the orientation as a rotation vector (axis times
  angle, radians, angle in [0, pi]); velocities are MuJoCo's free-joint velocities: linear velocity
  in the world frame followed by angular velocity in the body's local frame;
- a ball joint ``J`` becomes ``J_rx, J_ry, J_rz``: its rotation vector, and its local angular
  velocity.

Divergence
----------
A step diverges when qpos, qvel, the observation or the reward is not finite, or MuJoCo reports an
instability warning (bad qpos, qvel, qacc or ctrl; MuJoCo then silently resets its state, which
would otherwise look like a teleport). The step then returns ``truncated=True, diverged=True``, the
last finite observation and reward 0; the episode is over and the caller resets. No method of this
class returns NaN.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Final

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from c4il_sim.conventions import next_episode_index
from c4il_sim.env.ids import (
    CONTACT_FORCE_ENVS,
    FALL_TERMINATED_ENVS,
    NEVER_TERMINATED_ENVS,
    SUPPORTED_ENVS,
    contact_force_kwargs,
)
from c4il_sim.errors import ActionError, SimError, UnknownEnvError

__all__ = ["SUPPORTED_ENVS", "SimCore", "SimError", "StepOutcome"]


_LOG = logging.getLogger(__name__)

# MuJoCo warnings that mean the integration blew up (MuJoCo resets mjData when they fire).
_INSTABILITY_WARNINGS: Final[tuple[int, ...]] = tuple(
    int(w)
    for w in (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQACC,
        mujoco.mjtWarning.mjWARN_BADCTRL,
    )
)


def _route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to Python logging instead of stdout and a MUJOCO_LOG.TXT in the cwd.

    The hook is process-wide, so it is installed only when nobody installed one before.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda msg: logging.getLogger("c4il_sim.mujoco").warning("%s", msg))


@dataclass(frozen=True, slots=True)
class StepOutcome:
    """What one :meth:`SimCore.step` produced.

    :param observation: the observation after the step, shape (observation_dim,), float64, finite
        (on divergence: the last finite observation).
    :param reward: the environment's reward (0.0 on divergence).
    :param terminated: a terminal state was reached (Gymnasium's meaning).
    :param truncated: a time limit was hit, or the simulation diverged.
    :param diverged: the simulation diverged and was cut; reset before stepping again.
    :param info: Gymnasium's info dict; on divergence also ``"diverged": reason``.
    """

    observation: NDArray[np.float64]
    reward: float
    terminated: bool
    truncated: bool
    diverged: bool
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def done(self) -> bool:
        """True when the episode is over (terminated or truncated)."""
        return self.terminated or self.truncated


def _rotation_vector(quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation vector (axis * angle, angle in [0, pi]) of a MuJoCo quaternion (w, x, y, z), shape (3,)."""
    w = float(quat[0])
    v = quat[1:4]
    if w < 0.0:  # q and -q are the same rotation: take the one with the shorter angle
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        # Small angle: angle/sin(angle/2) -> 2, so the rotation vector tends to 2 v.
        return np.asarray(2.0 * v, dtype=np.float64)
    angle = 2.0 * np.arctan2(s, w)
    return np.asarray(v * (angle / s), dtype=np.float64)


class SimCore:
    """One supported MuJoCo Gymnasium environment with episode and step ids.

    :param env_id: one of :data:`SUPPORTED_ENVS`.
    :param seed: seed of the first :meth:`reset` that is given no seed itself (None: random).
    :param max_episode_steps: time limit in steps (None: the environment's default, 1000).
    :param early_termination: False: episodes of a body that falls run on to the time limit
        (:data:`FALL_TERMINATED_ENVS`); a no-op where nothing ends them early.
    :param start_speed: each episode's base starts moving forward (+x, the way the body faces) at
        a speed drawn uniformly from [0, start_speed] m/s by the environment's own generator: a
        cross-body reference state initialisation (DeepMimic's RSI with the one part of an
        expert's state that carries over to any body, its scaled speed). Locomotion envs only.
    :param contact_forces: False: the observation leaves out the bodies' external contact forces
        (:data:`CONTACT_FORCE_ENVS`: Ant-v5's last 78 numbers; 27 remain). The reward still charges
        them. Ant-v3's observation read them as zeros (MuJoCo 2 stopped computing them by default,
        gym issue 1541), so the published Ant results were learned without them.
    :raises UnknownEnvError: (a :class:`SimError`) for an unsupported ``env_id``.
    :raises SimError: for a negative seed or a non-positive ``max_episode_steps``, or
        ``early_termination=False`` for an environment whose task ends its episodes, or a
        ``start_speed`` that is negative, not finite, or given for a body that does not walk, or
        ``contact_forces=False`` for an environment whose observation holds none.

    Ids: ``episode_id`` is 0 before the first reset and increases by one at every reset;
    ``step_id`` is 0 after a reset and t after the t-th step of the episode; ``episode_index`` is
    0 after a reset with a seed (the constructor's counts) and one more after every other (the
    learner's episode count that the expert alignment cycles by, `c4il_sim.conventions.next_episode_index`).
    """

    def __init__(
        self,
        env_id: str,
        seed: int | None = None,
        max_episode_steps: int | None = None,
        early_termination: bool = True,
        start_speed: float = 0.0,
        contact_forces: bool = True,
    ) -> None:
        if env_id not in SUPPORTED_ENVS:
            raise UnknownEnvError(f"unknown env_id {env_id!r}; supported: {', '.join(SUPPORTED_ENVS)}")
        _check_seed(seed)
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int)
            or max_episode_steps < 1
        ):
            raise SimError(f"max_episode_steps must be a positive int or None, got {max_episode_steps!r}")
        _route_mujoco_warnings()
        self.env_id: str = env_id
        kwargs: dict[str, Any] = {}
        if max_episode_steps is not None:
            kwargs["max_episode_steps"] = max_episode_steps
        if not early_termination and env_id in FALL_TERMINATED_ENVS:
            kwargs["terminate_when_unhealthy"] = False
        elif not early_termination and env_id not in NEVER_TERMINATED_ENVS:
            raise SimError(
                f"{env_id} ends its episodes by its own task (a pendulum that falls), which cannot be turned "
                f"off; fixed-length episodes exist for {list(FALL_TERMINATED_ENVS + NEVER_TERMINATED_ENVS)}"
            )
        self.early_termination: bool = bool(early_termination)
        locomotion = FALL_TERMINATED_ENVS + NEVER_TERMINATED_ENVS
        if not (isinstance(start_speed, (int, float)) and math.isfinite(start_speed) and start_speed >= 0):
            raise SimError(f"start_speed must be a finite speed >= 0 in m/s; got {start_speed!r}")
        if start_speed and env_id not in locomotion:
            raise SimError(
                f"start_speed is for a body that walks ({', '.join(locomotion)}); {env_id} does not"
            )
        self.start_speed: float = float(start_speed)
        kwargs.update(contact_force_kwargs(env_id, contact_forces))
        if env_id not in CONTACT_FORCE_ENVS and not contact_forces:
            raise SimError(
                f"{env_id}'s observation holds no contact forces to leave out; only "
                f"{', '.join(CONTACT_FORCE_ENVS)} take contact_forces=False"
            )
        self.contact_forces: bool = bool(contact_forces)
        self.env: gym.Env[Any, Any] = gym.make(env_id, **kwargs)
        unwrapped: Any = self.env.unwrapped
        self._model: mujoco.MjModel = unwrapped.model
        self._data: mujoco.MjData = unwrapped.data
        # The base's forward velocity: a free joint's world-frame x, or a planar base's x slide
        # (rootx), the first joint of every locomotion env.
        self._forward_dof: int = int(self._model.jnt_dofadr[0])
        self.dt: float = float(unwrapped.dt)
        self.max_episode_steps: int | None = self.env.spec.max_episode_steps if self.env.spec else None

        act_shape = self.env.action_space.shape
        obs_shape = self.env.observation_space.shape
        assert act_shape is not None and len(act_shape) == 1, "supported envs have flat Box actions"
        assert obs_shape is not None and len(obs_shape) == 1, "supported envs have flat Box observations"
        self.action_dim: int = int(act_shape[0])
        self.observation_dim: int = int(obs_shape[0])

        self.joint_names: list[str] = []
        # Scalar (hinge/slide) joints: index into the output vector and into qpos, precomputed so
        # that joint_positions() is one fancy-index per step.
        scalar_out: list[int] = []
        scalar_qpos: list[int] = []
        # Multi-dof joints: (output offset, qpos address, is_free).
        self._multi: list[tuple[int, int, bool]] = []
        vel_index: list[int] = []
        m = self._model
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            jtype = int(m.jnt_type[j])
            qadr = int(m.jnt_qposadr[j])
            vadr = int(m.jnt_dofadr[j])
            out = len(self.joint_names)
            if jtype == mujoco.mjtJoint.mjJNT_FREE:
                self.joint_names += [f"{name}_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]
                self._multi.append((out, qadr, True))
                vel_index += range(vadr, vadr + 6)
            elif jtype == mujoco.mjtJoint.mjJNT_BALL:
                self.joint_names += [f"{name}_{c}" for c in ("rx", "ry", "rz")]
                self._multi.append((out, qadr, False))
                vel_index += range(vadr, vadr + 3)
            else:
                self.joint_names.append(name)
                scalar_out.append(out)
                scalar_qpos.append(qadr)
                vel_index.append(vadr)
        self._scalar_out = np.asarray(scalar_out, dtype=np.intp)
        self._scalar_qpos = np.asarray(scalar_qpos, dtype=np.intp)
        self._vel_index = np.asarray(vel_index, dtype=np.intp)
        self._warnings = self._data.warning.number  # a live view of mjData.warning[:].number
        self._instability = np.asarray(_INSTABILITY_WARNINGS, dtype=np.intp)

        self._pending_seed: int | None = seed
        self.episode_id: int = 0
        self.episode_index: int = -1
        self.step_id: int = 0
        self._done: bool = True
        self._observation: NDArray[np.float64] = np.zeros(self.observation_dim, dtype=np.float64)

    # -- state -------------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """True before the first reset and after an episode ended (step() then raises)."""
        return self._done

    @property
    def observation(self) -> NDArray[np.float64]:
        """The current observation (a copy), shape (observation_dim,); zeros before the first reset."""
        return self._observation.copy()

    @property
    def action_space(self) -> gym.spaces.Box:
        """The environment's action space (bounds of each action component)."""
        space = self.env.action_space
        assert isinstance(space, gym.spaces.Box)
        return space

    def joint_positions(self) -> NDArray[np.float64]:
        """Joint positions aligned with :attr:`joint_names`, shape (len(joint_names),), float64."""
        qpos = self._data.qpos
        out = np.empty(len(self.joint_names), dtype=np.float64)
        out[self._scalar_out] = qpos[self._scalar_qpos]
        for offset, qadr, is_free in self._multi:
            if is_free:
                out[offset : offset + 3] = qpos[qadr : qadr + 3]
                out[offset + 3 : offset + 6] = _rotation_vector(qpos[qadr + 3 : qadr + 7])
            else:
                out[offset : offset + 3] = _rotation_vector(qpos[qadr : qadr + 4])
        return out

    def joint_velocities(self) -> NDArray[np.float64]:
        """Joint velocities aligned with :attr:`joint_names`, shape (len(joint_names),), float64."""
        return np.asarray(self._data.qvel[self._vel_index], dtype=np.float64)

    # -- episode -----------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> NDArray[np.float64]:
        """Start a new episode and return its first observation, shape (observation_dim,).

        :param seed: seeds the environment's generator; None continues the current random stream
            (or uses the constructor's seed at the first reset that gets none).
        :raises SimError: for a negative seed, or if the environment resets to a non-finite state.
        """
        _check_seed(seed)
        if seed is None:
            seed, self._pending_seed = self._pending_seed, None
        else:
            self._pending_seed = None
        obs, _info = self.env.reset(seed=None if seed is None else int(seed))
        if self.start_speed:
            obs = self._start_moving()
        obs = np.asarray(obs, dtype=np.float64)
        if not (np.isfinite(obs).all() and np.isfinite(self._data.qpos).all()):
            raise SimError(f"{self.env_id}: reset produced a non-finite state")
        self.episode_id += 1
        self.episode_index = next_episode_index(self.episode_index, seeded=seed is not None)
        self.step_id = 0
        self._done = False
        self._observation = obs
        return obs.copy()

    def _start_moving(self) -> Any:
        """Add a forward base speed from U[0, start_speed] to the reset state; its observation."""
        unwrapped: Any = self.env.unwrapped
        qpos, qvel = self._data.qpos.copy(), self._data.qvel.copy()
        qvel[self._forward_dof] += unwrapped.np_random.uniform(0.0, self.start_speed)
        unwrapped.set_state(qpos, qvel)
        return unwrapped._get_obs()

    def state(self) -> NDArray[np.float64]:
        """The full physical state (qpos, qvel, and the constraint solver's warm start, which
        makes the next contact steps exact), shape (nq + 2 nv,): what `restore` takes."""
        return np.concatenate([self._data.qpos, self._data.qvel, self._data.qacc_warmstart])

    def restore(
        self, state: ArrayLike, episode_id: int, step_id: int, episode_index: int
    ) -> NDArray[np.float64]:
        """Put the simulator in ``state`` at step ``step_id`` of episode ``episode_id`` (a
        simulator restarted to continue where another left off); returns the observation there.

        The time limit counts on from ``step_id``; the next reset is episode ``episode_id + 1``.

        :raises SimError: a state of the wrong size or not finite, or ids that are not
            non-negative integers (episode_id >= 1).
        """
        nq, nv = self._model.nq, self._model.nv
        try:
            values = np.asarray(state, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise SimError(f"state is not numeric: {exc}") from None
        if values.shape != (nq + 2 * nv,) or not np.isfinite(values).all():
            raise SimError(
                f"a {self.env_id} state is {nq} positions, {nv} velocities and {nv} warm-start "
                f"accelerations, all finite; got {values.size} values"
            )
        if episode_id < 1 or step_id < 0 or episode_index < 0:
            raise SimError(
                f"restore needs episode_id >= 1, step_id >= 0, episode_index >= 0; got "
                f"{episode_id}, {step_id}, {episode_index}"
            )
        if self.max_episode_steps is not None and step_id >= self.max_episode_steps:
            raise SimError(f"step {step_id} is past {self.env_id}'s time limit of {self.max_episode_steps}")
        self.env.reset()  # the wrappers' own episode state (order enforcing, time limit)
        unwrapped: Any = self.env.unwrapped
        unwrapped.set_state(values[:nq], values[nq : nq + nv])
        self._data.qacc_warmstart[:] = values[nq + nv :]
        wrapper: Any = self.env
        while wrapper is not None:  # the time limit's count, wherever gym.make put it
            if hasattr(wrapper, "_elapsed_steps"):
                wrapper._elapsed_steps = int(step_id)
            wrapper = getattr(wrapper, "env", None)
        obs = np.asarray(unwrapped._get_obs(), dtype=np.float64)
        self.episode_id, self.step_id, self.episode_index = int(episode_id), int(step_id), int(episode_index)
        self._pending_seed = None
        self._done = False
        self._observation = obs
        return obs.copy()

    def check_action(self, action: ArrayLike) -> NDArray[np.float64]:
        """Validate an action and return it as a float64 array of shape (action_dim,).

        :raises ActionError: wrong length/shape, non-numeric, or NaN/inf components.
        """
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ActionError(f"action is not numeric: {exc}") from None
        if a.shape != (self.action_dim,):
            raise ActionError(
                f"action for {self.env_id} must have {self.action_dim} component(s), got shape {a.shape}"
            )
        if not np.isfinite(a).all():
            bad = [i for i in range(self.action_dim) if not np.isfinite(a[i])]
            raise ActionError(f"action has non-finite component(s) at index {bad}: {a.tolist()}")
        return a

    def step(self, action: ArrayLike) -> StepOutcome:
        """Apply one action for one environment step (dt seconds of simulated time).

        :param action: shape (action_dim,), finite.
        :raises ActionError: (a :class:`SimError`) for a bad action, or when no episode is running
            (before the first reset, or after the episode ended); nothing changes then.
        """
        a = self.check_action(action)
        if self._done:
            if self.episode_id == 0:
                raise ActionError("no episode running: call reset() first")
            raise ActionError(f"episode {self.episode_id} is over after step {self.step_id}: call reset()")
        self._warnings[self._instability] = 0
        reason: str | None = None
        with np.errstate(all="ignore"):
            try:
                obs_raw, reward_raw, terminated, truncated, info = self.env.step(a)
            except mujoco.FatalError as exc:
                obs_raw, reward_raw, terminated, truncated, info = self._observation, 0.0, False, True, {}
                reason = f"MuJoCo error: {exc}"
        self.step_id += 1
        obs = np.asarray(obs_raw, dtype=np.float64)
        reward = float(reward_raw)
        if reason is None:
            reason = self._divergence(obs, reward)
        if reason is not None:
            _LOG.warning(
                "%s diverged at episode %d step %d: %s", self.env_id, self.episode_id, self.step_id, reason
            )
            self._done = True
            return StepOutcome(
                observation=self._observation.copy(),
                reward=0.0,
                terminated=False,
                truncated=True,
                diverged=True,
                info={**info, "diverged": reason},
            )
        self._observation = obs
        self._done = bool(terminated or truncated)
        return StepOutcome(obs.copy(), reward, bool(terminated), bool(truncated), False, dict(info))

    def _divergence(self, obs: NDArray[np.float64], reward: float) -> str | None:
        """Why the last step diverged, or None when it did not."""
        fired = self._instability[self._warnings[self._instability] > 0]
        if fired.size:
            names = ", ".join(mujoco.mjtWarning(int(w)).name for w in fired)
            return f"MuJoCo instability warning ({names})"
        if not np.isfinite(self._data.qpos).all():
            return "non-finite qpos"
        if not np.isfinite(self._data.qvel).all():
            return "non-finite qvel"
        if not np.isfinite(obs).all():
            return "non-finite observation"
        if not np.isfinite(reward):
            return f"non-finite reward {reward}"
        return None

    # -- lifetime ----------------------------------------------------------------------------

    def close(self) -> None:
        """Release the environment."""
        self.env.close()

    def __enter__(self) -> SimCore:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"SimCore({self.env_id!r}, episode_id={self.episode_id}, step_id={self.step_id})"


def observes_contact_forces(env_id: str, observation_dim: int) -> bool:
    """Whether a policy that takes ``observation_dim`` numbers was trained on ``env_id`` with its
    contact forces in the observation: False only where leaving them out gives that length, so that
    a saved policy is played in the observation it learned on.
    """
    if env_id not in CONTACT_FORCE_ENVS:
        return True
    with SimCore(env_id, contact_forces=False) as core:
        return core.observation_dim != observation_dim


def _check_seed(seed: int | None) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise SimError(f"seed must be a non-negative int or None, got {seed!r}")
