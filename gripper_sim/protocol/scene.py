"""The hand's scene for Foxglove (and RViz): a frame tree and markers, packed as CDR.

Frame tree (root and display frame `palm`, z up out of the table)::

    palm -> link_A -> link_C        (finger 1: joint A at (P/2, 0), yaw q_A; C at L_L, yaw q_C)
    palm -> link_B -> link_D        (finger 2, the mirror image: yaw pi - q_B, then -q_D)
    palm -> object                  (the disk: (x, y), yaw theta)

Each link frame has its x axis along the link, from its joint, so the link is the capsule
(0, 0)-(L, 0) of radius E in its own frame (a box of 0..L by 2E for the `square` end
shape, whose end cylinders are then shrunk to nothing). The hand markers (`hand_markers_cdr`) are
therefore constant for a trial, frame-locked to their frames and moved by /tf; the
contact markers (`contact_markers_cdr`) carry the per-tick part: a force arrow per
touching body and the drive phase as text. Nothing here imports rclpy: the recorder, the
live view and the tests share these functions with sim_node.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

from ..model.params import BODY_NAMES, GraspInputs
from .cdr import Layout

__all__ = [
    "DISPLAY_FRAME",
    "LINK_FRAMES",
    "OBJECT_FRAME",
    "FRAME_PARENTS",
    "TF_TOPIC",
    "TF_TYPE",
    "TF_STATIC_TOPIC",
    "ROBOT_DESCRIPTION_TOPIC",
    "CONTACT_MARKERS",
    "Transform2D",
    "link_transforms",
    "object_transform",
    "tf_links_cdr",
    "tf_object_cdr",
    "tf_tree_cdr",
    "tf_cdr",
    "hand_marker_specs",
    "hand_markers_cdr",
    "arrow_scale",
    "contact_markers_cdr",
    "WORKSPACE_POINTS",
]

DISPLAY_FRAME = "palm"
#: Link frames in joint order (q[0..3] = A, B, C, D).
LINK_FRAMES: tuple[str, str, str, str] = ("link_A", "link_B", "link_C", "link_D")
OBJECT_FRAME = "object"
FRAME_PARENTS: dict[str, str] = {
    "link_A": DISPLAY_FRAME,
    "link_B": DISPLAY_FRAME,
    "link_C": "link_A",
    "link_D": "link_B",
    OBJECT_FRAME: DISPLAY_FRAME,
}
TF_TOPIC = "/tf"
TF_TYPE = "tf2_msgs/msg/TFMessage"
#: The frames fixed for a trial (the fingertips, protocol/urdf.py): latched, as tf2's
#: StaticTransformBroadcaster sends them.
TF_STATIC_TOPIC = "/tf_static"
#: The URDF of the trial's hand (std_msgs/String, latched, as robot_state_publisher's).
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
CONTACT_MARKERS = "/contact/markers"
#: Longest force arrow, in disk radii.
ARROW_MAX_R = 3.0
#: Points of the workspace outline (a half circle of radius workspace_radius, closed).
WORKSPACE_POINTS = 92

# visualization_msgs/Marker constants (Jazzy)
ARROW, CUBE, CYLINDER, LINE_STRIP, TEXT_VIEW_FACING = 0, 1, 3, 4, 9
ADD, DELETE = 0, 2

_GREY = (0.55, 0.55, 0.6, 1.0)
_LOWER = (0.2, 0.45, 0.8, 1.0)
_UPPER = (0.3, 0.65, 0.9, 1.0)
_DISK = (0.85, 0.55, 0.2, 1.0)
_MARK = (0.1, 0.1, 0.1, 1.0)
_OUTLINE = (0.3, 0.3, 0.3, 0.8)
_FORCE = (0.85, 0.1, 0.1, 1.0)
_TEXT = (0.1, 0.1, 0.1, 1.0)

Transform2D = tuple[str, str, float, float, float]  # child, parent, x (m), y (m), yaw (rad)


# ---------------------------------------------------------------------- frames
def link_transforms(P: float, L_L: float, q: Sequence[float]) -> list[Transform2D]:
    """The four link frames at joint angles q (closing-positive, JOINT_NAMES order)."""
    half_p = 0.5 * P
    return [
        ("link_A", DISPLAY_FRAME, half_p, 0.0, q[0]),
        ("link_B", DISPLAY_FRAME, -half_p, 0.0, math.pi - q[1]),
        ("link_C", "link_A", L_L, 0.0, q[2]),
        ("link_D", "link_B", L_L, 0.0, -q[3]),
    ]


def object_transform(pose: Sequence[float]) -> Transform2D:
    """The disk's frame at pose (x (m), y (m), theta (rad)) in the palm frame."""
    return (OBJECT_FRAME, DISPLAY_FRAME, pose[0], pose[1], pose[2])


