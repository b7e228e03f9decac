"""The hand as a one-command gripper: what control_msgs/GripperCommand's fields mean here.

GripperCommand speaks of one gripper opening (`position`, m) and one effort. This hand
has four joints and a triggered drive, so the mapping (docs/ROS.md, "GripperCommand") is:

- position (m): the opening, the distance between the fingertip centres `link_C_tip`
  and `link_D_tip` (the centres of the upper links' rounded ends) at joint angles q;
- a goal position below the current opening closes the hand: the triggered drive runs
  the grasp exactly as ~/start_grasp does (it stops at the torque thresholds, not at the
  position); a goal at or above the opening opens the hand to its initial angles (~/open);
- effort (N m): the largest resisting joint torque of /joint_states;
- stalled: both upper joints have reached their torque threshold (or travel limit), the
  condition on which the drive switches a finger off;
- reached_goal: the opening is at (closing: at or below; opening: at or above) the goal
  position, within POSITION_TOL_M.

No ROS import: the action server (gripper_sim.ros.gripper_action) and the tests share it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from ..core.drive import reached
from ..model.engine import pack_params
from ..model.params import GraspInputs
from .scene import link_transforms

__all__ = [
    "POSITION_TOL_M",
    "CLOSE",
    "OPEN",
    "GripperState",
    "opening",
    "direction",
    "gripper_state",
]

POSITION_TOL_M = 1e-9
CLOSE, OPEN = "close", "open"


@dataclass(frozen=True)
class GripperState:
    """GripperCommand's feedback/result fields for one joint state."""

    position: float  # m, the opening
    effort: float  # N m, the largest joint torque
    stalled: bool
    reached_goal: bool


def _tips(inputs: GraspInputs, q: Sequence[float]) -> tuple[tuple[float, float], ...]:
    """Fingertip centres (x, y) in `palm`, composed along the /tf frames."""
    frames = {
        child: (parent, x, y, yaw)
        for child, parent, x, y, yaw in link_transforms(inputs.P, inputs.L_L, q)
    }
    tips = []
    for upper in ("link_C", "link_D"):
        # point (L_U, 0) of the upper link, mapped up to palm
        px, py = inputs.L_U, 0.0
        frame = upper
        while frame in frames:
            parent, x, y, yaw = frames[frame]
            c, s = math.cos(yaw), math.sin(yaw)
            px, py = x + c * px - s * py, y + s * px + c * py
            frame = parent
        tips.append((px, py))
    return tuple(tips)


@lru_cache(maxsize=8)
def _params(inputs: GraspInputs) -> npt.NDArray[np.float64]:
    return pack_params(inputs)


def opening(inputs: GraspInputs, q: Sequence[float]) -> float:
    """The gripper opening (m) at joint angles q: the distance between the fingertips."""
    (x1, y1), (x2, y2) = _tips(inputs, q)
    return math.hypot(x1 - x2, y1 - y2)


def direction(inputs: GraspInputs, q: Sequence[float], goal_position: float) -> str:
    """CLOSE when `goal_position` (m) is below the opening at q, else OPEN."""
    return CLOSE if goal_position < opening(inputs, q) - POSITION_TOL_M else OPEN


def gripper_state(
    inputs: GraspInputs,
    q: Sequence[float],
    effort: Sequence[float],
    goal_position: float,
    goal_direction: str,
) -> GripperState:
    """The GripperCommand fields of the joint state (q rad, effort N m) for a goal."""
    position = opening(inputs, q)
    prm = _params(inputs)  # the same inputs on every state of a goal
    stalled = all(
        reached(prm, j, float(q[j]), float(effort[j])) for j in (2, 3)
    )  # upper joints C, D
    if goal_direction == CLOSE:
        at_goal = position <= goal_position + POSITION_TOL_M
    else:
        at_goal = position >= goal_position - POSITION_TOL_M
    return GripperState(position, float(np.max(effort)), bool(stalled), at_goal)
