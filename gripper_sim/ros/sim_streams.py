"""sim_node's per-trial streams: the publishers of the hand and the disk, what one tick
publishes (`publish_every`, `contact_topics`, `marker_rate`), the count of what each
stream has published in the current trial (`published:<topic>` in /trial/status), and
the parsing of /joint_commands."""

from __future__ import annotations

import math
import time
from typing import Any

from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8, UInt32
from visualization_msgs.msg import MarkerArray

from ..model.params import BODY_NAMES, JOINT_NAMES, GraspInputs
from ..model.session import TrialSession
from ..protocol import messages as m
from ..protocol import scene
from ..protocol import ticks as live
from ..protocol.status import published_key
from . import msgs as rm
from .sim_sinks import SimSinks
from .tf_publisher import TfPublisher

__all__ = ["PER_TRIAL_TOPICS", "BAD_COMMAND", "SimStreams", "parse_command", "warm_up"]

#: Every topic sim_node publishes per trial, with its message type and QoS (None: STREAM_QOS).
_STREAMS: tuple[tuple[str, Any, Any], ...] = (
    (m.JOINT_STATES, JointState, None),
    (m.CLOCK, Clock, None),  # late joiners read the current sim time
    (m.OBJECT_POSE, PoseStamped, None),
    (m.OBJECT_TWIST, TwistStamped, None),
    (m.CONTACT_STATE, UInt8, None),
    *((m.contact_wrench_topic(b), WrenchStamped, None) for b in BODY_NAMES),
    *((m.contact_point_topic(b), PointStamped, None) for b in BODY_NAMES),
    (scene.CONTACT_MARKERS, MarkerArray, None),
    (m.JOINT_LIMITS, JointState, None),
    (m.MARKERS, MarkerArray, rm.latched_qos(1)),  # the scene of the trial
    (m.TRIAL_ID, UInt32, rm.latched_qos(1)),
)
PER_TRIAL_TOPICS: tuple[str, ...] = tuple(topic for topic, _, _ in _STREAMS)
BAD_COMMAND = f"ignoring {m.JOINT_COMMANDS}: need 4 finite velocities for {list(JOINT_NAMES)}"


def warm_up(inputs: GraspInputs) -> None:
    """Load (or compile) every kernel a tick calls now: numba's loading leaves ~10^5
    objects that a garbage collection later would take tens of milliseconds to walk, in
    the middle of the real-time loop (run_nodes freezes what exists at start-up)."""
    session = TrialSession(inputs)
    session.tick([1.0, 1.0, 0.0, 0.0])
    session.result()
    session.engine.step([-1.0, -1.0, 0.0, 0.0])
    t = m.split_ns(0)
    parse_command(m.joint_command_cdr(t, [0.0] * 4))
    scene.hand_markers_cdr(inputs, t)
    live.tick_messages(session.engine, inputs, t, bodies=range(len(BODY_NAMES)), markers_text="")


def parse_command(data: bytes) -> tuple[int, list[float] | None]:
    """(stamp ns, joint speeds rad/s in JOINT_NAMES order) of a /joint_commands message;
    None for the speeds unless there are 4 finite ones."""
    parsed = m.JOINT_COMMAND_CDR.unpack(data)
    if parsed is not None:  # the layout grasp_controller publishes
        (sec, nanosec), speeds = parsed
        ns = int(sec) * 1_000_000_000 + int(nanosec)
        velocity = list(speeds)
    else:
        msg = deserialize_message(data, JointState)
        ns = rm.nanoseconds(msg.header.stamp)
        velocity, names = list(msg.velocity), list(msg.name)
        if names and names != list(JOINT_NAMES):
            try:
                velocity = [velocity[names.index(j)] for j in JOINT_NAMES]
            except (ValueError, IndexError):
                velocity = []
    if len(velocity) != 4 or not all(math.isfinite(v) for v in velocity):
        return ns, None
    return ns, [float(v) for v in velocity]


