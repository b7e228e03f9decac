"""What the live view serves for one engine tick, shared by sim_node and `gripper-sim live`.

`tick_messages` returns (topic, typename, CDR bytes) of everything sim_node publishes for
a tick, built by the same functions (`messages`, `scene`), plus /tf: the whole frame tree
(the link frames and the object frame) in one message every tick, which Foxglove's 3D
panel needs to place the frame-locked hand markers (display frame `palm`).
`trial_messages` gives the scene of a new trial: /tf of its first state, then
/hand/markers, so that no marker is ever older than the first transform of its frame.
`frame_messages` gives the hand's latched frames, /robot_description (the URDF) and
/tf_static (the fingertips): they outlast a trial, so sim_node hands the current ones to
its live view and bags at every trial start (FRAME_TOPICS), whenever they were published.
The rules of *when* (publish_every, the marker rate, which contact bodies) stay with the
caller, so the live view shows what sim_node publishes.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..core import layout as L
from ..core.trial import initial_state
from ..model.engine import Engine, pack_params
from ..model.params import BODY_NAMES, GraspInputs
from . import messages as m
from . import scene
from .cdr import Layout
from .urdf import description_cdr, robot_description, tip_static_cdr

__all__ = [
    "LiveMessage",
    "TYPES",
    "LATCHED_TOPICS",
    "LIVE_LATCHED",
    "FRAME_TOPICS",
    "ONE_TRIAL_TOPICS",
    "tick_messages",
    "trial_messages",
    "frame_messages",
    "trial_id_cdr",
    "phase_text",
    "contact_text",
]

LiveMessage = tuple[str, str, bytes]  # topic, typename, CDR bytes

JOINT_STATE = "sensor_msgs/msg/JointState"
CLOCK = "rosgraph_msgs/msg/Clock"
POSE = "geometry_msgs/msg/PoseStamped"
TWIST = "geometry_msgs/msg/TwistStamped"
UINT8 = "std_msgs/msg/UInt8"
UINT32 = "std_msgs/msg/UInt32"
WRENCH = "geometry_msgs/msg/WrenchStamped"
POINT = "geometry_msgs/msg/PointStamped"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
STATUS = "diagnostic_msgs/msg/DiagnosticStatus"
STRING = "std_msgs/msg/String"

#: Message type of every topic the live view serves.
TYPES: dict[str, str] = {
    m.JOINT_STATES: JOINT_STATE,
    m.JOINT_COMMANDS: JOINT_STATE,
    scene.TF_TOPIC: scene.TF_TYPE,
    scene.TF_STATIC_TOPIC: scene.TF_TYPE,
    scene.ROBOT_DESCRIPTION_TOPIC: STRING,
    m.CLOCK: CLOCK,
    m.OBJECT_POSE: POSE,
    m.OBJECT_TWIST: TWIST,
    m.CONTACT_STATE: UINT8,
    **{m.contact_wrench_topic(b): WRENCH for b in BODY_NAMES},
    **{m.contact_point_topic(b): POINT for b in BODY_NAMES},
    scene.CONTACT_MARKERS: MARKER_ARRAY,
    m.JOINT_LIMITS: JOINT_STATE,
    m.MARKERS: MARKER_ARRAY,
    m.TRIAL_ID: UINT32,
    m.TRIAL_STATUS: STATUS,
    m.GRASP_PHASE: STATUS,
    m.GRASP_OUTCOME: STATUS,
}
#: The hand's latched frames: they hold until the hand changes, across trials.
FRAME_TOPICS: tuple[str, ...] = (scene.ROBOT_DESCRIPTION_TOPIC, scene.TF_STATIC_TOPIC)
#: The topics whose every message is of one trial: all of TYPES but the hand's frames.
ONE_TRIAL_TOPICS: frozenset[str] = frozenset(TYPES) - frozenset(FRAME_TOPICS)
#: Transient-local in ROS: their last message is sent again to a client that subscribes.
LATCHED_TOPICS: tuple[str, ...] = (
    *FRAME_TOPICS,
    m.MARKERS,
    m.TRIAL_ID,
    m.TRIAL_STATUS,
    m.GRASP_PHASE,
    m.GRASP_OUTCOME,
)
#: What the live view hands a client that subscribes late: the latched topics (the URDF
#: and the fingertip frames among them) and the current scene (frame tree, force arrows
#: and phase text, torque thresholds), so a client that joins after the trial draws its
#: last state.
LIVE_LATCHED: tuple[str, ...] = (
    *LATCHED_TOPICS,
    scene.TF_TOPIC,
    scene.CONTACT_MARKERS,
    m.JOINT_LIMITS,
)


_UINT32_CDR = Layout().run("I", 4).done()


def trial_id_cdr(trial_id: int) -> bytes:
    """std_msgs/UInt32 of /trial_id (sim_node publishes the same message object)."""
    return _UINT32_CDR.pack((trial_id,))


def phase_text(finger_1: str, finger_2: str) -> str:
    """The drive phases as sim_node shows them in /contact/markers."""
    return f"finger 1: {finger_1}, finger 2: {finger_2}"


def contact_text(phases: str, mask: int) -> str:
    """The /contact/markers text: the drive phases and the CONTACT bodies."""
    touching = "+".join(b for k, b in enumerate(BODY_NAMES) if mask >> k & 1) or "none"
    return f"{phases}  |  CONTACT {touching}"


def tick_messages(
    engine: Engine,
    inputs: GraspInputs,
    t: m.Stamp,
    *,
    full: bool = True,
    bodies: Sequence[int] = (),
    markers_text: str | None = None,
    joint_states: bool = True,
    tf: bool = True,
) -> list[LiveMessage]:
    """The messages of one tick stamped `t`: /joint_states and /tf (unless switched off);
    with `full` also /clock, /object/pose and /twist, /contact/state, the wrench and point
    of each body in `bodies`, and /contact/markers (with `markers_text`) and /joint_limits
    unless `markers_text` is None. sim_node publishes these bytes and hands the same to
    its sinks."""
    out: list[LiveMessage] = []
    if joint_states:
        out.append((m.JOINT_STATES, JOINT_STATE, m.joint_state_cdr(engine, t)))
    if tf:
        tree = scene.tf_tree_cdr(inputs.P, inputs.L_L, engine.q.tolist(), engine.pose, t)
        out.append((scene.TF_TOPIC, scene.TF_TYPE, tree))
    if not full:
        return out
    out.append((m.CLOCK, CLOCK, m.clock_cdr(t)))
    pose, twist = m.object_cdr(engine, t)
    out.append((m.OBJECT_POSE, POSE, pose))
    out.append((m.OBJECT_TWIST, TWIST, twist))
    mask = engine.contact
    out.append((m.CONTACT_STATE, UINT8, m.contact_state_cdr(mask)))
    for b, wrench, point in m.contact_cdr(engine, t, bodies):
        out.append((m.contact_wrench_topic(BODY_NAMES[b]), WRENCH, wrench))
        out.append((m.contact_point_topic(BODY_NAMES[b]), POINT, point))
    if markers_text is not None:
        cdr = scene.contact_markers_cdr(
            inputs,
            t,
            mask,
            engine.contact_forces.tolist(),
            engine.contact_points.tolist(),
            engine.contact_normals.tolist(),
            markers_text,
        )
        out.append((scene.CONTACT_MARKERS, MARKER_ARRAY, cdr))
        out.append((m.JOINT_LIMITS, JOINT_STATE, m.joint_limits_cdr(inputs, t)))
    return out


def trial_messages(inputs: GraspInputs, t: m.Stamp) -> list[LiveMessage]:
    """The scene of a new trial whose first state is stamped `t`: /tf of that state (the
    engine's initial state of `inputs`: the open hand, the disk at its start), then the
    latched /hand/markers."""
    st = initial_state(pack_params(inputs))
    q = st[L.S_Q : L.S_Q + 4].tolist()
    pose = (float(st[L.S_X]), float(st[L.S_Y]), float(st[L.S_TH]))
    tree = scene.tf_tree_cdr(inputs.P, inputs.L_L, q, pose, t)
    return [
        (scene.TF_TOPIC, scene.TF_TYPE, tree),
        (m.MARKERS, MARKER_ARRAY, scene.hand_markers_cdr(inputs, t)),
    ]


def frame_messages(inputs: GraspInputs, t: m.Stamp) -> list[LiveMessage]:
    """The hand's latched frames (FRAME_TOPICS order): /robot_description (the URDF of
    `inputs`) and /tf_static (its fingertips, stamped `t`)."""
    return [
        (scene.ROBOT_DESCRIPTION_TOPIC, STRING, description_cdr(robot_description(inputs))),
        (scene.TF_STATIC_TOPIC, scene.TF_TYPE, tip_static_cdr(inputs, t)),
    ]
