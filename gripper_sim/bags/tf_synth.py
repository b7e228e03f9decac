"""/tf for bags: the frame tree computed from the recorded /joint_states and /object/pose.

The live graph here has no tf2_msgs type support, so sim_node cannot publish /tf; the
recorder writes it instead (the rosbags Jazzy typestore knows tf2_msgs/msg/TFMessage).
Each /joint_states message yields a TFMessage of the four link frames with the same
stamp, each /object/pose one of the object frame: every frame resolves at every stamp the
simulator published. The link frames need P and L_L, taken from the latest /trial/status
(states that arrive before any status wait, up to PENDING_MAX of them).
"""

from __future__ import annotations

import math
from typing import Any

from ..protocol import messages as m
from ..protocol import scene
from .writer import typestore

__all__ = ["TfSynthesizer", "SOURCE_TOPICS", "PENDING_MAX"]

SOURCE_TOPICS = frozenset({m.JOINT_STATES, m.OBJECT_POSE, m.TRIAL_STATUS})
PENDING_MAX = 100_000


class TfSynthesizer:
    """Turns recorded messages into /tf messages (CDR bytes), see the module docstring."""

    def __init__(self, geometry: tuple[float, float] | None = None) -> None:
        self._geometry = geometry  # (P, L_L), m: from a status, or the previous bag's
        self._pending: list[tuple[tuple[int, int], list[float], Any]] = []
        self.dropped = 0  # states that arrived before any status and did not fit PENDING_MAX

    @property
    def geometry(self) -> tuple[float, float] | None:
        """(P, L_L) in m of the latest /trial/status, or None before any."""
        return self._geometry

    @property
    def waiting(self) -> int:
        """States held until a /trial/status gives the geometry."""
        return len(self._pending)

    def feed(self, topic: str, data: bytes, tag: Any = None) -> list[tuple[Any, bytes]]:
        """The /tf messages that `data` on `topic` implies, each with the `tag` of the
        message it came from (the recorder passes the log time)."""
        if topic == m.JOINT_STATES:
            t, q = _joint_state(data)
            if self._geometry is None:
                if len(self._pending) < PENDING_MAX:
                    self._pending.append((t, q, tag))
                else:
                    self.dropped += 1
                return []
            return [(tag, scene.tf_links_cdr(*self._geometry, q, t))]
        if topic == m.OBJECT_POSE:
            t, pose = _object_pose(data)
            return [(tag, scene.tf_object_cdr(pose, t))]
        if topic == m.TRIAL_STATUS:
            geometry = _geometry(data)
            if geometry is None:
                return []
            self._geometry = geometry
            pending, self._pending = self._pending, []
            return [(tg, scene.tf_links_cdr(*geometry, q, t)) for t, q, tg in pending]
        return []


def _joint_state(data: bytes) -> tuple[tuple[int, int], list[float]]:
    parsed = m.JOINT_STATE_CDR.unpack(data)
    if parsed is not None:
        (sec, nanosec), position = parsed[0], parsed[1]
        return (int(sec), int(nanosec)), [float(v) for v in position]
    msg = typestore().deserialize_cdr(data, "sensor_msgs/msg/JointState")
    stamp = msg.header.stamp
    return (stamp.sec, stamp.nanosec), [float(v) for v in msg.position[:4]]


def _object_pose(data: bytes) -> tuple[tuple[int, int], tuple[float, float, float]]:
    parsed = m.POSE_CDR.unpack(data)
    if parsed is not None:
        (sec, nanosec), (x, y, _, _, _, qz, qw) = parsed[0], parsed[1]
        return (int(sec), int(nanosec)), (float(x), float(y), 2.0 * math.atan2(qz, qw))
    msg = typestore().deserialize_cdr(data, "geometry_msgs/msg/PoseStamped")
    p, o = msg.pose.position, msg.pose.orientation
    stamp = msg.header.stamp
    return (stamp.sec, stamp.nanosec), (p.x, p.y, 2.0 * math.atan2(o.z, o.w))


def _geometry(data: bytes) -> tuple[float, float] | None:
    """(P, L_L) from a sim /trial/status, or None for another DiagnosticStatus."""
    msg = typestore().deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticStatus")
    values = {kv.key: kv.value for kv in msg.values}
    try:
        return float(values["input.P"]), float(values["input.L_L"])
    except (KeyError, ValueError):
        return None
