"""policy_node against a robot: a policy trained by `c4il train` on the double pendulum (shipped in
bags/policies/double_pendulum) drives sim_node in real time (dt 0.05 s, commands at 100 Hz)
through a forward command controller's topic, and balances the full 50 s, with a return within
the noise of the same policy evaluated in process; the same with its ONNX export, side by side.
Then its safety on a robot the test plays: it waits for the first joint state, refuses bad ones,
holds (or zeroes) on stale ones and counts all of it on /diagnostics."""

from __future__ import annotations

import math
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pytest
from c4il_msgs.msg import StepResult
from c4il_msgs.srv import Reset
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from c4il_learner import cli
from c4il_learner.deployment.deployed_policy import load_deployed
from c4il_sim.env.core import SimCore
from c4il_sim.nodes.runtime import STEP_QOS
from ros_procs import ros_client, start_node

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "bags" / "policies" / "double_pendulum"
ENV = "InvertedDoublePendulum-v5"
COMMANDS = "/forward_command_controller/commands"
FULL = 1000  # steps of a full episode: 50 s at dt 0.05


@pytest.fixture(scope="module")
def onnx_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("onnx") / "double_pendulum.onnx"
    assert cli.main(["export-policy", str(POLICY), "--onnx", str(out), "--check", "0"]) == 0
    return out


def _in_process_returns(episodes: int = 3) -> list[float]:
    policy, returns = load_deployed(POLICY), []
    for seed in range(episodes):
        core, total = SimCore(ENV, seed=seed), 0.0
        obs = core.reset()
        while True:
            action = policy.act(obs)
            assert action is not None
            out = core.step(action)
            total += out.reward
            if out.terminated or out.truncated:
                break
            obs = out.observation
        core.close()
        returns.append(total)
    return returns


def test_a_trained_policy_balances_the_robot_through_policy_node(onnx_policy: Path) -> None:
    """The SB3 run folder and its ONNX export, each driving a simulator of its own, side by side."""
    reference = _in_process_returns()
    assert min(reference) > 9000, f"the shipped policy should balance in process: {reference}"
    robots = {"sb3": str(POLICY), "onnx": str(onnx_policy)}
    steps: dict[str, dict[int, list[StepResult]]] = {r: {} for r in robots}
    commands: dict[str, list[list[float]]] = {r: [] for r in robots}
    with ExitStack() as stack:
        nodes = []
        for robot, policy in robots.items():
            sim_params = {"env_id": ENV, "mode": "realtime", "realtime_factor": 1.0, "seed": 0,
                          "command_topic": f"/{robot}/commands"}  # fmt: skip
            policy_params = {
                "policy": policy, "joint_states_topic": f"/{robot}/joint_states",
                "command_topic": f"/{robot}/commands", "external_topic": f"/{robot}/external_observation",
                "rate_hz": 100.0,
            }  # fmt: skip
            nodes.append(stack.enter_context(start_node("sim_node", ns=f"/{robot}", params=sim_params)))
            nodes.append(stack.enter_context(start_node("policy_node", params=policy_params)))
        client = stack.enter_context(ros_client())
        for robot in robots:
            mine, sent = steps[robot], commands[robot]
            client.node.create_subscription(
                StepResult,
                f"/{robot}/step_result",
                lambda m, mine=mine: mine.setdefault(m.episode_id, []).append(m),
                STEP_QOS,
            )
            client.node.create_subscription(
                Float64MultiArray, f"/{robot}/commands", lambda m, sent=sent: sent.append(list(m.data)), 10
            )

        def ready() -> bool:
            return all(commands[r] and steps[r] for r in robots)

        client.spin_until(ready, 60, "each policy_node's first command and a step", nodes[1])
        # An episode that starts with the policy in charge: the robot is reset once it commands.
        driven = {}
        for robot in robots:
            reset = client.node.create_client(Reset, f"/{robot}/reset")
            response = client.call(reset, Reset.Request(seed=0), proc=nodes[0])
            assert response.success, response.message
            driven[robot] = int(response.episode_id)

        def over() -> bool:
            ends = [steps[r].get(driven[r], []) for r in robots]
            return all(e and (e[-1].terminated or e[-1].truncated) for e in ends)

        client.spin_until(over, 120, f"episodes {driven} to end", nodes[0])
        for node in nodes:
            assert node.alive(), node.output()
        assert "waiting for the first joint state on /sb3/joint_states" in nodes[1].output()
        logs = {
            robot: nodes[2 * k].output()[-1000:] + nodes[2 * k + 1].output()[-1000:]
            for k, robot in enumerate(robots)
        }
    mean, spread = float(np.mean(reference)), float(np.std(reference))
    for robot in robots:
        episode = steps[robot][driven[robot]]
        said = f"{robot}: episode {driven[robot]} of {sorted(steps[robot])}; its nodes said:\n{logs[robot]}"
        assert [m.step_id for m in episode] == list(range(len(episode))), f"a step unseen; {said}"
        last = episode[-1]
        assert (last.step_id, last.terminated, last.truncated) == (FULL, False, True), f"fell; {said}"
        graph_return = sum(m.reward for m in episode)
        print(f"{robot}: return {graph_return:.1f} through policy_node, in process {mean:.1f} ± {spread:.1f}")
        assert abs(graph_return - mean) <= max(5 * spread, 0.005 * mean), (robot, graph_return, reference)
        assert all(math.isfinite(v) and -1.0 <= v <= 1.0 for c in commands[robot] for v in c)


