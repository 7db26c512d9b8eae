"""c4il_learner.training.core: train() on any env factory (a plain Gymnasium env, a VecEnv, the
in-process SimCore env with the correspondence reward), its outputs, evaluation and resume rules.

Tiny budgets (a few hundred steps, 64-step rollouts): these tests check what is written, never how
well PPO learns.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from c4il_learner.errors import ConfigError, ResumeError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.core import train
from c4il_learner.training.evaluation import EVALUATIONS_HEADER, evaluate
from c4il_learner.training.run_folder import EPISODES_HEADER
from c4il_learner.training.sim_env import SimCoreEnv, make_env_factory, make_eval_env_factory

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"

TINY: dict[str, Any] = {
    "total_timesteps": 384,
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 2,
    "eval_every": 192,
    "eval_episodes": 2,
    "checkpoint_every": 128,
    "progress_every": 128,
}


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_train_on_a_plain_gymnasium_env(tmp_path: Path) -> None:
    """Any Gymnasium env factory plugs in; without r_env in info the step reward is the env return."""
    config = TrainConfig(out_dir=str(tmp_path / "run"), **TINY)
    lines: list[str] = []
    result = train(config, lambda: gym.make("InvertedDoublePendulum-v5"), log=lines.append)
    out = tmp_path / "run"
    for name in (
        "config.json",
        "episodes.csv",
        "evaluations.csv",
        "policy.zip",
        "policy_vecnormalize.pkl",
        "summary.json",
    ):
        assert (out / name).is_file(), name
    assert any(p.name.startswith("events.out.tfevents") for p in (out / "tb").iterdir())
    assert result.num_timesteps >= 384 and result.num_timesteps % 64 == 0
    episodes = _rows(out / "episodes.csv")
    assert list(episodes[0]) == list(EPISODES_HEADER)
    assert all(r["corr_return"] == "" and r["env_return"] == r["train_return"] for r in episodes)
    assert [int(r["episode"]) for r in episodes] == list(range(len(episodes)))
    evals = _rows(out / "evaluations.csv")
    assert list(evals[0]) == list(EVALUATIONS_HEADER)
    assert [int(r["step"]) for r in evals] == [192, result.num_timesteps]
    # Time balanced is the episode length times the environment's dt (0.05 s).
    assert all(
        float(r["mean_time_balanced_s"]) == pytest.approx(float(r["mean_length"]) * 0.05) for r in evals
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_timesteps"] == result.num_timesteps
    assert summary["final_evaluation"]["step"] == result.num_timesteps
    assert any(line.startswith("[train] step") for line in lines)
    assert any(line.startswith("[eval]") for line in lines)


def test_train_on_a_vecenv_with_the_correspondence_reward(tmp_path: Path) -> None:
    """The in-process factory: 2 SimCore envs in a DummyVecEnv, combined reward; the logs keep the
    three returns apart and combined = 0.5 env + 0.5 corr per episode."""
    config = TrainConfig(
        out_dir=str(tmp_path / "run"), reward_mode="combined", expert_bag=str(BAG), n_envs=2, **TINY
    )
    result = train(config, make_env_factory(config), make_eval_env=make_eval_env_factory(config), log=None)
    assert result.num_timesteps >= 384
    episodes = _rows(tmp_path / "run" / "episodes.csv")
    assert episodes
    for r in episodes:
        env_ret, corr_ret, train_ret = (
            float(r["env_return"]),
            float(r["corr_return"]),
            float(r["train_return"]),
        )
        assert train_ret == pytest.approx(0.5 * env_ret + 0.5 * corr_ret, rel=1e-5, abs=1e-4)
        assert 0 < corr_ret <= int(r["length"])
    # Evaluation scores the environment's own return, not the combined one.
    final = result.final
    assert final is not None and final.mean_return > final.mean_length * 5


def test_finished_run_is_not_redone_and_settings_must_match(tmp_path: Path) -> None:
    config = TrainConfig(out_dir=str(tmp_path / "run"), **TINY)
    first = train(config, lambda: gym.make("InvertedDoublePendulum-v5"), log=None)
    lines: list[str] = []
    again = train(config, lambda: gym.make("InvertedDoublePendulum-v5"), log=lines.append)
    assert again.num_timesteps == first.num_timesteps and "already finished" in lines[0]
    other = TrainConfig(out_dir=str(tmp_path / "run"), **{**TINY, "seed": 1})
    with pytest.raises(ResumeError, match="seed: saved 0, now 1"):
        train(other, lambda: gym.make("InvertedDoublePendulum-v5"), log=None)


def test_config_validation_names_the_setting() -> None:
    with pytest.raises(ConfigError, match="reward_mode 'bc'"):
        TrainConfig(reward_mode="bc").validate()
    with pytest.raises(ConfigError, match="needs an expert demonstration"):
        TrainConfig(reward_mode="combined").validate()
    with pytest.raises(ConfigError, match="total_timesteps must be > 0"):
        TrainConfig(total_timesteps=0).validate()
    with pytest.raises(ConfigError, match="unknown training settings"):
        TrainConfig.from_dict({"learning_rte": 1e-3})
    assert TrainConfig.from_dict(TrainConfig(net_arch=(64, 64)).to_dict()) == TrainConfig(net_arch=(64, 64))


def test_evaluate_counts_full_episodes_and_time() -> None:
    """A policy that does nothing falls within a second; the record says so on the env's return."""
    env = SimCoreEnv("InvertedDoublePendulum-v5")
    record = evaluate(lambda obs: np.zeros(1), env, n_episodes=3, seed=100, step=7)
    assert record.step == 7 and record.episodes == 3 and record.full_episodes == 0
    assert 0 < record.mean_length < 100
    assert record.mean_time_balanced_s == pytest.approx(record.mean_length * env.dt)
    again = evaluate(lambda obs: np.zeros(1), env, n_episodes=3, seed=100, step=7)
    assert again.mean_return == record.mean_return  # the same seeded episodes every time
    short = SimCoreEnv("InvertedDoublePendulum-v5", max_episode_steps=3)
    full = evaluate(lambda obs: np.zeros(1), short, n_episodes=2, seed=0, step=0)
    assert full.full_episodes == 2 and full.mean_length == 3


