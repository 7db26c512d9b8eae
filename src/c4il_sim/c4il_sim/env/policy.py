"""Load a saved stable-baselines3 PPO model (a ``.zip``) as a plain callable ``obs -> action``.

The expert that drives ``sim_node`` and ``c4il record``. A policy trained on normalised
observations (``c4il train`` writes ``policy.zip`` and ``policy_vecnormalize.pkl``) is loaded with
its observation statistics: ``NAME_vecnormalize.pkl`` beside ``NAME.zip`` is read when present,
and each observation is normalised as VecNormalize did in training. stable-baselines3 (and torch) are imported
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

    def __init__(
        self, model: Any, path: Path, deterministic: bool = True, normaliser: ObsNormaliser | None = None
    ) -> None:
        self.model = model
        self.path = path
        self.deterministic = deterministic
        self.normaliser = normaliser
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
        if self.normaliser is not None:
            obs = self.normaliser(obs)
        action, _state = self.model.predict(obs, deterministic=self.deterministic)
        out = np.asarray(action, dtype=np.float64).reshape(self.action_dim)
        if not np.isfinite(out).all():
            raise PolicyError(f"policy {self.path.name} produced a non-finite action {out.tolist()}")
        return out

    def check_fits(self, observation_dim: int | None, action_dim: int | None, name: str = "") -> Policy:
        """Self, if it takes observations of ``observation_dim`` and gives actions of
        ``action_dim`` numbers (None: any); raises :class:`PolicyError` otherwise."""
        shown = name or str(self.path)
        if observation_dim is not None and self.observation_dim != observation_dim:
            raise PolicyError(
                f"policy {shown!r} takes observations of length {self.observation_dim}, "
                f"the environment gives {observation_dim}"
            )
        if action_dim is not None and self.action_dim != action_dim:
            raise PolicyError(
                f"policy {shown!r} gives actions of length {self.action_dim}, "
                f"the environment takes {action_dim}"
            )
        return self

    def __repr__(self) -> str:
        return f"Policy({str(self.path)!r}, obs_dim={self.observation_dim}, action_dim={self.action_dim})"


class ObsNormaliser:
    """VecNormalize's observation normalisation with frozen statistics:
    ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``."""

    def __init__(
        self, mean: ArrayLike, var: ArrayLike, epsilon: float, clip_obs: float, source: Path
    ) -> None:
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.sqrt(np.asarray(var, dtype=np.float64) + float(epsilon))
        self.clip_obs = float(clip_obs)
        self.source = source

    def __call__(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        if obs.shape != self.mean.shape:
            raise PolicyError(
                f"{self.source.name} normalises observations of shape {self.mean.shape}, got {obs.shape}"
            )
        out = np.clip((obs - self.mean) / self.scale, -self.clip_obs, self.clip_obs)
        return out.astype(np.float32)


def normaliser_path(policy: Path) -> Path:
    """Where the observation statistics of ``policy`` (``NAME.zip``) lie: ``NAME_vecnormalize.pkl``,
    or, for a training checkpoint's ``model.zip`` (``checkpoints/step_N/``), ``vecnormalize.pkl``
    beside it."""
    beside = policy.with_name(policy.stem + "_vecnormalize.pkl")
    checkpoint = policy.with_name("vecnormalize.pkl")
    if not beside.is_file() and policy.name == "model.zip" and checkpoint.is_file():
        return checkpoint
    return beside


def _load_normaliser(path: Path) -> ObsNormaliser:
    import pickle

    try:
        with path.open("rb") as f:
            saved = pickle.load(f)  # a file the user names, written by SB3's VecNormalize.save
        rms = saved.obs_rms
        return ObsNormaliser(rms.mean, rms.var, saved.epsilon, saved.clip_obs, path)
    except Exception as exc:  # pickle and attribute errors of a file that is not VecNormalize's
        raise PolicyError(
            f"cannot read {str(path)!r} as stable-baselines3 VecNormalize statistics: "
            f"{type(exc).__name__}: {exc}"
        ) from exc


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
    stats = normaliser_path(p)
    normaliser = _load_normaliser(stats) if stats.is_file() else None
    return Policy(model, p, deterministic=deterministic, normaliser=normaliser).check_fits(
        observation_dim, action_dim, str(path)
    )
