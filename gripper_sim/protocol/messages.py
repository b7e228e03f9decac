"""Standard ROS 2 messages of the hand and the disk, packed as CDR from the engine's state.

The per-tick messages are packed straight into CDR bytes (`cdr.Layout`) and published as
such, several times cheaper than filling rclpy message objects. Conventions (docs/ROS.md):
frame `palm`, joint order JOINT_NAMES with closing-positive positions, efforts as
closing-positive resisting torques (N m), contact bodies in BODY_NAMES order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..model.engine import Engine
from ..model.params import JOINT_NAMES, GraspInputs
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
    "JOINT_LIMITS",
    "contact_wrench_topic",
    "contact_point_topic",
    "JOINT_STATE_CDR",
    "JOINT_COMMAND_CDR",
    "Stamp",
    "split_ns",
    "joint_state_cdr",
    "joint_command_cdr",
    "joint_limits_cdr",
    "clock_cdr",
    "object_cdr",
    "contact_state_cdr",
    "contact_cdr",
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
JOINT_LIMITS = "/joint_limits"


def contact_wrench_topic(body: str) -> str:
    """Force of `body` on the object (geometry_msgs/WrenchStamped)."""
    return f"/contact/{body}/wrench"


def contact_point_topic(body: str) -> str:
    """Contact point of `body` on the object's rim (geometry_msgs/PointStamped)."""
    return f"/contact/{body}/point"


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


def joint_limits_cdr(inputs: GraspInputs, t: Stamp) -> bytes:
    """/joint_limits (sensor_msgs/JointState, JOINT_NAMES order): position = the travel
    limits (rad), velocity = the drive speeds omega (rad/s), effort = the torque
    thresholds T_A..T_D (N m) of the trial; sent with the markers so that a plot shows the
    thresholds as lines next to the efforts."""
    return JOINT_STATE_CDR.pack(t, inputs.q_max, inputs.omegas, inputs.torque_limits)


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