def test_a_vecenv_factory_is_used_as_it_is(tmp_path: Path) -> None:
    config = TrainConfig(out_dir=str(tmp_path / "run"), normalize=False, **TINY)
    built: list[DummyVecEnv] = []

    def factory() -> DummyVecEnv:
        venv = DummyVecEnv([lambda: gym.make("InvertedDoublePendulum-v5")] * 3)
        built.append(venv)
        return venv

    result = train(config, factory, log=None)
    assert len(built) == 1 and result.num_timesteps % (3 * 64) == 0
    assert not (tmp_path / "run" / "policy_vecnormalize.pkl").exists()


def test_bad_expert_robot_is_a_clear_error_and_writes_nothing(tmp_path: Path) -> None:
    config = TrainConfig(
        out_dir=str(tmp_path / "run"),
        reward_mode="combined",
        expert_bag=str(BAG),
        expert_robot="nosuch",
        **TINY,
    )
    with pytest.raises(ConfigError, match="expert 'nosuch'"):
        train(config, make_env_factory(config), log=None)
    assert not (tmp_path / "run" / "config.json").exists()


def test_a_subprocvecenv_steps_exactly_as_the_dummyvecenv() -> None:
    """`make_env_factory(subproc=True)`, `c4il bench-graph --subproc`'s baseline: each worker builds its
    own correspondence, and the same seeds and actions give the same observations and rewards."""
    config = TrainConfig(reward_mode="combined", expert_bag=str(BAG), n_envs=2)
    dummy, sub = make_env_factory(config)(), make_env_factory(config, subproc=True)()
    try:
        assert type(sub).__name__ == "SubprocVecEnv" and sub.num_envs == 2
        dummy.seed(3)
        sub.seed(3)
        assert np.array_equal(dummy.reset(), sub.reset())
        rng = np.random.default_rng(0)
        corr = []
        for _ in range(40):  # episodes end and reset within these steps
            action = rng.uniform(-1, 1, (2, 1))
            (o1, r1, d1, i1), (o2, r2, d2, i2) = dummy.step(action), sub.step(action)
            # DummyVecEnv keeps rewards as float32, SubprocVecEnv as the workers' float64.
            assert (
                np.array_equal(o1, o2) and np.array_equal(r1, r2.astype(r1.dtype)) and np.array_equal(d1, d2)
            )
            assert [i["r_corr"] for i in i1] == [i["r_corr"] for i in i2]
            corr += [i["r_corr"] for i in i1]
        assert len(set(corr)) > 10  # the bodies move: rewards differ
    finally:
        dummy.close()
        sub.close()


def test_an_interrupt_swallowed_before_training_still_stops_it(tmp_path: Path) -> None:
    """A Ctrl-C whose KeyboardInterrupt something caught (a finaliser, a library's catch-all) still
    stops training at its first step, and the run folder stays one to resume."""
    import os
    import signal

    from c4il_learner import cli

    previous = signal.getsignal(signal.SIGINT)
    cli.watch_interrupts()
    try:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(100):  # the handler runs between bytecodes of this thread
                pass
        except KeyboardInterrupt:
            pass  # swallowed, as a library's `except BaseException: pass` would
        assert cli.interrupted()
        config = TrainConfig(out_dir=str(tmp_path / "run"), **TINY)
        with pytest.raises(KeyboardInterrupt):
            train(config, lambda: gym.make("InvertedDoublePendulum-v5"), log=None)
        assert not (tmp_path / "run" / "summary.json").exists()
        assert (tmp_path / "run" / "config.json").is_file()
    finally:
        signal.signal(signal.SIGINT, previous)
        cli._INTERRUPTED.clear()
    # Without an interrupt the same run trains to its end.
    assert train(config, lambda: gym.make("InvertedDoublePendulum-v5"), log=None).num_timesteps >= 384