class SimStreams:
    """The per-trial publishers of one node; `publish` counts every message it sends."""

    def __init__(self, node: Node, sinks: SimSinks, publish_every: int) -> None:
        self._pubs = {
            topic: node.create_publisher(kind, topic, rm.STREAM_QOS if qos is None else qos)
            for topic, kind, qos in _STREAMS
        }
        #: /tf, /tf_static and /robot_description (set by sim_node); /tf is built only
        #: while it has a subscriber or a sink watches, and is not counted per trial (a
        #: recorder writes its own /tf from /joint_states and /object/pose); the two
        #: latched ones go to the sinks at every trial start.
        self.frames: TfPublisher | None = None
        self._sinks = sinks
        self.counts: dict[str, int] = dict.fromkeys(PER_TRIAL_TOPICS, 0)
        self.unreported = False  # published since the counts were last reported
        self.publish_every = publish_every
        self.contact_topics = "touching"
        self.marker_period_ns = 0
        self.phase_text = "no grasp_controller"
        self._next_marker_ns = 0
        self._next_marker_wall = 0
        self._ticks_since_full = 0
        self._last_mask = 0

    def set_marker_rate(self, rate_hz: float, now_ns: int) -> None:
        self.marker_period_ns = round(1e9 / rate_hz) if rate_hz > 0.0 else 0
        self._next_marker_ns = now_ns

    def publish_tick(self, session: TrialSession, clock_ns: int, force_full: bool) -> None:
        """The state of `session` stamped `clock_ns`: /joint_states every tick, the rest on
        every `publish_every`-th (and with `force_full`); the same bytes (and /tf) to the
        sinks that watch."""
        engine, inputs = session.engine, session.inputs
        t = m.split_ns(clock_ns)
        joints = m.joint_state_cdr(engine, t)
        self.publish(m.JOINT_STATES, joints)  # first: the controller waits for it
        self._ticks_since_full += 1
        full = self._ticks_since_full >= self.publish_every or force_full
        sinks = self._sinks.watched() if self._sinks else []
        others: list[live.LiveMessage] = []
        if full:
            self._ticks_since_full = 0
            bodies, text = self._due_now(engine.contact, clock_ns)
            others = live.tick_messages(
                engine,
                inputs,
                t,
                bodies=bodies,
                markers_text=text,
                joint_states=False,
                tf=bool(sinks) or (self.frames is not None and self.frames.tf_wanted),
            )
            for topic, _, data in others:
                if topic == scene.TF_TOPIC:
                    if self.frames is not None:
                        self.frames.tf_publisher.publish(data)
                else:
                    self.publish(topic, data)
        elif sinks:
            others = live.tick_messages(engine, inputs, t, full=False, joint_states=False)
        for sink in sinks:
            sink.log(m.JOINT_STATES, live.JOINT_STATE, joints, clock_ns)
            for topic, typename, data in others:
                sink.log(topic, typename, data, clock_ns)

    def _due_now(self, mask: int, clock_ns: int) -> tuple[list[int], str | None]:
        """This tick's contact bodies (`contact_topics`) and marker text (None when the
        markers are not due)."""
        bodies: list[int] = []
        if self.contact_topics != "none":
            shown = mask | self._last_mask if self.contact_topics == "touching" else 0b11111
            bodies = [b for b in range(len(BODY_NAMES)) if shown >> b & 1]
        self._last_mask = mask
        period = self.marker_period_ns
        wall = time.monotonic_ns()
        text = None
        if period and clock_ns >= self._next_marker_ns and wall >= self._next_marker_wall:
            text = live.contact_text(self.phase_text, mask)
            self._next_marker_ns = clock_ns + period  # sim time, and at most as
            self._next_marker_wall = wall + period  # often in wall time (lockstep)
        return bodies, text

    def publish(self, topic: str, data: Any) -> bool:
        """Publish `data` (CDR bytes or a message) on `topic`; False for a topic that is
        not one of these streams."""
        publisher = self._pubs.get(topic)
        if publisher is None:
            return False
        publisher.publish(data)
        self.counts[topic] += 1
        self.unreported = True
        return True

    def new_trial(self, session: TrialSession, start_ns: int) -> None:
        """Counts from 0 for the new trial of `session` whose first state is stamped
        `start_ns`; its /trial_id and latched scene (/hand/markers) published, and the
        frames' latched messages (/robot_description, /tf_static) handed to the sinks
        after the /trial_id (that opens a trial's bag), whether new or not."""
        self.counts = dict.fromkeys(PER_TRIAL_TOPICS, 0)
        self.unreported = False
        self._next_marker_ns = start_ns
        self._next_marker_wall = 0
        self._ticks_since_full = self.publish_every  # the first state in full
        trial_id = UInt32(data=session.trial_id)
        self.publish(m.TRIAL_ID, trial_id)
        t0 = m.split_ns(start_ns)
        self.publish(m.MARKERS, scene.hand_markers_cdr(session.inputs, t0))
        if self.frames is not None:
            self.frames.new_trial(session.inputs, t0)
        if self._sinks:
            self._sinks.log(m.TRIAL_ID, serialize_message(trial_id), start_ns)
            # latched: the current URDF and fingertips, even when published at an earlier
            # trial, so that each trial's bag (and a late live client) has them
            for topic, data in self.frames.latched if self.frames is not None else ():
                self._sinks.log(topic, data, start_ns)
            for topic, _, data in live.trial_messages(session.inputs, t0):
                self._sinks.log(topic, data, start_ns)

    def report(self) -> dict[str, str]:
        """The `published:<topic>` key/values of the counts (reported now)."""
        self.unreported = False
        return {published_key(topic): str(n) for topic, n in self.counts.items()}
