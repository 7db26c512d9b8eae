"""Named PPO settings: the thesis' set (the `TrainConfig` defaults) and the RL Zoo's tuned sets for
MuJoCo locomotion, as `TrainConfig` fields.

ROS-free and light. ``c4il train --ppo-set zoo`` (and an experiment's ``ppo_set``) takes the set of
its ``--env``; flags given beside it still win. The RL Zoo's sets (rl-baselines3-zoo,
``hyperparams/ppo.yml``, the tuned MuJoCo entries, for the -v3 environments) are taken as they are
for the -v5 environments, which share their bodies and rewards:

- HalfCheetah, Hopper, Walker2d: tuned sets, 512-step rollouts, 20 or 5 epochs;
  HalfCheetah and Hopper with ``log_std_init=-2, ortho_init=False``, ReLU and [256, 256] networks;
  Walker2d with SB3's default policy ([64, 64], tanh);
- Ant: SB3's PPO defaults with normalisation (the zoo's "mujoco defaults"), on the observation
  the zoo measured them on: Ant-v3's contact forces read zero under MuJoCo 2 (gym issue 1541), so
  the set observes Ant-v5 without them (``contact_forces`` False, 27 numbers). With them (105
  numbers) the same set reached 767 at 1e6 steps here (docs/results/cheetah2ant_expert_start).

Every set normalises observations and rewards (``normalize: true`` in the zoo). Published levels at
1e6 steps (the zoo's benchmark): Ant-v3 2,934 +- 1,271, Walker2d-v3 3,572 +- 808, HalfCheetah-v3
5,819 +- 663, Hopper-v3 2,410 +- 10.
"""

from __future__ import annotations

from typing import Any, Final

from c4il_learner.errors import ConfigError

_ZOO_DEFAULT_NETWORK: Final = {
    "net_arch": (64, 64),
    "activation": "tanh",
    "log_std_init": 0.0,
    "ortho_init": True,
}
_ZOO_LOCOMOTION_NETWORK: Final = {
    "net_arch": (256, 256),
    "activation": "relu",
    "log_std_init": -2.0,
    "ortho_init": False,
}

#: The RL Zoo's PPO set of each environment, as TrainConfig fields.
ZOO_SETS: Final[dict[str, dict[str, Any]]] = {
    "HalfCheetah-v5": {
        "batch_size": 64,
        "n_steps": 512,
        "gamma": 0.98,
        "learning_rate": 2.0633e-05,
        "ent_coef": 0.000401762,
        "clip_range": 0.1,
        "n_epochs": 20,
        "gae_lambda": 0.92,
        "max_grad_norm": 0.8,
        "vf_coef": 0.58096,
        **_ZOO_LOCOMOTION_NETWORK,
    },
    "Hopper-v5": {
        "batch_size": 32,
        "n_steps": 512,
        "gamma": 0.999,
        "learning_rate": 9.80828e-05,
        "ent_coef": 0.00229519,
        "clip_range": 0.2,
        "n_epochs": 5,
        "gae_lambda": 0.99,
        "max_grad_norm": 0.7,
        "vf_coef": 0.835671,
        **_ZOO_LOCOMOTION_NETWORK,
    },
    "Walker2d-v5": {
        "batch_size": 32,
        "n_steps": 512,
        "gamma": 0.99,
        "learning_rate": 5.05041e-05,
        "ent_coef": 0.000585045,
        "clip_range": 0.1,
        "n_epochs": 20,
        "gae_lambda": 0.95,
        "max_grad_norm": 1.0,
        "vf_coef": 0.871923,
        **_ZOO_DEFAULT_NETWORK,
    },
    "Ant-v5": {
        "batch_size": 64,
        "n_steps": 2048,
        "gamma": 0.99,
        "learning_rate": 3e-4,
        "ent_coef": 0.0,
        "clip_range": 0.2,
        "n_epochs": 10,
        "gae_lambda": 0.95,
        "max_grad_norm": 0.5,
        "vf_coef": 0.5,
        **_ZOO_DEFAULT_NETWORK,
        "contact_forces": False,
    },
}

#: Names a ``ppo_set`` may take: ``thesis`` (the TrainConfig defaults) or ``zoo``.
PPO_SETS: Final = ("thesis", "zoo")


def ppo_set_values(name: str, env_id: str) -> dict[str, Any]:
    """The TrainConfig fields of PPO set ``name`` for ``env_id`` (``thesis``: none, the defaults).

    :raises ConfigError: an unknown set, or ``zoo`` for an environment it has no set for.
    """
    if name not in PPO_SETS:
        raise ConfigError(f"ppo_set {name!r} is not one of {list(PPO_SETS)}")
    if name == "thesis":
        return {}
    try:
        values = ZOO_SETS[env_id]
    except KeyError:
        raise ConfigError(
            f"the RL Zoo's PPO sets here cover {sorted(ZOO_SETS)}; {env_id!r} has none (use ppo_set thesis)"
        ) from None
    return {"normalize": True, **values}
