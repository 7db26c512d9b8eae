"""Every command of the README, as bash reads it from the README's text.

Commands run from a scratch folder that looks like the repository (the venv, the shipped bags and
the test robots, linked), so that what they write (runs/, bags/NAME) goes there. A command that
finishes must exit 0. One that runs on (training, benchmarks, the demo) must still be working after
a while without an error, then stop on SIGINT (0, or 130 for an interrupted trainer). A block of
node commands is a graph: its nodes run together, each as in its own terminal, and must work
together: a learner must train, a matcher must publish rewards. The real-robot recipe gets a robot
from this test: a ros2_control-like `/joint_states` stream and a `/robot_description`.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from c4il_msgs.msg import CorrespondenceReward
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from ros_procs import NodeProcess, RosClient, ros_client

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
NODES = (
    "sim_node",
    "matcher_node",
    "learner_node",
    "bag_player",
    "recorder_node",
    "composed_graph",
    "policy_node",
)
# Not run here, and why: the test command itself; the demo's set-up is test_workspace_setup's and
# the demo itself is `c4il demo --quick`, which is run.
NOT_RUN = {
    "make test": "the command that runs this test",
    "make demo": "its parts are run: set-up, c4il demo",
}
RUNS_ON_S = 8.0  # how long a command that runs on must work before it is stopped
GRAPH_S = 120.0  # how long a graph may take to show that it works
LATCHED = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)


@dataclass(frozen=True)
class Block:
    line: int  # where the block starts in the README
    exports: dict[str, str]
    commands: tuple[str, ...]

    @property
    def is_graph(self) -> bool:
        return all(_program(c) in NODES for c in self.commands)


def _strip_comment(line: str) -> str:
    """The line without a trailing ``# comment`` (a ``#`` outside quotes, after a space)."""
    quote = ""
    for i, ch in enumerate(line):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def _program(command: str) -> str:
    return Path(shlex.split(command)[0]).name


def readme_blocks() -> list[Block]:
    """The README's bash blocks: continuation lines joined, comments dropped, exports apart."""
    blocks, lines = [], README.read_text().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() != "```bash":
            i += 1
            continue
        start, body = i + 1, []
        i += 1
        while lines[i].strip() != "```":
            body.append(lines[i])
            i += 1
        joined = re.sub(r"\\\n\s*", "", "\n".join(body))
        exports: dict[str, str] = {}
        commands = []
        for raw in joined.splitlines():
            command = _strip_comment(raw)
            if not command:
                continue
            if command.startswith("export "):
                name, _, value = command[len("export ") :].partition("=")
                exports[name] = value
            else:
                commands.append(command)
        blocks.append(Block(start, exports, tuple(commands)))
    return blocks


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder that looks like the repository to the README's commands."""
    root = tmp_path_factory.mktemp("readme")
    (root / ".venv").symlink_to(REPO / ".venv")
    (root / "tests").symlink_to(REPO / "tests")
    (root / "bags").mkdir()
    for shipped in (REPO / "bags").iterdir():
        (root / "bags" / shipped.name).symlink_to(shipped)
    return root


def _start(command: str, cwd: Path, exports: dict[str, str]) -> NodeProcess:
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0", **exports}
    # bash reads the command as typed; exec, so that a signal reaches the command itself.
    return NodeProcess(["bash", "-c", f"cd {shlex.quote(str(cwd))} && exec {command}"], env)


def _check_no_error(proc: NodeProcess, command: str) -> None:
    out = proc.output()
    assert "Traceback" not in out, f"{command}\n{out[-3000:]}"


def _stop(proc: NodeProcess, command: str) -> None:
    code = proc.stop(signal.SIGINT, timeout=30.0)
    assert code in (0, 130), f"{command}: exit {code} after SIGINT\n{proc.output()[-3000:]}"
    _check_no_error(proc, command)


def _commands() -> Iterator[tuple[Block, str]]:
    for block in readme_blocks():
        if not block.is_graph:
            for command in block.commands:
                yield block, command


def test_the_readme_has_what_this_test_runs() -> None:
    blocks = readme_blocks()
    commands = [c for b in blocks for c in b.commands]
    assert len(blocks) >= 7 and len(commands) >= 25
    assert sum(b.is_graph for b in blocks) >= 5
    # Shell globbing and empty parameter values are what broke commands as typed before.
    for command in commands:
        assert not re.search(r"\s\[[^\]]*\]", command.replace(':="[', ":=")), f"a [placeholder]: {command}"
        assert ":=''" not in command and not re.search(r":=(\s|$)", command), f"an empty value: {command}"


