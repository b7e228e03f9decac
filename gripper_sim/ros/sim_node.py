"""`sim_node` (node `gripper_sim`): steps the grasp engine and publishes the hand and disk.

Modes (parameter `mode`): `realtime` steps every dt of wall time (divided by
`real_time_factor`) in a deadline-paced thread, applying the latest joint command;
`lockstep` steps a tick only when the command answering that tick's /joint_states has
arrived, so a trial equals `simulate()` bit for bit. Topics, services and parameters are
in docs/ROS.md ("sim_node", "Topics and services"). With `foxglove_port` set, the same
messages (and /tf) also go to a Foxglove WebSocket server (docs/FOXGLOVE.md, "Live view").
"""

from __future__ import annotations

import copy
import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8, UInt32
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from ..bags.recording import SimRecording, default_bag_name
from ..bags.writer import to_bag_qos
from ..core.trial import max_steps
from ..errors import BagError, InputError
from ..live.pacing import TickLog, middleware_threads, period_stats, set_priority, sleep_until
from ..live.server import LiveView, open_live_view
from ..model.engine import Engine, pack_params
from ..model.params import BODY_NAMES, JOINT_NAMES, GraspInputs
from ..protocol import messages as m
from ..protocol import scene
from ..protocol import ticks as live
from ..protocol.parameters import FIELDS, START_FIELDS, differing, inputs_to_values
from ..protocol.recorder_gate import PROGRESS_TOPIC, RecorderGate, window_error
from . import msgs as rm
from .parameters import (
    apply_changes,
    coerce_numbers,
    declare_grasp_parameters,
    grasp_inputs,
    refusal,
)
from .publication import ENV as PUBLICATION_ENV
from .publication import choose_publication_mode, publication_mode_for
from .spin import declare_executor_parameter, declare_typed, run_nodes
from .tf_publisher import TfPublisher

__all__ = ["SimNode", "MODES", "NODE_PARAMETERS", "READY", "RUNNING", "ENDED", "main"]

MODES = ("realtime", "lockstep")
DEFAULT_MODE = "realtime"
CONTACT_TOPICS = ("touching", "all", "none")
READY, RUNNING, ENDED = "ready", "running", "ended"
#: Behind by more than this many periods, the real-time loop drops ticks instead of
#: catching up (counted as `resyncs` in /diagnostics).
RESYNC_PERIODS = 5
#: lockstep: a state not answered within this time (wall) is published again, same stamp.
REPUBLISH_S = 0.5
STATUS_NAME = "gripper_sim: trial"
LOOP_NAME = "gripper_sim: real-time loop"


class Sink(Protocol):
    """Where sim_node sends its messages besides the publishers (LiveView, SimRecording)."""

    @property
    def watched(self) -> bool: ...

    def log(self, topic: str, typename: str, data: bytes, log_ns: int) -> None: ...


#: QoS of each topic sim_node writes into its own bags (as offered in the graph).
RECORDED_QOS = {
    topic: rm.latched_qos(10 if topic in (m.TRIAL_STATUS, m.GRASP_PHASE, m.GRASP_OUTCOME) else 1)
    if topic in live.LATCHED_TOPICS
    else rm.DATA_QOS
    for topic in live.TYPES
}


def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high)]


def _int_range(low: int, high: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=low, to_value=high)]


