"""Standard ROS 2 messages of the hand and the disk, built from the engine's state.

The per-tick messages are packed straight into CDR bytes (`cdr.Layout`) and published as
such, several times cheaper than filling rclpy message objects. Conventions (docs/ROS.md):
frame `palm`, joint order JOINT_NAMES with closing-positive positions, efforts as
closing-positive resisting torques (N m), contact bodies in BODY_NAMES order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

from ..engine import Engine
from ..params import BODY_NAMES, JOINT_NAMES, GraspInputs
from .cdr import Layout

__all__ = [
    "FRAME",
    "CLOCK",
    "JOINT_STATES",
    "JOINT_COMMANDS",
    "OBJECT_POSE",
    "OBJECT_TWIST",
    "CONTACT_STATE",
    "TRIAL_ID",
    "TRIAL_STATUS",
    "MARKERS",
    "DIAGNOSTICS",
    "GRASP_PHASE",
    "GRASP_OUTCOME",
    "contact_wrench_topic",
    "contact_point_topic",
    "DATA_QOS",
    "latched_qos",
    "stamp",
    "nanoseconds",
    "JOINT_STATE_CDR",
    "JOINT_COMMAND_CDR",
    "Stamp",
    "split_ns",
    "joint_state_cdr",
    "joint_command_cdr",
    "clock_cdr",
    "object_cdr",
    "contact_state_cdr",
    "contact_cdr",
    "hand_markers",
    "status",
    "values_of",
]

FRAME = "palm"
_NS = 1_000_000_000

# Topics (docs/ROS.md, "Topics and services")
CLOCK = "/clock"
JOINT_STATES = "/joint_states"
JOINT_COMMANDS = "/joint_commands"
OBJECT_POSE = "/object/pose"
OBJECT_TWIST = "/object/twist"
CONTACT_STATE = "/contact/state"
TRIAL_ID = "/trial_id"
TRIAL_STATUS = "/trial/status"
MARKERS = "/hand/markers"
DIAGNOSTICS = "/diagnostics"
GRASP_PHASE = "/grasp/phase"
GRASP_OUTCOME = "/grasp/outcome"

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


def contact_wrench_topic(body: str) -> str:
    """Force of `body` on the object (geometry_msgs/WrenchStamped)."""
    return f"/contact/{body}/wrench"


def contact_point_topic(body: str) -> str:
    """Contact point of `body` on the object's rim (geometry_msgs/PointStamped)."""
    return f"/contact/{body}/point"


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time of an integer time in nanoseconds."""
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def nanoseconds(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(t.sec) * _NS + int(t.nanosec)


# CDR layouts of the per-tick messages (their frame ids, names and lengths never change)
JOINT_STATE_CDR = (
    Layout().stamp().string("").strings(JOINT_NAMES).double_seq(4).double_seq(4).double_seq(4)
).done()
JOINT_COMMAND_CDR = (
    Layout().stamp().string("").strings(JOINT_NAMES).uint32(0).double_seq(4).uint32(0)
).done()
CLOCK_CDR = Layout().stamp().done()
POSE_CDR = Layout().stamp().string(FRAME).doubles(7).done()  # PoseStamped
TWIST_CDR = Layout().stamp().string(FRAME).doubles(6).done()  # TwistStamped, WrenchStamped
POINT_CDR = Layout().stamp().string(FRAME).doubles(3).done()  # PointStamped
UINT8_CDR = Layout().run("B", 1).done()

Stamp = tuple[int, int]  # (sec, nanosec)


def split_ns(ns: int) -> Stamp:
    """(sec, nanosec) of an integer time in nanoseconds."""
    sec, nanosec = divmod(ns, _NS)
    return sec, nanosec


def joint_state_cdr(engine: Engine, t: Stamp) -> bytes:
    """sensor_msgs/JointState: closing-positive q (rad), realised speeds (rad/s), resisting
    torques (N m), in JOINT_NAMES order."""
    return JOINT_STATE_CDR.pack(t, engine.q.tolist(), engine.qd.tolist(), engine.effort.tolist())


def joint_command_cdr(t: Stamp, velocities: Sequence[float]) -> bytes:
    """The controller's command: joint speeds (rad/s, closing-positive) answering tick `t`."""
    return JOINT_COMMAND_CDR.pack(t, velocities)


def clock_cdr(t: Stamp) -> bytes:
    """rosgraph_msgs/Clock."""
    return CLOCK_CDR.pack(t)


def object_cdr(engine: Engine, t: Stamp) -> tuple[bytes, bytes]:
    """geometry_msgs/PoseStamped and TwistStamped of the disk (frame palm)."""
    x, y, theta = engine.pose
    vx, vy, w = engine.twist
    half = 0.5 * theta
    pose = POSE_CDR.pack(t, (x, y, 0.0, 0.0, 0.0, math.sin(half), math.cos(half)))
    twist = TWIST_CDR.pack(t, (vx, vy, 0.0, 0.0, 0.0, w))
    return pose, twist


def contact_state_cdr(mask: int) -> bytes:
    """std_msgs/UInt8: the 5-bit CONTACT variable (bit i = BODY_NAMES[i])."""
    return UINT8_CDR.pack((mask,))


