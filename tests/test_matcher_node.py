"""matcher_node as a real process over DDS, with a real sim_node and bag_player where it matters.

- lock-step: sim_node (learner, InvertedDoublePendulum-v5) + bag_player (the shipped expert bag)
  + matcher_node: every learner step of a scripted action sequence gets exactly one reward, in
  order, with its ids, equal to the core library's reward of that step's state and the expert
  sample the bag holds for it;
- live mode (a robot: no steps, latest expert sample, best-effort joint states): shuffled joint
  order, an extra joint and NaN efforts give the ordered case's reward; a sample missing a joint is
  skipped and counted (diagnostics);
- the latched correspondence reaches a subscriber that starts after the matcher; a change of a
  matching parameter re-solves and republishes it;
- bad input: an unparsable URDF, a robot_description that never arrives, out-of-range or invalid
  parameters (at start and at run time);
- ROS QoS overrides: ``qos_overrides./expert/joint_states.subscription.reliability`` turns the
  expert subscription best effort on top of ``joint_state_qos``'s default.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from c4il_msgs.msg import Action, Correspondence, CorrespondenceReward, StepResult
from c4il_msgs.srv import Reset
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from c4il_matcher.body.robots import load_robot, robot_description
from c4il_matcher.matching.presets import PRESETS
from c4il_matcher.node.matcher_node import LATCHED_QOS
from c4il_matcher.node.qos import RELIABLE_QOS
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_sim.demonstrations.bags import read_demonstration
from c4il_sim.demonstrations.playback import lockstep_sample
from ros_procs import NodeProcess, RosClient, ros_client, start_node

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parent.parent / "bags" / "inverted_pendulum_expert"
LEARNER_ENV = "InvertedDoublePendulum-v5"
EPISODE_STEPS = 12
# These tests pin the node's mechanics on the thesis' setting (its pairs and distances are worked out
# by hand); the default preset on real robots is tests/test_matcher_node_real_robots.py.
FAST = {"status_period": 0.1, "log_period": 1.0, "preset": "thesis"}
LEARNER_JOINTS = ["slider", "hinge", "hinge2"]
EXPERT_JOINTS = ["slider", "hinge"]


@pytest.fixture(scope="module")
def model() -> CorrespondenceModel:
    """The model the node builds with the parameters of these tests, built here by the core library."""
    return CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), PRESETS["thesis"]
    )


def ns_of(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class Diagnostics:
    """The matcher's /diagnostics, as {status name suffix: {key: value}}."""

    def __init__(self, client: RosClient) -> None:
        self.latest: dict[str, dict[str, str]] = {}
        client.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 10)

    def _on(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("matcher_node: "):
                values = {kv.key: kv.value for kv in status.values}
                self.latest[status.name.removeprefix("matcher_node: ").split(" ")[0]] = values

    def get(self, role: str, key: str) -> int:
        return int(self.latest.get(role, {}).get(key, "-1"))


# -- lock-step: sim_node + bag_player + matcher_node ------------------------------------------


def test_lockstep_every_learner_step_gets_exactly_its_reward(model: CorrespondenceModel) -> None:
    demo = read_demonstration(BAG)
    lengths = [len(e) for e in demo.episodes]
    sim_params = {"env_id": LEARNER_ENV, "mode": "lockstep", "seed": 0, "max_episode_steps": EPISODE_STEPS}
    with (
        start_node("bag_player", params={"bag": str(BAG), "mode": "lockstep"}) as bag,
        start_node("sim_node", ns="/learner", params=sim_params) as sim,
        start_node("matcher_node", params=FAST) as matcher,
        ros_client("matcher_probe") as client,
    ):
        node = client.node
        steps: list[StepResult] = []
        learner: dict[int, JointState] = {}
        rewards: list[CorrespondenceReward] = []
        node.create_subscription(StepResult, "/learner/step_result", steps.append, RELIABLE_QOS)
        node.create_subscription(
            JointState,
            "/learner/joint_states",
            lambda m: learner.__setitem__(ns_of(m.header.stamp), m),
            RELIABLE_QOS,
        )
        reward_sub = node.create_subscription(
            CorrespondenceReward, "/correspondence/reward", rewards.append, RELIABLE_QOS
        )
        action_pub = node.create_publisher(Action, "/learner/action", RELIABLE_QOS)
        reset = node.create_client(Reset, "/learner/reset")
        diagnostics = Diagnostics(client)
        client.wait_matched(reward_sub, "matcher_node's reward", proc=matcher)
        client.wait_matched(action_pub, "sim_node's action", proc=sim)

        first = 0

        def answered(n: int) -> Callable[[], bool]:
            # The reward and the StepResult come from two processes: wait for both, never assume
            # that one arriving means the other has (the next action is built from the StepResult).
            return lambda: len(rewards) - first >= n and len(steps) >= n

        def reset_episode(seed: int) -> int:
            response = client.call(reset, Reset.Request(seed=seed), proc=sim)
            assert response.success, response.message
            return int(response.episode_id)

        # Discovery between the three processes takes a while on a loaded machine, and what one
        # of them sends before it is matched is lost: reset until step 0 of an episode comes back
        # as a reward, then the graph is connected and every later step must be answered.
        # (This probe's own step_result subscription is matched on its own, so wait for both.)
        deadline = time.monotonic() + 60.0

        def connected(episode: int) -> bool:
            return any((r.episode_id, r.step_id) == (episode, 0) for r in rewards) and any(
                (s.episode_id, s.step_id) == (episode, 0) for s in steps
            )

        while True:
            episode = reset_episode(seed=100)
            until = time.monotonic() + 1.0
            while time.monotonic() < until and not connected(episode):
                client.executor.spin_once(timeout_sec=0.01)
            if connected(episode):
                break
            assert time.monotonic() < deadline, f"no reward for a step 0 within 60 s:\n{matcher.output()}"
        # From here on every reward must be the answer to the next step.
        first = next(i for i, r in enumerate(rewards) if (r.episode_id, r.step_id) == (episode, 0))
        steps[:] = [s for s in steps if (s.episode_id, s.step_id) == (episode, 0)][-1:]  # step 0

        # A scripted action sequence over several episodes (each ends by falling or after
        # EPISODE_STEPS steps), every step answered before the next is sent.
        script = [math.sin(0.7 * k) for k in range(40)]
        expected: list[tuple[int, int]] = [(episode, 0)]
        for k, a in enumerate(script):
            if steps[-1].terminated or steps[-1].truncated:
                expected.append((reset_episode(seed=k), 0))
                client.spin_until(answered(len(expected)), 20.0, "reward of step 0", matcher)
            last = steps[-1]
            action_pub.publish(Action(episode_id=last.episode_id, step_id=last.step_id, data=[a]))
            expected.append((last.episode_id, last.step_id + 1))
            client.spin_until(answered(len(expected)), 20.0, f"reward of action {k}", matcher)
        # Nothing more is on its way: the matcher's own count holds still for half a second, and
        # counts every reward received (it may count more: rewards of the warm-up published before
        # it had discovered this subscriber).
        quiet = {"value": -1, "since": time.monotonic()}

        def settled() -> bool:
            value = diagnostics.get("reward", "published")
            if value != quiet["value"]:
                quiet.update(value=value, since=time.monotonic())
            return value >= len(rewards) and time.monotonic() - quiet["since"] > 0.5

        client.spin_until(settled, 20.0, "the matcher's reward count to settle")
        answers = rewards[first:]
        assert [(r.episode_id, r.step_id) for r in answers] == expected
        assert [(s.episode_id, s.step_id) for s in steps] == expected
        assert len({ep for ep, _ in expected}) >= 3, "the script should span several episodes"

        for r, s in zip(answers, steps, strict=True):
            assert r.header.stamp == s.header.stamp
            q_l = np.asarray(learner[ns_of(s.header.stamp)].position)
            position, index = lockstep_sample(lengths, int(s.episode_index), int(s.step_id))
            q_e = demo.episodes[position].positions[index]
            assert r.reward == pytest.approx(model.reward(q_l, q_e), rel=1e-12, abs=1e-15)
            assert r.distance == pytest.approx(model.distance(q_l, q_e), rel=1e-12, abs=1e-15)
            assert (r.expert_episode, r.expert_sample) == (demo.episodes[position].index, index)
        # the learner does move: the rewards are not all the same
        assert np.ptp([r.reward for r in answers]) > 1e-3
        assert diagnostics.get("learner", "skipped") == 0 and diagnostics.get("reward", "dropped") == 0
        for proc in (bag, sim, matcher):
            assert proc.alive(), proc.output()


# -- live mode: a robot's joint states --------------------------------------------------------


def joint_state(
    stamp_ns: int, names: list[str], positions: list[float], efforts: list[float] | None = None
) -> JointState:
    msg = JointState()
    msg.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    msg.name = names
    msg.position = positions
    if efforts is not None:
        msg.velocity = [math.nan] * len(names)
        msg.effort = efforts
    return msg


def test_live_mode_takes_joints_by_name_and_skips_incomplete_samples(model: CorrespondenceModel) -> None:
    params = {**FAST, "alignment": "latest", "learner_step_topic": "", "joint_state_qos": "sensor_data"}
    # The robot's topic is remapped: remapping works on the absolute default name.
    remap = ("-r", "/learner/joint_states:=/robot/joint_states")
    with start_node("matcher_node", *remap, params=params) as matcher, ros_client("live_probe") as client:
        node = client.node
        rewards: list[CorrespondenceReward] = []
        reward_sub = node.create_subscription(
            CorrespondenceReward, "/correspondence/reward", rewards.append, RELIABLE_QOS
        )
        # best effort, as many robot drivers publish
        expert_pub = node.create_publisher(JointState, "/expert/joint_states", qos_profile_sensor_data)
        robot_pub = node.create_publisher(JointState, "/robot/joint_states", qos_profile_sensor_data)
        diagnostics = Diagnostics(client)
        for endpoint, what in ((reward_sub, "reward"), (expert_pub, "expert"), (robot_pub, "robot")):
            client.wait_matched(endpoint, what, proc=matcher)

        def deliver(pub: Any, msg: JointState, role: str) -> None:
            # Best effort may lose a message (it never duplicates one): send until it is counted.
            before = diagnostics.get(role, "received")
            for _ in range(20):
                pub.publish(msg)
                until = time.monotonic() + 0.5
                while time.monotonic() < until and diagnostics.get(role, "received") == before:
                    client.executor.spin_once(timeout_sec=0.01)
                if diagnostics.get(role, "received") > before:
                    return
            raise AssertionError(f"{role} sample never counted; matcher output:\n{matcher.output()}")

        client.spin_until(lambda: "learner" in diagnostics.latest, 20.0, "the matcher's diagnostics", matcher)
        q_e = [0.05, -0.2]
        deliver(expert_pub, joint_state(1, ["hinge", "slider"], [q_e[1], q_e[0]]), "expert")

        q_l = [0.1, 0.3, -0.4]  # slider, hinge, hinge2
        # Warm-up: a reward published before the matcher has discovered this subscriber is lost,
        # so send a first sample until its reward comes back.
        for _ in range(40):
            deliver(robot_pub, joint_state(5, ["slider", "hinge", "hinge2"], q_l), "learner")
            until = time.monotonic() + 0.5
            while time.monotonic() < until and not rewards:
                client.executor.spin_once(timeout_sec=0.01)
            if rewards:
                break
        assert rewards, f"no reward for the warm-up sample; matcher output:\n{matcher.output()}"

        ordered = joint_state(10, ["slider", "hinge", "hinge2"], q_l)
        shuffled = joint_state(
            20, ["hinge2", "wheel", "slider", "hinge"], [q_l[2], 7.0, q_l[0], q_l[1]], efforts=[math.nan] * 4
        )
        incomplete = joint_state(30, ["slider", "hinge"], q_l[:2])
        nan_position = joint_state(40, ["slider", "hinge", "hinge2"], [0.0, math.nan, 0.0])
        for msg in (ordered, shuffled, incomplete, nan_position):
            deliver(robot_pub, msg, "learner")

        def answer(stamp: int) -> list[CorrespondenceReward]:
            return [r for r in rewards if ns_of(r.header.stamp) == stamp]

        client.spin_until(
            lambda: bool(answer(10) and answer(20)), 20.0, "the rewards of both samples", matcher
        )
        client.spin_until(
            lambda: diagnostics.get("learner", "skipped") == 2, 20.0, "the skips in the diagnostics", matcher
        )
        (a,), (b,) = answer(10), answer(20)
        assert a.reward == b.reward and a.distance == b.distance
        assert a.reward == pytest.approx(model.reward(q_l, q_e), rel=1e-12)
        assert (a.episode_id, a.step_id, a.expert_sample) == (0, 0, 0)
        assert not answer(30) and not answer(40)
        assert diagnostics.get("learner", "skipped.missing_joint") == 1
        assert diagnostics.get("learner", "skipped.non_finite_position") == 1
        # every sample that was not skipped got exactly one reward
        client.spin_until(
            lambda: diagnostics.get("reward", "published") == diagnostics.get("learner", "received") - 2,
            20.0,
            "published == received - skipped",
            matcher,
        )
        assert matcher.alive(), matcher.output()
    assert "missing from JointState on /robot/joint_states" in matcher.output()


def test_nearest_alignment_and_a_best_effort_publisher_on_a_reliable_subscription(
    model: CorrespondenceModel,
) -> None:
    params = {**FAST, "alignment": "nearest", "learner_step_topic": ""}
    with start_node("matcher_node", params=params) as matcher, ros_client("nearest_probe") as client:
        node = client.node
        rewards: list[CorrespondenceReward] = []
        node.create_subscription(CorrespondenceReward, "/correspondence/reward", rewards.append, RELIABLE_QOS)
        expert_pub = node.create_publisher(JointState, "/expert/joint_states", RELIABLE_QOS)
        learner_pub = node.create_publisher(JointState, "/learner/joint_states", RELIABLE_QOS)
        diagnostics = Diagnostics(client)
        for endpoint, what in ((expert_pub, "expert"), (learner_pub, "learner")):
            client.wait_matched(endpoint, what, proc=matcher)
        client.spin_until(lambda: "expert" in diagnostics.latest, 20.0, "the matcher's diagnostics", matcher)
        expert = [[0.0, 0.0], [0.2, -0.3], [-0.1, 0.4]]
        # The first sample until it is counted (samples sent before discovery completes are lost;
        # copies of it all hold the same pose), then the others, which reliable QoS delivers.
        for _ in range(40):
            expert_pub.publish(joint_state(1, EXPERT_JOINTS, expert[0]))
            until = time.monotonic() + 0.5
            while time.monotonic() < until and diagnostics.get("expert", "used") < 1:
                client.executor.spin_once(timeout_sec=0.01)
            if diagnostics.get("expert", "used") >= 1:
                break
        copies = diagnostics.get("expert", "used")
        assert copies >= 1, matcher.output()
        for q in expert[1:]:
            expert_pub.publish(joint_state(2, EXPERT_JOINTS, q))
        client.spin_until(
            lambda: diagnostics.get("expert", "used") == copies + 2, 20.0, "all expert samples", matcher
        )
        q_l = [0.18, -0.25, 0.05]
        for _ in range(40):  # until the matcher has discovered this subscriber
            learner_pub.publish(joint_state(7, LEARNER_JOINTS, q_l))
            until = time.monotonic() + 0.5
            while time.monotonic() < until and not rewards:
                client.executor.spin_once(timeout_sec=0.01)
            if rewards:
                break
        assert rewards, matcher.output()
        distances = [model.distance(q_l, q) for q in expert]
        best = int(np.argmin(distances))
        assert best == 1, "the learner pose is chosen near the second expert sample"
        assert rewards[0].expert_sample == copies  # its index in the (untagged) expert stream
        assert rewards[0].distance == pytest.approx(distances[best], rel=1e-12)

        # A robot driver publishing best effort does not match the default reliable subscription:
        # the matcher says which parameter fixes it.
        node.create_publisher(JointState, "/learner/joint_states", qos_profile_sensor_data)
        client.spin_until(
            lambda: "joint_state_qos:=sensor_data" in matcher.output(), 20.0, "the QoS warning", matcher
        )
        assert matcher.alive(), matcher.output()


# -- the latched correspondence, parameters ---------------------------------------------------


def test_joint_state_qos_takes_ros_qos_overrides() -> None:
    """The expert subscription is reliable (joint_state_qos's default) and, with the ROS override
    ``qos_overrides./expert/joint_states.subscription.reliability:=best_effort``, best effort; the
    learner's, not named by the override, stays reliable."""
    override = {"qos_overrides./expert/joint_states.subscription.reliability": "best_effort"}
    with (
        start_node("matcher_node", ns="/qos_plain", params=FAST) as plain,
        start_node("matcher_node", ns="/qos_override", params={**FAST, **override}) as overridden,
        ros_client("qos_probe") as client,
    ):

        def reliability(topic: str) -> dict[str, ReliabilityPolicy]:
            infos = client.node.get_subscriptions_info_by_topic(topic)
            return {
                i.node_namespace: i.qos_profile.reliability for i in infos if i.node_name == "matcher_node"
            }

        def both_subscribed() -> bool:
            return all(len(reliability(t)) == 2 for t in ("/expert/joint_states", "/learner/joint_states"))

        client.spin_until(both_subscribed, 30.0, "both matchers' joint-state subscriptions", proc=overridden)
        assert plain.alive(), plain.output()
        assert reliability("/expert/joint_states") == {
            "/qos_plain": ReliabilityPolicy.RELIABLE,
            "/qos_override": ReliabilityPolicy.BEST_EFFORT,
        }
        assert reliability("/learner/joint_states") == {
            "/qos_plain": ReliabilityPolicy.RELIABLE,
            "/qos_override": ReliabilityPolicy.RELIABLE,
        }


def receive_matching(client: RosClient, proc: NodeProcess, after: float = 0.0) -> Correspondence:
    got: list[Correspondence] = []
    sub = client.node.create_subscription(Correspondence, "/correspondence/matching", got.append, LATCHED_QOS)
    try:
        client.spin_until(
            lambda: any(ns_of(m.header.stamp) > after * 1e9 for m in got),
            20.0,
            "/correspondence/matching",
            proc,
        )
    finally:
        client.node.destroy_subscription(sub)
    return got[-1]


def set_parameters(client: RosClient, proc: NodeProcess, **values: Any) -> Any:
    """Set ``values`` in one atomic request; returns its SetParametersResult."""
    srv = client.node.create_client(SetParametersAtomically, "/matcher_node/set_parameters_atomically")
    request = SetParametersAtomically.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    )
    return client.call(srv, request, proc=proc).result