def _joint_state(client, hinge: float = 0.0) -> JointState:
    msg = JointState(name=["slider", "hinge", "hinge2"], position=[0.0, hinge, 0.0], velocity=[0.0, 0.0, 0.0])
    msg.header.stamp = client.node.get_clock().now().to_msg()
    return msg


@pytest.mark.parametrize("on_stale", ["hold", "zero"])
def test_policy_node_waits_refuses_bad_states_and_holds_on_stale_ones(on_stale: str) -> None:
    params = {
        "policy": str(POLICY), "joint_states_topic": "/fake/joint_states", "external_topic": "/fake/extra",
        "rate_hz": 50.0, "stale_timeout": 0.3, "on_stale": on_stale, "status_period": 0.2,
    }  # fmt: skip
    commands: list[list[float]] = []
    diagnostics: list[dict[str, str]] = []
    with start_node("policy_node", params=params) as node, ros_client() as client:
        states = client.node.create_publisher(JointState, "/fake/joint_states", 10)
        extra = client.node.create_publisher(Float64MultiArray, "/fake/extra", 10)
        client.node.create_subscription(
            Float64MultiArray, COMMANDS, lambda m: commands.append(list(m.data)), 10
        )

        def on_diag(msg: DiagnosticArray) -> None:
            for s in msg.status:
                if s.name.startswith("policy_node"):
                    diagnostics.append({"level": str(s.level[0]), **{kv.key: kv.value for kv in s.values}})

        client.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        client.wait_matched(states, "policy_node's joint state subscription", proc=node)
        client.spin_until(lambda: len(diagnostics) >= 3, 20, "diagnostics", node)
        assert commands == [] and diagnostics[-1]["commands_sent"] == "0", "nothing before the first state"

        def feed(seconds: float, msg_of=lambda: _joint_state(client, 0.05)) -> None:
            end = client.node.get_clock().now().nanoseconds + seconds * 1e9
            while client.node.get_clock().now().nanoseconds < end:
                states.publish(msg_of())
                extra.publish(Float64MultiArray(data=[0.0]))
                client.executor.spin_once(timeout_sec=0.02)

        feed(1.0)
        assert len(commands) > 10 and all(math.isfinite(c[0]) for c in commands)
        fresh = commands[-1]
        # bad states: a NaN, a missing joint; refused, counted, the last good one stays
        nan = _joint_state(client)
        nan.position = [0.0, float("nan"), 0.0]
        missing = JointState(name=["slider", "hinge"], position=[0.0, 0.0], velocity=[0.0, 0.0])
        for bad in (nan, missing):
            states.publish(bad)
        client.spin_until(lambda: int(diagnostics[-1]["refused_states"]) >= 2, 10, "refusals counted", node)
        assert all(math.isfinite(c[0]) for c in commands)
        # stale: nothing more arrives
        seen = len(commands)
        client.spin_until(lambda: int(diagnostics[-1]["stale_ticks"]) > 40, 10, "stale ticks counted", node)
        assert diagnostics[-1]["level"] == "1", "WARN while stale"
        held = commands[seen + 20 :]
        assert held, "commands go on while stale"
        expected = fresh if on_stale == "hold" else [0.0]
        assert all(c == expected for c in held), (held[:3], expected)
        assert (
            f"joint states older than 0.3 s: {'holding' if on_stale == 'hold' else 'commanding zeros'}"
            in (node.output())
        )
        assert "joint state refused" in node.output()
        assert node.alive()


