"""GWIL's reward inside PPO (`c4il_learner.training.gw_relabel`): the rollout buffer holds, for every step,
the reward of its state in its episode's coupling, the advantages follow from those rewards, the
scaling is VecNormalize's, and a run in a gw mode resumes with its logs intact."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from c4il_learner.errors import ExpertDataError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.core import train
from c4il_learner.training.gw_relabel import GWRelabel, expert_states
from c4il_learner.training.gw_reward import gw_rewards
from c4il_learner.training.rewards import INFO_GW_STATE, RewardMix
from c4il_learner.training.sim_env import make_env_factory, make_eval_env_factory

BAG = "bags/inverted_pendulum_expert"


class _StateInInfo(gym.Wrapper[Any, Any, Any, Any]):
    """The learner's state in ``info`` and the gw mode's step-time reward (0), as the training
    wrappers give them."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, r_env, terminated, truncated, info = self.env.step(action)
        info = {**info, INFO_GW_STATE: np.array(obs, dtype=np.float64)}
        return obs, RewardMix("gw").combine(float(r_env), None), terminated, truncated, info


class _Capture(BaseCallback):
    """Records each step's state and done flag, and the buffer after GWRelabel has rewritten it."""

    def __init__(self) -> None:
        super().__init__()
        self.states: list[list[np.ndarray]] = []
        self.dones: list[np.ndarray] = []
        self.rollouts: list[dict[str, np.ndarray]] = []

    def _on_step(self) -> bool:
        self.states.append([np.asarray(i[INFO_GW_STATE]) for i in self.locals["infos"]])
        self.dones.append(np.asarray(self.locals["dones"]).copy())
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.locals["rollout_buffer"]
        again = copy.deepcopy(buffer)
        again.compute_returns_and_advantage(last_values=self.locals["values"], dones=self.locals["dones"])
        self.rollouts.append(
            {
                "rewards": buffer.rewards.copy(),
                "advantages": buffer.advantages.copy(),
                "advantages_again": again.advantages.copy(),
            }
        )


def _episodes(states: list[list[np.ndarray]], dones: list[np.ndarray], env: int) -> list[list[int]]:
    """Step indices of each episode of env ``env``."""
    out: list[list[int]] = [[]]
    for t, done in enumerate(dones):
        out[-1].append(t)
        if done[env]:
            out.append([])
    return [e for e in out if e]


@pytest.mark.parametrize("offset", [0.0, 1.0], ids=["as GWIL", "offset 1"])
def test_every_step_of_a_rollout_gets_the_reward_of_its_state_in_its_episodes_coupling(
    tmp_path: Path, offset: float
) -> None:
    torch.set_num_threads(1)
    expert = expert_states(BAG, drop_positions=())
    assert len(expert) == 5 and expert[0].shape == (1001, 4)  # slider, hinge: positions and velocities
    expert = [e[:150] for e in expert]  # a shorter expert keeps the test fast
    venv = DummyVecEnv([lambda: _StateInInfo(gym.make("InvertedDoublePendulum-v5")) for _ in range(2)])
    n_steps = 64
    relabel = GWRelabel(
        expert,
        weight=1.0,
        offset=offset,
        gamma=0.99,
        normalise=False,
        solver="exact",
        max_states=0,
        log_path=tmp_path / "gw_episodes.csv",
    )
    capture = _Capture()
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))  # no empty SB3 folder in the temp dir
    model.learn(total_timesteps=2 * n_steps * 2, callback=[relabel, capture])
    assert len(capture.rollouts) == 2
    first = capture.rollouts[0]
    states, dones = capture.states[:n_steps], capture.dones[:n_steps]
    checked = 0
    for env in range(2):
        for k, steps in enumerate(_episodes(states, dones, env)):
            trajectory = np.stack([states[t][env] for t in steps])
            expected = gw_rewards(expert[k % len(expert)], trajectory, max_states=0).rewards
            np.testing.assert_allclose(first["rewards"][steps, env], expected + offset, rtol=1e-6)  # float32
            checked += len(steps)
    assert checked == 2 * n_steps
    # short, falling episodes: nothing like the expert
    assert np.all(first["rewards"] < offset) and np.all(first["rewards"] >= offset - 1.0)
    # the advantages are those of the rewritten rewards
    for rollout in capture.rollouts:
        np.testing.assert_allclose(rollout["advantages"], rollout["advantages_again"], rtol=1e-6)
    relabel.close()


