"""c4il_msgs StepResultBatch and ActionBatch <-> rows (`c4il_sim.env.batch.StepRow`, `ActionRow`).

Every node that speaks batches converts here, and checks what it receives here: a batch whose
arrays do not agree in length is refused with what was wrong, never half read.
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from typing import Any

import numpy as np

from c4il_sim.env.batch import ActionRow, StepRow
from c4il_sim.errors import SimError

__all__ = ["BatchError", "action_batch", "action_rows", "step_batch", "step_rows"]


class BatchError(SimError):
    """A batch message whose arrays do not agree (what was wrong is in the message)."""


def _flat(parts: Sequence[np.ndarray]) -> array[float]:
    # array('d', bytes) takes the buffer as is: no per-element conversion by the message setter.
    return array("d", np.concatenate(parts).tobytes() if parts else b"")


def step_batch(msg: Any, rows: Sequence[StepRow], num_envs: int, joint_names: Sequence[str]) -> Any:
    """Fill ``msg`` (a c4il_msgs/StepResultBatch, reused) with ``rows``; the header is the caller's."""
    msg.num_envs = num_envs
    msg.env_index = [r.env_index for r in rows]
    msg.episode_id = [r.episode_id for r in rows]
    msg.step_id = [r.step_id for r in rows]
    msg.episode_index = [r.episode_index for r in rows]
    msg.reward = [r.reward for r in rows]
    msg.terminated = [r.terminated for r in rows]
    msg.truncated = [r.truncated for r in rows]
    msg.observation_dim = int(rows[0].observation.size) if rows else 0
    msg.observation = _flat([r.observation for r in rows])
    msg.state_dim = int(rows[0].state.size) if rows else 0
    msg.state = _flat([r.state for r in rows])
    msg.joint_names = list(joint_names)
    msg.position = _flat([r.position for r in rows])
    msg.velocity = _flat([r.velocity for r in rows])
    return msg


def _table(values: Any, rows: int, width: int, what: str) -> np.ndarray:
    flat = np.asarray(values, dtype=np.float64)
    if flat.size != rows * width:
        raise BatchError(f"{what} has {flat.size} values; {rows} row(s) of {width} need {rows * width}")
    return flat.reshape(rows, width)


def step_rows(msg: Any) -> list[StepRow]:
    """The rows of a c4il_msgs/StepResultBatch; raises BatchError when its arrays disagree."""
    n = len(msg.env_index)
    for name in ("episode_id", "step_id", "episode_index", "reward", "terminated", "truncated"):
        if len(getattr(msg, name)) != n:
            raise BatchError(f"{name} has {len(getattr(msg, name))} entries for {n} row(s)")
    joints = len(msg.joint_names)
    obs = _table(msg.observation, n, int(msg.observation_dim), "observation")
    state = _table(msg.state, n, int(msg.state_dim), "state")
    pos = _table(msg.position, n, joints, "position")
    vel = _table(msg.velocity, n, joints, "velocity")
    return [
        StepRow(
            int(msg.env_index[k]),
            int(msg.episode_id[k]),
            int(msg.step_id[k]),
            int(msg.episode_index[k]),
            obs[k],
            float(msg.reward[k]),
            bool(msg.terminated[k]),
            bool(msg.truncated[k]),
            state[k],
            pos[k],
            vel[k],
        )
        for k in range(n)
    ]


def action_batch(msg: Any, rows: Sequence[ActionRow], action_dim: int) -> Any:
    """Fill ``msg`` (a c4il_msgs/ActionBatch) with ``rows``; the header is the caller's."""
    msg.env_index = [r.env_index for r in rows]
    msg.episode_id = [r.episode_id for r in rows]
    msg.step_id = [r.step_id for r in rows]
    msg.action_dim = action_dim
    msg.data = _flat([np.asarray(r.action, dtype=np.float64).reshape(action_dim) for r in rows])
    return msg


def action_rows(msg: Any) -> list[ActionRow]:
    """The rows of a c4il_msgs/ActionBatch; raises BatchError when its arrays disagree."""
    n = len(msg.env_index)
    for name in ("episode_id", "step_id"):
        if len(getattr(msg, name)) != n:
            raise BatchError(f"{name} has {len(getattr(msg, name))} entries for {n} row(s)")
    data = _table(msg.data, n, int(msg.action_dim), "data")
    return [
        ActionRow(int(msg.env_index[k]), int(msg.episode_id[k]), int(msg.step_id[k]), data[k].copy())
        for k in range(n)
    ]
