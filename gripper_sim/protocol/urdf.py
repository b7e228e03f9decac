"""The hand as a URDF robot description, generated from GraspInputs (no ROS import).

The URDF's frames are the frames of `scene` (and of /tf), so RViz's RobotModel and
Foxglove's URDF layer draw the hand wherever /tf (or /joint_states through a
robot_state_publisher) puts it:

- `palm` (root): the palm capsule, the segment between the lower joints swept by a disc
  of radius P_O, as a box with a cylinder at each end, height H (the object's height);
- `link_A`, `link_C` (finger 1) and `link_B`, `link_D` (finger 2): each link frame has its
  x axis along the link from its joint, and the link is the capsule (0, 0)-(L, 0) of the
  finger's half thickness E_1 or E_2 (visual and collision);
- revolute joints `joint_A`..`joint_D` whose position is the closing coordinate q of
  /joint_states: joint A at (P/2, 0) turning about +z, joint B at (-P/2, 0) with yaw pi
  turning about -z (the mirror image), joints C and D at L_L along their lower link;
  limits [0, q_max] rad, effort the torque threshold (N m), velocity the drive speed
  omega (rad/s);
- fixed joints to `link_C_tip` and `link_D_tip`, the centres of the fingertips' rounded
  ends (L_U along the upper links): the static part of the tree (/tf_static).

`description_cdr` and `tip_static_cdr` pack the description (std_msgs/String) and the
fingertip frames (tf2_msgs/TFMessage) as the CDR bytes sim_node publishes on
/robot_description and /tf_static and hands to its live view and bags.

Numbers are written with `repr`, so the description is exact to the last bit.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from ..model.params import JOINT_NAMES, GraspInputs
from .cdr import Layout
from .scene import DISPLAY_FRAME, LINK_FRAMES, tf_cdr

__all__ = [
    "ROBOT_NAME",
    "TIP_FRAMES",
    "TIP_PARENTS",
    "robot_description",
    "tip_transforms",
    "description_cdr",
    "tip_static_cdr",
]

ROBOT_NAME = "gripper_sim"
#: Fingertip frames (fixed to the upper links) and their parents.
TIP_FRAMES: tuple[str, str] = ("link_C_tip", "link_D_tip")
TIP_PARENTS: dict[str, str] = {"link_C_tip": "link_C", "link_D_tip": "link_D"}
_PALM_RGBA = "0.55 0.55 0.6 1"
_LOWER_RGBA = "0.2 0.45 0.8 1"
_UPPER_RGBA = "0.3 0.65 0.9 1"


def _num(value: float) -> str:
    return repr(float(value))


def _xyz(x: float, y: float, z: float) -> str:
    return f"{_num(x)} {_num(y)} {_num(z)}"


def _capsule(length: float, radius: float, height: float, x0: float) -> list[str]:
    """Geometry elements of the capsule (x0, 0)-(x0 + length, 0) of `radius`, `height`
    tall, standing on z = 0: a box and a cylinder (axis z) at each end."""
    z = 0.5 * height
    box = (
        f'<origin xyz="{_xyz(x0 + 0.5 * length, 0.0, z)}" rpy="0 0 0"/>'
        f'<geometry><box size="{_xyz(length, 2.0 * radius, height)}"/></geometry>'
    )
    parts = [box]
    for x in (x0, x0 + length):
        parts.append(
            f'<origin xyz="{_xyz(x, 0.0, z)}" rpy="0 0 0"/>'
            f'<geometry><cylinder radius="{_num(radius)}" length="{_num(height)}"/></geometry>'
        )
    return parts


def _link(name: str, shapes: list[str], rgba: str) -> str:
    material = f'<material name="{name}_colour"><color rgba="{rgba}"/></material>'
    body = "".join(
        f"<visual>{shape}{material}</visual><collision>{shape}</collision>" for shape in shapes
    )
    return f"  <link name={quoteattr(name)}>{body}</link>\n"


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    yaw: float = 0.0,
    *,
    axis_z: float = 1.0,
    limit: tuple[float, float, float, float] | None = None,
) -> str:
    """A joint element; `limit` = (lower rad, upper rad, effort N m, velocity rad/s)."""
    text = (
        f'  <joint name={quoteattr(name)} type="{kind}">'
        f"<parent link={quoteattr(parent)}/><child link={quoteattr(child)}/>"
        f'<origin xyz="{_xyz(*xyz)}" rpy="0 0 {_num(yaw)}"/>'
    )
    if kind != "fixed":
        text += f'<axis xyz="0 0 {_num(axis_z)}"/>'
    if limit is not None:
        lower, upper, effort, velocity = limit
        text += (
            f'<limit lower="{_num(lower)}" upper="{_num(upper)}" '
            f'effort="{_num(effort)}" velocity="{_num(velocity)}"/>'
        )
    return text + "</joint>\n"


def tip_transforms(inputs: GraspInputs) -> list[tuple[str, str, float, float, float]]:
    """(child, parent, x m, y m, yaw rad) of the fingertip frames: constant for a trial."""
    return [(tip, TIP_PARENTS[tip], inputs.L_U, 0.0, 0.0) for tip in TIP_FRAMES]


def tip_static_cdr(inputs: GraspInputs, t: tuple[int, int]) -> bytes:
    """/tf_static (tf2_msgs/TFMessage) of the fingertip frames of `inputs`, stamped t."""
    return tf_cdr(tip_transforms(inputs), t)


def description_cdr(description: str) -> bytes:
    """/robot_description (std_msgs/String) carrying the URDF text `description`."""
    return Layout().string(description).done().pack()


def robot_description(inputs: GraspInputs) -> str:
    """The URDF (XML text) of the hand with the geometry, travel limits, torque thresholds
    and drive speeds of `inputs`; see the module docstring for frames and joints."""
    h = inputs.H
    half_p = 0.5 * inputs.P
    link_a, link_b, link_c, link_d = LINK_FRAMES
    joint_a, joint_b, joint_c, joint_d = JOINT_NAMES
    q_max = inputs.q_max
    torque = inputs.torque_limits
    omega = inputs.omegas

    def limit(j: int) -> tuple[float, float, float, float]:
        return (0.0, q_max[j], torque[j], omega[j])

    parts = [
        '<?xml version="1.0"?>\n',
        f"<robot name={quoteattr(ROBOT_NAME)}>\n",
        _link(DISPLAY_FRAME, _capsule(inputs.P, inputs.P_O, h, -half_p), _PALM_RGBA),
        _link(link_a, _capsule(inputs.L_L, inputs.E_1, h, 0.0), _LOWER_RGBA),
        _link(link_c, _capsule(inputs.L_U, inputs.E_1, h, 0.0), _UPPER_RGBA),
        _link(link_b, _capsule(inputs.L_L, inputs.E_2, h, 0.0), _LOWER_RGBA),
        _link(link_d, _capsule(inputs.L_U, inputs.E_2, h, 0.0), _UPPER_RGBA),
        *(f"  <link name={quoteattr(tip)}/>\n" for tip in TIP_FRAMES),
        _joint(joint_a, "revolute", DISPLAY_FRAME, link_a, (half_p, 0.0, 0.0), limit=limit(0)),
        _joint(
            joint_b,
            "revolute",
            DISPLAY_FRAME,
            link_b,
            (-half_p, 0.0, 0.0),
            math.pi,
            axis_z=-1.0,
            limit=limit(1),
        ),
        _joint(joint_c, "revolute", link_a, link_c, (inputs.L_L, 0.0, 0.0), limit=limit(2)),
        _joint(
            joint_d,
            "revolute",
            link_b,
            link_d,
            (inputs.L_L, 0.0, 0.0),
            axis_z=-1.0,
            limit=limit(3),
        ),
        *(
            _joint(f"{parent}_tip_joint", "fixed", parent, child, (x, y, 0.0), yaw)
            for child, parent, x, y, yaw in tip_transforms(inputs)
        ),
        "</robot>\n",
    ]
    return "".join(parts)
