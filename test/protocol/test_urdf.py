"""The generated URDF against the physics' own geometry: forward kinematics by yourdfpy
(an independent URDF implementation) at random joint angles and random hand geometry
equals gripper_sim.core.geometry's link segments to 1e-9 m; shapes have the links' real
length and thickness; limits are the trial's."""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gripper_sim.core.geometry import SEG_AX, SEG_AY, SEG_BX, SEG_BY, body_segments
from gripper_sim.core.layout import BODY_A, BODY_B, BODY_C, BODY_D
from gripper_sim.model.engine import pack_params
from gripper_sim.model.params import JOINT_NAMES, GraspInputs
from gripper_sim.protocol import scene
from gripper_sim.protocol.urdf import TIP_FRAMES, robot_description

yourdfpy = pytest.importorskip("yourdfpy")

TOL_M = 1e-9

geometry = st.fixed_dictionaries(
    {
        "P": st.floats(0.02, 0.2),
        "L_L": st.floats(0.03, 0.2),
        "L_U": st.floats(0.01, 0.1),
        "E_1": st.floats(0.002, 0.01),
        "E_2": st.floats(0.002, 0.01),
        "P_O": st.floats(0.002, 0.01),
    }
)
angles = st.lists(st.floats(0.0, math.pi), min_size=4, max_size=4)


def _robot(inputs: GraspInputs) -> yourdfpy.URDF:
    text = robot_description(inputs)
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


def _point(robot: yourdfpy.URDF, frame: str, x: float) -> np.ndarray:
    """Where the point (x, 0, 0) of `frame` is in `palm`, by the URDF's kinematics."""
    transform = robot.get_transform(frame_to=frame, frame_from=scene.DISPLAY_FRAME)
    return (transform @ np.array([x, 0.0, 0.0, 1.0]))[:3]


def _set_joints(robot: Any, q: list[float]) -> None:
    """Set the joint angles q (rad). yourdfpy skips an update whose configuration is
    np.allclose to the current one (a change below ~1e-8 rad from 0 is dropped), so the
    angles are first set far away and then to q."""
    robot.update_cfg(dict(zip(JOINT_NAMES, [v + 1.0 for v in q], strict=True)))
    robot.update_cfg(dict(zip(JOINT_NAMES, q, strict=True)))


@settings(max_examples=60, deadline=None)
@given(geometry, angles)
def test_forward_kinematics_equals_core_geometry(dims: dict[str, float], q: list[float]) -> None:
    inputs = GraspInputs(**dims, y_i=0.01)  # a new geometry each example: a new URDF
    robot = _robot(inputs)
    _set_joints(robot, q)
    seg = np.zeros((5, 5))
    body_segments(pack_params(inputs), np.array(q), seg)
    lengths = {"link_A": inputs.L_L, "link_B": inputs.L_L, "link_C": inputs.L_U}
    lengths["link_D"] = inputs.L_U
    bodies = {"link_A": BODY_A, "link_B": BODY_B, "link_C": BODY_C, "link_D": BODY_D}
    for frame, body in bodies.items():
        joint_end = _point(robot, frame, 0.0)
        tip_end = _point(robot, frame, lengths[frame])
        want_joint = (seg[body, SEG_AX], seg[body, SEG_AY], 0.0)
        want_tip = (seg[body, SEG_BX], seg[body, SEG_BY], 0.0)
        assert np.allclose(joint_end, want_joint, rtol=0.0, atol=TOL_M), frame
        assert np.allclose(tip_end, want_tip, rtol=0.0, atol=TOL_M), frame
    for tip, body in zip(TIP_FRAMES, (BODY_C, BODY_D), strict=True):
        want = (seg[body, SEG_BX], seg[body, SEG_BY], 0.0)
        assert np.allclose(_point(robot, tip, 0.0), want, rtol=0.0, atol=TOL_M), tip


@settings(max_examples=30, deadline=None)
@given(geometry, angles)
def test_urdf_frames_equal_the_tf_tree(dims: dict[str, float], q: list[float]) -> None:
    """/tf's link frames (scene.link_transforms, which the bags and sim_node publish) are
    the URDF's frames: same parents, same poses."""
    inputs = GraspInputs(**dims, y_i=0.01)
    robot = _robot(inputs)
    _set_joints(robot, q)
    for child, parent, x, y, yaw in scene.link_transforms(inputs.P, inputs.L_L, q):
        assert scene.FRAME_PARENTS[child] == parent
        transform = robot.get_transform(frame_to=child, frame_from=parent)
        assert np.allclose(transform[:3, 3], (x, y, 0.0), rtol=0.0, atol=TOL_M)
        rotation = transform[:2, :2]
        want = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        assert np.allclose(rotation, want, rtol=0.0, atol=1e-12)


def _visuals(root: ET.Element, link: str) -> list[ET.Element]:
    (element,) = root.findall(f"link[@name='{link}']")
    return [v.find("geometry")[0] for v in element.findall("visual")]  # type: ignore[index]


def test_shapes_have_the_links_length_and_thickness() -> None:
    inputs = GraspInputs(P=0.07, P_O=0.005, L_L=0.11, L_U=0.045, E_1=0.006, E_2=0.009, H=0.03)
    root = ET.fromstring(robot_description(inputs))
    expect = {
        "palm": (inputs.P, inputs.P_O),
        "link_A": (inputs.L_L, inputs.E_1),
        "link_C": (inputs.L_U, inputs.E_1),
        "link_B": (inputs.L_L, inputs.E_2),
        "link_D": (inputs.L_U, inputs.E_2),
    }
    for link, (length, radius) in expect.items():
        box, end_1, end_2 = _visuals(root, link)
        size = [float(v) for v in box.attrib["size"].split()]
        assert size == [length, 2.0 * radius, inputs.H], link
        for end in (end_1, end_2):
            assert float(end.attrib["radius"]) == radius
            assert float(end.attrib["length"]) == inputs.H
        (collision,) = root.findall(f"link[@name='{link}']")
        assert len(collision.findall("collision")) == 3


def test_joint_limits_are_the_trials() -> None:
    inputs = GraspInputs(q_max_lower=2.5, q_max_upper=1.75, omega_C=0.5, F_r=None, T_B=0.3)
    robot = _robot(inputs)
    for j, name in enumerate(JOINT_NAMES):
        joint = robot.joint_map[name]
        assert joint.type == "revolute"
        assert joint.limit.lower == 0.0
        assert joint.limit.upper == inputs.q_max[j]
        assert joint.limit.effort == inputs.torque_limits[j]
        assert joint.limit.velocity == inputs.omegas[j]


def test_a_geometry_change_changes_the_description() -> None:
    base = GraspInputs()
    assert robot_description(base) == robot_description(GraspInputs())
    for change in ({"L_L": 0.1}, {"E_2": 0.004}, {"P": 0.06}, {"q_max_upper": 2.0}):
        changed = robot_description(base.replace(**change))
        assert changed != robot_description(base), change
    # the disk's start is no part of the hand
    assert robot_description(base.replace(x_i=0.01)) == robot_description(base)
