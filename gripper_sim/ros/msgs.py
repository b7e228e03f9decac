"""ROS 2 message objects and QoS profiles shared by the nodes (the CDR packers of the
per-tick messages are in gripper_sim.protocol.messages, which imports no ROS package)."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "DATA_QOS",
    "STREAM_QOS",
    "latched_qos",
    "matching_qos",
    "message_class",
    "stamp",
    "nanoseconds",
    "status",
    "values_of",
]

_NS = 1_000_000_000

#: Per-tick data: reliable, so that a recorder or a test sees every tick.
DATA_QOS = QoSProfile(
    depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)


def latched_qos(depth: int = 1) -> QoSProfile:
    """Reliable, transient-local: a late subscriber still gets the last `depth` messages."""
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def matching_qos(offered: list[QoSProfile], depth: int, *, keep_all: bool) -> QoSProfile:
    """A subscription's QoS that matches every publisher offering `offered`: RELIABLE
    unless one is best-effort (a reliable reader does not match it), TRANSIENT_LOCAL if
    every one is (a transient-local reader does not match a volatile one), else VOLATILE;
    KEEP_ALL if `keep_all`, else KEEP_LAST `depth`."""
    best_effort = any(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def message_class(msgtype: str) -> Any:
    """The Python message class of `msgtype` ('pkg/msg/Name'); ImportError, AttributeError
    or ValueError if it is not installed or not such a name."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


#: sim_node's per-trial streams (/clock, /joint_states, /object/*, /contact/*,
#: /joint_limits): reliable KEEP_LAST like the data (a reliable KEEP_LAST writer drops what
#: a lagging reader has not acknowledged once `depth` newer samples exist, so depth 1 lost
#: clocks even in lockstep), and transient-local, so that a subscriber that matches late
#: (a recorder discovers each topic on its own, after the sim's first messages on it may
#: have gone) still gets the writer's last `depth` messages; a volatile subscriber matches
#: too and gets only new ones.
STREAM_QOS = latched_qos(DATA_QOS.depth)


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time of an integer time in nanoseconds."""
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def nanoseconds(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(t.sec) * _NS + int(t.nanosec)


def status(
    name: str, message: str, values: Mapping[str, Any], level: bytes = DiagnosticStatus.OK
) -> DiagnosticStatus:
    """A diagnostic_msgs/DiagnosticStatus with string key-values (floats as exact repr)."""
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id="gripper_sim",
        values=[KeyValue(key=str(k), value=_text(v)) for k, v in values.items()],
    )


def _text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple):
        return ",".join(_text(v) for v in value)
    return str(value)


def values_of(msg: DiagnosticStatus) -> dict[str, str]:
    """The key-values of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in msg.values}