def _tf_layout(transforms: Sequence[tuple[str, str]]) -> Layout:
    """tf2_msgs/TFMessage of fixed (child, parent) frames: per transform stamp and 7 doubles."""
    layout = Layout().uint32(len(transforms))
    for child, parent in transforms:
        layout.stamp().string(parent).string(child).doubles(7)
    return layout.done()


TF_LINKS_CDR = _tf_layout([(c, p) for c, p, *_ in link_transforms(0.0, 0.0, (0.0,) * 4)])
TF_OBJECT_CDR = _tf_layout([(OBJECT_FRAME, DISPLAY_FRAME)])
TF_TREE_CDR = _tf_layout(
    [(c, p) for c, p, *_ in link_transforms(0.0, 0.0, (0.0,) * 4)] + [(OBJECT_FRAME, DISPLAY_FRAME)]
)


def _tf_runs(transforms: Sequence[Transform2D], t: tuple[int, int]) -> list[Sequence[float]]:
    runs: list[Sequence[float]] = []
    for _, _, x, y, yaw in transforms:
        runs += [t, (x, y, 0.0, 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))]
    return runs


def tf_links_cdr(P: float, L_L: float, q: Sequence[float], t: tuple[int, int]) -> bytes:
    """/tf (tf2_msgs/TFMessage) of the four link frames, stamped t = (sec, nanosec)."""
    return TF_LINKS_CDR.pack(*_tf_runs(link_transforms(P, L_L, q), t))


def tf_object_cdr(pose: Sequence[float], t: tuple[int, int]) -> bytes:
    """/tf (tf2_msgs/TFMessage) of the object frame, stamped t."""
    return TF_OBJECT_CDR.pack(*_tf_runs([object_transform(pose)], t))


def tf_tree_cdr(
    P: float, L_L: float, q: Sequence[float], pose: Sequence[float], t: tuple[int, int]
) -> bytes:
    """/tf of the whole frame tree in one message (the four links, then the object),
    stamped t: a client that keeps only the last /tf message can place every frame."""
    transforms = [*link_transforms(P, L_L, q), object_transform(pose)]
    return TF_TREE_CDR.pack(*_tf_runs(transforms, t))


@lru_cache(maxsize=8)
def _fixed_layout(frames: tuple[tuple[str, str], ...]) -> Layout:
    return _tf_layout(frames)


def tf_cdr(transforms: Sequence[Transform2D], t: tuple[int, int]) -> bytes:
    """tf2_msgs/TFMessage of any (child, parent, x, y, yaw) transforms, each stamped t
    (e.g. /tf_static: the fingertips of protocol/urdf.py)."""
    layout = _fixed_layout(tuple((child, parent) for child, parent, *_ in transforms))
    return layout.pack(*_tf_runs(transforms, t))


