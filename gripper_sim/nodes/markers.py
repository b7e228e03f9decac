"""/hand/markers: the palm, the four links and the disk as a MarkerArray, packed as CDR.

Each body is a capsule of its real size (MODEL-NOTES item 3: the segment swept by a disc
of radius E, or P_O for the palm), drawn as a box plus two end cylinders of height H; the
disk is a cylinder 2R x H with a radius on top that shows its rotation. The markers'
names, types and colours never change, so the array has a fixed CDR layout and costs
about as much to publish as a JointState (building 17 Marker objects would take the
real-time thread ~0.3 ms).
"""

from __future__ import annotations

import math

from visualization_msgs.msg import Marker

from ..engine import Engine
from ..params import GraspInputs
from .cdr import Layout
from .messages import FRAME, Stamp

__all__ = ["MARKER_SPECS", "MARKERS_CDR", "hand_markers_cdr"]

_GREY = (0.55, 0.55, 0.6, 1.0)
_LOWER = (0.2, 0.45, 0.8, 1.0)
_UPPER = (0.3, 0.65, 0.9, 1.0)
_DISK = (0.85, 0.55, 0.2, 1.0)
_MARK = (0.1, 0.1, 0.1, 1.0)
_CAPSULE = (Marker.CUBE, Marker.CYLINDER, Marker.CYLINDER)

#: (namespace, id, type, RGBA) of every marker, in array order.
MARKER_SPECS: tuple[tuple[str, int, int, tuple[float, float, float, float]], ...] = (
    *(
        (f"{ns}", k, kind, color)
        for ns, color in (
            ("palm", _GREY),
            ("link_A", _LOWER),
            ("link_C", _UPPER),
            ("link_B", _LOWER),
            ("link_D", _UPPER),
        )
        for k, kind in enumerate(_CAPSULE)
    ),
    ("object", 0, Marker.CYLINDER, _DISK),
    ("object", 1, Marker.CUBE, _MARK),
)


def _marker(layout: Layout, ns: str, ident: int, kind: int, color: tuple[float, ...]) -> None:
    """One visualization_msgs/Marker (Jazzy): stamp and pose + scale vary, the rest is fixed."""
    layout.stamp().string(FRAME).string(ns).int32(ident).int32(kind).int32(Marker.ADD)
    layout.doubles(10)  # pose: position x y z, orientation x y z w; scale x y z
    layout.float32s(color)
    layout.int32(0).uint32(0)  # lifetime 0: forever
    layout.uint8(0)  # frame_locked
    layout.uint32(0).uint32(0)  # points, colors
    layout.string("")  # texture_resource
    layout.int32(0).uint32(0).string("").string("").uint32(0)  # texture: empty image
    layout.uint32(0)  # uv_coordinates
    layout.string("").string("")  # text, mesh_resource
    layout.string("").uint32(0)  # mesh_file: no file
    layout.uint8(0)  # mesh_use_embedded_materials


def _array_layout() -> Layout:
    layout = Layout().uint32(len(MARKER_SPECS))
    for spec in MARKER_SPECS:
        _marker(layout, *spec)
    return layout.done()


MARKERS_CDR = _array_layout()

Pose10 = tuple[float, float, float, float, float, float, float, float, float, float]


def _capsule(ax: float, ay: float, bx: float, by: float, r: float, h: float) -> list[Pose10]:
    """Box and end cylinders of the capsule a-b of radius r: (position, quaternion, scale)."""
    yaw = math.atan2(by - ay, bx - ax)
    qz, qw = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    d = max(2.0 * r, 1e-6)
    length = max(math.hypot(bx - ax, by - ay), 1e-6)
    z = 0.5 * h
    return [
        (0.5 * (ax + bx), 0.5 * (ay + by), z, 0.0, 0.0, qz, qw, length, d, h),
        (ax, ay, z, 0.0, 0.0, qz, qw, d, d, h),
        (bx, by, z, 0.0, 0.0, qz, qw, d, d, h),
    ]


def hand_markers_cdr(inputs: GraspInputs, engine: Engine, t: Stamp) -> bytes:
    """The MarkerArray of the hand and the disk as they are now, stamped `t`."""
    q = engine.q.tolist()
    half_p = 0.5 * inputs.P
    ll, lu, h = inputs.L_L, inputs.L_U, inputs.H
    poses = _capsule(-half_p, 0.0, half_p, 0.0, inputs.P_O, h)
    links: dict[int, list[Pose10]] = {}
    for f, (lower, upper, radius) in enumerate(((0, 2, inputs.E_1), (1, 3, inputs.E_2))):
        sign = 1.0 if f == 0 else -1.0  # finger 2 is the mirror image of finger 1
        a, b = q[lower], q[lower] + q[upper]
        tip_x, tip_y = half_p + ll * math.cos(a), ll * math.sin(a)
        end_x, end_y = tip_x + lu * math.cos(b), tip_y + lu * math.sin(b)
        links[lower] = _capsule(sign * half_p, 0.0, sign * tip_x, tip_y, radius, h)
        links[upper] = _capsule(sign * tip_x, tip_y, sign * end_x, end_y, radius, h)
    poses += links[0] + links[2] + links[1] + links[3]  # A, C, B, D as in MARKER_SPECS
    x, y, theta = engine.pose
    qz, qw = math.sin(0.5 * theta), math.cos(0.5 * theta)
    r = inputs.R
    poses.append((x, y, 0.5 * h, 0.0, 0.0, qz, qw, 2.0 * r, 2.0 * r, h))
    mark_x, mark_y = x + 0.5 * r * math.cos(theta), y + 0.5 * r * math.sin(theta)
    poses.append((mark_x, mark_y, h + 0.001, 0.0, 0.0, qz, qw, r, 0.1 * r, 0.002))
    runs: list[tuple[float | int, ...]] = []
    for pose in poses:
        runs += [t, pose]
    return MARKERS_CDR.pack(*runs)
