"""The named PPO sets (c4il_learner.training.ppo_sets) and how `c4il train --ppo-set` applies them."""

from __future__ import annotations

import argparse

import pytest
import torch

from c4il_learner.commands.train import config_from_args, configure
from c4il_learner.errors import ConfigError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.core import policy_kwargs_of
from c4il_learner.training.ppo_sets import ZOO_SETS, ppo_set_values


def _config(*argv: str) -> TrainConfig:
    parser = argparse.ArgumentParser()
    configure(parser)
    return config_from_args(parser.parse_args(list(argv)))


def test_zoo_set_of_walker2d_is_the_rl_zoos() -> None:
    c = _config("--env", "Walker2d-v5", "--ppo-set", "zoo")
    assert (c.n_steps, c.batch_size, c.n_epochs, c.gamma, c.gae_lambda, c.clip_range) == (
        512,
        32,
        20,
        0.99,
        0.95,
        0.1,
    )
    assert (c.learning_rate, c.net_arch, c.activation, c.normalize) == (5.05041e-05, (64, 64), "tanh", True)


def test_a_flag_beside_the_set_wins() -> None:
    c = _config("--env", "HalfCheetah-v5", "--ppo-set", "zoo", "--lr", "1e-4")
    assert c.learning_rate == 1e-4 and c.n_steps == 512 and c.log_std_init == -2.0


def test_thesis_set_changes_nothing() -> None:
    assert _config("--ppo-set", "thesis").to_dict() == _config().to_dict()
    assert policy_kwargs_of(TrainConfig()) == {"net_arch": {"pi": [128], "vf": [128]}}


def test_zoo_locomotion_policy_is_relu_with_a_low_initial_spread() -> None:
    c = _config("--env", "HalfCheetah-v5", "--ppo-set", "zoo")
    kwargs = policy_kwargs_of(c)
    assert kwargs["activation_fn"] is torch.nn.ReLU
    assert kwargs["log_std_init"] == -2.0 and kwargs["ortho_init"] is False
    assert kwargs["net_arch"] == {"pi": [256, 256], "vf": [256, 256]}


def test_an_environment_without_a_zoo_set_is_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="InvertedDoublePendulum-v5"):
        ppo_set_values("zoo", "InvertedDoublePendulum-v5")
    with pytest.raises(ConfigError, match="not one of"):
        ppo_set_values("tuned", "Ant-v5")


@pytest.mark.parametrize("env_id", sorted(ZOO_SETS))
def test_every_zoo_set_is_a_valid_config(env_id: str) -> None:
    TrainConfig.from_dict({"env_id": env_id, **ppo_set_values("zoo", env_id)}).validate()


def test_zoo_ant_set_observes_ant_v5_as_the_zoo_measured_ant_v3_without_contact_forces() -> None:
    from c4il_learner.ros.ros_env import _spaces
    from c4il_learner.training.sim_env import make_env_factory, make_eval_env_factory

    c = _config("--env", "Ant-v5", "--ppo-set", "zoo")
    assert c.contact_forces is False
    train_env, eval_env = make_env_factory(c)(), make_eval_env_factory(c)()
    assert train_env.observation_space.shape == eval_env.observation_space.shape == (27,)
    assert _spaces("Ant-v5", c.contact_forces)[0].shape == (27,)  # the node graph's learner
    assert _config("--env", "Ant-v5").contact_forces is True  # Gymnasium's default otherwise
    assert _config("--env", "Ant-v5", "--no-contact-forces").contact_forces is False