@pytest.mark.parametrize(
    ("line", "command"), [(b.line, c) for b, c in _commands()], ids=[c[:60] for _b, c in _commands()]
)
def test_command_runs_as_typed(workdir: Path, line: int, command: str) -> None:
    if command in NOT_RUN:
        pytest.skip(f"README line {line}: {command!r} is not run here: {NOT_RUN[command]}")
    proc = _start(command, workdir, {})
    try:
        deadline = time.monotonic() + RUNS_ON_S
        while proc.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        if not proc.alive():
            assert proc.returncode == 0, f"README line {line}: {command}\n{proc.output()[-3000:]}"
            _check_no_error(proc, command)
            return
    finally:
        if proc.alive():
            _stop(proc, command)
        else:
            proc.stop()


def _robot_streams(client: RosClient, robot_urdf: str) -> Callable[[], None]:
    """Publish what a ros2_control robot publishes; returns a function that publishes one more
    joint state (shuffled names, a joint nobody matches, NaN velocities and efforts)."""
    node = client.node
    description = node.create_publisher(String, "/robot_description", LATCHED)
    description.publish(String(data=robot_urdf))
    states = node.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
    count = {"k": 0}

    def publish() -> None:
        k = count["k"] = count["k"] + 1
        msg = JointState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = ["hinge2", "gripper", "slider", "hinge"]
        msg.position = [0.1 * math.sin(0.1 * k), 0.0, 0.05 * math.sin(0.05 * k), 0.1 * math.cos(0.1 * k)]
        msg.velocity = [float("nan")] * 4
        msg.effort = [float("nan")] * 4
        states.publish(msg)

    return publish


@pytest.mark.parametrize(
    "line", [b.line for b in readme_blocks() if b.is_graph], ids=lambda line: f"README line {line}"
)
def test_node_block_runs_as_a_graph(workdir: Path, line: int) -> None:
    (block,) = [b for b in readme_blocks() if b.line == line]
    robot = any(":=/joint_states" in c for c in block.commands)
    programs = {_program(c) for c in block.commands}
    learner = "learner_node" in programs
    # A matcher with a source on both sides (simulators, a bag, the robot) must publish rewards.
    scoring = "matcher_node" in programs and (robot or bool(programs & {"sim_node", "bag_player"}))
    # A policy with a robot (a simulator taking commands) must command it.
    commanding = "policy_node" in programs
    procs = [_start(c, workdir, block.exports) for c in block.commands]
    try:
        with ros_client("readme_probe") as client:
            rewards: list[CorrespondenceReward] = []
            client.node.create_subscription(
                CorrespondenceReward, "/correspondence/reward", rewards.append, 100
            )
            commands: list[Float64MultiArray] = []
            client.node.create_subscription(
                Float64MultiArray, "/forward_command_controller/commands", commands.append, 100
            )
            publish = None
            if robot:
                urdf = (
                    REPO / "src/c4il_matcher/c4il_matcher/robots/inverted_double_pendulum.urdf"
                ).read_text()
                publish = _robot_streams(client, urdf)

            def works() -> bool:
                if publish is not None:
                    publish()
                # Training: a progress line, or one PPO rollout (2,048 steps) scored through the
                # graph, so that its first update has begun (seconds sooner than a progress line).
                trained = not learner or any(
                    "[train] step" in p.output() or ("training " in p.output() and len(rewards) > 2048)
                    for p in procs
                )
                scored = not scoring or len(rewards) >= 5
                commanded = not commanding or len(commands) >= 20
                settled = learner or scoring or commanding or time.monotonic() > started + RUNS_ON_S
                return trained and scored and commanded and settled

            started = time.monotonic()
            deadline = started + GRAPH_S
            while not works():
                for command, proc in zip(block.commands, procs, strict=True):
                    assert proc.alive(), f"README line {line}: {command} stopped\n{proc.output()[-3000:]}"
                assert time.monotonic() < deadline, "\n\n".join(p.output()[-2000:] for p in procs)
                client.executor.spin_once(timeout_sec=0.05)
            assert all(math.isfinite(r.reward) and 0.0 <= r.reward <= 1.0 for r in rewards)
            assert all(math.isfinite(v) and abs(v) <= 1.0 for c in commands for v in c.data)
        # A graph that only waits (for robots that are not there) must have stayed up meanwhile.
        for command, proc in zip(block.commands, procs, strict=True):
            assert proc.alive(), f"README line {line}: {command} stopped\n{proc.output()[-3000:]}"
    finally:
        for command, proc in zip(block.commands, procs, strict=True):
            if proc.alive():
                _stop(proc, command)
            else:
                proc.stop()
