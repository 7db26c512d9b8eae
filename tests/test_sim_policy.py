"""Tests of c4il_sim.policy: loading a real saved stable-baselines3 PPO model, and clear errors."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from c4il_sim.env_core import SimCore
from c4il_sim.errors import PolicyError, SimError
from c4il_sim.policy import load_policy


@pytest.fixture(scope="module")
def saved_ppo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained PPO for InvertedPendulum-v5, saved the way SB3 saves (NAME -> NAME.zip)."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    with SimCore("InvertedPendulum-v5", seed=0) as core:
        model = PPO("MlpPolicy", core.env, n_steps=64, batch_size=32, seed=0, device="cpu")
        path = tmp_path_factory.mktemp("policy") / "ppo_pendulum"
        model.save(path)
    return path.with_name("ppo_pendulum.zip")


def test_load_and_act(saved_ppo: Path) -> None:
    from stable_baselines3 import PPO

    policy = load_policy(saved_ppo, observation_dim=4, action_dim=1)
    assert (policy.observation_dim, policy.action_dim) == (4, 1)
    reference = PPO.load(saved_ppo, device="cpu")
    with SimCore("InvertedPendulum-v5", seed=1) as core:
        obs = core.reset()
        for _ in range(5):
            action = policy(obs)
            assert action.shape == (1,) and action.dtype == np.float64
            expected, _ = reference.predict(obs.astype(np.float32), deterministic=True)
            np.testing.assert_allclose(action, np.asarray(expected, dtype=np.float64).reshape(1), rtol=1e-6)
            obs = core.step(action).observation


def test_name_without_zip_suffix(saved_ppo: Path) -> None:
    assert load_policy(saved_ppo.with_suffix("")).path == saved_ppo


def test_wrong_observation_shape_at_call(saved_ppo: Path) -> None:
    with pytest.raises(PolicyError, match=r"shape \(4,\)"):
        load_policy(saved_ppo)(np.zeros(9))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(PolicyError, match="not found") as err:
        load_policy(tmp_path / "nope.zip")
    assert isinstance(err.value, SimError)


def test_directory(tmp_path: Path) -> None:
    with pytest.raises(PolicyError, match="not a file"):
        load_policy(tmp_path)


def test_not_a_zip(tmp_path: Path) -> None:
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"this is no model")
    with pytest.raises(PolicyError, match="not a zip"):
        load_policy(bad)


def test_zip_without_a_model(tmp_path: Path) -> None:
    bad = tmp_path / "empty.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(PolicyError, match="cannot load"):
        load_policy(bad)


def test_dimensions_must_fit(saved_ppo: Path) -> None:
    with pytest.raises(PolicyError, match=r"observations of length 4.*gives 9"):
        load_policy(saved_ppo, observation_dim=9)
    with pytest.raises(PolicyError, match=r"actions of length 1.*takes 6"):
        load_policy(saved_ppo, action_dim=6)
