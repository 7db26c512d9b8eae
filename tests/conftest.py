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