#: sim_node's own parameters (the GraspInputs fields come from ros.parameters): name,
#: default, descriptor. docs/ROS.md ("sim_node") has the same table.
NODE_PARAMETERS: tuple[tuple[str, Any, ParameterDescriptor], ...] = (
    (
        "with_controller",
        False,
        ParameterDescriptor(
            description="also run grasp_controller in this process, in the same executor",
            read_only=True,
        ),
    ),
    ("mode", DEFAULT_MODE, ParameterDescriptor(description="'realtime' or 'lockstep'")),
    (
        "real_time_factor",
        1.0,
        ParameterDescriptor(
            description="realtime mode: sim seconds per wall second",
            floating_point_range=_float_range(0.01, 100.0),
        ),
    ),
    (
        "marker_rate",
        30.0,
        ParameterDescriptor(
            description="MarkerArray rate on /contact/markers, Hz of sim time and at most that "
            "in wall time (0: off)",
            floating_point_range=_float_range(0.0, 1000.0),
        ),
    ),
    (
        "step_count",
        1,
        ParameterDescriptor(
            description="ticks that one ~/step call runs while paused",
            integer_range=_int_range(1, 1_000_000),
        ),
    ),
    (
        "contact_topics",
        "touching",
        ParameterDescriptor(
            description="/contact/<body>/wrench and /point: 'touching' (on the ticks the body "
            "touches the object, and once more when it lets go), 'all' (every tick) or 'none'"
        ),
    ),
    (
        "publish_every",
        1,
        ParameterDescriptor(
            description="publish /clock, /object/*, /contact/* and markers on every N-th tick "
            "only (and on a trial's first and last); /joint_states goes out every tick",
            integer_range=_int_range(1, 1000),
        ),
    ),
    (
        "realtime_priority",
        50,
        ParameterDescriptor(
            description="SCHED_FIFO priority of the real-time thread (1-99; 0: normal "
            "scheduling), the executor thread one below in realtime mode; needs CAP_SYS_NICE "
            "or an rtprio limit, else a warning; read at start-up",
            integer_range=_int_range(0, 99),
            read_only=True,
        ),
    ),
    (
        "recorder_window",
        250,
        ParameterDescriptor(
            description="lockstep: step at most this many ticks ahead of the slowest "
            "recorder node (it announces what it has taken on /_recorder_progress), so "
            "its DDS queues (qos_depth, 1000) never overflow; 0: never wait, else at "
            "least 20",
            integer_range=_int_range(0, 100_000),
        ),
    ),
    (
        "timing_log",
        "",
        ParameterDescriptor(
            description="file (.npz) that receives the real-time tick start times at exit"
        ),
    ),
    (
        "foxglove_port",
        0,
        ParameterDescriptor(
            description="serve the topics and /tf live to Foxglove on this WebSocket port "
            "(1-65535; 0: off); read at start-up",
            integer_range=_int_range(0, 65535),
            read_only=True,
        ),
    ),
    (
        "foxglove_host",
        "127.0.0.1",
        ParameterDescriptor(
            description="loopback address of the Foxglove WebSocket server (127.0.0.1, ::1 "
            "or localhost); read at start-up",
            read_only=True,
        ),
    ),
    (
        "record_output",
        "",
        ParameterDescriptor(
            description="write bags in this process into this directory ('': off): every "
            "message the simulator publishes or receives, lossless at any lockstep rate "
            "(docs/ROS.md, 'Recording in sim_node'); read at start-up",
            read_only=True,
        ),
    ),
    (
        "record_split",
        "trial",
        ParameterDescriptor(
            description="record_output: 'trial' (one bag per trial, <name>_trial<NNNN>) or "
            "'session' (one bag)",
            read_only=True,
        ),
    ),
    (
        "record_bag_name",
        "",
        ParameterDescriptor(
            description="record_output: bag name ('': grasp_YYYYmmdd_HHMMSS at start-up)",
            read_only=True,
        ),
    ),
)


