"""matcher_node with the default preset on real robot descriptions (tests/data/robots): a
JointState from each robot, names shuffled and one extra joint added as ros2_control publishes
them, gets a finite reward, equal to the core library's."""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from c4il_msgs.msg import CorrespondenceReward
from sensor_msgs.msg import JointState

from c4il_matcher.body.robots import load_robot
from c4il_matcher.node.qos import RELIABLE_QOS
from c4il_matcher.reward.model import CorrespondenceModel
from ros_procs import RosClient, ros_client, start_node

pytestmark = pytest.mark.ros

ROBOTS = Path(__file__).resolve().parent / "data" / "robots"
# Every vendored robot appears once as learner and once as expert.
PAIRS = [
    ("go1", "a1"),
    ("a1", "go2"),
    ("go2", "b1"),
    ("b1", "solo12"),
    ("solo12", "anymal_c"),
    ("anymal_c", "anymal_b"),
    ("anymal_b", "go1"),
    ("ur5", "ur3"),
    ("ur3", "panda"),
    ("panda", "ur10"),
    ("ur10", "ur5"),
    ("talos", "g1"),
    ("g1", "erd_human"),
    ("erd_human", "talos_reduced"),
    ("talos_reduced", "talos"),
]


def _state(names: list[str], values: np.ndarray, rng: random.Random) -> JointState:
    order = list(range(len(names)))
    rng.shuffle(order)
    msg = JointState()
    msg.name = [names[i] for i in order] + ["some_gripper_joint"]
    msg.position = [float(values[i]) for i in order] + [0.3]
    msg.velocity = [math.nan] * (len(names) + 1)
    return msg


def _send_until(
    client: RosClient, pub: Any, msg: JointState, done: Callable[[], bool], timeout: float = 20.0
) -> None:
    # Samples sent before discovery completes are lost: send again until the answer comes.
    until = time.monotonic() + timeout
    while time.monotonic() < until and not done():
        pub.publish(msg)
        stop = time.monotonic() + 0.3
        while time.monotonic() < stop and not done():
            client.executor.spin_once(timeout_sec=0.01)


@pytest.mark.parametrize(("learner", "expert"), PAIRS)
def test_a_real_robots_joint_state_gets_a_finite_reward(learner: str, expert: str) -> None:
    learner_urdf, expert_urdf = str(ROBOTS / f"{learner}.urdf"), str(ROBOTS / f"{expert}.urdf")
    params: dict[str, Any] = {
        "learner_robot": learner_urdf,
        "expert_robot": expert_urdf,
        "alignment": "latest",
        "learner_step_topic": "",
        "status_period": 0.2,
    }
    model = CorrespondenceModel.build(load_robot(learner_urdf), load_robot(expert_urdf))
    rng = random.Random(f"{learner}-{expert}")
    q_e = np.array([rng.uniform(-0.5, 0.5) for _ in model.expert.joint_names])
    q_l = np.array([rng.uniform(-0.5, 0.5) for _ in model.learner.joint_names])
    with start_node("matcher_node", params=params) as matcher, ros_client("real_robot_probe") as client:
        rewards: list[CorrespondenceReward] = []
        sub = client.node.create_subscription(
            CorrespondenceReward, "/correspondence/reward", rewards.append, RELIABLE_QOS
        )
        expert_pub = client.node.create_publisher(JointState, "/expert/joint_states", RELIABLE_QOS)
        learner_pub = client.node.create_publisher(JointState, "/learner/joint_states", RELIABLE_QOS)
        for endpoint, what in ((sub, "reward"), (expert_pub, "expert"), (learner_pub, "learner")):
            client.wait_matched(endpoint, what, timeout=30.0, proc=matcher)
        expert_msg = _state(model.expert.joint_names, q_e, rng)
        learner_msg = _state(model.learner.joint_names, q_l, rng)

        def rewarded() -> bool:
            return bool(rewards)

        until = time.monotonic() + 30.0
        while time.monotonic() < until and not rewards:
            expert_pub.publish(expert_msg)
            _send_until(client, learner_pub, learner_msg, rewarded, timeout=1.0)
        assert rewards, matcher.output()
        got = rewards[-1]
        assert math.isfinite(got.reward) and 0.0 < got.reward <= 1.0
        assert got.reward == pytest.approx(model.reward(q_l, q_e), rel=1e-9)
        assert matcher.alive(), matcher.output()
