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
the start-up value of a parameter from the command line instead, merging `-p` rules and
`--params-file`s the way rcl and rclpy do. `choose_publication_mode` sets the
variable for the start-up `mode` unless the user has set it.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from .spin import parameter_rule, ros_flags

__all__ = [
    "ENV",
    "full_name",
    "startup_value",
    "publication_mode_for",
    "choose_publication_mode",
]

ENV = "RMW_FASTRTPS_PUBLICATION_MODE"
WILDCARD = "/**"


def _key(name: str) -> str:
    """A node entry's key as rcl stores it: a fully qualified name (or the wildcard)."""
    name = name.strip()
    return WILDCARD if name in ("/**", "**") else "/" + name.strip("/")


def full_name(args: Sequence[str], node: str) -> str:
    """The fully qualified name node `node` gets from the `-r __node:=` / `-r __ns:=`
    remaps of `args` (also `node:__node:=`)."""
    name, ns = node, "/"
    for flag, rule in ros_flags(args):
        target, sep, value = rule.partition(":=")
        if flag not in ("-r", "--remap") or not sep:
            continue
        owner, colon, key = target.rpartition(":")
        if colon and owner != node:
            continue
        if key == "__node":
            name = value
        elif key == "__ns":
            ns = value
    ns = ns.strip("/")
    return f"/{ns}/{name}" if ns else f"/{name}"


def _file_entries(data: Any, prefix: str = "") -> list[tuple[str, dict[str, Any]]]:
    """(node key, parameters) of a params file, in file order; namespaces nest."""
    out: list[tuple[str, dict[str, Any]]] = []
    if not isinstance(data, dict):
        return out
    for key, section in data.items():
        if not isinstance(section, dict):
            continue
        path = f"{prefix}/{str(key).strip('/')}" if prefix else str(key)
        params = section.get("ros__parameters")
        if isinstance(params, dict):
            out.append((_key(path), params))
        else:
            out.extend(_file_entries(section, path))
    return out


def startup_value(args: Sequence[str], node: str, name: str) -> Any:
    """The value parameter `name` of node `node` starts with, from the command line `args`
    (None: not set there, or a params file cannot be read), merged as rcl and rclpy do:
    `-p` rules (node-less ones in the wildcard entry `/**`) and params files fill one
    table of node entries in command-line order, a later value replacing an earlier one
    inside its entry; the node then applies the entries that match it (`/**` and its
    fully qualified name, after remaps) in the order they were first created. Other
    wildcard patterns than `/**` are not matched."""
    entries: dict[str, dict[str, Any]] = {}
    for flag, value in ros_flags(args):
        rule = parameter_rule(flag, value)
        if rule is not None:
            entries.setdefault(_key(rule.node or WILDCARD), {})[rule.name] = rule.value
        elif flag == "--params-file":
            try:
                data = yaml.safe_load(Path(value).read_text())
            except (OSError, yaml.YAMLError):
                return None
            for key, params in _file_entries(data):
                entries.setdefault(key, {}).update(params)
    me = full_name(args, node)
    found = None
    for key, params in entries.items():
        if key in (WILDCARD, me) and name in params:
            found = params[name]
    return found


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
