"""`recorder`: records ROS 2 topics into rosbag2 MCAP bags, one per session or per trial.

Subscriptions are raw (`raw=True`): the exact CDR bytes each publisher sent are written
with rosbags (bags/writer.py: MCAP, Jazzy message definitions, chunks closed at 1 MiB or
0.5 s so a killed recorder loses at most about that), so every reader (rosbags AnyReader,
`mcap` + `mcap_ros2`, Foxglove) gets `ros2msg` schemas and `cdr` messages.

Parameters (see docs/ROS.md, "Recorder"):

- `output` (string, `bags`): directory that receives the bags.
- `bag_name` (string, `grasp_YYYYmmdd_HHMMSS` at start-up): name of the bag directory.
- `split` (`session` | `trial`): one bag for the whole run, or one bag
  `<output>/<bag_name>_trial<NNNN>` per trial of the simulator (bags/router.py); then
  `<output>/<bag_name>_journal` also holds every message as taken, so that a killed
  recorder loses no more than in a session bag (removed after a clean exit).
- `topics` (string array, empty): topics to record; empty records every topic in the graph
  except /rosout and /parameter_events (and hidden topics), re-discovered every 0.5 s.
- `qos_depth` (integer, 10000): KEEP_LAST depth of every subscription.
- `realtime_priority` (integer, 40): SCHED_FIFO priority of the taking thread and of the
  middleware's threads, the writer thread then SCHED_FIFO 1 (0: normal scheduling).
- `tf` (bool, true): write /tf (tf2_msgs/TFMessage) into every bag, computed from the
  recorded /joint_states, /object/pose and /trial/status (bags/tf_synth.py).

Two threads. The executor's callbacks only take messages from the middleware (every
subscription's queue, emptied on each callback) and queue them; a writer thread files and
writes them. So the DDS queues are emptied as fast as messages come, whatever writing
costs. Lockstep flow control (protocol/recorder_gate.py) is announced by the writer
thread on /_recorder_progress: the newest sim-time stamp it has handled, so a lockstep sim
never gets more than `recorder_window` ticks ahead of the writing (the in-process queue
stays short, and the DDS queues, emptied first, shorter still).

One clock: a message's log time is its header stamp (sim time) where it has one, else the
newest sim-time stamp taken before it (the sim time at which it was taken).

Loss is counted per topic (bags/loss.py: gaps in /joint_states stamps, gaps in the
publication sequence numbers of a topic with one publisher and the middleware's
message-lost events, the simulator's `published:<topic>` counts), logged at WARN when it
grows, published on /diagnostics (1 Hz) and written into each bag: a `/recorder/status`
DiagnosticStatus whenever a loss is found and when the bag closes, and the metadata
custom_data `gripper_sim.lost` (JSON {topic: lost}) and `gripper_sim.complete`.

Exit status: 0 after SIGINT/SIGTERM (every bag closed, metadata.yaml written), 2 for an
invalid parameter or a bag directory that exists already (never overwritten), 1 when a bag
cannot be written.
"""

from __future__ import annotations

import contextlib
import importlib
import queue
import re
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.utilities import try_shutdown
from rosbags.interfaces import Nodetype, Qos

from ..bags.loss import STATUS_NAME, LossCounter
from ..bags.loss import STATUS_TOPIC as LOSS_TOPIC
from ..bags.router import Message, TrialRouter, stamp_ns
from ..bags.tf_synth import SOURCE_TOPICS as TF_SOURCES
from ..bags.tf_synth import TfSynthesizer
from ..bags.writer import BagExistsError, BagFile, definition, to_bag_qos, typestore
from ..errors import BagError, GripperSimError, InputError
from ..live.pacing import middleware_threads, set_priority
from ..protocol.recorder_gate import PROGRESS_TOPIC, Announcer
from ..protocol.scene import TF_TOPIC, TF_TYPE
from .spin import check_overrides, declare_typed, parameter_error_line, remember_arguments

__all__ = [
    "TRIAL_TOPIC",
    "STATUS_TOPIC",
    "Recorder",
    "RecorderExitError",
    "main",
    "validate_parameter",
]

