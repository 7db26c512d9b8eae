"""Test-wide set-up: every test run gets its own ROS domain and keeps DDS discovery on this host.

The variables are set at import time, before any test imports rclpy or starts a node process, so
that both this process and every child process inherit them.
"""

from __future__ import annotations

import os
import random

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """The ROS_DOMAIN_ID of this test run (random per run, shared by the nodes it starts)."""
    return int(os.environ["ROS_DOMAIN_ID"])