def test_correspondence_reaches_a_late_subscriber_and_parameters_are_checked(
    model: CorrespondenceModel,
) -> None:
    with start_node("matcher_node", params=FAST) as matcher, ros_client("late_probe") as client:
        # Start listening only once the matcher has solved and published.
        client.spin_until(lambda: "correspondence (" in matcher.output(), 20.0, "the solve", matcher)
        first = receive_matching(client, matcher)
        corr = model.correspondence
        assert (
            list(first.learner_nodes) == corr.learner_nodes and list(first.expert_nodes) == corr.expert_nodes
        )
        assert [(p.learner_index, p.expert_index) for p in first.pairs] == corr.pairs
        assert {p.learner_index for p in first.pairs} == set(range(len(corr.learner_nodes)))
        assert {p.expert_index for p in first.pairs} == set(range(len(corr.expert_nodes)))
        assert len(first.scores) == len(corr.learner_nodes) * len(corr.expert_nodes)
        assert first.solver == "spectral" and first.solve_seconds > 0.0
        # Each body's frame as the correspondence saw it: A row-major and each axis's cue.
        for side in ("learner", "expert"):
            rotation, cues = model.base_frame(side)
            assert list(getattr(first, f"{side}_frame")) == pytest.approx(rotation.reshape(-1).tolist())
            assert getattr(first, f"{side}_frame_cues") == " ".join(f"{a}={c}" for a, c in cues.items())

        # Rejected, with a reason: out of range (rclpy's range check), invalid for the method,
        # read-only; the node keeps running.
        for values, mentions in (
            ({"tau": -1.0}, "tau"),
            ({"w_rot": 5000.0}, "w_rot"),
            ({"base_offset": [1.0, 2.0]}, "base_offset"),
            ({"learner_reference": [0.0, 0.1]}, "learner reference"),
            ({"solver": "simulated_annealing"}, "solver"),
            ({"alignment": "nearest"}, "read-only"),
        ):
            result = set_parameters(client, matcher, **values)
            assert not result.successful, values
            assert mentions in result.reason, (values, result.reason)

        # Accepted: re-solved and republished (a newer stamp) with the new parameter.
        before = ns_of(first.header.stamp) / 1e9
        result = set_parameters(client, matcher, w_rot=0.0, learner_reference=[0.0, 0.2, -0.2])
        assert result.successful, result.reason
        second = receive_matching(client, matcher, after=before)
        expected = CorrespondenceModel.build(
            model.learner,
            model.expert,
            dataclasses.replace(PRESETS["thesis"], w_rot=0.0, learner_reference=[0.0, 0.2, -0.2]),
        ).correspondence
        assert [(p.learner_index, p.expert_index) for p in second.pairs] == expected.pairs
        np.testing.assert_allclose(second.scores, expected.scores.reshape(-1), rtol=1e-9, atol=1e-12)
        assert not np.allclose(second.scores, first.scores)  # it did re-solve with the new values
        assert matcher.alive(), matcher.output()