#: Topic on which the simulator announces the current trial (std_msgs/msg/UInt32,
#: reliable, transient-local), incremented on every reset.
TRIAL_TOPIC = "/trial_id"
#: The simulator's trial state (diagnostic_msgs/msg/DiagnosticStatus; key-values trial_id,
#: trial_start_ns = stamp of the trial's first state, stamp_ns = last state published,
#: published:<topic> = messages published on <topic> in the trial so far).
STATUS_TOPIC = "/trial/status"
STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
#: Followed for split=trial even when `topics` does not list them (used, not recorded).
TRIAL_TOPICS = (TRIAL_TOPIC, STATUS_TOPIC)
#: Topics stamped in sim time (header.stamp, /clock's clock, a MarkerArray's first marker):
#: they advance the recorder's sim time and are filed by stamp for split=trial.
SIM_TIME_TOPICS = re.compile(
    r"/clock|/joint_states|/joint_commands|/object/pose|/object/twist|/hand/markers"
    r"|/contact/[^/]+/(wrench|point)|/contact/markers|/joint_limits"
)
#: Never recorded when `topics` is empty (ros2 bag record --all leaves them out too).
EXCLUDED_TOPICS = frozenset({"/rosout", "/parameter_events"})
DIAGNOSTICS_TOPIC = "/diagnostics"
SPLIT_MODES = ("session", "trial")
DISCOVERY_PERIOD_S = 0.5
MAX_QOS_DEPTH = 1_000_000
#: Default KEEP_LAST depth: the reader's queue rides out a 10 s stall of the recorder at
#: 1 kHz (1000 lost 50 of 10,000 states under the standard load, docs/PERFORMANCE.md).
QOS_DEPTH = 10_000
REALTIME_PRIORITY = 40
WRITER_PRIORITY = 1  # SCHED_FIFO of the writer thread when realtime_priority > 0
WRITER_IDLE_S = 0.1  # the writer thread's wait for work before it flushes a due chunk
NEW_SIM_BACK_NS = 1_000_000_000  # sim time going back by more: a new simulator

#: The recorder's parameters (validated by `validate_parameter`).
PARAMETERS = ("output", "bag_name", "split", "qos_depth", "realtime_priority", "tf", "topics")

EXIT_OK = 0
EXIT_WRITE_ERROR = 1
EXIT_BAD_INPUT = 2