# ---------------------------------------------------------------------- markers
def _marker(
    layout: Layout,
    frame: str,
    ns: str,
    ident: int,
    kind: int,
    color: tuple[float, float, float, float],
    *,
    frame_locked: bool = False,
    points: int = 0,
    text: str = "",
    action: int | None = ADD,
) -> None:
    """One visualization_msgs/Marker (Jazzy): stamp and pose + scale are runs; the action
    too when `action` is None; `points` points (a run of 3 doubles each)."""
    layout.stamp().string(frame).string(ns).int32(ident).int32(kind)
    if action is None:
        layout.run("i", 4)
    else:
        layout.int32(action)
    layout.doubles(10)  # pose: position x y z, orientation x y z w; scale x y z
    layout.float32s(color)
    layout.int32(0).uint32(0)  # lifetime 0: forever
    layout.uint8(int(frame_locked))
    layout.uint32(points)
    if points:
        layout.doubles(3 * points)
    layout.uint32(0)  # colors
    layout.string("")  # texture_resource
    layout.int32(0).uint32(0).string("").string("").uint32(0)  # texture: empty image
    layout.uint32(0)  # uv_coordinates
    layout.string(text).string("")  # text, mesh_resource
    layout.string("").uint32(0)  # mesh_file: no file
    layout.uint8(0)  # mesh_use_embedded_materials


Pose10 = tuple[float, float, float, float, float, float, float, float, float, float]
MarkerSpec = tuple[str, str, int, int, tuple[float, float, float, float]]  # frame ns id type rgba


def _capsule_parts(
    length: float, radius: float, h: float, x0: float = 0.0, square: bool = False
) -> list[Pose10]:
    """Box and end cylinders of the capsule (x0, 0)-(x0 + length, 0) of `radius`, height h;
    for a flat-ended bar (`square`) the box alone, the end cylinders shrunk to nothing."""
    d = max(2.0 * radius, 1e-6)
    z = 0.5 * h
    e = 1e-6 if square else d  # m, diameter of the end cylinders
    return [
        (x0 + 0.5 * length, 0.0, z, 0.0, 0.0, 0.0, 1.0, max(length, 1e-6), d, h),
        (x0, 0.0, z, 0.0, 0.0, 0.0, 1.0, e, e, h),
        (x0 + length, 0.0, z, 0.0, 0.0, 0.0, 1.0, e, e, h),
    ]


def hand_marker_specs() -> list[MarkerSpec]:
    """(frame, namespace, id, type, RGBA) of every hand marker, in array order."""
    specs: list[MarkerSpec] = []
    bodies = [
        (DISPLAY_FRAME, "palm", _GREY),
        ("link_A", "link_A", _LOWER),
        ("link_C", "link_C", _UPPER),
        ("link_B", "link_B", _LOWER),
        ("link_D", "link_D", _UPPER),
    ]
    for frame, ns, color in bodies:
        specs += [(frame, ns, k, kind, color) for k, kind in enumerate((CUBE, CYLINDER, CYLINDER))]
    specs.append((OBJECT_FRAME, "object", 0, CYLINDER, _DISK))
    specs.append((OBJECT_FRAME, "object", 1, CUBE, _MARK))
    specs.append((DISPLAY_FRAME, "workspace", 0, LINE_STRIP, _OUTLINE))
    return specs


@lru_cache(maxsize=1)
def _hand_layout() -> Layout:
    specs = hand_marker_specs()
    layout = Layout().uint32(len(specs))
    for frame, ns, ident, kind, color in specs:
        locked = frame != DISPLAY_FRAME
        points = WORKSPACE_POINTS if kind == LINE_STRIP else 0
        _marker(layout, frame, ns, ident, kind, color, frame_locked=locked, points=points)
    return layout.done()


