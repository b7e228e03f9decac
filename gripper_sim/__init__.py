"""gripper_sim: quasi-dynamic simulation of a planar two-finger underactuated hand.

Layout (each package depends only on those above it; only `ros` imports rclpy):

- `core`: the compiled physics kernels (geometry, contacts, friction, drive, trial loops);
- `model`: the inputs (`GraspInputs`), `simulate()` and the tick-by-tick `Engine`/`Drive`;
- `protocol`: topic names, CDR packers and codecs of the node protocol;
- `analysis`: SGR, sweeps, optimisation, the paper's design study;
- `viz`: plots, SGR maps, animations; `bags`: rosbag2 MCAP writing, reading, recovery;
- `live`: the Foxglove live view; `ros`: the ROS 2 nodes, client and ROS sweep;
- `cli`: the `gripper-sim` command line.
"""

from __future__ import annotations

from .errors import BagError, GripperSimError, InputError, SimulationError
from .model.params import GraspInputs, load_inputs, reference_inputs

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
