"""Tests of c4il_sim.env.policy: loading a real saved stable-baselines3 PPO model, and clear errors."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from c4il_sim.env.core import SimCore
from c4il_sim.env.policy import Policy, load_policy
from c4il_sim.errors import PolicyError, SimError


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


def test_a_policy_trained_on_normalised_observations_is_loaded_with_its_statistics(tmp_path: Path) -> None:
    """``c4il train`` writes policy.zip and policy_vecnormalize.pkl: the loaded policy acts as the
    trained model does on the normalised observation."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(DummyVecEnv([lambda: SimCore("InvertedPendulum-v5", seed=0).env]), gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)  # moves the running statistics away from (0, 1)
    model.save(tmp_path / "policy.zip")
    venv.save(str(tmp_path / "policy_vecnormalize.pkl"))
    assert np.abs(venv.obs_rms.mean).max() > 1e-3
    policy = load_policy(tmp_path / "policy.zip")
    assert policy.normaliser is not None
    with SimCore("InvertedPendulum-v5", seed=3) as core:
        obs = core.reset()
        for _ in range(5):
            expected, _ = model.predict(venv.normalize_obs(obs[None].astype(np.float32)), deterministic=True)
            np.testing.assert_allclose(
                policy(obs), np.asarray(expected, dtype=np.float64).reshape(1), atol=1e-6
            )
            obs = core.step(policy(obs)).observation
    # the same weights without the statistics act differently: the file is really used
    (tmp_path / "policy_vecnormalize.pkl").rename(tmp_path / "elsewhere.pkl")
    plain = load_policy(tmp_path / "policy.zip")
    assert plain.normaliser is None
    # a training checkpoint (checkpoints/step_N/model.zip + vecnormalize.pkl) loads with its statistics
    step = tmp_path / "checkpoints" / "step_000000128"
    step.mkdir(parents=True)
    (tmp_path / "policy.zip").rename(step / "model.zip")
    (tmp_path / "elsewhere.pkl").rename(step / "vecnormalize.pkl")
    checkpoint = load_policy(step / "model.zip")
    assert checkpoint.normaliser is not None and checkpoint.normaliser.source == step / "vecnormalize.pkl"


def test_statistics_that_are_not_vecnormalize_are_refused(saved_ppo: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copy(saved_ppo, tmp_path / "expert.zip")
    (tmp_path / "expert_vecnormalize.pkl").write_bytes(b"not a pickle")
    with pytest.raises(PolicyError, match="VecNormalize statistics"):
        load_policy(tmp_path / "expert.zip")


def test_train_expert_evaluates_a_saved_policy(saved_ppo: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from c4il_sim.train_expert import main

    rc = main(
        ["--env", "InvertedPendulum-v5", "--evaluate", str(saved_ppo), "--eval-seeds", "2", "--target", "1"]
    )
    out = capsys.readouterr().out
    assert rc == 0 and f"evaluated {saved_ppo}" in out and "seeds [1000, 1001]" in out
    assert (
        main(["--env", "InvertedPendulum-v5", "--evaluate", str(saved_ppo), "--eval-seeds", "2"]) == 1
    )  # < 1000
    assert main(["--evaluate", str(saved_ppo.with_name("missing.zip"))]) == 2


@pytest.mark.parametrize("forces", [False, True])
def test_an_ant_policy_is_evaluated_in_the_observation_it_learned_on(
    forces: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Untrained, so its episodes are short; what matters is that 27 and 105 numbers both play.
    import torch
    from stable_baselines3 import PPO

    from c4il_sim.train_expert import main

    torch.set_num_threads(1)
    with SimCore("Ant-v5", seed=0, contact_forces=forces) as core:
        PPO("MlpPolicy", core.env, n_steps=64, batch_size=32, seed=0, device="cpu").save(tmp_path / "ant")
    rc = main(
        ["--env", "Ant-v5", "--evaluate", str(tmp_path / "ant.zip"), "--eval-seeds", "1", "--target=-1e9"]
    )
    assert rc == 0, capsys.readouterr().err
    assert "episode lengths: [" in capsys.readouterr().out


def _forward_speed(policy: Policy, core: SimCore) -> tuple[int, float]:
    """Steps and mean forward velocity (the environment's ``x_velocity``) of one deterministic
    episode of ``policy`` on evaluation seed 1000."""
    speeds = []
    with core:
        obs = core.reset(seed=1000)
        done = False
        while not done:
            outcome = core.step(policy(obs))
            speeds.append(outcome.info["x_velocity"])
            obs, done = outcome.observation, outcome.done
        return core.step_id, float(np.mean(speeds))


SHIPPED_WALKER = Path(__file__).resolve().parents[1] / "bags/policies/cheetah2walker_correspondence.zip"


def test_the_shipped_correspondence_only_walker_walks() -> None:
    """bags/policies/cheetah2walker_correspondence.zip, trained on the cheetah's motion alone
    (docs/results/cheetah2walker_expert_start, seed 0), with its statistics beside it: on the first
    evaluation seed it stays up for all 1,000 steps at more than half the scaled target speed
    (4.48 m/s); a walker that stands or falls does neither."""
    policy = load_policy(SHIPPED_WALKER, observation_dim=17, action_dim=6)
    steps, speed = _forward_speed(policy, SimCore("Walker2d-v5"))
    assert steps == 1000
    assert speed > 0.5 * 4.48


SHIPPED_ANT = SHIPPED_WALKER.with_name("cheetah2ant_correspondence.zip")


def test_the_shipped_correspondence_only_ant_moves_forward_without_its_contact_forces() -> None:
    """bags/policies/cheetah2ant_correspondence.zip, trained on the cheetah's motion alone
    (docs/results/cheetah2ant_low_std, seed 2) on Ant-v5's 27 positions and velocities: on
    the first evaluation seed it stays up for all 1,000 steps and runs along +x at more than half
    the scaled target 4.34 m/s (3.7 there; standing still makes 0)."""
    policy = load_policy(SHIPPED_ANT, observation_dim=27, action_dim=8)
    steps, speed = _forward_speed(policy, SimCore("Ant-v5", contact_forces=False))
    assert steps == 1000
    assert speed > 0.5 * 4.34
