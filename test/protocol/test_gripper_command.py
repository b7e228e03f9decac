"""The GripperCommand mapping without ROS: the opening is the fingertip distance that
core.geometry gives, the direction follows the goal, stalled is the drive's switch-off
condition on both upper joints."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gripper_sim.core.geometry import SEG_BX, SEG_BY, body_segments
from gripper_sim.core.layout import BODY_C, BODY_D
from gripper_sim.model.engine import pack_params
from gripper_sim.model.params import GraspInputs
from gripper_sim.protocol.gripper_command import (
    CLOSE,
    OPEN,
    direction,
    gripper_state,
    opening,
)


def test_open_hand_opening_is_the_span() -> None:
    inputs = GraspInputs()  # fingers straight out along the palm line
    assert math.isclose(opening(inputs, inputs.q_initial), inputs.S, rel_tol=1e-15)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, math.pi), min_size=4, max_size=4))
def test_opening_is_the_tip_distance_of_core_geometry(q: list[float]) -> None:
    inputs = GraspInputs(L_U=0.05, P=0.07)
    seg = np.zeros((5, 5))
    body_segments(pack_params(inputs), np.array(q), seg)
    tips = [(seg[b, SEG_BX], seg[b, SEG_BY]) for b in (BODY_C, BODY_D)]
    assert math.isclose(opening(inputs, q), math.dist(*tips), rel_tol=0.0, abs_tol=1e-12)


def test_direction_and_reached_goal() -> None:
    inputs = GraspInputs()
    q0 = inputs.q_initial
    now = opening(inputs, q0)
    assert direction(inputs, q0, 0.0) == CLOSE
    assert direction(inputs, q0, now) == OPEN
    assert direction(inputs, q0, now + 1.0) == OPEN
    assert gripper_state(inputs, q0, (0.0,) * 4, now, OPEN).reached_goal
    assert not gripper_state(inputs, q0, (0.0,) * 4, now + 0.01, OPEN).reached_goal
    assert not gripper_state(inputs, q0, (0.0,) * 4, 0.0, CLOSE).reached_goal
    assert gripper_state(inputs, q0, (0.0,) * 4, now, CLOSE).reached_goal


def test_stalled_needs_both_upper_thresholds() -> None:
    inputs = GraspInputs(F_r=None, T_A=0.3, T_B=0.3, T_C=0.2, T_D=0.25)
    q = (0.5, 0.5, 0.2, 0.2)
    below = gripper_state(inputs, q, (0.3, 0.3, 0.2, 0.1), 0.0, CLOSE)
    both = gripper_state(inputs, q, (0.0, 0.0, 0.2, 0.25), 0.0, CLOSE)
    assert not below.stalled and both.stalled
    assert both.effort == 0.25 and below.effort == 0.3
