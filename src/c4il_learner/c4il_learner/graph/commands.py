"""The command lines of a training graph: which nodes, their parameters and topics, and starting them.

Per learner simulator a ``sim_node`` and its ``matcher_node`` (or a ``bag_player`` feeding it),
one ``learner_node`` for all of them; or (``composed``) all of them in one ``composed_graph``
process, configured by a params file. Used by `c4il demo`, `c4il experiment --graph`
(`c4il_learner.graph.runner`), `c4il soak` and `c4il bench-graph`; `c4il_learner.graph.launch`
runs the processes.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from c4il_learner.errors import LearnerError
from c4il_learner.graph.launch import Graph, executable, ros_args

LEARNER_ENV = "InvertedDoublePendulum-v5"
REPO_ROOT = Path(__file__).resolve().parents[4]
#: The shipped single-pendulum demonstration, relative to the working folder or the repository.
SHIPPED_BAG = "bags/inverted_pendulum_expert"
EXPERT_SOURCES = ("matcher", "bag_player")
GRAPH_MODES = ("separate", "composed")
#: Per graph mode, the process that trains (its exit ends a run).
MAIN_PROCESS = {"separate": "learner_node", "composed": "composed_graph"}


def shipped_bag() -> Path:
    """The shipped demonstration: in the working folder, else in this checkout."""
    for base in (Path.cwd(), REPO_ROOT):
        if (base / SHIPPED_BAG).exists():
            return base / SHIPPED_BAG
    raise LearnerError(f"the shipped demonstration {SHIPPED_BAG} was not found; pass --bag PATH")


def graph_commands(
    *,
    bag: Path | None,
    learner_params: dict[str, Any],
    matcher_params: dict[str, Any],
    seed: int,
    n_envs: int = 1,
    expert_source: str = "matcher",
    mode: str = "separate",
    params_dir: Path | None = None,
    auto_reset: bool = True,
    sim_params: dict[str, Any] | None = None,
    envs_per_sim: int = 1,
) -> dict[str, list[str]]:
    """The command lines of the graph: per learner simulator the simulator and its matcher (and,
    with ``expert_source="bag_player"``, a bag player in lock-step); one learner for all of them.

    ``bag`` None (reward mode ``env`` only): no expert, so no matcher in separate mode.

    ``expert_source``: ``matcher`` (default) lets each matcher read the demonstration itself and
    take the sample of every learner step (one hop less per step); ``bag_player`` replays it on
    ``/expert/joint_states`` for the matcher (and anyone else) to subscribe to. Both pair the same
    samples (`c4il_matcher.reward.expert_alignment`).

    ``auto_reset``: the simulators start their next episode by themselves (one reset service round
    trip less per episode). ``sim_params``: more parameters of every simulator (``early_termination``).

    ``mode``: ``separate`` (default) runs every node as its own process; ``composed`` runs them all
    in one ``composed_graph`` process (`c4il_learner.ros.composed`), configured by a params file
    written into ``params_dir``; its process is `MAIN_PROCESS` ``composed_graph``.

    With one simulator the topics are the standard ones (``/learner/...``, ``/expert/joint_states``,
    ``/correspondence/reward``). With ``n_envs`` > 1 simulator i lives in ``/learner_<i>`` and its
    expert samples and rewards under that namespace too, so that every trio runs apart.

    ``envs_per_sim`` > 1: each simulator steps that many environments (``num_envs``) and speaks
    batches; its matcher scores them (``learner_batch_topic``) and publishes reward batches; the
    learner trains on ``n_envs`` x ``envs_per_sim`` environments. Needs ``expert_source`` matcher.
    """
    if mode not in GRAPH_MODES:
        raise LearnerError(f"graph mode must be one of {', '.join(GRAPH_MODES)}; got {mode!r}")
    if mode == "composed" and (expert_source != "matcher" or params_dir is None):
        raise LearnerError("a composed graph takes its expert samples from the matcher, and needs params_dir")
    if n_envs < 1 or envs_per_sim < 1:
        raise LearnerError(f"n_envs and envs_per_sim must be >= 1; got {n_envs} and {envs_per_sim}")
    batched = envs_per_sim > 1
    if batched and expert_source != "matcher":
        raise LearnerError(
            "a simulator of batches is scored by a matcher that reads the demonstration itself"
        )
    if bag is None and learner_params.get("reward_mode", "env") != "env":
        raise LearnerError(
            f"reward mode {learner_params['reward_mode']!r} needs an expert demonstration (expert_bag)"
        )
    if expert_source not in EXPERT_SOURCES:
        raise LearnerError(f"expert_source must be one of {', '.join(EXPERT_SOURCES)}; got {expert_source!r}")
    matcher_base = {
        "learner_robot": "inverted_double_pendulum",
        "expert_robot": "inverted_pendulum",
        "alignment": "time",
        **matcher_params,
    }
    commands: dict[str, list[str]] = {}
    params: dict[str, dict[str, Any]] = {}  # composed: the params file's sections
    namespaces, reward_topics = [], []
    for i in range(n_envs):
        ns = "/learner" if n_envs == 1 else f"/learner_{i}"
        suffix = "" if n_envs == 1 else f"_{i}"
        expert_topic = "/expert/joint_states" if n_envs == 1 else f"{ns}/expert/joint_states"
        reward_topic = "/correspondence/reward" if n_envs == 1 else f"{ns}/correspondence/reward"
        if batched:
            reward_topic += "_batch"
        player = {"bag": str(bag), "mode": "lockstep", "step_result_topic": f"{ns}/step_result"}
        # The bag's topic and joints, where given, are the player's as much as the matcher's.
        if matcher_base.get("expert_bag_topic"):
            player["bag_topic"] = matcher_base["expert_bag_topic"]
        if matcher_base.get("expert_bag_joint_names"):
            player["joint_names"] = matcher_base["expert_bag_joint_names"]
        player |= {
            "topic": expert_topic,
            "info_topic": f"{expert_topic.rsplit('/', 1)[0]}/demonstration_info",
        }
        matcher = {
            **matcher_base,
            "learner_topic": f"{ns}/joint_states",
            "learner_step_topic": f"{ns}/step_result",
            "expert_topic": expert_topic,
            "reward_topic": reward_topic,
            "matching_topic": reward_topic.rsplit("/", 1)[0] + "/matching",
        }
        if batched:
            matcher |= {"learner_batch_topic": f"{ns}/step_batch", "reward_batch_topic": reward_topic}
        if expert_source == "matcher" and bag is not None:
            matcher["expert_bag"] = str(bag)
        env_id = learner_params.get("env_id", LEARNER_ENV)
        sim = {
            "env_id": env_id,
            "mode": "lockstep",
            "seed": seed + i * envs_per_sim,
            "auto_reset": auto_reset,
        }
        if batched:
            sim["num_envs"] = envs_per_sim
        sim |= sim_params or {}
        if expert_source == "bag_player" and bag is not None:
            commands[f"bag_player{suffix}"] = [
                executable("bag_player"),
                *ros_args(params=player, name=f"bag_player{suffix}"),
            ]
        if mode == "composed":
            # The container wires each matcher to its namespace's topics itself.
            params[f"{ns}/sim_node"] = sim
            params[f"{ns}/matcher_node"] = {**matcher_base, "expert_bag": str(bag) if bag else ""}
        else:
            commands[f"sim_node{suffix}"] = [executable("sim_node"), *ros_args(ns, sim)]
            if bag is not None:  # without an expert (reward env) there is nothing to match
                commands[f"matcher_node{suffix}"] = [
                    executable("matcher_node"),
                    *ros_args(params=matcher, name=f"matcher_node{suffix}"),
                ]
        namespaces.append(ns)
        reward_topics.append(reward_topic)
    learner = {
        "seed": seed,
        "namespaces": namespaces,
        "reward_topics": reward_topics,
        "sim_auto_reset": auto_reset,
        **({"envs_per_sim": envs_per_sim} if batched else {}),
        **learner_params,
    }
    if mode == "composed":
        assert params_dir is not None
        params["/learner_node"] = learner
        path = write_params_file(params_dir / "composed_graph.yaml", params)
        commands[MAIN_PROCESS["composed"]] = [
            executable("composed_graph"),
            "--ros-args",
            "--params-file",
            str(path),
        ]
    else:
        commands["learner_node"] = [executable("learner_node"), *ros_args(params=learner)]
    return commands


def write_params_file(path: Path, nodes: dict[str, dict[str, Any]]) -> Path:
    """A ROS 2 params file: one section per node (fully qualified name) with its parameters.

    Written as JSON, which is YAML (flow style), so that values keep their types exactly.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    sections = {
        ("/" + name.lstrip("/")): {"ros__parameters": {k: v for k, v in values.items() if v is not None}}
        for name, values in nodes.items()
    }
    path.write_text(json.dumps(sections, indent=2) + "\n")
    return path


def main_process(commands: dict[str, list[str]]) -> str:
    """The process whose exit ends a run: the learner, or the composed graph that holds it."""
    return MAIN_PROCESS["composed"] if MAIN_PROCESS["composed"] in commands else MAIN_PROCESS["separate"]


def start_graph(
    graph: Graph,
    commands: dict[str, list[str]],
    say: Callable[[str], None],
    log_paths: dict[str, Path] | None = None,
) -> dict[str, Any]:
    """Start every node; returns them by name (the learner's end ends the run)."""
    started = {}
    for name, argv in commands.items():
        node = graph.start(name, argv, (log_paths or {}).get(name))
        say(f"started {name:<13} pid {node.process.pid:<7} log {node.log_path}")
        started[name] = node
    return started
