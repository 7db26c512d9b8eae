"""c4il_sim.nodes.runtime: every node under either executor stops on SIGINT promptly and cleanly,
and a node that cannot start says why in one line with exit status 2 (never a traceback).

Real processes: each executable of the graph, started as a user starts it, with ``C4IL_EXECUTOR``
choosing the executor.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState

from c4il_sim.conventions import episode_tag, next_episode_index, parse_episode_tag, stamp_ns, stamp_of
from c4il_sim.nodes.runtime import (
    EXECUTORS,
    STEP_QOS,
    STREAM_QOS,
    descriptor,
    retunable_publisher,
    retunable_subscription,
)
from ros_procs import start_node, wait_for

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
POLICY = Path(__file__).resolve().parents[1] / "bags" / "policies" / "double_pendulum"

# Each executable with parameters that keep it running, and a line that says it is up.
NODES: dict[str, tuple[dict[str, Any], str]] = {
    "sim_node": ({"env_id": "InvertedDoublePendulum-v5", "mode": "realtime"}, "in realtime mode"),
    "matcher_node": ({"expert_bag": str(BAG)}, "alignment time"),
    "bag_player": ({"bag": str(BAG), "mode": "realtime"}, "realtime x1"),
    # With no simulator to talk to, these wait (spinning) for one.
    "learner_node": ({"namespaces": ["/t_nobody"], "reward_mode": "env"}, "training InvertedDoublePendulum"),
    "composed_graph": ({"reward_mode": "env"}, "training InvertedDoublePendulum"),
    # With no robot, it waits for the first joint state.
    "policy_node": ({"policy": str(POLICY), "external_topic": "/x"}, "waiting for the first joint state"),
}


def test_conventions_round_trip() -> None:
    assert parse_episode_tag(episode_tag(3)) == (3, None)
    assert parse_episode_tag(episode_tag(3, 17)) == (3, 17)
    assert parse_episode_tag("episode_3:sample_2") == (3, 2)
    assert parse_episode_tag("base_link") is None
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_797_000_000_123_456_789):
        assert stamp_ns(stamp_of(ns)) == ns
    assert [next_episode_index(4, seeded) for seeded in (True, False)] == [0, 5]


def test_descriptor_is_read_only_unless_said_with_its_range() -> None:
    rate = descriptor("speed", floats=(0.01, 100.0))
    assert rate.read_only and rate.description == "speed" and not rate.integer_range
    assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (0.01, 100.0)
    count = descriptor("count", read_only=False, constraints="positive", ints=(0, 9), step=1)
    assert not count.read_only and count.additional_constraints == "positive"
    assert [(r.from_value, r.to_value, r.step) for r in count.integer_range] == [(0, 9, 1)]


def test_retunable_endpoints_take_qos_overrides_and_leave_the_shared_profile() -> None:
    context = Context()
    rclpy.init(context=context)
    try:
        overrides = [
            Parameter("qos_overrides./retuned.publisher.reliability", value="best_effort"),
            Parameter("qos_overrides./recorded.subscription.depth", value=7),
        ]
        node = rclpy.create_node("retune_probe", context=context, parameter_overrides=overrides)
        retuned = retunable_publisher(node, JointState, "/retuned", STEP_QOS)
        plain = retunable_publisher(node, JointState, "/plain", STEP_QOS)
        recorded = retunable_subscription(node, JointState, "/recorded", lambda _msg: None, STREAM_QOS)
        assert retuned.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert retuned.qos_profile.depth == STEP_QOS.depth
        assert plain.qos_profile == STEP_QOS
        assert recorded.qos_profile.depth == 7
        # The shared profiles are copied, never changed by an override.
        assert STEP_QOS.reliability == ReliabilityPolicy.RELIABLE and STREAM_QOS.depth == 10
        # rclpy declares the overridable policies as read-only parameters, defaults from the profile.
        assert node.get_parameter("qos_overrides./plain.publisher.depth").value == STEP_QOS.depth
        assert node.describe_parameter("qos_overrides./plain.publisher.reliability").read_only
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("executor", EXECUTORS)
@pytest.mark.parametrize("executable", sorted(NODES))
def test_sigint_stops_every_node_promptly_under_either_executor(
    executable: str, executor: str, tmp_path: Path
) -> None:
    params, ready = NODES[executable]
    if executable in ("learner_node", "composed_graph"):
        params = {**params, "out_dir": str(tmp_path / "run")}
    with start_node(executable, params=params, env={"C4IL_EXECUTOR": executor}) as proc:
        wait_for(lambda: ready in proc.output(), 60.0, f"{executable} to start", proc=proc)
        proc.popen.send_signal(signal.SIGINT)
        # The spin loop looks at the context every 0.1 s, so it stops well within a second; how
        # long it takes is not asserted (a shared machine can stall any process), only that it
        # stops by itself, with the right status and no traceback.
        try:
            code = proc.popen.wait(timeout=60.0)
        except subprocess.TimeoutExpired:
            proc.stop()  # asks for its stack (SIGUSR1) before it kills it
            pytest.fail(f"{executable} did not stop within 60 s of SIGINT; it said:\n{proc.output()[-8000:]}")
        output = proc.output()
    interrupted = 130 if executable in ("learner_node", "composed_graph") else 0
    assert code == interrupted, output
    assert "Traceback" not in output, output


# A node that signals itself inside a timer callback and then, still inside it, waits long enough
# for rclpy's own handler thread to have shut the context down.
_SIGNALS_ITSELF = """#!{python}
import os, sys, time
from rclpy.node import Node
from c4il_sim.nodes.runtime import run_node

