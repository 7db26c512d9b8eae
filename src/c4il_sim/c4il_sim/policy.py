"""Load a saved stable-baselines3 PPO model (a ``.zip``) as a plain callable ``obs -> action``.

The expert that drives ``sim_node`` and ``c4il record``. stable-baselines3 (and torch) are imported
only when a policy is loaded, so that the rest of c4il_sim starts fast without them.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from c4il_sim.errors import PolicyError

__all__ = ["Policy", "load_policy"]


class Policy:
    """A loaded policy: call it with an observation of shape (observation_dim,) to get an action of
    shape (action_dim,), float64, finite.

    :param model: the stable-baselines3 model.
    :param path: the file it was loaded from.
    :param deterministic: take the mean action (True) or sample (False).
    """

    def __init__(self, model: Any, path: Path, deterministic: bool = True) -> None:
        self.model = model
        self.path = path
        self.deterministic = deterministic
        obs_shape = model.observation_space.shape
        act_shape = model.action_space.shape
        self.observation_dim: int = int(np.prod(obs_shape)) if obs_shape else 0
        self.action_dim: int = int(np.prod(act_shape)) if act_shape else 0

    def __call__(self, observation: ArrayLike) -> NDArray[np.float64]:
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape != (self.observation_dim,):
            raise PolicyError(
                f"policy {self.path.name} takes observations of shape ({self.observation_dim},), "
                f"got {obs.shape}"
            )
        action, _state = self.model.predict(obs, deterministic=self.deterministic)
        out = np.asarray(action, dtype=np.float64).reshape(self.action_dim)
        if not np.isfinite(out).all():
            raise PolicyError(f"policy {self.path.name} produced a non-finite action {out.tolist()}")
        return out

    def __repr__(self) -> str:
        return f"Policy({str(self.path)!r}, obs_dim={self.observation_dim}, action_dim={self.action_dim})"


def load_policy(
    path: str | Path,
    *,
    observation_dim: int | None = None,
    action_dim: int | None = None,
    deterministic: bool = True,
) -> Policy:
    """Load a stable-baselines3 PPO model saved with ``model.save(path)``.

    :param path: the ``.zip`` file (``NAME`` is accepted for ``NAME.zip``, like SB3's ``save``).
    :param observation_dim: if given, the policy must take observations of this length.
    :param action_dim: if given, the policy must give actions of this length.
    :param deterministic: act with the mean action (the expert) rather than sampling.
    :raises PolicyError: (a SimError) when the file is missing, is not a saved SB3 PPO model, or does
        not fit the given dimensions.
    """
    p = Path(path)
    if not p.is_file() and p.suffix != ".zip" and p.with_name(p.name + ".zip").is_file():
        p = p.with_name(p.name + ".zip")
    if not p.exists():
        raise PolicyError(f"policy file not found: {str(path)!r} (expected a stable-baselines3 PPO .zip)")
    if not p.is_file():
        raise PolicyError(f"policy path is not a file: {str(path)!r}")
    if not zipfile.is_zipfile(p):
        raise PolicyError(f"policy file {str(path)!r} is not a zip archive saved by stable-baselines3")
    try:
        from stable_baselines3 import PPO

        model = PPO.load(p, device="cpu")
    except Exception as exc:  # SB3 raises many kinds (KeyError, ValueError, pickle errors...)
        raise PolicyError(
            f"cannot load {str(path)!r} as a stable-baselines3 PPO model: {type(exc).__name__}: {exc}"
        ) from exc
    policy = Policy(model, p, deterministic=deterministic)
    if observation_dim is not None and policy.observation_dim != observation_dim:
        raise PolicyError(
            f"policy {str(path)!r} takes observations of length {policy.observation_dim}, "
            f"the environment gives {observation_dim}"
        )
    if action_dim is not None and policy.action_dim != action_dim:
        raise PolicyError(
            f"policy {str(path)!r} gives actions of length {policy.action_dim}, "
            f"the environment takes {action_dim}"
        )
    return policy
