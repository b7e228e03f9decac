"""gripper_sim: quasi-dynamic simulation of a planar two-finger underactuated hand.

The physics core (`gripper_sim.core`, `gripper_sim.engine`) imports no rclpy; the ROS 2
nodes in `gripper_sim.nodes` are thin adapters over it.
"""

from __future__ import annotations

from .errors import BagError, GripperSimError, InputError, SimulationError
from .params import GraspInputs, load_inputs, reference_inputs

__all__ = [
    "BagError",
    "GraspInputs",
    "GripperSimError",
    "InputError",
    "SimulationError",
    "load_inputs",
    "reference_inputs",
]

__version__ = "0.1.0"
