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

Both latched messages are published as the CDR bytes of protocol/urdf.py, and `latched`
keeps the current ones: sim_node hands them to its live view and its own bags at every
trial start (sim_streams.py), as a transient-local subscriber joining then would get them.
"""

from __future__ import annotations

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
from ..protocol import ticks as live
from ..protocol.urdf import description_cdr, robot_description, tip_static_cdr

__all__ = [
    "TF_STATIC_TOPIC",
    "ROBOT_DESCRIPTION",
    "TF_QOS",
    "TF_STATIC_QOS",
    "TfPublisher",
]

TF_STATIC_TOPIC = scene.TF_STATIC_TOPIC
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


class TfPublisher:
    """The publishers and the parameter of the module docstring, on sim_node's node."""

    def __init__(self, node: Node, inputs: GraspInputs) -> None:
        self._node = node
        self._updating = False
        self._description = robot_description(inputs)
        self._latched: dict[str, bytes] = {}  # topic: the CDR bytes last published
        #: sim_node publishes the per-tick /tf bytes on this publisher.
        self.tf_publisher: Publisher = node.create_publisher(TFMessage, scene.TF_TOPIC, TF_QOS)
        self._static_pub = node.create_publisher(TFMessage, TF_STATIC_TOPIC, TF_STATIC_QOS)
        self._description_pub = node.create_publisher(
            String, scene.ROBOT_DESCRIPTION_TOPIC, TF_STATIC_QOS
        )
        node.declare_parameter(
            ROBOT_DESCRIPTION,
            self._description,
            ParameterDescriptor(
                description="URDF of the hand of the current trial (also latched on "
                "/robot_description); set by sim_node from the grasp parameters at each reset",
            ),
        )
        node.add_on_set_parameters_callback(self._on_set_parameters)
        self._publish(scene.ROBOT_DESCRIPTION_TOPIC, description_cdr(self._description))

    @property
    def tf_wanted(self) -> bool:
        """Whether /tf has a subscriber: packing and sending it costs the tick ~0.1 ms
        (bench/bench_ros_lockstep.py), so sim_node builds it only then (or for its sinks)."""
        return self.tf_publisher.get_subscription_count() > 0

    @property
    def description(self) -> str:
        """The URDF now published."""
        return self._description

    @property
    def latched(self) -> list[tuple[str, bytes]]:
        """(topic, CDR bytes) of the latched messages published last, in FRAME_TOPICS
        order: what a transient-local subscriber joining now gets."""
        return [(t, self._latched[t]) for t in live.FRAME_TOPICS if t in self._latched]

    def _publish(self, topic: str, data: bytes) -> None:
        pub = self._description_pub if topic == scene.ROBOT_DESCRIPTION_TOPIC else self._static_pub
        pub.publish(data)
        self._latched[topic] = data

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        if not self._updating and any(p.name == ROBOT_DESCRIPTION for p in params):
            return SetParametersResult(
                successful=False,
                reason=f"{ROBOT_DESCRIPTION}: generated from the grasp parameters; set those "
                "and call ~/reset",
            )
        return SetParametersResult(successful=True)

    def new_trial(self, inputs: GraspInputs, t0: m.Stamp) -> None:
        """A trial starts at stamp t0 with `inputs`: /tf_static for it (stamped t0), and a
        new robot description when the hand's geometry, limits or drive differ."""
        description = robot_description(inputs)
        if description != self._description:
            self._updating = True
            try:
                self._node.set_parameters([Parameter(ROBOT_DESCRIPTION, value=description)])
            finally:
                self._updating = False
            self._description = description
            self._publish(scene.ROBOT_DESCRIPTION_TOPIC, description_cdr(description))
        # every trial, stamped at its start: a bag of any trial then holds it with log
        # time = header stamp (one clock), at the cost of one small message per trial
        self._publish(scene.TF_STATIC_TOPIC, tip_static_cdr(inputs, t0))
