"""Run one experiment run through the node graph (`c4il experiment ip2idp --graph`).

The same `TrainConfig` as the in-process runner, trained by ``learner_node`` against a lock-step
``sim_node``, the expert demonstration replayed by ``bag_player`` and the reward of
``matcher_node``: every step crosses DDS. Each run gets a ROS domain of its own, so parallel runs
use the default topic names without hearing each other.
"""

from __future__ import annotations

import os
import random
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from c4il_learner.config import TrainConfig
from c4il_learner.demo import graph_commands, start_graph
from c4il_learner.graph_launch import Graph, GraphError, isolated_ros_env
from c4il_learner.learner_node import MATCHER_SIDE

if TYPE_CHECKING:
    from c4il_learner.experiment import RunSpec


class GraphRunner:
    """Runs each `RunSpec` as a node graph of four processes; `stop` ends the graphs running."""

    name = "node graph"

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self._domains = random.SystemRandom().sample(range(1, 101), 100)

    def _domain(self) -> int:
        with self._lock:
            return self._domains.pop()

    def __call__(self, spec: RunSpec) -> int:
        config = TrainConfig.from_dict(spec.config)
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
        if config.tau is not None:
            matcher["tau"] = float(config.tau)
        if not config.expert_bag:
            raise GraphError("a run through the graph needs an expert demonstration (expert_bag)")
        commands = graph_commands(
            bag=Path(config.expert_bag),
            learner_params=learner,
            matcher_params=matcher,
            seed=config.seed,
            n_envs=config.n_envs,
        )
        env = isolated_ros_env({**os.environ, "ROS_DOMAIN_ID": str(self._domain())})
        graph = Graph(spec.out_dir / "logs", env)
        with spec.log_path.open("a") as log:

            def say(text: str) -> None:
                log.write(f"[graph] {text}\n")
                log.flush()

            try:
                nodes = start_graph(graph, commands, say, log_paths={"learner_node": spec.log_path})
                learner_node = nodes["learner_node"]
                while learner_node.alive():
                    if self._stopped.is_set():
                        return 130
                    graph.check_alive(except_for=["learner_node"])
                    time.sleep(1.0)
                return int(learner_node.process.returncode)
            except GraphError as error:
                say(f"failed: {error}")
                return 1
            finally:
                graph.stop()

    def stop(self) -> None:
        """Stop every graph (each run resumes from its checkpoint next time)."""
        self._stopped.set()