def hand_markers_cdr(inputs: GraspInputs, t: tuple[int, int]) -> bytes:
    """visualization_msgs/MarkerArray of the palm, the links, the disk (with a radius that
    shows theta) and the workspace outline, each in its own frame: constant for a trial."""
    h = inputs.H
    half_p = 0.5 * inputs.P
    poses = _capsule_parts(inputs.P, inputs.P_O, h, x0=-half_p)
    lower_square = inputs.end_shape_lower == "square"
    upper_square = inputs.end_shape_upper == "square"
    for length, radius, square in (
        (inputs.L_L, inputs.E_1, lower_square),
        (inputs.L_U, inputs.E_1, upper_square),
        (inputs.L_L, inputs.E_2, lower_square),
        (inputs.L_U, inputs.E_2, upper_square),
    ):
        poses += _capsule_parts(length, radius, h, square=square)
    r = inputs.R
    poses.append((0.0, 0.0, 0.5 * h, 0.0, 0.0, 0.0, 1.0, 2.0 * r, 2.0 * r, h))
    poses.append((0.5 * r, 0.0, h + 0.001, 0.0, 0.0, 0.0, 1.0, r, 0.1 * r, 0.002))
    width = max(0.05 * inputs.P_O, 0.0005)
    poses.append((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, width, 0.0, 0.0))
    rw = inputs.workspace_radius
    outline: list[float] = []
    for k in range(WORKSPACE_POINTS - 1):
        phi = math.pi * k / (WORKSPACE_POINTS - 2)
        outline += [rw * math.cos(phi), rw * math.sin(phi), 0.0]
    outline += [rw, 0.0, 0.0]  # back along the palm line: a closed outline
    runs: list[Sequence[float]] = []
    for k, pose in enumerate(poses):
        runs += [t, pose]
        if k == len(poses) - 1:
            runs.append(outline)
    return _hand_layout().pack(*runs)


def arrow_scale(inputs: GraspInputs) -> float:
    """Arrow length per newton (m/N): the force that reaches the lower joint's torque
    threshold at mid-link, T_A / (L_L / 2), is drawn as long as the disk radius R."""
    reference = inputs.torque_limits[0] / (0.5 * inputs.L_L)  # N
    return inputs.R / reference if reference > 0.0 else 0.0


@lru_cache(maxsize=64)
def _contact_layout(text: str) -> Layout:
    n = len(BODY_NAMES)
    layout = Layout().uint32(n + 1)
    for b in range(n):
        _marker(layout, DISPLAY_FRAME, "force", b, ARROW, _FORCE, points=2, action=None)
    _marker(layout, DISPLAY_FRAME, "phase", 0, TEXT_VIEW_FACING, _TEXT, text=text)
    return layout.done()


def contact_markers_cdr(
    inputs: GraspInputs,
    t: tuple[int, int],
    mask: int,
    forces: Sequence[Sequence[float]],
    points: Sequence[Sequence[float]],
    normals: Sequence[Sequence[float]],
    text: str,
) -> bytes:
    """MarkerArray: per body a force arrow from its contact point along the force it
    exerts on the object (`arrow_scale` m/N, at most ARROW_MAX_R R long: jam forces can be
    large; DELETE while the body does not touch), and
    `text` (the drive phase and CONTACT) above the workspace."""
    scale = arrow_scale(inputs)
    longest = ARROW_MAX_R * inputs.R
    shaft = 0.1 * inputs.R
    shape = (0.0, 0.0, inputs.H + 0.002, 0.0, 0.0, 0.0, 1.0, shaft, 2.0 * shaft, 2.0 * shaft)
    runs: list[Sequence[float]] = []
    for b in range(len(BODY_NAMES)):
        fn, ft = forces[b]
        nx, ny = normals[b]
        px, py = points[b]
        fx, fy = fn * nx - ft * ny, fn * ny + ft * nx  # N, t = z x n
        length = scale * math.hypot(fx, fy)
        k = scale if length <= longest else longest / math.hypot(fx, fy)
        touching = bool(mask >> b & 1)
        runs += [t, (ADD if touching else DELETE,), shape]
        runs.append((px, py, 0.0, px + k * fx, py + k * fy, 0.0))
    z = inputs.H + 0.01
    size = 0.25 * inputs.R
    runs += [t, (0.0, 1.08 * inputs.workspace_radius, z, 0.0, 0.0, 0.0, 1.0, size, size, size)]
    return _contact_layout(text).pack(*runs)
