"""Example node: grasp the disk at (0, 0.12) m through sim_node and grasp_controller.

Start the two nodes first with the same params file (P=config/gripper_sim.params.yaml),
then run this script:

    .venv/bin/python -m gripper_sim.ros.sim_node --ros-args --params-file $P
    .venv/bin/python -m gripper_sim.ros.grasp_controller --ros-args --params-file $P
    .venv/bin/python examples/grasp_client.py [x y] [--timeout S]

It prints one line: the outcome, its reason, the final object pose and the grasp time.
Exit status 0 on success, 1 if a ROS call failed or timed out, 2 for a refused start.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import rclpy
from rclpy.node import Node

from gripper_sim.errors import InputError, RosError
from gripper_sim.ros.client import GraspClient


class GraspClientNode(Node):
    """A node that owns a GraspClient."""

    def __init__(self) -> None:
        super().__init__("grasp_client_example")
        self.client = GraspClient(self)


def main(args: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if args is None else args)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("x", nargs="?", type=float, default=0.0, help="m (default 0)")
    parser.add_argument("y", nargs="?", type=float, default=0.12, help="m (default 0.12)")
    parser.add_argument("--timeout", type=float, default=60.0, help="s (default 60)")
    opts = parser.parse_args(rclpy.utilities.remove_ros_args(argv))
    rclpy.init(args=argv)
    node = GraspClientNode()
    try:
        result = node.client.grasp_at(opts.x, opts.y, timeout=opts.timeout)
    except InputError as exc:
        print(f"grasp_client: {exc}", file=sys.stderr)
        return 2
    except RosError as exc:
        print(f"grasp_client: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.client.close()
        node.destroy_node()
        rclpy.try_shutdown()
    x, y, theta = result.final
    print(
        f"trial {result.trial_id} at ({opts.x:g}, {opts.y:g}) m: {result.outcome} "
        f"({result.reason}); final pose x={x:.4f} m y={y:.4f} m theta={theta:.4f} rad; "
        f"grasp time {result.time:.3f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
