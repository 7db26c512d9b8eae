"""sim_node as a real process over DDS: lock-step contract, bad input, start-up errors, realtime,
clean shutdown; and divergence through a real in-process SimNode."""

from __future__ import annotations

import json
import signal
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from c4il_msgs.msg import Action, StepResult
from c4il_msgs.srv import Reset
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from c4il_sim.env.core import SimCore
from c4il_sim.nodes.sim_node import STATUS_QOS, STEP_QOS, SimNode
from ros_procs import NodeProcess, RosClient, ros_client, start_node

pytestmark = pytest.mark.ros

ENV = "InvertedDoublePendulum-v5"
EPISODE_STEPS = 25


@dataclass
class Probe:
    """The test side of one sim_node: what it received, and the endpoints it talks through."""

    client: RosClient
    proc: NodeProcess | None  # None for a node in this process
    ns: str
    steps: list[Any] = field(default_factory=list)
    joints: list[Any] = field(default_factory=list)
    status: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        node = self.client.node
        self.step_sub = node.create_subscription(
            StepResult, f"{self.ns}/step_result", self.steps.append, STEP_QOS
        )
        self.joint_sub = node.create_subscription(
            JointState, f"{self.ns}/joint_states", self.joints.append, STEP_QOS
        )
        self.status_sub = node.create_subscription(
            String, f"{self.ns}/sim_node/status", lambda m: self.status.append(json.loads(m.data)), STATUS_QOS
        )
        self.action_pub = node.create_publisher(Action, f"{self.ns}/action", STEP_QOS)
        self.reset_client = node.create_client(Reset, f"{self.ns}/reset")

    def wait_connected(self) -> None:
        for endpoint, what in (
            (self.step_sub, "step_result"),
            (self.joint_sub, "joint_states"),
            (self.action_pub, "action"),
        ):
            self.client.wait_matched(endpoint, f"{self.ns}/{what}", proc=self.proc)

    def reset(self, seed: int) -> Any:
        response = self.client.call(self.reset_client, Reset.Request(seed=seed), proc=self.proc)
        assert response.success, response.message
        return response

    def reset_and_sync(self, seed: int) -> Any:
        """Reset, wait for the new episode's step-0 StepResult and its JointState, then forget all
        earlier messages: afterwards ``steps[0]`` and ``joints[0]`` are step 0 of the new episode."""
        response = self.reset(seed)
        ep = response.episode_id

        def first() -> Any:
            return next((m for m in self.steps if (m.episode_id, m.step_id) == (ep, 0)), None)

        def synced() -> bool:
            sr = first()
            return sr is not None and any(j.header.stamp == sr.header.stamp for j in self.joints)

        self.client.spin_until(synced, 20.0, f"step 0 of episode {ep}", self.proc)
        sr = first()
        self.steps[:] = self.steps[self.steps.index(sr) :]
        self.joints[:] = self.joints[[j.header.stamp for j in self.joints].index(sr.header.stamp) :]
        return response

    def send(self, episode_id: int, step_id: int, data: Any) -> None:
        msg = Action(episode_id=episode_id, step_id=step_id)
        msg.data = [float(x) for x in data]
        msg.header.stamp = self.client.node.get_clock().now().to_msg()
        self.action_pub.publish(msg)

    def wait_steps(self, n: int, what: str) -> None:
        self.client.spin_until(
            lambda: len(self.steps) >= n and len(self.joints) >= n, 20.0, what, proc=self.proc
        )

    def latest_status(self, predicate: Any, what: str) -> dict[str, Any]:
        self.client.spin_until(
            lambda: bool(self.status) and predicate(self.status[-1]), 20.0, what, self.proc
        )
        return self.status[-1]


@pytest.fixture(scope="module")
def lockstep() -> Iterator[Probe]:
    params = {"env_id": ENV, "mode": "lockstep", "max_episode_steps": EPISODE_STEPS, "status_period": 0.1}
    with start_node("sim_node", ns="/t1", params=params) as proc, ros_client("sim_probe") as client:
        probe = Probe(client, proc, "/t1")
        probe.wait_connected()
        yield probe
        assert proc.alive(), f"sim_node died:\n{proc.output()}"