# -- bad input at start -----------------------------------------------------------------------


def run_to_exit(*ros_args: str, params: dict[str, Any], timeout: float = 30.0) -> tuple[int, str]:
    with start_node("matcher_node", *ros_args, params=params) as proc:
        code = proc.wait(timeout)
    return code, proc.output()


def test_an_unparsable_urdf_fails_the_start_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    code, output = run_to_exit(params={"learner_robot": str(bad)})
    assert code == 2, output
    assert "cannot start" in output and "broken.urdf" in output and "learner" in output


@pytest.mark.parametrize(
    ("params", "mentions"),
    [
        ({"tau": -1.0}, "tau"),
        ({"alignment": "closest"}, "alignment must be one of"),
        ({"joint_state_qos": "fast"}, "joint_state_qos"),
        ({"base_offset": [0.0, 1.0]}, "base_offset"),
        ({"expert_reference": [0.0, 0.0, 0.0]}, "expert reference"),
        ({"learner_batch_topic": "/learner/step_batch"}, "a learner batch (learner_batch_topic) holds n"),
    ],
)
def test_bad_parameters_fail_the_start_with_a_reason(params: dict[str, Any], mentions: str) -> None:
    code, output = run_to_exit(params=params)
    assert code == 2, output
    assert "cannot start" in output and mentions in output, output