def test_rewards_are_scaled_as_vecnormalize_scales_them(tmp_path: Path) -> None:
    venv = VecNormalize(
        DummyVecEnv([lambda: gym.make("InvertedDoublePendulum-v5")]), norm_obs=False, gamma=0.9
    )
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    raw, scaled, dones = [], [], []
    for _ in range(300):
        _, reward, done, _ = venv.step(rng.uniform(-1, 1, size=(1, 1)))
        raw.append(venv.get_original_reward().copy())
        scaled.append(np.asarray(reward).copy())
        dones.append(np.asarray(done).copy())
    relabel = GWRelabel(
        [np.zeros((2, 1))],
        weight=1.0,
        gamma=0.9,
        normalise=True,
        solver="exact",
        max_states=0,
        log_path=tmp_path / "gw.csv",
    )
    relabel.returns = np.zeros(1)
    ours = relabel._scale(np.stack(raw), np.stack(dones))
    np.testing.assert_allclose(ours, np.stack(scaled), rtol=1e-6)  # VecNormalize gives float32
    relabel.close()


def test_a_gw_run_logs_its_couplings_and_resumes_where_its_checkpoint_was(tmp_path: Path) -> None:
    config = TrainConfig(
        reward_mode="gw_combined",
        expert_bag=BAG,
        total_timesteps=2048,
        n_steps=512,
        n_epochs=1,
        eval_every=1024,
        eval_episodes=1,
        checkpoint_every=1024,
        progress_every=0,
        out_dir=str(tmp_path / "run"),
    )
    train(config, make_env_factory(config), make_eval_env=make_eval_env_factory(config), log=None)
    out = tmp_path / "run"
    state = json.loads((out / "checkpoints" / "latest.json").read_text())
    with (out / "gw_episodes.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert state["num_timesteps"] == 2048 and state["gw"]["rows"] == len(rows) > 0
    assert state["gw"]["couplings"] >= len(rows) and state["gw"]["solve_s"] > 0
    for row in rows:
        assert -1.0 <= float(row["gw_return"]) / int(row["length"]) <= 0.0 and float(row["gw_distance"]) >= 0
    # the episodes' GW distances are the mean of their rewards' negatives
    assert {int(r["expert_episode"]) for r in rows} == set(range(5))
    longer = TrainConfig.from_dict({**config.to_dict(), "total_timesteps": 3072})
    train(longer, make_env_factory(longer), make_eval_env=make_eval_env_factory(longer), log=None)
    with (out / "gw_episodes.csv").open(newline="") as f:
        after = list(csv.DictReader(f))
    assert after[: len(rows)] == rows and len(after) > len(rows)
    steps = [int(r["step"]) for r in after]
    assert steps == sorted(steps) and steps[-1] == 3072


def test_a_gw_mode_without_states_in_info_says_what_is_missing(tmp_path: Path) -> None:
    venv = DummyVecEnv([lambda: gym.make("InvertedDoublePendulum-v5")])
    relabel = GWRelabel(
        [np.zeros((3, 4))],
        weight=1.0,
        gamma=0.99,
        normalise=False,
        solver="exact",
        max_states=0,
        log_path=tmp_path / "gw.csv",
    )
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))
    with pytest.raises(ExpertDataError, match="gw_state"):
        model.learn(total_timesteps=32, callback=relabel)
    relabel.close()