class RecorderExitError(GripperSimError):
    """Stop the recorder with an exit status and one log line (no traceback)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def validate_parameter(name: str, value: Any) -> str | None:
    """Why `value` is not allowed for parameter `name`, or None if it is fine."""
    if name == "output":
        if not isinstance(value, str) or not value.strip():
            return "must be a non-empty directory path"
        out = Path(value)
        if out.exists() and not out.is_dir():
            return "is a file; must be a directory that receives the bags"
        if out.is_dir() and ((out / "metadata.yaml").exists() or any(out.glob("*.mcap"))):
            return "is itself a bag; give the directory that should receive the new bags"
    elif name == "bag_name":
        if not isinstance(value, str) or not value.strip():
            return "must be a non-empty directory name"
        if "/" in value or value in (".", ".."):
            return "must be a plain directory name (no '/'); put the directory in 'output'"
    elif name == "tf":
        if not isinstance(value, bool):
            return "must be true or false"
    elif name == "split":
        if value not in SPLIT_MODES:
            return "must be 'session' or 'trial'"
    elif name == "qos_depth":
        if isinstance(value, bool) or not isinstance(value, int):
            return "must be an integer"
        if not 1 <= value <= MAX_QOS_DEPTH:
            return f"must be an integer in [1, {MAX_QOS_DEPTH}]"
    elif name == "realtime_priority":
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 98:
            return "must be an integer in [0, 98] (0: normal scheduling)"
    elif name == "topics":
        if not isinstance(value, list | tuple) or not all(isinstance(t, str) for t in value):
            return "must be a list of topic names"
        for topic in value:
            if not topic.startswith("/") or topic.endswith("/") or "//" in topic:
                return f"{topic!r} is not an absolute topic name such as '/joint_states'"
    return None


@dataclass
class _Topic:
    """One recorded topic: its subscription and what every bag needs to know about it."""

    name: str
    msgtype: str
    msg_cls: Any
    msgdef: str
    rihs01: str
    offered_qos: list[Qos]
    recorded: bool  # False: /trial_id, /trial/status subscribed only to split, not asked for
    subscription: Any = None
    stamp_at: int | None = None  # CDR offset of its header stamp (None: no header)
    sim_time: bool = False  # its stamp is sim time (SIM_TIME_TOPICS)
    single_writer: bool = False  # one publisher: its sequence numbers show gaps
    last_seq: int = 0  # publication sequence number of the last message taken


@dataclass
class _Bag:
    """One open bag and what is counted of it."""

    file: BagFile
    trial: int | None
    loss: LossCounter
    tf: TfSynthesizer | None = None  # parameter `tf`: /tf from this bag's states
    last_ns: int = 0  # the newest log time written

    @property
    def path(self) -> Path:
        return self.file.path


_STOP = object()  # the writer thread's end-of-work marker


def _import_msg(msgtype: str) -> Any:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _status_values(data: bytes) -> dict[str, str]:
    try:
        msg: Any = typestore().deserialize_cdr(data, STATUS_TYPE)
    except Exception:
        return {}
    return {str(kv.key): str(kv.value) for kv in msg.values}


class Recorder(Node):
    """Raw-subscribes to topics and writes their CDR bytes into rosbag2 MCAP bags."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
        self._declare("output", "bags", "directory that receives the bags")
        self._declare("bag_name", f"grasp_{stamp}", "bag directory name (under output)")
        self._declare("split", "session", "'session': one bag; 'trial': one per trial")
        self._declare(
            "qos_depth",
            QOS_DEPTH,
            "KEEP_LAST depth of every (reliable) subscription (10000: 10 s at 1 kHz)",
        )
        self._declare(
            "realtime_priority",
            REALTIME_PRIORITY,
            "SCHED_FIFO priority of the thread that takes messages and of the middleware's "
            "threads (0: normal scheduling); below sim_node's (50), above every normal "
            "process, so a busy machine cannot starve the taking",
        )
        self._declare(
            "tf",
            True,
            "write /tf computed from /joint_states, /object/pose and /trial/status (the "
            "frame tree Foxglove needs, docs/FOXGLOVE.md); the graph's own /tf is then not "
            "recorded",
        )
        self.declare_parameter(
            "topics",
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description="topics to record; empty: all, re-discovered"),
        )
        try:
            self._param("topics")
        except ParameterUninitializedException:  # not overridden: initialise to []
            self.set_parameters([Parameter("topics", Parameter.Type.STRING_ARRAY, [])])
        check_overrides(self)
        for name in PARAMETERS:
            value = self._param(name)
            reason = validate_parameter(name, list(value) if name == "topics" else value)
            if reason is not None:
                raise InputError(name, value, reason)

        self.output = Path(self._param("output"))
        self.bag_name: str = self._param("bag_name")
        self.split: str = self._param("split")
        self.exit_status = EXIT_OK
        self.stop_requested = False

        self._typestore = typestore()
        self._topics: dict[str, _Topic] = {}
        self._skipped: set[str] = set()  # topics that cannot be recorded (warned once)
        self._bags_written: list[tuple[Path, dict[str, int]]] = []
        self._tf = bool(self._param("tf"))
        self._geometry: tuple[float, float] | None = None  # (P, L_L) of the latest status
        self._tf_topic = _Topic(
            name=TF_TOPIC,
            msgtype=TF_TYPE,
            msg_cls=None,
            msgdef=definition(TF_TYPE)[0],
            rihs01=definition(TF_TYPE)[1],
            offered_qos=[],
            recorded=True,
        )
        self._status_topic = _Topic(
            name=LOSS_TOPIC,
            msgtype=STATUS_TYPE,
            msg_cls=None,
            msgdef=definition(STATUS_TYPE)[0],
            rihs01=definition(STATUS_TYPE)[1],
            offered_qos=[],
            recorded=True,
        )
        if self._tf:
            self._skipped.add(TF_TOPIC)  # written by this recorder, not taken from the graph
        self._skipped.add(LOSS_TOPIC)

        # Taking (executor thread): the sim time seen, what to announce.
        self._sim_now_ns = 0  # the newest sim-time stamp taken
        self._progress_pub = self.create_publisher(KeyValue, PROGRESS_TOPIC, 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._full_name = self.get_fully_qualified_name()
        self._own_diagnostics = f"{STATUS_NAME}\0".encode()  # the name in its CDR
        self._progress = Announcer()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._taken = 0

        # Writing (writer thread only, once started): bags, router, loss counters.
        self._session: _Bag | None = None
        self._trial_bags: dict[int, _Bag] = {}
        self._loss = LossCounter()  # the whole session, for /diagnostics
        self._router: TrialRouter | None = None
        self._journal: _Bag | None = None  # split=trial: every message as taken
        self._closed = False
        self._written = 0
        self._handled = 0
        self._loss_values: dict[str, str] = self._loss.values()
        if self.split == "session":
            self._session = self._open_bag(self.output / self.bag_name, None)
        else:
            self._router = TrialRouter(
                self._open_trial, self._write_routed, self._close_trial, started_ns=time.time_ns()
            )
            # Messages wait in memory until their trial is certain: the journal has them
            # on disk from the start, for bag-recover after a kill (removed on a clean exit).
            self._journal = self._open_bag(self.output / f"{self.bag_name}_journal", None)
            self.get_logger().info(
                f"split=trial: one bag per trial, {self.output / self.bag_name}_trial<NNNN>"
            )
        self._writer_error: BaseException | None = None
        self._writer = threading.Thread(target=self._write_loop, name="bag-writer", daemon=True)

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._discovery_timer = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self._diagnostics_timer = self.create_timer(1.0, self._publish_diagnostics)
        self._writer.start()
        self._discover()

    # ------------------------------------------------------------------ parameters
    def _declare(self, name: str, default: Any, description: str) -> None:
        declare_typed(self, name, default, ParameterDescriptor(description=description))

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name not in PARAMETERS:
                continue
            value = list(p.value) if p.name == "topics" and p.value is not None else p.value
            reason = validate_parameter(p.name, value)
            if reason is not None:
                return SetParametersResult(
                    successful=False, reason=f"{p.name} = {p.value!r}: {reason}"
                )
            fixed = ("output", "bag_name", "split", "tf", "realtime_priority")
            if p.name in fixed and value != self._param(p.name):
                return SetParametersResult(
                    successful=False,
                    reason=f"{p.name} is fixed while recording; restart the recorder to change it",
                )
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ discovery
    def _wanted(self) -> tuple[set[str] | None, bool]:
        """(explicit topic set or None for all, whether TRIAL_TOPICS are needed to split)."""
        topics = list(self._param("topics") or [])
        return (set(topics) if topics else None), self.split == "trial"

    def _discover(self) -> None:
        wanted, need_trial = self._wanted()
        for name, types in self.get_topic_names_and_types():
            if name in self._topics or name in self._skipped:
                continue
            is_wanted = (
                name in wanted
                if wanted is not None
                else name not in EXCLUDED_TOPICS and not topic_or_service_is_hidden(name)
            )
            if not is_wanted and not (need_trial and name in TRIAL_TOPICS):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:  # only subscribers so far: QoS and type unknown
                continue
            self._subscribe(name, types, infos, recorded=is_wanted)
        if wanted is not None:  # `topics` changed at run time: drop topics no longer asked
            for name in [n for n, t in self._topics.items() if t.recorded and n not in wanted]:
                if need_trial and name in TRIAL_TOPICS:  # still needed to split
                    self._topics[name].recorded = False
                    continue
                topic = self._topics.pop(name)
                if topic.subscription is not None:
                    self.destroy_subscription(topic.subscription)
                self.get_logger().info(f"stopped recording {name} (not in 'topics')")

    def _subscribe(self, name: str, types: list[str], infos: list[Any], *, recorded: bool) -> None:
        log = self.get_logger()
        msgtype = types[0]
        if len(types) > 1:
            log.warning(f"{name} has several types {types}; recording {msgtype}")
        if msgtype not in self._typestore.fielddefs:
            log.warning(f"not recording {name}: {msgtype} is unknown to the rosbags typestore")
            self._skipped.add(name)
            return
        try:
            msg_cls = _import_msg(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            log.warning(f"not recording {name}: cannot import {msgtype} ({exc})")
            self._skipped.add(name)
            return
        msgdef, rihs01 = definition(msgtype)
        for info in infos:
            offered = str(info.topic_type_hash)
            if offered.startswith("RIHS01_") and offered != rihs01 and set(offered[7:]) != {"0"}:
                log.warning(
                    f"{name}: the publisher's type hash {offered} differs from the rosbags "
                    f"Jazzy definition {rihs01}; readers may fail to decode it"
                )
                break

        # Match the publishers: a reliable subscription does not match a best-effort
        # publisher, a transient-local one does not match a volatile publisher.
        best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        # The trial topics are rare and must not be dropped by this reader: keep them all.
        keep_all = self.split == "trial" and name in TRIAL_TOPICS
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
            depth=int(self._param("qos_depth")),
            reliability=ReliabilityPolicy.BEST_EFFORT
            if best_effort
            else ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        topic = _Topic(
            name=name,
            msgtype=msgtype,
            msg_cls=msg_cls,
            msgdef=msgdef,
            rihs01=rihs01,
            offered_qos=[to_bag_qos(i.qos_profile) for i in infos],
            recorded=recorded,
            stamp_at=self._stamp_offset(msgtype),
            sim_time=SIM_TIME_TOPICS.fullmatch(name) is not None,
            single_writer=len(infos) == 1,
        )
        callback: Any = self._make_callback(topic)  # (bytes, MessageInfo): rclpy binds it
        events = SubscriptionEventCallbacks(message_lost=self._lost_callback(name))
        topic.subscription = self.create_subscription(
            msg_cls, name, callback, qos, raw=True, event_callbacks=events
        )
        self._topics[name] = topic
        what = "recording" if recorded else "following (for split=trial)"
        log.info(
            f"{what} {name} [{msgtype}] "
            f"({'best-effort' if best_effort else 'reliable'}, "
            f"{'transient-local' if latched else 'volatile'}, "
            f"{'keep all' if keep_all else f'depth {qos.depth}'})"
        )

    def _stamp_offset(self, msgtype: str) -> int | None:
        """Where the stamp is in the CDR of `msgtype`: 4 (a header or Clock first), 8 (a
        sequence of messages with a header first, e.g. MarkerArray), else None."""
        first = self._typestore.fielddefs[msgtype][1][:1]
        if not first:
            return None
        kind = first[0][1]
        if kind[1] in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time"):
            return 4
        if kind[0] == Nodetype.SEQUENCE and kind[1][0][0] == Nodetype.NAME:
            inner = self._typestore.fielddefs[kind[1][0][1]][1][:1]
            if inner and inner[0][1][1] == "std_msgs/msg/Header":
                return 8
        return None

    def take_with_priority(self) -> None:
        """In the executor's thread: SCHED_FIFO `realtime_priority` for it and for the
        middleware's threads (the writer thread runs SCHED_FIFO 1: below them, above every
        normal process); a warning if that is not permitted."""
        priority = int(self._param("realtime_priority"))
        if priority <= 0:
            return
        try:
            for tid in (0, *middleware_threads()):
                set_priority(tid, priority)
        except OSError as exc:
            self.get_logger().warning(
                f"realtime_priority: SCHED_FIFO {priority} refused ({exc.strerror}); taking "
                "keeps normal scheduling (give the process CAP_SYS_NICE or an rtprio limit, "
                "or set realtime_priority:=0)"
            )
            return
        self.get_logger().info(f"taking thread and middleware threads: SCHED_FIFO {priority}")

    # ------------------------------------------------------------------ taking (executor)
    def _make_callback(self, topic: _Topic) -> Callable[[bytes, Any], None]:
        def callback(data: bytes, info: Any) -> None:
            self._take_one(topic, data, info)
            self._take_pass()

        return callback

    def _take_one(self, topic: _Topic, data: bytes, info: Any) -> None:
        """Queue one message for the writer thread, with its log time (sim ns); the
        recorder's own /diagnostics are not recorded (its bags have /recorder/status)."""
        if topic.name == DIAGNOSTICS_TOPIC and self._own_diagnostics in data:
            return
        source_ns = info["source_timestamp"]
        seq = info.get("publication_sequence_number", 0)
        if seq and topic.single_writer:  # the writer numbers its samples 1, 2, ...
            last, topic.last_seq = topic.last_seq, seq
            if last and seq > last + 1:
                missed = seq - last - 1
                self.get_logger().warning(
                    f"{topic.name}: {missed} messages lost before this one (publication "
                    f"sequence {last} -> {seq})"
                )
                self._queue.put(("seq", topic.name, missed))
        stamp = stamp_ns(data, topic.stamp_at) if topic.stamp_at is not None else None
        if stamp is not None and topic.sim_time and stamp > self._sim_now_ns:
            self._sim_now_ns = stamp
        log_ns = stamp if stamp is not None else self._sim_now_ns
        sim_stamp = stamp if topic.sim_time else None
        self._queue.put(
            (topic, Message(topic.name, log_ns, data, source_ns, sim_stamp, topic.recorded))
        )
        self._taken += 1

    def _take_pass(self) -> int:
        """Empty every subscription's queue."""
        n = 0
        for topic in list(self._topics.values()):
            sub = topic.subscription
            try:
                with sub.handle:
                    while True:
                        taken = sub.handle.take_message(topic.msg_cls, True)
                        if taken is None:
                            break
                        self._take_one(topic, taken[0], taken[1])
                        n += 1
            except Exception:  # destroyed meanwhile (topics changed): the next pass skips it
                continue
        return n

    def _publish_progress(self) -> None:
        stamp = self._progress.announced()
        self._progress_pub.publish(KeyValue(key=self._full_name, value=str(stamp)))

    def _lost_callback(self, topic: str) -> Callable[[Any], None]:
        return lambda info: self._on_message_lost(topic, info)

    def _on_message_lost(self, topic: str, info: Any) -> None:
        """The middleware's message-lost event: counted by the writer thread, said now."""
        count = int(getattr(info, "total_count_change", 0))
        if count > 0:
            self.get_logger().warning(f"the middleware lost {count} messages of {topic}")
            self._queue.put(("lost", topic, count))

    def _publish_diagnostics(self) -> None:
        """1 Hz: the session's loss per topic on /diagnostics (stamped in sim time)."""
        values = dict(self._loss_values)  # the writer thread's latest snapshot
        values["taken"] = str(self._taken)
        values["written"] = str(self._written)
        level = DiagnosticStatus.OK if values["complete"] == "true" else DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level,
            name=STATUS_NAME,
            message="no message lost" if level == DiagnosticStatus.OK else "messages lost",
            hardware_id=self._full_name,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self._sim_now_ns, 1_000_000_000)
        self._diag_pub.publish(msg)

    # ------------------------------------------------------------------ writing (thread)
    def _write_loop(self) -> None:
        """The writer thread: file and write every queued message, flush due chunks."""
        get = self._queue.get
        if int(self._param("realtime_priority")) > 0:
            # the lowest real-time priority: above every normal process, below taking
            with contextlib.suppress(OSError):  # take_with_priority warns
                set_priority(0, WRITER_PRIORITY)
        try:
            while True:
                try:
                    item = get(timeout=WRITER_IDLE_S)
                except queue.Empty:
                    if self._progress.due():
                        self._publish_progress()
                    self._flush_due()
                    self._loss_values = self._loss.values()
                    continue
                if item is _STOP:
                    return
                self._handle(item)
                self._handled += 1
                self._handled_progress(item)
                if self._handled % 1000 == 0:
                    self._loss_values = self._loss.values()
        except BaseException as exc:  # reported by the main thread (exit status 1)
            self._writer_error = exc
            self.stop_requested = True

    def _handled_progress(self, item: Any) -> None:
        """Lockstep flow control (recorder_gate): announce the newest sim-time stamp this
        thread has handled, so the sim never gets further ahead of the writing than
        `recorder_window` (the in-process queue stays short, the DDS queues shorter)."""
        msg = item[1] if len(item) == 2 else None
        stamp = msg.stamp_ns if isinstance(msg, Message) else None
        if stamp is None:
            return
        newest = self._progress.taken_ns
        fresh = stamp >= newest or stamp < newest - NEW_SIM_BACK_NS  # older: another topic's
        if fresh and self._progress.took(stamp):
            self._publish_progress()

    def _handle(self, item: Any) -> None:
        if item[0] in ("lost", "seq"):
            kind, topic, count = item
            for loss in (self._loss, *(bag.loss for bag in self._open_bags())):
                if kind == "seq":
                    loss.lost_by_sequence(topic, count)
                else:
                    loss.lost_by_middleware(topic, count)
            self._say_losses(self._open_bags())
            return
        _, msg = item
        if self._session is not None:
            if msg.recorded:
                self._write(self._session, msg)
        elif self._router is not None:
            if self._journal is not None and msg.recorded:
                self._write_raw(self._journal, msg.topic, msg.log_ns, msg.data)
            self._router.take(msg)

    def _open_bags(self) -> list[_Bag]:
        if self._session is not None:
            return [self._session]
        return list(self._trial_bags.values())

    def _flush_due(self) -> None:
        for bag in self._open_bags():
            bag.file.flush_due()
        if self._journal is not None:
            self._journal.file.flush_due()

    def _write(self, bag: _Bag, msg: Message) -> None:
        name = msg.topic
        self._write_raw(bag, name, msg.log_ns, msg.data)
        stamp = msg.stamp_ns
        bag.loss.took(name, stamp)
        self._loss.took(name, stamp)
        if name == STATUS_TOPIC:
            values = _status_values(msg.data)
            bag.loss.status(values)
            self._loss.status(values)
        if bag.tf is not None and name in TF_SOURCES:
            for tf_log_ns, tf_data in bag.tf.feed(name, msg.data, msg.log_ns):
                self._write_raw(bag, TF_TOPIC, tf_log_ns, tf_data)
            self._geometry = bag.tf.geometry or self._geometry
        if bag.loss.dirty:
            self._say_losses([bag])

    def _write_raw(self, bag: _Bag, name: str, log_ns: int, data: bytes) -> None:
        if name not in bag.file.conns:
            special = {TF_TOPIC: self._tf_topic, LOSS_TOPIC: self._status_topic}
            self._add_connection(bag, special.get(name) or self._topics[name])
        bag.file.write(name, log_ns, data)
        bag.last_ns = max(bag.last_ns, log_ns)
        self._written += 1

    def _say_losses(self, bags: list[_Bag]) -> None:
        """A loss grew: WARN, and a /recorder/status into the bag concerned."""
        for bag in bags:
            if not bag.loss.new_losses():
                continue
            lost = bag.loss.lost()
            detail = ", ".join(f"{t}: {n}" for t, n in sorted(lost.items()))
            self.get_logger().warning(f"{bag.path.name}: messages lost so far ({detail})")
            self._write_status(bag)

    def _write_status(self, bag: _Bag, *, final: bool = False) -> None:
        values = bag.loss.values(final=final)
        level = 0 if values["complete"] == "true" else 1  # OK, WARN
        status = self._typestore.types[STATUS_TYPE](
            level=level,
            name=STATUS_NAME,
            message="no message lost" if level == 0 else "messages lost",
            hardware_id=self._full_name,
            values=[
                self._typestore.types["diagnostic_msgs/msg/KeyValue"](key=k, value=v)
                for k, v in values.items()
            ],
        )
        data = bytes(self._typestore.serialize_cdr(status, STATUS_TYPE))
        self._write_raw(bag, LOSS_TOPIC, bag.last_ns, data)

    # ------------------------------------------------------------------ trials (thread)
    def _open_trial(self, trial: int) -> bool:
        """Router: open the bag of `trial`; False (and the recorder stops) if refused."""
        if self.stop_requested and self.exit_status != EXIT_OK:
            return False
        try:
            self._trial_bags[trial] = self._open_bag(
                self.output / f"{self.bag_name}_trial{trial:04d}", trial
            )
        except RecorderExitError as exc:
            self.get_logger().error(f"{exc} (trial {trial}); closing the open bags and stopping")
            self.exit_status = exc.status
            self.stop_requested = True
            return False
        return True

    def _write_routed(self, trial: int, msg: Message) -> None:
        self._write(self._trial_bags[trial], msg)

    def _close_trial(self, trial: int) -> None:
        bag = self._trial_bags.pop(trial, None)
        if bag is not None:
            self._close_bag(bag)

    # ------------------------------------------------------------------ bags
    def _open_bag(self, path: Path, trial: int | None) -> _Bag:
        custom = {"gripper_sim.split": self.split, "gripper_sim.writer": "recorder"}
        if trial is not None:
            custom["gripper_sim.trial_id"] = str(trial)
        try:
            bag = _Bag(file=BagFile(path, custom), trial=trial, loss=LossCounter(trial=trial))
        except BagExistsError as exc:
            raise RecorderExitError(EXIT_BAD_INPUT, str(exc)) from None
        except BagError as exc:
            raise RecorderExitError(EXIT_WRITE_ERROR, str(exc)) from None
        if self._tf:
            bag.tf = TfSynthesizer(self._geometry)
        for topic in list(self._topics.values()):
            if topic.recorded:
                self._add_connection(bag, topic)
        self.get_logger().info(f"recording to {path}")
        return bag

    def _add_connection(self, bag: _Bag, topic: _Topic) -> None:
        bag.file.add(
            topic.name, topic.msgtype, topic.offered_qos, msgdef=topic.msgdef, rihs01=topic.rihs01
        )

    def _close_bag(self, bag: _Bag) -> None:
        """Its loss status and metadata in, then closed (metadata.yaml, MCAP summary)."""
        try:
            self._write_status(bag, final=True)
            bag.file.set_custom("gripper_sim.lost", bag.loss.metadata())
            complete = not bag.loss.lost(final=True)
            bag.file.set_custom("gripper_sim.complete", "true" if complete else "false")
            bag.file.close()
        except BagError as exc:
            self.get_logger().error(str(exc))
            self.exit_status = self.exit_status or EXIT_WRITE_ERROR
            return
        counts = {t: n for t, n in bag.file.counts.items() if t != LOSS_TOPIC}
        detail = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
        lost = bag.loss.lost(final=True)
        said = f"closed {bag.path}: {sum(counts.values())} messages ({detail})"
        # two call sites: rclpy refuses one call site logging at two severities
        if lost:
            self.get_logger().warning(f"{said}; LOST {lost}")
        else:
            self.get_logger().info(said)
        self._bags_written.append((bag.path, counts))

    def drain(self, max_s: float = 0.5) -> int:
        """Take every message already received by the middleware; returns how many.

        Called after the stop request and before `close()`: the subscriptions' queues are
        emptied until a pass finds nothing (or `max_s` elapses, for publishers that go on).
        """
        total = 0
        deadline = time.monotonic() + max_s
        while time.monotonic() < deadline:
            got = self._take_pass()
            total += got
            if got == 0:
                break
        return total

    def close(self) -> list[tuple[Path, dict[str, int]]]:
        """Let the writer thread write everything queued, then close every bag (each
        message still held filed by the best guess); (path, counts) of each bag written."""
        if self._closed:
            return list(self._bags_written)
        self._closed = True
        self._queue.put(_STOP)
        self._writer.join()
        if self._writer_error is not None:
            self.get_logger().error(f"recording stopped: {self._writer_error}")
            self.exit_status = self.exit_status or EXIT_WRITE_ERROR
        if self._router is not None:
            router = self._router
            router.close()
            if router.late:
                self.get_logger().warning(
                    f"{sum(router.late.values())} messages of trials {sorted(router.late)} "
                    "came after their trial's bag was complete and went into a later bag"
                )
            if router.unrouted and self.exit_status == EXIT_OK:
                self.get_logger().error(
                    f"{router.unrouted} messages received without any {TRIAL_TOPIC} or "
                    f"{STATUS_TOPIC} were not written"
                )
        if self._session is not None:
            self._close_bag(self._session)
            self._session = None
        if self._journal is not None:
            journal, self._journal = self._journal, None
            try:
                journal.file.close()
            except BagError as exc:
                self.get_logger().error(str(exc))
            if self.exit_status == EXIT_OK:  # every trial bag is closed: not needed
                shutil.rmtree(journal.path, ignore_errors=True)
            else:
                self.get_logger().warning(f"kept {journal.path}: every message as taken")
        return list(self._bags_written)


def _install_stop_handlers(flag: dict[str, bool]) -> dict[int, Any]:
    """SIGINT/SIGTERM/SIGHUP set a flag that the spin loop checks; returns the old handlers."""

    def handler(signum: int, frame: FrameType | None) -> None:
        flag["stop"] = True

    old: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        old[sig] = signal.signal(sig, handler)
    return old


def main(args: Iterable[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; returns the exit status.

    Its own loop rather than spin.run_nodes: the recorder stops by itself when a trial's
    bag cannot be created (exit 2) and drains the middleware's queues before closing."""
    # rclpy's own handlers would shut the context down at once, before the queued messages
    # are taken and the bags closed. Ours only ask the loop below to stop.
    argv = list(args) if args is not None else None
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    remember_arguments(rclpy.get_default_context(), argv)
    flag = {"stop": False}
    old_handlers = _install_stop_handlers(flag)
    logger = get_logger("recorder")
    node: Recorder | None = None
    status = EXIT_OK
    try:
        try:
            node = Recorder()
        except InputError as exc:
            logger.error(f"invalid parameter {exc.field} = {exc.value!r}: {exc.allowed}")
            return EXIT_BAD_INPUT
        except RecorderExitError as exc:
            logger.error(str(exc))
            return exc.status
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            logger.error(parameter_error_line(exc))
            return EXIT_BAD_INPUT
        except ValueError as exc:
            logger.error(f"invalid parameter: {' '.join(str(exc).split())}")
            return EXIT_BAD_INPUT
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.take_with_priority()
        try:
            while not flag["stop"] and not node.stop_requested:
                executor.spin_once(timeout_sec=0.1)
        except Exception as exc:  # e.g. the disk is full: still close what was written
            node.get_logger().error(f"recording stopped: {' '.join(str(exc).split())}")
            node.exit_status = EXIT_WRITE_ERROR
        finally:
            node.stop_requested = True
            try:
                node.drain()
            except Exception as exc:
                node.get_logger().error(f"could not drain the queues: {exc}")
                node.exit_status = node.exit_status or EXIT_WRITE_ERROR
            node.close()
            status = node.exit_status
            executor.shutdown(timeout_sec=1.0)
    finally:
        if node is not None:
            if not node._closed:
                node.close()
            node.destroy_node()
        try_shutdown()
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
    return status


if __name__ == "__main__":
    sys.exit(main())
