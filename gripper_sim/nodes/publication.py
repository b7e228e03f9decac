"""Fast DDS publication mode of sim_node's process, chosen from the mode it starts in.

rmw_fastrtps publishes synchronously by default: `publish()` sends to every matched
reader (shared memory or UDP loopback) on the calling thread. In real time that thread is
the 1 kHz loop, and each remote subscriber (the recorder) adds its send to every tick's
work; the rare slow send overruns the period. ASYNCHRONOUS mode queues the sample and a
Fast DDS thread sends it, so the tick's work shrinks (bench/bench_ros_realtime.py: late
ticks 0.29 % -> 0.07 % with the recorder on). In lockstep the extra thread hop is on the
critical path of every round trip (bench/bench_ros_lockstep.py: 3,600 -> 2,000 ticks/s),
so there synchronous is better.

Fast DDS reads RMW_FASTRTPS_PUBLICATION_MODE once, when the process's participant is
created (with its first node), before any parameter can be read. `startup_value` reads
the start-up value of a parameter from the command line instead: the last `-p` rule for
it, else the last `--params-file` that sets it. `choose_publication_mode` sets the
variable for the start-up `mode` unless the user has set it.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from .spin import command_line_overrides, ros_flags

__all__ = ["ENV", "startup_value", "publication_mode_for", "choose_publication_mode"]

ENV = "RMW_FASTRTPS_PUBLICATION_MODE"
_WILDCARDS = ("/**", "**")


def _file_value(data: Any, node: str, name: str) -> Any:
    """`name` from a params-file mapping for node `node` (its name, /name, a namespaced
    key ending in /name, or a wildcard); the node's own entry wins over a wildcard."""
    if not isinstance(data, dict):
        return None
    found, wild = None, None
    for key, section in data.items():
        if not isinstance(section, dict):
            continue
        key = str(key)
        params = section.get("ros__parameters")
        if isinstance(params, dict) and name in params:
            if key in _WILDCARDS:
                wild = params[name]
            elif key.rstrip("/").rsplit("/", 1)[-1] == node:
                found = params[name]
        else:  # a namespace level: {ns: {node: {ros__parameters: ...}}}
            nested = _file_value(section, node, name)
            if nested is not None:
                found = nested
    return found if found is not None else wild


def startup_value(args: Sequence[str], node: str, name: str) -> Any:
    """The value parameter `name` of node `node` starts with, from the command line `args`
    (-p rules first, then params files); None if neither sets it or a file is unreadable."""
    rules = [o for o in command_line_overrides(args) if o.name == name and o.applies_to(node)]
    if rules:
        return rules[-1].value
    value = None
    for path in (value for flag, value in ros_flags(args) if flag == "--params-file"):
        try:
            data = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError):
            return None
        found = _file_value(data, node, name)
        if found is not None:
            value = found
    return value


def publication_mode_for(mode: Any) -> str:
    """ASYNCHRONOUS for real time (any value but 'lockstep'), SYNCHRONOUS for lockstep."""
    return "SYNCHRONOUS" if mode == "lockstep" else "ASYNCHRONOUS"


def choose_publication_mode(args: Sequence[str] | None, node: str, default_mode: str) -> str:
    """Set RMW_FASTRTPS_PUBLICATION_MODE for the mode `node` starts in (None args:
    sys.argv), unless it is set already; the value in effect."""
    if os.environ.get(ENV):
        return os.environ[ENV]
    mode = startup_value(sys.argv if args is None else args, node, "mode")
    os.environ[ENV] = publication_mode_for(default_mode if mode is None else mode)
    return os.environ[ENV]