def test_lockstep_answers_each_action_once_in_order(lockstep: Probe) -> None:
    p = lockstep
    response = p.reset_and_sync(seed=3)
    ep = response.episode_id
    assert [m.step_id for m in p.steps] == [0] and len(p.joints) == 1

    reference = SimCore(ENV, max_episode_steps=EPISODE_STEPS)
    obs = reference.reset(seed=3)
    np.testing.assert_array_equal(np.asarray(response.observation), obs)
    rng = np.random.default_rng(0)
    t = 0
    while not reference.done:
        action = rng.uniform(-0.3, 0.3, reference.action_dim)
        p.send(ep, t, action)
        t += 1
        p.wait_steps(t + 1, f"StepResult of step {t}")
        expected = reference.step(action)
        sr, js = p.steps[t], p.joints[t]
        assert (sr.episode_id, sr.step_id) == (ep, t)
        np.testing.assert_array_equal(np.asarray(sr.observation), expected.observation)
        assert sr.reward == expected.reward
        assert (sr.terminated, sr.truncated) == (expected.terminated, expected.truncated)
        assert js.header.stamp == sr.header.stamp
        assert list(js.name) == reference.joint_names
        assert js.header.frame_id == f"episode_{ep}"  # episode boundaries survive `ros2 bag record`
        np.testing.assert_array_equal(np.asarray(js.position), reference.joint_positions())
        np.testing.assert_array_equal(np.asarray(js.velocity), reference.joint_velocities())
    assert p.steps[-1].terminated or p.steps[-1].truncated
    # Exactly one StepResult and one JointState per action, in order, stamps strictly increasing.
    assert [m.step_id for m in p.steps] == list(range(t + 1))
    assert len(p.joints) == t + 1
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in p.steps]
    assert stamps == sorted(set(stamps))

    # The episode is over: the next action is refused until a reset.
    p.send(ep, t, np.zeros(1))
    status = p.latest_status(lambda s: s["rejected"].get("episode_over", 0) >= 1, "episode_over rejection")
    assert status["waiting_for_reset"] is True
    assert p.reset(seed=4).episode_id == ep + 1


def test_bad_actions_are_rejected_and_counted(lockstep: Probe) -> None:
    p = lockstep
    ep = p.reset_and_sync(seed=5).episode_id
    before = p.latest_status(lambda s: s["episode_id"] == ep, "status of the new episode")["rejected"]
    p.steps.clear()
    p.joints.clear()

    p.send(ep, 0, [0.0, 0.0])  # wrong length
    p.send(ep, 0, [])  # wrong length
    p.send(ep, 0, [float("nan")])  # NaN
    p.send(ep, 0, [float("inf")])  # inf
    p.send(ep, 7, [0.0])  # a future step
    p.send(ep - 1, 0, [0.0])  # the previous episode
    p.send(ep, 0, [0.1])  # the one good action
    p.send(ep, 0, [0.1])  # its duplicate: never a second step; its result is published again
    p.send(ep, 1, [0.2])  # good again
    p.wait_steps(3, "the results of the two good actions, one of them twice")

    status = p.latest_status(lambda s: s["rejected_total"] >= sum(before.values()) + 6, "rejection counters")
    rejected = {k: v - before.get(k, 0) for k, v in status["rejected"].items() if v != before.get(k, 0)}
    assert rejected == {"wrong_length": 2, "non_finite": 2, "stale_ids": 2}
    assert status["republished"] >= 1 and status["steps"] >= 2
    assert [(m.episode_id, m.step_id) for m in p.steps] == [(ep, 1), (ep, 1), (ep, 2)]
    assert p.steps[0].header.stamp == p.steps[1].header.stamp  # the same step, not a new one
    assert len(p.joints) == 3
    for m in p.steps:
        assert np.isfinite(np.asarray(m.observation)).all()
    assert p.proc is not None
    output = p.proc.output()
    for reason in ("wrong_length", "non_finite", "stale_ids"):
        assert f"action rejected ({reason})" in output
    assert p.proc.alive()


def _failing_start(params: dict[str, Any]) -> tuple[int, str]:
    with start_node("sim_node", ns="/bad", params=params) as proc:
        code = proc.wait(timeout=60)
    return code, proc.output()


def test_unknown_env_id_fails_at_start() -> None:
    code, output = _failing_start({"env_id": "Nope-v0"})
    assert code != 0
    assert "unknown env_id 'Nope-v0'" in output and "InvertedPendulum-v5" in output
    assert "Traceback" not in output


