"""Test-wide environment: ROS 2 traffic stays on this machine, in a private domain.

Set at import time, before any test module imports rclpy or starts a node, so every
ROS 2 participant created by the tests (in this process or in child processes, which
inherit os.environ) uses loopback discovery and a domain of its own. An existing
ROS_DOMAIN_ID (e.g. exported by scripts/test.sh) is kept.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from ros_helpers.load import StandardLoad

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# 100..199: derived from the PID so that concurrent test runs do not see each other's nodes.
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))


@pytest.fixture
def standard_load() -> Iterator[StandardLoad]:
    """The standard load (2 x os.cpu_count() busy processes) for the duration of a test;
    every one of them is killed at teardown, whatever the test did."""
    with StandardLoad() as load:
        assert load.alive() == load.count
        yield load
