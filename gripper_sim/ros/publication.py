"""Fast DDS publication mode of sim_node's process: a documented default, or the user's.

rmw_fastrtps publishes synchronously by default: `publish()` sends to every matched
reader (shared memory or UDP loopback) on the calling thread. In real time that thread is
the 1 kHz loop, and each remote subscriber (the recorder) adds its send to every tick's
work; the rare slow send overruns the period. ASYNCHRONOUS mode queues the sample and a
Fast DDS thread sends it, so the tick's work shrinks (bench/bench_ros_realtime.py: late
ticks 0.29 % -> 0.07 % with the recorder on). In lockstep the extra thread hop is on the
critical path of every round trip (bench/bench_ros_lockstep.py: 3,600 -> 2,000 ticks/s),
so there synchronous is better.

Fast DDS reads RMW_FASTRTPS_PUBLICATION_MODE once, when the process's participant is
created (with its first node), before any parameter can be read. So the mode is not
derived from the command line: sim_node sets the variable for its default mode (real
time: ASYNCHRONOUS) unless the user has set it; a user who starts in lockstep sets
RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS (docs/ROS.md, "Publication mode").
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

__all__ = ["ENV", "publication_mode_for", "choose_publication_mode"]

ENV = "RMW_FASTRTPS_PUBLICATION_MODE"


def publication_mode_for(mode: Any) -> str:
    """ASYNCHRONOUS for real time (any value but 'lockstep'), SYNCHRONOUS for lockstep."""
    return "SYNCHRONOUS" if mode == "lockstep" else "ASYNCHRONOUS"


def choose_publication_mode(args: Sequence[str] | None, node: str, default_mode: str) -> str:
    """Set RMW_FASTRTPS_PUBLICATION_MODE for `default_mode` (the mode sim_node starts in
    when not told otherwise) unless the user's environment sets it; the value in effect.
    `args` and `node` are not read: rcl alone parses the command line."""
    del args, node
    if os.environ.get(ENV):
        return os.environ[ENV]
    os.environ[ENV] = publication_mode_for(default_mode)
    return os.environ[ENV]
