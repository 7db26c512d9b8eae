"""The yardstick of a transfer between bodies: the expert's speed, scaled to the learner's size.

Under dynamic similarity (Froude) a body k times the size moves alike at sqrt(k) times the speed,
so a learner that takes up an expert's gait should travel at

    v_target = v_expert * sqrt(reach_learner / reach_expert)

with each reach as the motion reward measures it (`c4il_matcher.reward.motion.BodyMotion.reach`), the
same that sets the reward's time scale. ``v_expert`` is the demonstration's mean forward speed of
its base: the velocity of a planar base's forward slide (HalfCheetah's ``rootx``, what its
``x_velocity`` measures) or of a free base's ``J_x``, over every recorded sample.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_learner.training.config import TrainConfig


@dataclass(frozen=True)
class TargetSpeed:
    """The expert's speed and both reaches; :attr:`target` is the learner's scaled speed (m/s)."""

    expert_speed: float
    expert_reach: float
    learner_reach: float
    forward_joint: str

    @property
    def scale(self) -> float:
        return math.sqrt(self.learner_reach / self.expert_reach)

    @property
    def target(self) -> float:
        return self.expert_speed * self.scale

    def fraction(self, learner_speed: float) -> float:
        """v_learner / v_target (NaN for an unknown speed)."""
        return learner_speed / self.target if self.target else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "scale": self.scale, "target": self.target}


def _forward_joint(graph: Any) -> str:
    base = graph.base
    if base.kind == "planar":
        return str(base.joints[0])
    if base.kind == "free":
        return f"{base.joints[0]}_x"
    raise ConfigError(f"the expert {graph.name!r} has a fixed base: it does not travel, so no speed to scale")


def target_speed(config: TrainConfig) -> TargetSpeed:
    """The scaled speed of ``config``'s expert demonstration for its learner.

    :raises ExpertDataError: no demonstration, or one without the base's forward velocity.
    :raises ConfigError: a robot cannot be loaded, or the expert has a fixed base.
    """
    from c4il_learner.training.sim_env import match_params
    from c4il_matcher.body.robots import load_robot
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.reward.motion import MotionModel
    from c4il_sim.demonstrations.bags import read_demonstration
    from c4il_sim.errors import SimError

    if not config.expert_bag:
        raise ExpertDataError("no expert demonstration given (expert_bag): no speed to scale")
    try:
        expert_graph = load_robot(config.expert_robot)
        model = MotionModel.build(load_robot(config.learner_robot), expert_graph, match_params(config))
    except MatcherError as exc:
        raise ConfigError(f"cannot measure the bodies' reach: {exc}") from exc
    joint = _forward_joint(expert_graph)
    try:
        demo = read_demonstration(config.expert_bag, topic=config.expert_topic)
    except SimError as exc:
        raise ExpertDataError(f"cannot read the expert demonstration {config.expert_bag}: {exc}") from exc
    if joint not in demo.joint_names:
        raise ExpertDataError(
            f"the expert demonstration {config.expert_bag} has no joint {joint!r} (the base's forward "
            f"motion); it has {list(demo.joint_names)}"
        )
    column = list(demo.joint_names).index(joint)
    if any(e.velocities is None for e in demo.episodes):
        raise ExpertDataError(
            f"the expert demonstration {config.expert_bag} carries no joint velocities: no speed to scale"
        )
    speeds = np.concatenate([np.asarray(e.velocities)[:, column] for e in demo.episodes])
    return TargetSpeed(
        expert_speed=float(np.mean(speeds)),
        expert_reach=float(model.expert.reach),
        learner_reach=float(model.learner.reach),
        forward_joint=joint,
    )
