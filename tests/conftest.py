"""Test-wide set-up: every test run gets its own ROS domain and keeps DDS discovery on this host.

The variables are set at import time, before any test imports rclpy or starts a node process, so
that both this process and every child process inherit them.
"""

from __future__ import annotations

import os
import random

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
# pytest-xdist's workers inherit the controller's domain: each takes the next one, so that the
# nodes of tests running side by side never see each other.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
if _WORKER.startswith("gw"):
    os.environ["ROS_DOMAIN_ID"] = str((int(os.environ["ROS_DOMAIN_ID"]) - 1 + int(_WORKER[2:])) % 101 + 1)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """The ROS_DOMAIN_ID of this test run (random per run, shared by the nodes it starts)."""
    return int(os.environ["ROS_DOMAIN_ID"])


# The files that take the most of a worker's time, slowest first (seconds per file measured with
# `pytest --durations=0` on 2026-12-24: 226 down to 34; every other file takes under 20). xdist's
# loadfile hands out files in collection order under `--no-loadscope-reorder` (the Makefile), so
# these go first and short files fill in at the end, when the workers would otherwise wait for
# the last long one. A file missing here only runs later; the order changes no result.
SLOWEST_FIRST = (
    "test_readme_commands.py",
    "test_learner_experiment.py",
    "test_bad_parameters_nodes.py",
    "test_faults.py",
    "test_learner_experiment_ray.py",
    "test_policy_node.py",
    "test_learner_ros_env.py",
    "test_workspace_setup.py",
    "test_node_runtime.py",
    "test_learner_graph_runner.py",
    "test_learner_batch_env.py",
    "test_alignment_both_paths.py",
    "test_matcher_ties.py",
    "test_matcher_node_real_robots.py",
    "test_learner_train_cli.py",
    "test_matcher_node.py",
    "test_learner_demo.py",
    "test_learner_bench_graph.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {name: k for k, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file stays together