class SimNode(Node):
    """The simulator: one Engine, its trial state machine, publishers and services."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("gripper_sim", **kwargs)
        declare_grasp_parameters(self)
        declare_executor_parameter(self)
        for name, default, descriptor in NODE_PARAMETERS:  # rclpy writes into descriptors
            declare_typed(self, name, default, copy.deepcopy(descriptor))
        self._inputs = grasp_inputs(self)  # the parameters' values (InputError: exit 2)
        mode = self._param("mode")
        if mode not in MODES:
            raise InputError("mode", mode, "must be 'realtime' or 'lockstep'")
        contact_topics = self._param("contact_topics")
        if contact_topics not in CONTACT_TOPICS:
            raise InputError(
                "contact_topics", contact_topics, "must be 'touching', 'all' or 'none'"
            )

        self._lock = threading.RLock()
        self._mode: str = mode
        self._rtf = float(self._param("real_time_factor"))
        self._marker_period_ns = self._marker_period(float(self._param("marker_rate")))
        self._contact_topics: str = contact_topics
        self._last_mask = 0
        self._engine = Engine(self._inputs)
        self._warm_up()
        self._trial_inputs = self._inputs
        self._clock_ns = 0
        self._trial_id = 0
        self._state = READY
        self._termination = "running"
        self._trial_start_ns = 0
        self._end_ns = 0
        self._k = 0
        self._n_max = 0
        self._dt_ns = 1
        self._paused = False
        self._budget = 0
        self._cmd: list[float] | None = None
        self._cmd_ns = -1
        self._cmd_used = True
        self._published_ns = -1
        self._published_wall = 0.0
        self._next_marker_ns = 0
        self._next_marker_wall = 0
        self._publish_every = int(self._param("publish_every"))
        self._ticks_since_full = 0
        self._status_due = False
        self._bad_commands = 0
        self._lockstep_ticks = 0
        self._resyncs = 0
        self._ticks = TickLog()
        self._recorders = RecorderGate()
        self._recorder_window = int(self._param("recorder_window"))
        reason = window_error(self._recorder_window)
        if reason is not None:
            raise InputError("recorder_window", self._recorder_window, reason)

        qos = rm.DATA_QOS
        self._clock_pub = self.create_publisher(Clock, m.CLOCK, qos)
        self._joints_pub = self.create_publisher(JointState, m.JOINT_STATES, qos)
        self._pose_pub = self.create_publisher(PoseStamped, m.OBJECT_POSE, qos)
        self._twist_pub = self.create_publisher(TwistStamped, m.OBJECT_TWIST, qos)
        self._contact_pub = self.create_publisher(UInt8, m.CONTACT_STATE, qos)
        self._wrench_pubs = [
            self.create_publisher(WrenchStamped, m.contact_wrench_topic(b), qos) for b in BODY_NAMES
        ]
        self._point_pubs = [
            self.create_publisher(PointStamped, m.contact_point_topic(b), qos) for b in BODY_NAMES
        ]
        self._marker_pub = self.create_publisher(MarkerArray, m.MARKERS, rm.latched_qos(1))
        self._contact_markers_pub = self.create_publisher(MarkerArray, scene.CONTACT_MARKERS, qos)
        self._limits_pub = self.create_publisher(JointState, m.JOINT_LIMITS, qos)
        self._trial_pub = self.create_publisher(UInt32, m.TRIAL_ID, rm.latched_qos(1))
        self._status_pub = self.create_publisher(
            DiagnosticStatus, m.TRIAL_STATUS, rm.latched_qos(10)
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, m.DIAGNOSTICS, 10)
        #: Per-tick topics (those of live.tick_messages but /joint_states).
        self._tick_pubs: dict[str, Any] = {
            m.CLOCK: self._clock_pub,
            m.OBJECT_POSE: self._pose_pub,
            m.OBJECT_TWIST: self._twist_pub,
            m.CONTACT_STATE: self._contact_pub,
            scene.CONTACT_MARKERS: self._contact_markers_pub,
            m.JOINT_LIMITS: self._limits_pub,
        }
        for body, wrench_pub, point_pub in zip(
            BODY_NAMES, self._wrench_pubs, self._point_pubs, strict=True
        ):
            self._tick_pubs[m.contact_wrench_topic(body)] = wrench_pub
            self._tick_pubs[m.contact_point_topic(body)] = point_pub
        self._frames = TfPublisher(self, self._inputs)  # /tf, /tf_static, robot_description
        self._tick_pubs[scene.TF_TOPIC] = self._frames.tf_publisher
        self.create_subscription(JointState, m.JOINT_COMMANDS, self._on_command, qos, raw=True)
        self._phase_text = "no grasp_controller"
        self._controller_opening = False  # its /grasp/phase says it opens the hand
        self.create_subscription(KeyValue, PROGRESS_TOPIC, self._on_recorder_progress, 100)
        self.create_subscription(
            DiagnosticStatus, m.GRASP_PHASE, self._on_phase, rm.latched_qos(10)
        )
        self._live: LiveView | None = None
        self._recording: SimRecording | None = None
        self._sinks: list[Sink] = []
        self._recording = self._open_recording()
        try:
            self._live = self._open_live_view()
        except BaseException:
            self._close_sinks()
            raise
        #: Where the messages go besides the publishers: the live view, the own bags.
        self._sinks = [s for s in (self._live, self._recording) if s is not None]
        if self._sinks:
            self.create_subscription(
                DiagnosticStatus, m.GRASP_OUTCOME, self._on_outcome, rm.latched_qos(10), raw=True
            )

        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_service(Trigger, "~/step", self._on_step)
        self.create_timer(1.0, self._diagnostics_timer)
        self.create_timer(0.25, self._republish_if_unanswered)

        self.add_pre_set_parameters_callback(coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        with self._lock:
            try:
                self._new_trial(self._inputs)
            except BaseException:
                self._close_sinks()
                raise
        self._stopping = threading.Event()
        self._wake = threading.Event()
        self._loop = threading.Thread(target=self._realtime_loop, name="realtime", daemon=True)
        self._loop.start()
        self.get_logger().info(
            f"mode {self._mode}, dt {self._trial_inputs.dt} s, trial {self._trial_id} ready "
            f"at ({self._trial_inputs.x_i}, {self._trial_inputs.y_i}); "
            f"{PUBLICATION_ENV}={os.environ.get(PUBLICATION_ENV, '(unset)')}"
        )
        self._check_publication_mode()

    def _check_publication_mode(self) -> None:
        """Say so when the publication mode (fixed when the process started) does not suit
        the current mode (a mode change, or a variable set by the user)."""
        suits = publication_mode_for(self._mode)
        current = os.environ.get(PUBLICATION_ENV) or "SYNCHRONOUS"  # Jazzy's default
        if current != suits:
            self.get_logger().info(
                f"publishing is {current} (fixed at start-up); mode {self._mode} runs best "
                f"with {PUBLICATION_ENV}={suits}: start sim_node with that variable set "
                "(docs/ROS.md, publication mode)"
            )

    def _warm_up(self) -> None:
        """Load (or compile) every kernel a tick calls now, before gc.freeze() in
        run_nodes: numba's loading leaves ~10^5 objects that a garbage collection later
        would take tens of milliseconds to walk, in the middle of the real-time loop."""
        engine = Engine(self._inputs)
        engine.reset()
        engine.step([1.0, 1.0, 0.0, 0.0])
        engine.outside_workspace()
        engine.classify()
        t = m.split_ns(0)
        m.joint_state_cdr(engine, t)
        m.object_cdr(engine, t)
        m.contact_cdr(engine, t, range(len(BODY_NAMES)))
        scene.hand_markers_cdr(self._inputs, t)
        forces, points = engine.contact_forces.tolist(), engine.contact_points.tolist()
        normals = engine.contact_normals.tolist()
        scene.contact_markers_cdr(self._inputs, t, 0b11111, forces, points, normals, "")
        live.tick_messages(engine, self._inputs, t, bodies=range(len(BODY_NAMES)), markers_text="")

    # ------------------------------------------------------------------ parameters
    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    @staticmethod
    def _marker_period(rate: float) -> int:
        return round(1e9 / rate) if rate > 0.0 else 0

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        grasp = [p for p in params if p.name in FIELDS]
        with self._lock:
            inputs = self._inputs
            if grasp:
                moving = [p.name for p in grasp if p.name not in START_FIELDS]
                if moving and self._state == RUNNING:
                    return SetParametersResult(
                        successful=False,
                        reason=(
                            f"{moving[0]} cannot change while trial {self._trial_id} is running "
                            "(only x_i, y_i, mode and rates can); change it after the trial "
                            "has ended, then call ~/reset"
                        ),
                    )
                try:
                    inputs = apply_changes(self._inputs, grasp)
                except InputError as exc:
                    return refusal(exc)
            node_values: dict[str, Any] = {}
            for p in params:
                if p.name == "mode" and p.value not in MODES:
                    return SetParametersResult(
                        successful=False,
                        reason=f"mode = {p.value!r}: must be 'realtime' or 'lockstep'",
                    )
                if p.name == "recorder_window" and window_error(int(p.value)) is not None:
                    return SetParametersResult(
                        successful=False,
                        reason=f"recorder_window = {p.value!r}: {window_error(int(p.value))}",
                    )
                if p.name == "contact_topics" and p.value not in CONTACT_TOPICS:
                    return SetParametersResult(
                        successful=False,
                        reason=f"contact_topics = {p.value!r}: must be 'touching', 'all' or 'none'",
                    )
                node_values[p.name] = p.value
            self._inputs = inputs
            self._apply_node_parameters(node_values)
            if grasp:
                self._publish_status()
        return SetParametersResult(successful=True)

    def _apply_node_parameters(self, values: dict[str, Any]) -> None:
        if "real_time_factor" in values:
            self._rtf = float(values["real_time_factor"])
        if "marker_rate" in values:
            self._marker_period_ns = self._marker_period(float(values["marker_rate"]))
            self._next_marker_ns = self._clock_ns
        if "contact_topics" in values:
            self._contact_topics = str(values["contact_topics"])
        if "publish_every" in values:
            self._publish_every = int(values["publish_every"])
        if "recorder_window" in values:
            self._recorder_window = int(values["recorder_window"])
            if self._mode == "lockstep":
                self._lockstep_try()
        if "mode" in values and values["mode"] != self._mode:
            self._mode = str(values["mode"])
            self._executor_priority()  # this callback runs in the executor's thread
            self._ticks.gap()
            self.get_logger().info(f"mode {self._mode}")
            self._check_publication_mode()
            self._publish_status()
            if self._mode == "lockstep":
                self._lockstep_try()
            self._wake.set()

    # ------------------------------------------------------------------ trials
    def _new_trial(self, inputs: GraspInputs) -> None:
        """Open hand, disk at (x_i, y_i): trial id + 1, state ready (lock held)."""
        engine = Engine(inputs)
        engine.reset()
        self._engine = engine
        self._trial_inputs = inputs
        self._dt_ns = round(inputs.dt * 1e9)
        self._n_max = int(max_steps(pack_params(inputs)))
        self._trial_id += 1
        self._state = READY
        self._termination = "running"
        self._k = 0
        self._end_ns = 0
        self._trial_start_ns = self._clock_ns + self._dt_ns
        self._next_marker_ns = self._trial_start_ns
        self._next_marker_wall = 0
        self._ticks_since_full = self._publish_every  # the first state in full
        trial_id = UInt32(data=self._trial_id)
        self._trial_pub.publish(trial_id)
        if self._sinks:
            self._sink_log(m.TRIAL_ID, serialize_message(trial_id), self._trial_start_ns)
        self._publish_status()
        t0 = m.split_ns(self._trial_start_ns)
        self._marker_pub.publish(scene.hand_markers_cdr(inputs, t0))  # latched: the scene
        self._frames.new_trial(inputs, t0)
        if self._sinks:
            for topic, _, data in live.trial_messages(inputs, t0):
                self._sink_log(topic, data, self._trial_start_ns)
        if self._mode == "lockstep":
            self._clock_ns = self._trial_start_ns
            self._publish_state()

    def _advance(self, cmd: list[float]) -> bool:
        """The trial logic of one tick under `cmd` (the order of run_trial); True if the
        engine stepped. Lock held."""
        if self._state == ENDED:  # after the trial the hand may only open (~/open)
            if max(cmd) > 0.0 or min(cmd) >= 0.0:
                return False
            self._engine.step(cmd)
            return True
        if not any(cmd):
            self._end("motors_off")
            return False
        if self._k >= self._n_max:
            self._end("time_cap")
            return False
        if self._state == READY:
            self._state = RUNNING
            self._publish_status()
        self._engine.step(cmd)
        self._k += 1
        if self._engine.outside_workspace():
            self._end("left_workspace", after_step=True)
        return True

    def _end(self, termination: str, *, after_step: bool = False) -> None:
        self._state = ENDED
        self._termination = termination
        self._end_ns = self._clock_ns + (self._dt_ns if after_step else 0)
        self._status_due = True

    # ------------------------------------------------------------------ publishing
    def _publish_state(self) -> None:
        """Publish the engine state stamped with the current clock, and hand the same
        bytes (and /tf) to the sinks (lock held)."""
        engine = self._engine
        t = m.split_ns(self._clock_ns)
        joints = m.joint_state_cdr(engine, t)
        self._joints_pub.publish(joints)  # first: the controller waits for it
        self._published_ns = self._clock_ns
        self._published_wall = time.monotonic()
        self._ticks_since_full += 1
        full = self._ticks_since_full >= self._publish_every or self._status_due
        sinks = [sink for sink in self._sinks if sink.watched] if self._sinks else []
        others: list[live.LiveMessage] = []
        if full:
            self._ticks_since_full = 0
            bodies, text = self._due_now()
            others = live.tick_messages(
                engine,
                self._trial_inputs,
                t,
                bodies=bodies,
                markers_text=text,
                joint_states=False,
                tf=bool(sinks) or self._frames.tf_wanted,
            )
            publishers = self._tick_pubs
            for topic, _, data in others:
                publisher = publishers.get(topic)
                if publisher is not None:
                    publisher.publish(data)
        elif sinks:
            others = live.tick_messages(
                engine, self._trial_inputs, t, full=False, joint_states=False
            )
        if sinks:
            ns = self._clock_ns
            for sink in sinks:
                sink.log(m.JOINT_STATES, live.JOINT_STATE, joints, ns)
                for topic, typename, data in others:
                    sink.log(topic, typename, data, ns)
        if self._status_due:
            self._publish_status()

    def _due_now(self) -> tuple[list[int], str | None]:
        """This tick's contact bodies (`contact_topics`) and marker text (None when the
        markers are not due) (lock held)."""
        mask = self._engine.contact
        bodies: list[int] = []
        if self._contact_topics != "none":
            shown = mask | self._last_mask if self._contact_topics == "touching" else 0b11111
            bodies = [b for b in range(len(BODY_NAMES)) if shown >> b & 1]
        self._last_mask = mask
        period = self._marker_period_ns
        wall = time.monotonic_ns()
        text = None
        if period and self._clock_ns >= self._next_marker_ns and wall >= self._next_marker_wall:
            text = live.contact_text(self._phase_text, mask)
            self._next_marker_ns = self._clock_ns + period  # sim time, and at most as
            self._next_marker_wall = wall + period  # often in wall time (lockstep)
        return bodies, text

    def _on_phase(self, msg: DiagnosticStatus) -> None:
        """The controller's drive phases, shown in /contact/markers (and the live view)."""
        values = rm.values_of(msg)
        f1, f2 = values.get("finger_1", "?"), values.get("finger_2", "?")
        with self._lock:
            self._phase_text = live.phase_text(f1, f2)
            self._controller_opening = values.get("state") == "opening"
            if self._sinks:
                self._sink_log(m.GRASP_PHASE, serialize_message(msg))

    # ------------------------------------------------------------------ live view
    def _open_live_view(self) -> LiveView | None:
        """The Foxglove server of `foxglove_port` (None when 0); InputError (exit 2) when
        the port is taken or the host is not a loopback address."""
        port = int(self._param("foxglove_port"))
        if port == 0:
            return None
        host = str(self._param("foxglove_host"))
        try:
            view = open_live_view(host, port)
        except InputError as exc:
            raise InputError(f"foxglove_{exc.field}", exc.value, exc.allowed) from None
        self.get_logger().info(
            f"live view: {view.url} (Foxglove: Open connection -> Foxglove WebSocket)"
        )
        return view

    def _open_recording(self) -> SimRecording | None:
        """The in-process bags of `record_output` (None when ''); InputError (exit 2) for a
        bad split or name, or a bag that exists already."""
        output = str(self._param("record_output"))
        if not output:
            return None
        name = str(self._param("record_bag_name")) or default_bag_name()
        qos = {topic: to_bag_qos(q) for topic, q in RECORDED_QOS.items()}
        recording = SimRecording(Path(output), name, str(self._param("record_split")), qos)
        self.get_logger().info(
            f"recording in-process to {output}/{name}"
            + ("_trial<NNNN>" if recording.split == "trial" else "")
        )
        return recording

    def _close_sinks(self) -> None:
        """Stop the live view and close the own bags (metadata.yaml written)."""
        if self._live is not None:
            self._live.close()
            self._live = None
        if self._recording is not None:
            recording, self._recording = self._recording, None
            try:
                for path, counts in recording.close():
                    self.get_logger().info(f"closed {path}: {sum(counts.values())} messages")
            except BagError as exc:
                self.get_logger().error(str(exc))
        self._sinks = []

    def _sink_log(self, topic: str, data: bytes, log_ns: int | None = None) -> None:
        """One message to every sink, logged at sim time `log_ns` (default: the last
        published stamp)."""
        ns = max(self._published_ns, self._clock_ns) if log_ns is None else log_ns
        for sink in self._sinks:
            sink.log(topic, live.TYPES[topic], data, max(ns, 0))

    def _on_outcome(self, data: bytes) -> None:
        """The controller's /grasp/outcome, to the sinks."""
        with self._lock:
            if self._sinks:  # empty once closed
                self._sink_log(m.GRASP_OUTCOME, data)

    def _publish_status(self) -> None:
        self._status_due = False
        engine = self._engine
        x, y, theta = engine.pose
        pending = differing(self._inputs, self._trial_inputs)
        values: dict[str, Any] = {
            "trial_id": self._trial_id,
            "state": self._state,
            "termination": self._termination,
            "paused": self._paused,
            "mode": self._mode,
            "tick": self._k,
            "t": engine.t,
            "stamp_ns": self._published_ns,
            "trial_start_ns": self._trial_start_ns,
            "end_ns": self._end_ns,
            "q": engine.q.tolist(),
            "x": x,
            "y": y,
            "theta": theta,
            "contact": engine.contact,
            "pending": ",".join(pending),
        }
        values.update(inputs_to_values(self._trial_inputs))
        status = rm.status(STATUS_NAME, self._state, values)
        self._status_pub.publish(status)
        if self._sinks:
            self._sink_log(m.TRIAL_STATUS, serialize_message(status))

    def _diagnostics_timer(self) -> None:
        """/diagnostics at 1 Hz; while the real-time loop ticks, it publishes them itself
        (between two ticks, so that their cost never delays a tick)."""
        with self._lock:
            looping = self._mode == "realtime" and not self._paused
        if not looping:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        with self._lock:
            recent = self._ticks.recent(1001)
            period = self._period_ns()
            values: dict[str, Any] = {"mode": self._mode, "trial_id": self._trial_id}
            values["realtime_ticks"] = self._ticks.total
            values["lockstep_ticks"] = self._lockstep_ticks
            values["resyncs"] = self._resyncs
            values["bad_commands"] = self._bad_commands
            values["recorders"] = ",".join(self._recorders.recorders)
            values["recorder_waits"] = self._recorders.waits
        stats = period_stats(recent, period)
        for key in ("p50_ms", "p99_ms", "max_ms", "late_fraction"):
            values[f"period_{key}"] = stats[key]
        level = DiagnosticStatus.OK
        if self._mode == "realtime" and stats["late_fraction"] > 0.001:
            level = DiagnosticStatus.WARN
        msg = DiagnosticArray(status=[rm.status(LOOP_NAME, "last 1000 ticks", values, level)])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    # ------------------------------------------------------------------ commands
    def _on_command(self, data: bytes) -> None:
        parsed = m.JOINT_COMMAND_CDR.unpack(data)
        if parsed is not None:  # the layout grasp_controller publishes
            (sec, nanosec), velocity = parsed
            ns = int(sec) * 1_000_000_000 + int(nanosec)
            cmd = self._checked(list(velocity))
        else:
            msg = deserialize_message(data, JointState)
            ns = rm.nanoseconds(msg.header.stamp)
            cmd = self._command_of(msg)
        if cmd is None:
            return
        with self._lock:
            if self._sinks:
                self._sink_log(m.JOINT_COMMANDS, data, ns)
            self._cmd, self._cmd_ns, self._cmd_used = cmd, ns, False
            if self._mode == "lockstep":
                self._lockstep_try()

    def _command_of(self, msg: JointState) -> list[float] | None:
        velocity = list(msg.velocity)
        names = list(msg.name)
        if names and names != list(JOINT_NAMES):
            try:
                velocity = [velocity[names.index(j)] for j in JOINT_NAMES]
            except (ValueError, IndexError):
                velocity = []
        return self._checked(velocity)

    def _checked(self, velocity: list[float]) -> list[float] | None:
        if len(velocity) != 4 or not all(math.isfinite(v) for v in velocity):
            self._bad_commands += 1
            self.get_logger().warning(
                f"ignoring {m.JOINT_COMMANDS}: need 4 finite velocities for {list(JOINT_NAMES)}",
                throttle_duration_sec=5.0,
            )
            return None
        return [float(v) for v in velocity]

    def _applicable(self) -> list[float] | None:
        """The latest command if it belongs to the current trial (lock held)."""
        if self._cmd is None or self._cmd_ns < self._trial_start_ns:
            return None
        return self._cmd

    def _lockstep_try(self) -> None:
        """Step once if the latest command answers the last published state and no recorder
        node lags too far behind (lock held)."""
        cmd = self._applicable()
        if cmd is None or self._cmd_used or self._cmd_ns != self._published_ns:
            return
        window_ns = self._recorder_window * self._dt_ns
        if not self._recorders.may_step(self._clock_ns + self._dt_ns, window_ns):
            return
        if self._paused:
            if self._budget <= 0:
                return
            self._budget -= 1
        self._cmd_used = True
        if self._advance(cmd):
            self._clock_ns += self._dt_ns
            self._lockstep_ticks += 1
            self._publish_state()
        elif self._status_due:
            self._publish_status()

    def _on_recorder_progress(self, msg: KeyValue) -> None:
        """A recorder node has taken every /joint_states up to the sim time it announces."""
        try:
            taken_ns = int(msg.value)
        except ValueError:
            return
        with self._lock:
            self._recorders.heard(str(msg.key), taken_ns)
            if self._mode == "lockstep":
                self._lockstep_try()

    def _recorders_present(self) -> None:
        """Tell the recorder gate which recorders publish progress now (lock held)."""
        names = {
            f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in self.get_publishers_info_by_topic(PROGRESS_TOPIC)
        }
        for name in self._recorders.present(names):
            self.get_logger().warning(
                f"recorder {name} left the ROS graph: lockstep no longer waits for it"
            )

    def _republish_if_unanswered(self) -> None:
        with self._lock:
            if self._mode == "lockstep":
                self._recorders_present()
                self._lockstep_try()  # a recorder it waited for may have left the graph
            # After a trial, lockstep steps only while the controller opens the hand; its
            # first opening command answers the trial's last state, which the command that
            # ended the trial answered already without a step: that state waits again.
            opening = self._state == ENDED and self._controller_opening
            if opening and self.count_publishers(m.JOINT_COMMANDS) == 0:
                opening = False  # the controller is gone: no one to answer
            waiting = self._mode == "lockstep" and not self._paused
            waiting = waiting and (self._state != ENDED or opening)
            unanswered = self._cmd_ns != self._published_ns or (opening and self._cmd_used)
            if waiting and unanswered and time.monotonic() - self._published_wall > REPUBLISH_S:
                self._publish_state()

    # ------------------------------------------------------------------ real time
    def _period_ns(self) -> int:
        return max(1, round(self._trial_inputs.dt * 1e9 / self._rtf))

    def on_spin_thread(self) -> None:
        """Called in the executor's thread when it starts spinning."""
        self._executor_priority()

    def _executor_priority(self) -> None:
        """Scheduling for the current mode. In realtime mode (with `realtime_priority` p)
        the executor's thread gets SCHED_FIFO p - 1 and the middleware's threads p - 2:
        otherwise another process could preempt one of them while it holds the GIL or a
        DDS lock that the real-time thread is waiting for. In lockstep mode they run flat
        out, so they keep normal scheduling (FIFO threads at 100 % would starve e.g. the
        recorder). Called in the executor's thread: at start and from the `mode` callback."""
        priority = int(self._param("realtime_priority"))
        if priority <= 0:
            return
        realtime = self._mode == "realtime"
        self._set_priority(0, max(priority - 1, 1) if realtime else 0, "executor thread")
        for tid in middleware_threads():
            self._set_priority(tid, max(priority - 2, 1) if realtime else 0, "DDS threads")

    def _set_priority(self, tid: int, priority: int, thread: str) -> bool:
        """SCHED_FIFO `priority` (0: normal scheduling) for thread `tid` (0: this one)."""
        try:
            set_priority(tid, priority)
        except OSError as exc:
            self.get_logger().warning(
                f"realtime_priority: SCHED_FIFO {priority} refused for the {thread} "
                f"({exc.strerror}); it keeps normal scheduling (give the process "
                "CAP_SYS_NICE or an rtprio limit, or set realtime_priority:=0)",
                once=True,
            )
            return False
        return True

    def _realtime_tick(self) -> None:
        """One tick of the real-time loop (lock held)."""
        if self._paused:
            if self._budget <= 0:
                return
            self._budget -= 1
        cmd = self._applicable()
        if cmd is not None:
            self._advance(cmd)
        self._clock_ns += self._dt_ns
        self._publish_state()

    def _realtime_loop(self) -> None:
        priority = int(self._param("realtime_priority"))
        if priority > 0 and self._set_priority(0, priority, "real-time thread"):
            self.get_logger().info(f"real-time thread: SCHED_FIFO priority {priority}")
        deadline = 0
        last_diagnostics = time.perf_counter_ns()
        while not self._stopping.is_set():
            with self._lock:
                active = self._mode == "realtime" and (not self._paused or self._budget > 0)
                period = self._period_ns()
            if not active:
                with self._lock:
                    self._ticks.gap()
                deadline = 0
                self._wake.wait(0.05)
                self._wake.clear()
                continue
            now = time.perf_counter_ns()
            if deadline == 0:
                deadline = now + period
            elif now - deadline > RESYNC_PERIODS * period:
                deadline = now
                self._resyncs += 1
            sleep_until(deadline)
            start = time.perf_counter_ns()
            with self._lock:
                if self._mode == "realtime":
                    self._ticks.add(start)
                    self._realtime_tick()
                    self._ticks.done(time.perf_counter_ns())
            if start - last_diagnostics >= 1_000_000_000:
                self._publish_diagnostics()
                last_diagnostics = start
            deadline += period

    # ------------------------------------------------------------------ services
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if self._state == RUNNING and not self._paused:
                response.success = False
                response.message = (
                    f"trial {self._trial_id} is running: it ends when both motors are off "
                    "(grasp_controller ~/stop) or the object leaves the workspace; "
                    "~/pause first to abort it"
                )
                return response
            try:
                self._new_trial(self._inputs)
            except InputError as exc:
                response.success = False
                response.message = f"{exc.field} = {exc.value!r}: {exc.allowed}"
                return response
            x, y = self._trial_inputs.x_i, self._trial_inputs.y_i
            response.success = True
            response.message = f"trial {self._trial_id} ready: object at x={x!r} y={y!r} m"
        return response

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if self._paused:
                response.success, response.message = False, "already paused"
                return response
            self._paused = True
            self._budget = 0
            self._publish_status()
            response.success, response.message = True, f"paused at t={self._engine.t!r} s"
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if not self._paused:
                response.success, response.message = False, "not paused"
                return response
            self._paused = False
            self._publish_status()
            if self._mode == "lockstep":
                self._lockstep_try()
            self._wake.set()
            response.success, response.message = True, "resumed"
        return response

    def _on_step(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        with self._lock:
            if not self._paused:
                response.success = False
                response.message = "not paused: ~/step runs ticks only while paused (~/pause)"
                return response
            n = int(self._param("step_count"))
            self._budget += n
            if self._mode == "lockstep":
                self._lockstep_try()
            self._wake.set()
            response.success = True
            response.message = f"stepping {n} ticks ({self._budget} to go)"
        return response

    # ------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """Stop the real-time thread and write the timing log if one was asked for."""
        self._stopping.set()
        self._wake.set()
        self._loop.join(timeout=2.0)
        with self._lock:
            self._close_sinks()
        path = str(self._param("timing_log"))
        if path:
            with self._lock:
                self._ticks.save(path)
            self.get_logger().info(f"tick times written to {path}")


def _nodes() -> list[Node]:
    """SimNode, and GraspController too when `with_controller` is true."""
    sim = SimNode()
    if not sim.get_parameter("with_controller").value:
        return [sim]
    from .grasp_controller import GraspController

    try:
        return [sim, GraspController()]
    except BaseException:
        sim.close()
        sim.destroy_node()
        raise


def main(args: Sequence[str] | None = None) -> int:
    """Run `gripper_sim` until SIGINT/SIGTERM; the exit status."""
    sys.setswitchinterval(1e-4)  # the real-time thread gets the GIL within 0.1 ms
    choose_publication_mode(args, "gripper_sim", DEFAULT_MODE)  # before the first node
    return run_nodes([_nodes], "gripper_sim", args)


if __name__ == "__main__":
    sys.exit(main())
