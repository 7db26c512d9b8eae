"""Run one training run through the node graph (`c4il train --graph`, `c4il experiment ip2idp --graph`).

The same `TrainConfig` as the in-process runner, trained by ``learner_node`` against lock-step
``sim_node``s and the rewards of ``matcher_node``s that read the expert demonstration: every step
crosses DDS. ``separate`` runs each node as its own process; ``composed`` runs them all in one
``composed_graph`` process (still over topics). Each run gets a ROS domain of its own, so parallel
runs use the default topic names without hearing each other.
"""

from __future__ import annotations

import os
import random
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from c4il_learner.graph.commands import GRAPH_MODES, graph_commands, main_process, start_graph
from c4il_learner.graph.launch import Graph, GraphError, isolated_ros_env
from c4il_learner.ros.learner_node import MATCHER_SIDE
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.sim_env import uses_motion
from c4il_sim.env.core import SimCore

if TYPE_CHECKING:
    from c4il_learner.experiments.runner import RunSpec


class GraphRunner:
    """Runs each `RunSpec` as a node graph; `stop` ends the graphs running.

    :param mode: ``separate`` (a process per node) or ``composed`` (one process).
    :param echo: called with each progress line of the learner while it trains (None: quiet).
    :param envs_per_sim: environments per simulator (its ``num_envs``): a run's ``n_envs``
        environments on ``n_envs / envs_per_sim`` simulators, each speaking batches when > 1.
    """

    def __init__(
        self, mode: str = "separate", echo: Callable[[str], None] | None = None, envs_per_sim: int = 1
    ) -> None:
        if mode not in GRAPH_MODES:
            raise GraphError(f"graph mode must be one of {', '.join(GRAPH_MODES)}; got {mode!r}")
        if envs_per_sim < 1:
            raise GraphError(f"envs_per_sim must be >= 1; got {envs_per_sim}")
        self.envs_per_sim = envs_per_sim
        self.mode = mode
        self.name = f"node graph ({mode})"
        self.echo = echo
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self._domains = random.SystemRandom().sample(range(1, 101), 100)

    def _domain(self) -> int:
        with self._lock:
            return self._domains.pop()

    def __call__(self, spec: RunSpec) -> int:
        config = TrainConfig.from_dict(spec.config)
        if config.n_envs % self.envs_per_sim:
            raise GraphError(
                f"n_envs {config.n_envs} is not a multiple of envs_per_sim {self.envs_per_sim}: every "
                "simulator steps the same number of environments"
            )
        spec.out_dir.mkdir(parents=True, exist_ok=True)
        learner: dict[str, Any] = {
            k: v for k, v in config.to_dict().items() if k not in MATCHER_SIDE and v is not None
        }
        learner["out_dir"] = str(spec.out_dir)
        matcher: dict[str, Any] = {
            "learner_robot": config.learner_robot,
            "expert_robot": config.expert_robot,
            "alignment": config.alignment,
            "preset": config.preset,
        }
        matcher |= _matcher_overrides(config)
        if config.tau is not None:
            matcher["tau"] = float(config.tau)
        if uses_motion(config):
            # The matcher resamples the demonstration onto the learner's clock.
            with SimCore(config.env_id) as core:
                matcher |= {
                    "alignment_window": float(config.alignment_window),
                    "expert_start": float(config.expert_start),
                    "learner_dt": core.dt,
                }
        if config.expert_topic:
            matcher["expert_bag_topic"] = config.expert_topic
        if config.expert_joint_names:
            matcher["expert_bag_joint_names"] = list(config.expert_joint_names)
        commands = graph_commands(
            bag=Path(config.expert_bag) if config.expert_bag else None,
            learner_params=learner,
            matcher_params=matcher,
            seed=config.seed,
            n_envs=config.n_envs // self.envs_per_sim,
            envs_per_sim=self.envs_per_sim,
            mode=self.mode,
            params_dir=spec.out_dir,
            sim_params={
                "early_termination": bool(config.early_termination),
                "start_speed": float(config.start_speed),
                "contact_forces": bool(config.contact_forces),
            },
        )
        main = main_process(commands)
        env = isolated_ros_env({**os.environ, "ROS_DOMAIN_ID": str(self._domain())})
        graph = Graph(spec.out_dir / "logs", env)
        with spec.log_path.open("a") as log:

            def say(text: str) -> None:
                log.write(f"[graph] {text}\n")
                log.flush()

            try:
                offset = spec.log_path.stat().st_size if spec.log_path.exists() else 0
                nodes = start_graph(graph, commands, say, log_paths={main: spec.log_path})
                trainer = nodes[main]
                while trainer.alive():
                    if self._stopped.is_set():
                        return 130
                    graph.check_alive(except_for=[main])
                    offset = self._echo(spec.log_path, offset)
                    time.sleep(0.5 if self.echo else 1.0)
                self._echo(spec.log_path, offset)
                return int(trainer.process.returncode)
            except GraphError as error:
                say(f"failed: {error}")
                return 1
            finally:
                graph.stop()

    def _echo(self, log_path: Path, offset: int) -> int:
        """Pass the learner's new progress and error lines to ``echo``; the new offset."""
        if self.echo is None or not log_path.exists():
            return offset
        with log_path.open("rb") as f:
            f.seek(offset)
            data = f.read()
        complete = data[: data.rfind(b"\n") + 1]
        for line in complete.decode(errors="replace").splitlines():
            if "[train]" in line or "[eval]" in line or "ERROR" in line or "FATAL" in line:
                self.echo(line.split("]: ", 1)[-1])
        return offset + len(complete)

    def stop(self) -> None:
        """Stop every graph (each run resumes from its checkpoint next time)."""
        self._stopped.set()


def _matcher_overrides(config: TrainConfig) -> dict[str, Any]:
    """``config.match_overrides`` as matcher_node parameters: a reference pose given as
    {joint: value} becomes the list in the robot's joint order that the parameter takes."""
    from c4il_matcher.body.robots import load_robot

    out: dict[str, Any] = {}
    for name, value in config.match_overrides.items():
        if name in ("learner_reference", "expert_reference") and isinstance(value, dict):
            robot = config.learner_robot if name == "learner_reference" else config.expert_robot
            value = [float(value.get(joint, 0.0)) for joint in load_robot(robot).joint_names]
        elif isinstance(value, tuple):
            value = list(value)
        out[name] = value
    return out