def test_a_robot_description_that_never_arrives_fails_after_the_timeout() -> None:
    code, output = run_to_exit(params={"learner_robot": "topic", "description_timeout": 1.0})
    assert code == 2, output
    # A real robot's robot_state_publisher publishes /robot_description: the learner's default.
    assert "no usable robot_description on /robot_description within 1 s" in output


def test_robot_descriptions_from_topics_and_a_bad_one_named(model: CorrespondenceModel) -> None:
    """Both robots from their robot_description topics (``topic``, and ``''`` as well); a broken
    URDF on one is reported; with no timeout the node waits as long as it takes."""
    params = {**FAST, "learner_robot": "topic", "expert_robot": ""}
    with ros_client("description_probe") as client:
        topics = {"learner": "/robot_description", "expert": "/expert/robot_description"}
        pubs = {
            side: client.node.create_publisher(String, topic, LATCHED_QOS) for side, topic in topics.items()
        }
        # Latched before the matcher exists, as robot_state_publisher does.
        pubs["learner"].publish(String(data=robot_description("inverted_double_pendulum")))
        pubs["expert"].publish(String(data="<robot name='broken'><link name='a'></robot>"))
        with start_node("matcher_node", params=params) as matcher:
            wait_for_output(client, matcher, lambda out: "cannot use the expert URDF" in out, "the rejection")
            pubs["expert"].publish(String(data=robot_description("inverted_pendulum")))
            got = receive_matching(client, matcher)
            assert [(p.learner_index, p.expert_index) for p in got.pairs] == model.correspondence.pairs
            assert matcher.alive(), matcher.output()


def wait_for_output(
    client: RosClient, proc: NodeProcess, predicate: Callable[[str], bool], what: str
) -> None:
    client.spin_until(lambda: predicate(proc.output()), 20.0, what, proc)