class SignalsItself(Node):
    def __init__(self):
        super().__init__("signals_itself")
        self.ticks = 0
        self.create_timer(0.05, self.tick)

    def tick(self):
        self.ticks += 1
        if self.ticks == 1:
            os.kill(os.getpid(), {signum})
            time.sleep(0.5)
            print(f"inside the callback: ok={{self.context.ok()}}", flush=True)

    def destroy_node(self):
        print(f"ticks={{self.ticks}}", flush=True)
        super().destroy_node()

sys.exit(run_node("signals_itself", SignalsItself, None))
"""


@pytest.mark.parametrize("executor", EXECUTORS)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_never_shuts_the_context_down_inside_a_spin(
    executor: str, signum: int, tmp_path: Path
) -> None:
    # A context shut down while the EventsExecutor registers a node's entities leaves callbacks
    # registered, and the process aborts when the executor goes ("Destroying callback manager with
    # callbacks remaining"; once in CI, on sim_node). The stop waits for the spin to return.
    script = tmp_path / "signals_itself.py"
    script.write_text(_SIGNALS_ITSELF.format(python=sys.executable, signum=int(signum)))
    script.chmod(0o755)
    with start_node(str(script), env={"C4IL_EXECUTOR": executor}) as proc:
        code = proc.popen.wait(timeout=60.0)
        output = proc.output()
    assert code == 0, output
    assert "inside the callback: ok=True" in output, output
    assert "ticks=1" in output, output  # stopped right after that spin, before another tick


@pytest.mark.parametrize(
    "executable", ["sim_node", "matcher_node", "bag_player", "learner_node", "policy_node"]
)
def test_a_bad_command_line_is_one_line_and_status_2(executable: str) -> None:
    # `-p name:=` with nothing after := is what bash makes of `-p name:=''`; rcl refuses it.
    with start_node(executable, "-p", "bag:=", "-p") as proc:
        code = proc.wait(timeout=60.0)
        output = proc.output()
    assert code == 2, output
    assert "Traceback" not in output and "cannot start" in output, output


def test_sigusr1_prints_where_a_node_is_and_lets_it_go_on() -> None:
    params, ready = NODES["sim_node"]
    with start_node("sim_node", params=params) as proc:
        wait_for(lambda: ready in proc.output(), 60.0, "sim_node to start", proc=proc)
        proc.popen.send_signal(signal.SIGUSR1)
        # The dump is written frame by frame: read it once its outermost frame (the script) is out.
        wait_for(lambda: "in <module>" in proc.output(), 30.0, "the whole stack dump", proc=proc)
        assert "most recent call first" in proc.output() and proc.alive(), proc.output()
        assert "nodes/runtime.py" in proc.output(), proc.output()  # the dump is of its spin loop
        proc.popen.send_signal(signal.SIGINT)
        assert proc.popen.wait(timeout=60.0) == 0, proc.output()