def test_missing_policy_file_fails_at_start(tmp_path: Path) -> None:
    missing = tmp_path / "no_such_policy.zip"
    code, output = _failing_start(
        {"env_id": "InvertedPendulum-v5", "mode": "realtime", "policy": str(missing)}
    )
    assert code != 0
    assert "policy file not found" in output and "no_such_policy.zip" in output
    assert "Traceback" not in output


def test_out_of_range_parameter_fails_at_start() -> None:
    code, output = _failing_start({"realtime_factor": 1000.0})
    assert code != 0 and "realtime_factor" in output and "Traceback" not in output


def _offered_reliability(client: RosClient, topic: str, proc: NodeProcess) -> list[ReliabilityPolicy]:
    """The reliability each publisher of ``topic`` offers, as the ROS graph reports it."""
    node = client.node
    client.spin_until(
        lambda: bool(node.get_publishers_info_by_topic(topic)), 30.0, f"a publisher of {topic}", proc
    )
    return [info.qos_profile.reliability for info in node.get_publishers_info_by_topic(topic)]


def test_joint_states_qos_is_overridable_the_ros_way() -> None:
    """``qos_overrides./<ns>/joint_states.publisher.reliability`` retunes joint_states; without it the
    publisher offers its default (reliable); step_result, a lock-step protocol topic, stays reliable."""
    override = {"qos_overrides./qos_be/joint_states.publisher.reliability": "best_effort"}
    with (
        start_node("sim_node", ns="/qos_default") as default,
        start_node("sim_node", ns="/qos_be", params=override) as retuned,
        ros_client("qos_probe") as client,
    ):
        assert _offered_reliability(client, "/qos_default/joint_states", default) == [
            ReliabilityPolicy.RELIABLE
        ]
        assert _offered_reliability(client, "/qos_be/joint_states", retuned) == [
            ReliabilityPolicy.BEST_EFFORT
        ]
        assert _offered_reliability(client, "/qos_be/step_result", retuned) == [ReliabilityPolicy.RELIABLE]
        assert default.alive() and retuned.alive()


@pytest.fixture(scope="module")
def untrained_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    with SimCore("InvertedPendulum-v5") as core:
        path = tmp_path_factory.mktemp("sim_node_policy") / "ppo.zip"
        PPO("MlpPolicy", core.env, n_steps=64, batch_size=32, seed=0, device="cpu").save(path)
    return path


@pytest.mark.parametrize("with_policy", [False, True], ids=["held-action", "policy"])
def test_realtime_steps_by_itself_resets_and_stops_cleanly(with_policy: bool, untrained_policy: Path) -> None:
    params: dict[str, Any] = {
        "env_id": "InvertedPendulum-v5",
        "mode": "realtime",
        "realtime_factor": 20.0,
        "max_episode_steps": 15,
        "status_period": 0.1,
    }
    if with_policy:
        params["policy"] = str(untrained_policy)
    with start_node("sim_node", ns="/rt", params=params) as proc, ros_client("rt_probe") as client:
        p = Probe(client, proc, "/rt")
        sensor: list[JointState] = []  # a best-effort (sensor-data) subscriber matches too
        sensor_sub = client.node.create_subscription(
            JointState, "/rt/joint_states", sensor.append, qos_profile_sensor_data
        )
        p.wait_connected()
        client.wait_matched(sensor_sub, "joint_states with sensor-data QoS", proc=proc)
        p.send(0, 0, [0.5])  # ids are not checked in realtime; rejected only when a policy drives
        client.spin_until(lambda: len({m.episode_id for m in p.steps}) >= 3, 30.0, "three episodes", proc)
        by_episode: dict[int, list[int]] = {}
        for m in p.steps:
            by_episode.setdefault(m.episode_id, []).append(m.step_id)
            assert np.isfinite(np.asarray(m.observation)).all()
        episodes = sorted(by_episode)
        assert episodes == list(range(episodes[0], episodes[0] + len(episodes)))
        for ep in episodes[1:-1]:  # complete episodes: reset, then consecutive steps to the end
            ids = by_episode[ep]
            assert ids == list(range(len(ids))) and ids[0] == 0
            last = next(m for m in p.steps if m.episode_id == ep and m.step_id == ids[-1])
            assert last.terminated or last.truncated
        client.spin_until(lambda: len(sensor) >= 5, 10.0, "joint states on the sensor-data subscriber", proc)
        status = p.latest_status(lambda s: s["actions_received"] >= 1, "the action to be counted")
        if with_policy:
            assert status["rejected"] == {"policy_driven": 1}
        else:
            assert status["actions_accepted"] == 1 and status["rejected"] == {}
        if not with_policy:  # parameters: realtime_factor may change, within its range; env_id is read-only
            params_client = AsyncParameterClient(client.node, "/rt/sim_node")
            client.spin_until(params_client.services_are_ready, 20.0, "parameter services", proc)
            for parameter, ok in (
                (Parameter("realtime_factor", value=30.0), True),
                (Parameter("realtime_factor", value=500.0), False),
                (Parameter("env_id", value="Ant-v5"), False),
            ):
                future = params_client.set_parameters([parameter])
                client.spin_until(future.done, 20.0, f"setting {parameter.name}", proc)
                assert future.result().results[0].successful is ok, (parameter.name, parameter.value)
        sig = signal.SIGTERM if with_policy else signal.SIGINT
        assert proc.stop(sig) == 0, proc.output()
    assert "Traceback" not in proc.output()


