"""sim_node's parameters: their table (names, defaults, descriptions, ranges) and the validated,
read-only configuration they give (`SimNodeConfig`). The node only wires.
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node

from c4il_sim.env.batch import MAX_ENVS, MAX_THREADS
from c4il_sim.env.core import SUPPORTED_ENVS
from c4il_sim.errors import SimError
from c4il_sim.nodes.runtime import declare_all, descriptor

MODES = ("lockstep", "realtime")


@dataclass(frozen=True)
class SimNodeConfig:
    """The node's parameters, validated."""

    env_id: str
    """One of SUPPORTED_ENVS."""
    seed: int | None
    """Seed of the first episode (parameter -1: random)."""
    mode: str
    """'lockstep' or 'realtime'."""
    policy: str
    """Path of a saved SB3 PPO model driving the simulator ('' = none)."""
    realtime_factor: float
    """Speed of realtime mode relative to the environment's own rate (1 = real time)."""
    max_episode_steps: int | None
    """Time limit in steps (parameter 0: the environment's default)."""
    status_period: float
    """Seconds between ~/status messages."""
    auto_reset: bool = False
    """Lock-step: start the next episode at once when one ends (no reset call needed)."""
    early_termination: bool = True
    """False: a body that falls runs on to the time limit (GWIL's fixed-length episodes)."""
    start_speed: float = 0.0
    """Episodes start moving forward at a speed from [0, start_speed] m/s (`SimCore`)."""
    contact_forces: bool = True
    """False: the observation leaves out Ant-v5's contact forces (`SimCore`)."""
    num_envs: int = 1
    """How many environments the node steps (`c4il_sim.env.batch.SimBatch`)."""
    batch: bool = False
    """The batch topics (step_batch, action_batch) even with one environment; always with more."""
    threads: int = 1
    """A batch's environments are stepped on this many threads (`SimBatch`)."""
    command_topic: str = ""
    """Realtime: also take actions as std_msgs/Float64MultiArray here, as a ros2_control forward
    command controller takes its ``~/commands`` ('' = none)."""

    @property
    def batched(self) -> bool:
        """True when the node speaks StepResultBatch and ActionBatch."""
        return self.batch or self.num_envs > 1


def declare_sim_parameters(node: Node) -> SimNodeConfig:
    """Declare sim_node's parameters on ``node`` and validate them; raises SimError when bad."""
    declared = [
        (
            "env_id",
            "InvertedPendulum-v5",
            descriptor("Gymnasium MuJoCo environment id", constraints="one of " + ", ".join(SUPPORTED_ENVS)),
        ),
        ("seed", -1, descriptor("seed of the first episode (-1: random)", ints=(-1, 2**31 - 1))),
        (
            "mode",
            "lockstep",
            descriptor(
                "lockstep: step on each action answering the current step; realtime: step every dt",
                constraints="lockstep or realtime",
            ),
        ),
        (
            "policy",
            "",
            descriptor(
                "saved stable-baselines3 PPO .zip that drives the simulator ('' = none); needs realtime"
            ),
        ),
        (
            "realtime_factor",
            1.0,
            descriptor(
                "realtime mode: speed relative to the environment's own rate (1.0 = real time)",
                read_only=False,
                floats=(0.01, 100.0),
            ),
        ),
        (
            "max_episode_steps",
            0,
            descriptor("time limit in steps (0: the environment's default)", ints=(0, 100_000_000)),
        ),
        ("status_period", 1.0, descriptor("seconds between ~/status messages", floats=(0.05, 3600.0))),
        (
            "auto_reset",
            False,
            descriptor(
                "lockstep: when an episode ends, start the next at once (no seed) and publish its "
                "step 0, as a vectorised env does; the reset service still works"
            ),
        ),
        (
            "early_termination",
            True,
            descriptor(
                "end an episode when the body falls (Gymnasium's default); false: run on to the time "
                "limit (Ant-v5, Walker2d-v5 only)"
            ),
        ),
        (
            "start_speed",
            0.0,
            descriptor(
                "each episode's base starts moving forward at a speed drawn from [0, start_speed] m/s "
                "(a cross-body reference state initialisation; locomotion envs only)",
                floats=(0.0, 100.0),
            ),
        ),
        (
            "contact_forces",
            True,
            descriptor(
                "the observation holds the bodies' contact forces (Gymnasium's default); false: Ant-v5's "
                "27 positions and velocities only, what its published results were learned on"
            ),
        ),
        (
            "num_envs",
            1,
            descriptor(
                "lockstep: how many environments the node steps, environment i seeded with seed + i; "
                "more than 1 publishes step_batch and takes action_batch",
                ints=(1, MAX_ENVS),
            ),
        ),
        (
            "threads",
            1,
            descriptor(
                "num_envs > 1: step the environments on this many threads, a share each (MuJoCo lets go "
                "of the GIL while it integrates; the results are the same as on one)",
                ints=(1, MAX_THREADS),
            ),
        ),
        (
            "batch",
            False,
            descriptor(
                "lockstep: publish step_batch and take action_batch (c4il_msgs StepResultBatch, "
                "ActionBatch) instead of step_result and action, also with one environment"
            ),
        ),
        (
            "command_topic",
            "",
            descriptor(
                "realtime: also take actions as std_msgs/Float64MultiArray on this topic, in action "
                "order, as a ros2_control forward_command_controller takes its ~/commands ('' = none)"
            ),
        ),
    ]
    get = declare_all(node, declared, SimError)

    mode = str(get("mode"))
    if mode not in MODES:
        raise SimError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    policy = str(get("policy"))
    if policy and mode != "realtime":
        raise SimError(
            f"policy {policy!r} drives the simulator by itself, which needs mode:=realtime "
            "(lockstep steps only on actions)"
        )
    num_envs, batch = int(get("num_envs")), bool(get("batch"))
    if (num_envs > 1 or batch) and mode != "lockstep":
        raise SimError(
            f"num_envs:={num_envs} batch:={str(batch).lower()} steps a batch of environments for a learner, "
            "which needs mode:=lockstep (a realtime simulator is one body)"
        )
    command_topic = str(get("command_topic"))
    if command_topic and mode != "realtime":
        raise SimError(
            f"command_topic:={command_topic} takes a controller's commands, which needs mode:=realtime "
            "(lockstep steps only on a learner's actions)"
        )
    seed = int(get("seed"))
    max_steps = int(get("max_episode_steps"))
    return SimNodeConfig(
        env_id=str(get("env_id")),
        seed=None if seed < 0 else seed,
        mode=mode,
        policy=policy,
        realtime_factor=float(get("realtime_factor")),
        max_episode_steps=max_steps or None,
        status_period=float(get("status_period")),
        auto_reset=bool(get("auto_reset")),
        early_termination=bool(get("early_termination")),
        start_speed=float(get("start_speed")),
        contact_forces=bool(get("contact_forces")),
        num_envs=num_envs,
        batch=batch,
        threads=int(get("threads")),
        command_topic=command_topic,
    )
