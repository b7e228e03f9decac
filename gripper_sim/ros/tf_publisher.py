"""sim_node's frames for ROS 2 tools: /tf, /tf_static and the robot description.

- /tf (tf2_msgs/TFMessage, reliable, volatile, depth 100 as tf2's TransformBroadcaster):
  the bytes `scene.tf_links_cdr` and `scene.tf_object_cdr` pack, the same the bags carry
  (bags/tf_synth.py) and the live view serves, published by sim_node with the other
  per-tick topics (every `publish_every`-th tick and a trial's first and last) while
  /tf has a subscriber (`tf_wanted`);
- /tf_static (transient local, depth 1, as tf2's StaticTransformBroadcaster): the frames
  fixed for a trial, the fingertips `link_C_tip` and `link_D_tip` (protocol/urdf.py),
  sent again at each trial whose geometry differs;
- /robot_description (std_msgs/String, reliable, transient local, as
  robot_state_publisher) and the read-only-by-convention parameter `robot_description`:
  the URDF of the trial's hand (protocol/urdf.py), replaced when a trial's geometry
  differs from the previous one.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import TransformStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from ..model.params import GraspInputs
from ..protocol import messages as m
from ..protocol import scene
from ..protocol.urdf import robot_description, tip_transforms
from . import msgs as rm

__all__ = [
    "TF_STATIC_TOPIC",
    "ROBOT_DESCRIPTION",
    "TF_QOS",
    "TF_STATIC_QOS",
    "TfPublisher",
    "static_message",
]

TF_STATIC_TOPIC = "/tf_static"
ROBOT_DESCRIPTION = "robot_description"
#: tf2_ros's DynamicBroadcasterQoS: reliable, volatile, keep last 100.
TF_QOS = QoSProfile(
    depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
#: tf2_ros's StaticBroadcasterQoS (and robot_state_publisher's /robot_description).
TF_STATIC_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def static_message(inputs: GraspInputs, ns: int) -> TFMessage:
    """/tf_static of a trial: the fingertip frames, stamped `ns` (the trial's start)."""
    out = TFMessage()
    for child, parent, x, y, yaw in tip_transforms(inputs):
        tf = TransformStamped()
        tf.header.stamp = rm.stamp(ns)
        tf.header.frame_id = parent
        tf.child_frame_id = child
        tf.transform.translation.x = x
        tf.transform.translation.y = y
        tf.transform.rotation.z = math.sin(0.5 * yaw)
        tf.transform.rotation.w = math.cos(0.5 * yaw)
        out.transforms.append(tf)
    return out


class TfPublisher:
    """The publishers and the parameter of the module docstring, on sim_node's node."""

    def __init__(self, node: Node, inputs: GraspInputs) -> None:
        self._node = node
        self._updating = False
        self._description = robot_description(inputs)
        self._static_key: tuple[float, ...] | None = None
        #: sim_node publishes the per-tick /tf bytes on this publisher.
        self.tf_publisher: Publisher = node.create_publisher(TFMessage, scene.TF_TOPIC, TF_QOS)
        self._static_pub = node.create_publisher(TFMessage, TF_STATIC_TOPIC, TF_STATIC_QOS)
        self._description_pub = node.create_publisher(String, "/robot_description", TF_STATIC_QOS)
        node.declare_parameter(
            ROBOT_DESCRIPTION,
            self._description,
            ParameterDescriptor(
                description="URDF of the hand of the current trial (also latched on "
                "/robot_description); set by sim_node from the grasp parameters at each reset",
            ),
        )
        node.add_on_set_parameters_callback(self._on_set_parameters)
        self._description_pub.publish(String(data=self._description))

    @property
    def tf_wanted(self) -> bool:
        """Whether /tf has a subscriber: packing and sending it costs the tick ~0.1 ms
        (bench/bench_ros_lockstep.py), so sim_node builds it only then (or for its sinks)."""
        return self.tf_publisher.get_subscription_count() > 0

    @property
    def description(self) -> str:
        """The URDF now published."""
        return self._description

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        if not self._updating and any(p.name == ROBOT_DESCRIPTION for p in params):
            return SetParametersResult(
                successful=False,
                reason=f"{ROBOT_DESCRIPTION}: generated from the grasp parameters; set those "
                "and call ~/reset",
            )
        return SetParametersResult(successful=True)

    def new_trial(self, inputs: GraspInputs, t0: m.Stamp) -> None:
        """A trial starts at stamp t0 with `inputs`: /tf_static for it, and a new robot
        description when the hand's geometry, limits or drive differ."""
        description = robot_description(inputs)
        if description != self._description:
            self._updating = True
            try:
                self._node.set_parameters([Parameter(ROBOT_DESCRIPTION, value=description)])
            finally:
                self._updating = False
            self._description = description
            self._description_pub.publish(String(data=description))
        key = tuple(v for _, _, *pose in tip_transforms(inputs) for v in pose)
        if key != self._static_key:
            self._static_key = key
            ns = t0[0] * 1_000_000_000 + t0[1]
            self._static_pub.publish(static_message(inputs, ns))