def test_a_reset_robot_starts_from_zero_commands_one_period_after_step_0() -> None:
    """sim_node as a robot (realtime, command_topic): the command held at a reset does not carry
    into the new episode, and its first step waits one period, so a controller answers step 0."""
    params = {
        "env_id": ENV,
        "mode": "realtime",
        "realtime_factor": 0.5,
        "seed": 0,
        "command_topic": "/bot/commands",
    }
    period = 0.05 / 0.5
    steps: dict[int, list[StepResult]] = {}
    with start_node("sim_node", ns="/bot", params=params) as proc, ros_client("reset_probe") as client:
        client.node.create_subscription(
            StepResult, "/bot/step_result", lambda m: steps.setdefault(m.episode_id, []).append(m), STEP_QOS
        )
        commands = client.node.create_publisher(Float64MultiArray, "/bot/commands", 10)
        client.wait_matched(commands, "sim_node's command subscription", proc=proc)
        commands.publish(Float64MultiArray(data=[1.0]))  # held until the reset
        client.spin_until(lambda: sum(map(len, steps.values())) >= 3, 30.0, "steps under the command", proc)
        reset = client.node.create_client(Reset, "/bot/reset")
        episode = int(client.call(reset, Reset.Request(seed=3), proc=proc).episode_id)
        client.spin_until(lambda: len(steps.get(episode, [])) >= 2, 30.0, "the new episode's step 1", proc)
    step0, step1 = steps[episode][:2]
    with SimCore(ENV, seed=3) as core:
        np.testing.assert_array_equal(step0.observation, core.reset(3))
        np.testing.assert_array_equal(step1.observation, core.step(np.zeros(1)).observation)
    with SimCore(ENV, seed=3) as core:  # the held command would have moved it elsewhere
        core.reset(3)
        assert not np.array_equal(step1.observation, core.step(np.ones(1)).observation)
    apart = Time.from_msg(step1.header.stamp) - Time.from_msg(step0.header.stamp)
    assert apart.nanoseconds >= 0.9 * period * 1e9, (
        f"step 1 came {apart.nanoseconds / 1e6:.1f} ms after step 0"
    )


def test_divergence_in_a_running_node_truncates_without_nan() -> None:
    """A real SimNode in this process; divergence injected into its real MuJoCo data."""
    with ros_client("diverge_probe") as client:
        node = SimNode(
            "sim_node",
            context=client.node.context,
            namespace="/div",
            parameter_overrides=[Parameter("env_id", value=ENV)],
        )
        client.executor.add_node(node)
        try:
            p = Probe(client, None, "/div")
            p.wait_connected()
            ep = p.reset_and_sync(seed=0).episode_id
            last_obs = np.asarray(p.steps[-1].observation)
            node.core.env.unwrapped.data.qvel[:] = 1e30
            p.send(ep, 0, [0.0])
            p.client.spin_until(lambda: p.steps[-1].step_id == 1, 10.0, "the diverged step")
            sr = p.steps[-1]
            assert sr.truncated and not sr.terminated
            np.testing.assert_array_equal(np.asarray(sr.observation), last_obs)
            assert np.isfinite(np.asarray(p.joints[-1].position)).all()
            assert node.status()["diverged"] == 1 and node.status()["waiting_for_reset"]
            p.send(ep, 1, [0.0])
            p.client.spin_until(lambda: node.rejected["episode_over"] == 1, 10.0, "episode_over rejection")
            assert p.reset(seed=1).episode_id == ep + 1
        finally:
            client.executor.remove_node(node)
            node.close()