def test_policy_node_will_not_start_without_the_parts_joint_states_lack() -> None:
    with start_node("policy_node", params={"policy": str(POLICY)}) as node:
        assert node.wait(60) == 2
        out = node.output()
    assert "needs what joint states do not carry: constraint force on the cart" in out
    assert "-p external_topic:=TOPIC" in out


def test_trajectory_commands_name_the_controllers_joints() -> None:
    params = {
        "policy": str(POLICY), "joint_states_topic": "/fake2/joint_states", "external_topic": "/fake2/extra",
        "command_type": "trajectory", "command_topic": "/arm_controller/joint_trajectory",
        "command_joints": ["slider"], "rate_hz": 50.0,
    }  # fmt: skip
    got: list[JointTrajectory] = []
    with start_node("policy_node", params=params) as node, ros_client() as client:
        states = client.node.create_publisher(JointState, "/fake2/joint_states", 10)
        extra = client.node.create_publisher(Float64MultiArray, "/fake2/extra", 10)
        client.node.create_subscription(JointTrajectory, "/arm_controller/joint_trajectory", got.append, 10)
        client.wait_matched(states, "policy_node's joint state subscription", proc=node)

        def fed() -> bool:
            # as ros2_control's joint_state_broadcaster publishes: any order, a joint the policy does
            # not read (NaN velocity: no such interface), NaN efforts
            msg = JointState(name=["gripper", "hinge2", "slider", "hinge"], position=[0.3, 0.0, 0.0, 0.05],
                             velocity=[float("nan"), 0.0, 0.0, 0.0], effort=[float("nan")] * 4)  # fmt: skip
            msg.header.stamp = client.node.get_clock().now().to_msg()
            states.publish(msg)
            extra.publish(Float64MultiArray(data=[0.0]))
            return len(got) >= 5

        client.spin_until(fed, 20, "trajectory commands", node)
        assert "joint state refused" not in node.output()
    assert all(list(m.joint_names) == ["slider"] and len(m.points) == 1 for m in got)
    assert all(math.isfinite(m.points[0].positions[0]) and abs(m.points[0].positions[0]) <= 1.0 for m in got)


@pytest.mark.parametrize(
    ("executable", "params", "message"),
    [
        ("policy_node", {"policy": str(POLICY), "external_topic": "/x", "command_joints": ["hinge"]},
         "command_joints ['hinge'] are not the policy's actuated joints ['slider']"),
        ("policy_node", {"policy": str(POLICY), "external_topic": "/x", "on_stale": "brake"},
         "on_stale:=brake: expected one of hold, zero"),
        ("policy_node", {"policy": "NOT_ONNX"}, "as ONNX: "),
        ("policy_node", {"policy": "/no/such/run"}, "no policy at '/no/such/run'"),
        ("sim_node", {"env_id": ENV, "command_topic": COMMANDS},
         "takes a controller's commands, which needs mode:=realtime"),
    ],
)  # fmt: skip
def test_bad_parameters_stop_the_node_with_status_2(
    executable: str, params: dict, message: str, tmp_path: Path
) -> None:
    if params.get("policy") == "NOT_ONNX":
        (tmp_path / "policy.onnx").write_text("not an ONNX file")
        params = {**params, "policy": str(tmp_path / "policy.onnx")}
    with start_node(executable, params=params) as node:
        assert node.wait(60) == 2
        assert message in node.output()


def test_a_policy_that_gives_nan_is_held_and_actions_are_clipped(onnx_policy: Path) -> None:
    from c4il_learner.deployment.deployed_policy import DeployedPolicy
    from c4il_learner.deployment.policy_export import read_metadata

    meta = read_metadata(onnx_policy)
    outputs = iter([np.array([float("nan")]), np.array([7.0]), np.array([-0.25])])
    policy = DeployedPolicy(lambda _obs: next(outputs), meta, onnx_policy)  # a fault injected
    obs = np.zeros(policy.observation_dim)
    assert policy.act(obs) is None
    assert policy.act(obs).tolist() == [1.0]  # type: ignore[union-attr]
    assert policy.act(obs).tolist() == [-0.25]  # type: ignore[union-attr]
