"""The named experiments of `c4il experiment`: which learner, which expert, which budget, which yardstick.

* ``ip2idp``: the thesis' experiment, a single inverted pendulum teaching a double one
  (InvertedDoublePendulum-v5). Scored by the environment's return and the time balanced.
* ``cheetah2ant``: the thesis' planned next one (sections 4.1.1, 4.1.3, 5.4), a HalfCheetah-v5
  expert teaching an Ant-v5 learner: graphs of different size, topology and dimension.
* ``cheetah2walker``: GWIL's own locomotion pair (cheetah_run -> walker_walk), on Gymnasium's
  HalfCheetah-v5 and Walker2d-v5: the same simulator, bodies and step as the rest of C4IL, and the
  RL Zoo's published PPO levels to hold each learner's own reward against.

The two locomotion pairs share one setting (`_locomotion`): the upright running cheetah's
demonstration (bags/half_cheetah_runner), the ``motion`` preset (base compared base to base, a
reward that carries motion) with the ``window`` alignment, GWIL's fixed-length training episodes
(no early termination, in every mode), the RL Zoo's tuned PPO set of the learner, 1e6 steps and 3
seeds, evaluations every 50,000 steps over 3 episodes (each at most 3,000 steps, 6 % of the
budget) with the environment's own termination. They are scored by the environment's return, the
episode length and the forward velocity (``x_velocity``), also as a fraction of the expert's speed
scaled to the learner (`c4il_learner.experiments.target_speed`), the same for every mode.

Each runs every reward mode of `c4il_learner.training.rewards`: the thesis' three and GWIL's two.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

from c4il_learner.training.ppo_sets import ppo_set_values
from c4il_learner.training.rewards import REWARD_MODES

#: The ant's reference pose: where Ant-v5 settles under zero action (hips 0, each ankle at the end
#: of its range nearest 0). Its zero pose lies outside the ankles' ranges (legs flat on the ground).
ANT_REST_POSE: Final[dict[str, float]] = {
    "hip_1": 0.0,
    "ankle_1": 0.524,
    "hip_2": 0.0,
    "ankle_2": -0.524,
    "hip_3": 0.0,
    "ankle_3": -0.524,
    "hip_4": 0.0,
    "ankle_4": 0.524,
}


def _locomotion(env_id: str, learner_robot: str, **overrides: Any) -> dict[str, Any]:
    """The `TrainConfig` fields of a locomotion transfer from the running cheetah (module docstring)."""
    return {
        "env_id": env_id,
        "expert_robot": "half_cheetah",
        "learner_robot": learner_robot,
        "preset": "motion",
        "alignment": "window",
        "early_termination": False,
        **ppo_set_values("zoo", env_id),
        "eval_every": 50_000,
        "eval_episodes": 3,
        "checkpoint_every": 50_000,
        "progress_every": 25_000,
        **({"match_overrides": overrides} if overrides else {}),
    }


@dataclass(frozen=True)
class ExperimentKind:
    """One named experiment.

    :param name: the subcommand.
    :param title: the heading of its ``results.md``.
    :param expert_bag: the default demonstration.
    :param base_config: `TrainConfig` fields every run shares (the rest are `TrainConfig`'s).
    :param timesteps: default budget per run.
    :param seeds: default number of seeds.
    :param solved_return: an evaluation return that counts as solved (None: no such line).
    :param yardstick: beside the return, ``time_balanced`` (pendulums) or ``forward_velocity``.
    """

    name: str
    title: str
    expert_bag: str
    base_config: dict[str, Any] = field(default_factory=dict)
    timesteps: int = 300_000
    seeds: int = 6
    modes: tuple[str, ...] = REWARD_MODES
    solved_return: float | None = None
    yardstick: str = "time_balanced"


KINDS: Final[dict[str, ExperimentKind]] = {
    "ip2idp": ExperimentKind(
        name="ip2idp",
        title="Double pendulum learner from the single pendulum's demonstration (ip2idp)",
        expert_bag="bags/inverted_pendulum_expert",
        timesteps=300_000,
        seeds=6,
        solved_return=9000.0,
        yardstick="time_balanced",
    ),
    "cheetah2ant": ExperimentKind(
        name="cheetah2ant",
        title="Ant learner from HalfCheetah's demonstration (cheetah2ant)",
        expert_bag="bags/half_cheetah_runner",
        base_config=_locomotion("Ant-v5", "ant", learner_reference=ANT_REST_POSE),
        timesteps=1_000_000,
        seeds=3,
        solved_return=None,
        yardstick="forward_velocity",
    ),
    "cheetah2walker": ExperimentKind(
        name="cheetah2walker",
        title="Walker2d learner from HalfCheetah's demonstration (cheetah2walker, GWIL's pair)",
        expert_bag="bags/half_cheetah_runner",
        base_config=_locomotion("Walker2d-v5", "walker2d"),
        timesteps=1_000_000,
        seeds=3,
        solved_return=None,
        yardstick="forward_velocity",
    ),
}