def contact_cdr(engine: Engine, t: Stamp, bodies: Sequence[int]) -> list[tuple[int, bytes, bytes]]:
    """(body, WrenchStamped, PointStamped) of each body in `bodies`: the force of the body on
    the object (N) in frame palm, its moment about the palm origin (N m), and the contact
    point on the object's rim (m)."""
    forces = engine.contact_forces.tolist()
    points = engine.contact_points.tolist()
    normals = engine.contact_normals.tolist()
    out = []
    for b in bodies:
        fn, ft = forces[b]
        nx, ny = normals[b]
        px, py = points[b]
        fx = fn * nx - ft * ny  # t = z x n = (-n_y, n_x)
        fy = fn * ny + ft * nx
        wrench = TWIST_CDR.pack(t, (fx, fy, 0.0, 0.0, 0.0, px * fy - py * fx))
        out.append((b, wrench, POINT_CDR.pack(t, (px, py, 0.0))))
    return out


def _capsule(
    markers: list[Marker],
    t: Time,
    ns: str,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    radius: float,
    height: float,
    color: tuple[float, float, float],
) -> None:
    """A capsule (segment a-b swept by a disc of `radius`) as a box and two end cylinders."""
    length = math.hypot(bx - ax, by - ay)
    yaw = math.atan2(by - ay, bx - ax)
    shapes = [(Marker.CUBE, 0.5 * (ax + bx), 0.5 * (ay + by), length, 2.0 * radius)]
    shapes += [(Marker.CYLINDER, ax, ay, 2.0 * radius, 2.0 * radius)]
    shapes += [(Marker.CYLINDER, bx, by, 2.0 * radius, 2.0 * radius)]
    for k, (kind, cx, cy, sx, sy) in enumerate(shapes):
        m = Marker()
        m.header.frame_id = FRAME
        m.header.stamp = t
        m.ns = ns
        m.id = k
        m.type = kind
        m.action = Marker.ADD
        m.pose.position.x = cx
        m.pose.position.y = cy
        m.pose.position.z = 0.5 * height
        m.pose.orientation.z = math.sin(0.5 * yaw)
        m.pose.orientation.w = math.cos(0.5 * yaw)
        m.scale.x = max(sx, 1e-6)
        m.scale.y = max(sy, 1e-6)
        m.scale.z = height
        m.color.r, m.color.g, m.color.b = color
        m.color.a = 1.0
        markers.append(m)


def hand_markers(inputs: GraspInputs, engine: Engine, t: Time) -> MarkerArray:
    """The palm and the four links as capsules of their real size, and the disk."""
    q = engine.q.tolist()
    half_p = 0.5 * inputs.P
    ll, lu = inputs.L_L, inputs.L_U
    height = inputs.H
    markers: list[Marker] = []
    grey = (0.55, 0.55, 0.6)
    _capsule(markers, t, "palm", -half_p, 0.0, half_p, 0.0, inputs.P_O, height, grey)
    for f, (lower, upper, radius) in enumerate(((0, 2, inputs.E_1), (1, 3, inputs.E_2))):
        sign = 1.0 if f == 0 else -1.0  # finger 2 is the mirror image of finger 1
        root = (sign * half_p, 0.0)
        a = q[lower]
        tip = (sign * (half_p + ll * math.cos(a)), ll * math.sin(a))
        b = a + q[upper]
        end = (
            sign * (half_p + ll * math.cos(a) + lu * math.cos(b)),
            ll * math.sin(a) + lu * math.sin(b),
        )
        names = BODY_NAMES[lower], BODY_NAMES[upper]
        _capsule(markers, t, f"link_{names[0]}", *root, *tip, radius, height, (0.2, 0.45, 0.8))
        _capsule(markers, t, f"link_{names[1]}", *tip, *end, radius, height, (0.3, 0.65, 0.9))
    x, y, theta = engine.pose
    disk = Marker()
    disk.header.frame_id = FRAME
    disk.header.stamp = t
    disk.ns = "object"
    disk.id = 0
    disk.type = Marker.CYLINDER
    disk.action = Marker.ADD
    disk.pose.position.x = x
    disk.pose.position.y = y
    disk.pose.position.z = 0.5 * height
    disk.pose.orientation.z = math.sin(0.5 * theta)
    disk.pose.orientation.w = math.cos(0.5 * theta)
    disk.scale.x = disk.scale.y = 2.0 * inputs.R
    disk.scale.z = height
    disk.color.r, disk.color.g, disk.color.b, disk.color.a = 0.85, 0.55, 0.2, 1.0
    mark = Marker()  # a radius drawn on top of the disk shows its rotation
    mark.header = disk.header
    mark.ns = "object"
    mark.id = 1
    mark.type = Marker.CUBE
    mark.action = Marker.ADD
    mark.pose.position.x = x + 0.5 * inputs.R * math.cos(theta)
    mark.pose.position.y = y + 0.5 * inputs.R * math.sin(theta)
    mark.pose.position.z = height + 0.001
    mark.pose.orientation = disk.pose.orientation
    mark.scale.x = inputs.R
    mark.scale.y = 0.1 * inputs.R
    mark.scale.z = 0.002
    mark.color.r = mark.color.g = mark.color.b = 0.1
    mark.color.a = 1.0
    markers += [disk, mark]
    return MarkerArray(markers=markers)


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
