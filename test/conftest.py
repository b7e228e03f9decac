"""Test-wide environment: ROS 2 traffic stays on this machine, in a private domain.

Set at import time, before any test module imports rclpy or starts a node, so every
ROS 2 participant created by the tests (in this process or in child processes, which
inherit os.environ) uses loopback discovery and a domain of its own. An existing
ROS_DOMAIN_ID (e.g. exported by scripts/test.sh) is kept.
"""

from __future__ import annotations

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# 100..199: derived from the PID so that concurrent test runs do not see each other's nodes.
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
