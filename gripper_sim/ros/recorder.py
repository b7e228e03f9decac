"""`recorder`: records ROS 2 topics into rosbag2 MCAP bags, one per session or per trial.

Subscriptions are raw (`raw=True`): the exact CDR bytes each publisher sent are written
with rosbags (`Writer(..., version=9, storage_plugin=StoragePlugin.MCAP)`), with the
message definitions of the rosbags Jazzy typestore, so every reader (rosbags AnyReader,
`mcap` + `mcap_ros2`, Foxglove) gets `ros2msg` schemas and `cdr` messages.

Parameters (see docs/ROS.md, "Recorder"):

- `output` (string, `bags`): directory that receives the bags.
- `bag_name` (string, `grasp_YYYYmmdd_HHMMSS` at start-up): name of the bag directory.
- `split` (`session` | `trial`): one bag for the whole run, or one bag
  `<output>/<bag_name>_trial<NNNN>` per trial of the simulator.
- `topics` (string array, empty): topics to record; empty records every topic in the graph
  except /rosout and /parameter_events (and hidden topics), re-discovered every 0.5 s.
- `qos_depth` (integer, 1000): KEEP_LAST depth of every subscription.
- `trial_grace` (double, 10 s): split=trial: how late a message may arrive (see below).
- `tf` (bool, true): write /tf (tf2_msgs/TFMessage) into every bag, computed from the
  recorded /joint_states, /object/pose and /trial/status (bags/tf_synth.py): the frame
  tree Foxglove's 3D panel needs; the graph's own /tf is then not recorded.

Log time of each message = the time the recorder takes it from the middleware, on the node
clock (system time, or /clock when `use_sim_time` is true).

split=trial files each message by what it says, not by when it arrives (the middleware
delivers topics independently, a repaired message seconds late): /trial_id, /trial/status
and /grasp/outcome by their trial id, /grasp/phase by its sim_trial_id, the topics stamped
in sim time by their stamp against each trial's first stamp (`trial_start_ns` of
/trial/status), the others by publish time against the publish time of each trial's
/trial_id (or first /trial/status). The trials are learnt from /trial_id and /trial/status,
so a lost /trial_id (a depth-1 writer) loses no trial. A message is written once its trial
is certain, i.e. once a later trial's start is known or the simulator has reported (in
/trial/status) being in that trial after the message was published, or at the latest
`trial_grace` s after it arrived; a trial's bag is closed `trial_grace` s after a later
trial became known (and every message received until then is written).

Lockstep flow control: every PROGRESS_EVERY (10) /joint_states taken, and at the latest
0.1 s after taking one, the recorder announces on the hidden topic /_recorder_progress
(diagnostic_msgs/KeyValue: its node name, the sim-time stamp of the newest /joint_states
it has taken), and a lockstep sim_node waits whenever it would get more than
`recorder_window` ticks ahead (protocol/recorder_gate.py): a recorder that takes every topic
it records loses nothing however fast lockstep could go.

Exit status: 0 after SIGINT/SIGTERM (every bag closed, metadata.yaml written), 2 for an
invalid parameter or a bag directory that exists already (never overwritten), 1 when a bag
cannot be written.
"""

from __future__ import annotations

import bisect
import importlib
import re
import signal
import struct
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from diagnostic_msgs.msg import KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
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

from ..bags.tf_synth import SOURCE_TOPICS as TF_SOURCES
from ..bags.tf_synth import TfSynthesizer
from ..bags.writer import BagError, BagExistsError, BagFile, definition, to_bag_qos, typestore
from ..errors import InputError
from ..protocol.recorder_gate import PROGRESS_TOPIC, Announcer
from ..protocol.scene import TF_TOPIC, TF_TYPE
from .spin import check_overrides, declare_typed, parameter_error_line, remember_arguments

__all__ = ["TRIAL_TOPIC", "STATUS_TOPIC", "Recorder", "main", "validate_parameter"]

#: Topic on which the simulator announces the current trial (std_msgs/msg/UInt32,
#: reliable, transient-local), incremented on every reset.
TRIAL_TOPIC = "/trial_id"
PROGRESS_SOURCE = "/joint_states"  # the topic whose progress a lockstep sim waits for
TRIAL_TYPE = "std_msgs/msg/UInt32"
#: The simulator's trial state (diagnostic_msgs/msg/DiagnosticStatus; key-values trial_id,
#: trial_start_ns = stamp of the trial's first state, stamp_ns = last state published).
STATUS_TOPIC = "/trial/status"
STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
#: Followed for split=trial even when `topics` does not list them (used, not recorded).
TRIAL_TOPICS = (TRIAL_TOPIC, STATUS_TOPIC)
#: DiagnosticStatus topics filed by the trial id in one of their key-values.
TRIAL_KEYS = {
    STATUS_TOPIC: "trial_id",
    "/grasp/outcome": "trial_id",
    "/grasp/phase": "sim_trial_id",
}
#: Topics stamped in sim time (header.stamp, /clock's clock, a MarkerArray's first marker),
#: filed by stamp; /contact/state (UInt8) has none and is filed by publish time.
SIM_TIME_TOPICS = re.compile(
    r"/clock|/joint_states|/joint_commands|/object/pose|/object/twist|/hand/markers"
    r"|/contact/[^/]+/(wrench|point)|/contact/markers"
)
#: Never recorded when `topics` is empty (ros2 bag record --all leaves them out too).
EXCLUDED_TOPICS = frozenset({"/rosout", "/parameter_events"})
SPLIT_MODES = ("session", "trial")
DISCOVERY_PERIOD_S = 0.5
#: Default of `trial_grace` (s): the middleware has delivered a reliable message about 2 s
#: late on a loaded machine (a repair waits for the writer's next heartbeat, 3 s apart).
TRIAL_GRACE_S = 10.0
MAX_TRIAL_GRACE_S = 3600.0
#: Messages taken from one subscription per executor callback (amortises executor cost).
TAKE_BATCH = 256
#: Held messages written per 0.1 s timer tick at most (a backlog drains without stalling
#: the executor; each callback also writes about twice as many as it took).
RELEASE_BATCH = 4096
MAX_QOS_DEPTH = 1_000_000

#: The recorder's parameters (validated by `validate_parameter`).
PARAMETERS = ("output", "bag_name", "split", "qos_depth", "trial_grace", "tf", "topics")

EXIT_OK = 0
EXIT_WRITE_ERROR = 1
EXIT_BAD_INPUT = 2


class RecorderExitError(Exception):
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
    elif name == "trial_grace":
        if isinstance(value, bool) or not isinstance(value, int | float):
            return "must be a number of seconds"
        if not 0.0 <= value <= MAX_TRIAL_GRACE_S:
            return f"must be in [0, {MAX_TRIAL_GRACE_S:g}] s"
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
    trial_key: str | None = None  # split=trial: the key-value naming the trial
    stamp_at: int | None = None  # split=trial: CDR offset of the sim-time stamp


@dataclass
class _Bag:
    """One open bag."""

    file: BagFile
    trial: int | None
    tf: TfSynthesizer | None = None  # parameter `tf`: /tf from this bag's states

    @property
    def path(self) -> Path:
        return self.file.path

    @property
    def counts(self) -> dict[str, int]:
        return self.file.counts


@dataclass
class _Trial:
    """What the recorder knows of one trial of the simulator (split=trial).

    Times are publish (source) times in ns, stamps sim time in ns."""

    trial: int
    start_source_ns: int | None = None  # its /trial_id: the sim's later messages are of it
    start_stamp_ns: int | None = None  # trial_start_ns: stamp of its first state
    first_seen_ns: int | None = None  # earliest publish time of a status of it (start <=)
    last_seen_ns: int = 0  # latest publish time at which the sim said it was in it
    bag: _Bag | None = None  # None: refused (or after the refused trial)
    superseded_at: float | None = None  # monotonic time a later trial became known
    closed: bool = False


@dataclass(slots=True)
class _Held:
    """A received message waiting until its trial is certain (split=trial)."""

    topic: str
    log_ns: int
    data: bytes
    source_ns: int
    trial: int | None  # from its content
    stamp_ns: int | None  # its sim-time stamp
    received: float  # monotonic


def _import_msg(msgtype: str) -> Any:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _stamp_ns(data: bytes, offset: int) -> int | None:
    """The builtin_interfaces/Time at `offset` of a CDR message (offset 8: the first element
    of a sequence of stamped messages, None if it is empty)."""
    if len(data) < offset + 8:
        return None
    endian = "<" if data[1] == 1 else ">"  # encapsulation CDR_LE / CDR_BE
    if offset == 8 and struct.unpack_from(endian + "I", data, 4)[0] == 0:
        return None
    sec, nanosec = struct.unpack_from(endian + "iI", data, offset)
    return int(sec) * 1_000_000_000 + int(nanosec)


class Recorder(Node):
    """Raw-subscribes to topics and writes their CDR bytes into rosbag2 MCAP bags."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
        self._declare("output", "bags", "directory that receives the bags")
        self._declare("bag_name", f"grasp_{stamp}", "bag directory name (under output)")
        self._declare("split", "session", "'session': one bag; 'trial': one per trial")
        self._declare("qos_depth", 1000, "KEEP_LAST depth of every (reliable) subscription")
        self._declare(
            "trial_grace",
            TRIAL_GRACE_S,
            "split=trial: s a message may arrive late (the bag of a trial closes that long "
            "after a later trial became known; a message waits at most that long for a "
            "possible next trial's announcement)",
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
        self._session: _Bag | None = None
        self._trials: dict[int, _Trial] = {}  # trial mode, every trial learnt of
        self._order: list[int] = []  # their ids, ascending
        self._held: deque[_Held] = deque()  # trial mode, in arrival order
        self._grace = float(self._param("trial_grace"))
        self._started_ns = time.time_ns()  # statuses published before: history, no trial
        self._late: dict[int, int] = {}  # trial -> messages that came after its bag closed
        self._starts_told = False  # a /trial/status has told a trial's first stamp
        self._refused: int | None = None  # the trial whose bag could not be created
        self._closed = False
        self._log_clock: Any = self.get_clock()  # a ROSClock: follows use_sim_time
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
        if self._tf:
            self._skipped.add(TF_TOPIC)  # written by this recorder, not taken from the graph
        self._now: Callable[[], int] = time.time_ns
        #: Lockstep flow control (protocol/recorder_gate.py): what this recorder has taken.
        self._progress_pub = self.create_publisher(KeyValue, PROGRESS_TOPIC, 10)
        self._full_name = self.get_fully_qualified_name()
        self._progress = Announcer()

        if self.split == "session":
            self._session = self._open_bag(self.output / self.bag_name, None)
        else:
            self.get_logger().info(
                f"split=trial: one bag per trial, {self.output / self.bag_name}_trial<NNNN>"
            )

        self.add_pre_set_parameters_callback(self._coerce_grace)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._discovery_timer = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self._grace_timer = self.create_timer(0.1, self._close_expired)
        self._discover()

    # ------------------------------------------------------------------ parameters
    def _declare(self, name: str, default: Any, description: str) -> None:
        declare_typed(self, name, default, ParameterDescriptor(description=description))

    @staticmethod
    def _coerce_grace(params: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: an integer `trial_grace` (e.g. 3) is that many seconds."""
        return [
            Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            if p.name == "trial_grace" and p.type_ == Parameter.Type.INTEGER
            else p
            for p in params
        ]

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
            if p.name in ("output", "bag_name", "split", "tf") and value != self._param(p.name):
                return SetParametersResult(
                    successful=False,
                    reason=f"{p.name} is fixed while recording; restart the recorder to change it",
                )
        for p in params:
            if p.name == "trial_grace":
                self._grace = float(p.value)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ discovery
    def _wanted(self) -> tuple[set[str] | None, bool]:
        """(explicit topic set or None for all, whether TRIAL_TOPICS are needed to split)."""
        topics = list(self._param("topics") or [])
        return (set(topics) if topics else None), self.split == "trial"

    def _discover(self) -> None:
        self._now = self._clock_now if self._log_clock.ros_time_is_active else time.time_ns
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

    def _clock_now(self) -> int:
        return int(self._log_clock.now().nanoseconds)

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
            trial_key=TRIAL_KEYS.get(name) if msgtype == STATUS_TYPE else None,
            stamp_at=self._stamp_offset(msgtype) if SIM_TIME_TOPICS.fullmatch(name) else None,
        )
        callback: Any = self._make_callback(topic)  # (bytes, MessageInfo): rclpy binds it
        topic.subscription = self.create_subscription(msg_cls, name, callback, qos, raw=True)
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

    # ------------------------------------------------------------------ messages
    def _make_callback(self, topic: _Topic) -> Callable[[bytes, Any], None]:
        record = self._record
        release = self._release

        announce = topic.name == PROGRESS_SOURCE

        def callback(data: bytes, info: Any) -> None:
            received = time.monotonic()
            record(topic, data, info["source_timestamp"], received)
            last = data
            # Take what else is queued on this subscription now: one executor round trip
            # per batch instead of per message keeps up with far more than 1 kHz.
            sub = topic.subscription
            n = 1
            try:
                with sub.handle:
                    for _ in range(TAKE_BATCH):
                        taken = sub.handle.take_message(topic.msg_cls, True)
                        if taken is None:
                            break
                        record(topic, taken[0], taken[1]["source_timestamp"], received)
                        last = taken[0]
                        n += 1
            except Exception:  # destroyed meanwhile (topics changed): the next spin skips it
                pass
            if announce:
                self._announce(last, n)
            release(2 * n + 64)  # write held messages whose trial is now certain

        return callback

    def _announce(self, joint_states: bytes, taken: int) -> None:
        """Tell a lockstep sim how far this recorder has taken /joint_states (Announcer)."""
        stamp = _stamp_ns(joint_states, 4)
        if stamp is not None and self._progress.took(stamp, taken):
            self._publish_progress()

    def _publish_progress(self) -> None:
        stamp = self._progress.announced()
        self._progress_pub.publish(KeyValue(key=self._full_name, value=str(stamp)))

    def _record(self, topic: _Topic, data: bytes, source_ns: int, received: float) -> None:
        if self._closed:
            return
        now = self._now()
        if self._session is not None:
            if topic.recorded:
                self._write(self._session, topic.name, now, data)
            return
        trial = stamp = None
        if topic.name == TRIAL_TOPIC and topic.msgtype == TRIAL_TYPE:
            trial = self._on_trial(data, source_ns)
        elif topic.trial_key is not None:
            trial = self._on_status(topic, data, source_ns)
        elif topic.stamp_at is not None:
            stamp = _stamp_ns(data, topic.stamp_at)
        if topic.recorded:
            self._held.append(_Held(topic.name, now, data, source_ns, trial, stamp, received))

    def _write(self, bag: _Bag, name: str, log_ns: int, data: bytes) -> None:
        if name not in bag.file.conns:
            self._add_connection(bag, self._tf_topic if name == TF_TOPIC else self._topics[name])
        bag.file.write(name, log_ns, data)
        if bag.tf is not None and name in TF_SOURCES:
            for tf_log_ns, tf_data in bag.tf.feed(name, data, log_ns):
                self._write(bag, TF_TOPIC, tf_log_ns, tf_data)
            self._geometry = bag.tf.geometry or self._geometry

    # ------------------------------------------------------------------ trials
    def _on_trial(self, data: bytes, source_ns: int) -> int | None:
        """A /trial_id message: the sim's messages published from now on are of its trial."""
        try:
            msg: Any = self._typestore.deserialize_cdr(data, TRIAL_TYPE)
            trial = int(msg.data)
        except Exception as exc:  # a malformed message must not stop the recording
            self.get_logger().error(f"cannot decode {TRIAL_TOPIC}: {exc}")
            return None
        self._seen(self._learn(trial), source_ns, start=True)
        return trial

    def _on_status(self, topic: _Topic, data: bytes, source_ns: int) -> int | None:
        """A DiagnosticStatus naming a trial (TRIAL_KEYS); a /trial/status also tells the
        trial's first stamp and that the sim was in that trial when it was published."""
        try:
            msg: Any = self._typestore.deserialize_cdr(data, STATUS_TYPE)
            values = {str(kv.key): str(kv.value) for kv in msg.values}
            trial = int(values[topic.trial_key or ""])
        except Exception:  # no (valid) trial id: filed like an unstamped message
            return None
        if trial <= 0:
            return None
        live = source_ns >= self._started_ns  # latched history names old trials: no bags
        if topic.name != STATUS_TOPIC:
            if live:
                self._learn(trial)  # e.g. an outcome that came before its trial's /trial_id
            return trial
        known = self._learn(trial) if live else self._trials.get(trial)
        if known is not None:
            try:
                first, last = int(values["trial_start_ns"]), int(values["stamp_ns"])
            except (KeyError, ValueError):
                first = last = -1
            if first >= 0:
                known.start_stamp_ns = first
                self._starts_told = True
            # published before the trial's first state: nothing of it was published before
            self._seen(known, source_ns, start=0 <= last < first)
        return trial

    def _learn(self, trial: int) -> _Trial:
        """The trial `trial`, registered and its bag opened if it is new (no bag for the
        refused trial and later ones: their messages are known, and dropped)."""
        known = self._trials.get(trial)
        if known is not None:
            return known
        now = time.monotonic()
        known = _Trial(trial=trial)
        for other in self._trials.values():
            if other.trial < trial and other.superseded_at is None:
                other.superseded_at = now
            elif other.trial > trial:
                known.superseded_at = now
        self._trials[trial] = known
        bisect.insort(self._order, trial)
        if self._refused is not None and trial >= self._refused:
            return known
        path = self.output / f"{self.bag_name}_trial{trial:04d}"
        try:
            known.bag = self._open_bag(path, trial)
        except RecorderExitError as exc:
            self.get_logger().error(f"{exc} (trial {trial}); closing the open bags and stopping")
            self.exit_status = exc.status
            self._refused = trial  # nothing of this trial or later ones is recorded
            self.stop_requested = True
        return known

    @staticmethod
    def _seen(known: _Trial | None, source_ns: int, *, start: bool) -> None:
        """The sim said at `source_ns` that it was in trial `known` (`start`: and had
        published nothing of it before)."""
        if known is None or not source_ns:
            return
        if start and (known.start_source_ns is None or source_ns < known.start_source_ns):
            known.start_source_ns = source_ns
        if known.first_seen_ns is None or source_ns < known.first_seen_ns:
            known.first_seen_ns = source_ns
        known.last_seen_ns = max(known.last_seen_ns, source_ns)

    def _before(self, held: _Held, known: _Trial) -> bool | None:
        """Whether `held` was published before trial `known` started (None: not known yet).
        Once the sim has told trial starts (/trial/status), a stamped message is judged by
        its stamp only: its publish time can precede the trial's /trial_id, delivered
        first, so it waits for that trial's status. Without statuses, publish times."""
        if held.stamp_ns is not None and known.start_stamp_ns is not None:
            return held.stamp_ns < known.start_stamp_ns
        if held.stamp_ns is not None and self._starts_told:
            return None
        source = held.source_ns
        if not source:
            return None
        if known.start_source_ns is not None:
            return source < known.start_source_ns
        if known.first_seen_ns is not None and source >= known.first_seen_ns:
            return False
        previous = self._trials.get(known.trial - 1)
        if previous is not None and source <= previous.last_seen_ns:
            return True
        return None

    def _route(self, held: _Held, final: bool) -> int | None:
        """The trial `held` belongs to, or None while that is not certain (`final`: the best
        guess instead). Before every known trial: the first one (its bag takes what the
        latched topics replay of earlier trials)."""
        order = self._order
        if not order:
            return None
        if held.trial is not None:
            if held.trial in self._trials:
                return held.trial
            if held.trial > order[-1] and not final:
                return None  # its trial's announcement is still on its way
            below = bisect.bisect_right(order, held.trial)
            return order[below - 1] if below else order[0]
        unknown_later = False
        for idx in range(len(order) - 1, -1, -1):
            known = self._trials[order[idx]]
            before = self._before(held, known)
            if before is None:
                unknown_later = True
            elif not before:  # published in `known` or in a trial after it
                nxt = order[idx + 1] if idx + 1 < len(order) else None
                if unknown_later or (nxt is not None and nxt != known.trial + 1):
                    return known.trial if final else None  # a trial between may be unknown
                if nxt is None and not 0 < held.source_ns <= known.last_seen_ns:
                    return known.trial if final else None  # a next trial may have begun
                return known.trial
        return order[0] if final or not unknown_later else None

    def _release(self, limit: int | None = None, *, final: bool = False) -> None:
        """Write the held messages, in arrival order, as long as their trial is certain (or
        they have waited `trial_grace` s, or `final`); at most `limit` of them."""
        held = self._held
        now = time.monotonic()
        done = 0
        while held and (limit is None or done < limit):
            first = held[0]
            trial = self._route(first, final or now - first.received >= self._grace)
            if trial is None:
                return
            held.popleft()
            done += 1
            self._file(first, trial)

    def _file(self, held: _Held, trial: int) -> None:
        """Write `held` into the bag of `trial` (nothing of a refused trial or later)."""
        if self._refused is not None and trial >= self._refused:
            return
        known = self._trials[trial]
        bag = known.bag
        if bag is None or known.closed:
            bag = self._fallback_bag()
            if bag is None:
                return
            if trial not in self._late:
                self.get_logger().warning(
                    f"a {held.topic} message of trial {trial} arrived after that trial's bag "
                    f"was closed (trial_grace = {self._grace:g} s); writing it to {bag.path.name}"
                )
            self._late[trial] = self._late.get(trial, 0) + 1
        self._write(bag, held.topic, held.log_ns, held.data)

    def _fallback_bag(self) -> _Bag | None:
        """The latest open trial bag (for a message whose own bag is closed already)."""
        for trial in reversed(self._order):
            known = self._trials[trial]
            if known.bag is not None and not known.closed:
                return known.bag
        return None

    def _close_expired(self) -> None:
        """Timer: write held messages that are due, then close each trial's bag once a later
        trial has been known for `trial_grace` s and everything received until then is
        written."""
        self._release(RELEASE_BATCH)
        if self._progress.due():  # fewer than PROGRESS_EVERY since the last announcement
            self._publish_progress()
        now = time.monotonic()
        oldest = self._held[0].received if self._held else now
        for trial in self._order:
            known = self._trials[trial]
            if known.closed or known.superseded_at is None or known.bag is None:
                continue
            due = known.superseded_at + self._grace
            if now >= due and oldest >= due:
                known.closed = True
                self._close_bag(known.bag)

    # ------------------------------------------------------------------ bags
    def _open_bag(self, path: Path, trial: int | None) -> _Bag:
        custom = {"gripper_sim.split": self.split}
        if trial is not None:
            custom["gripper_sim.trial_id"] = str(trial)
        try:
            bag = _Bag(file=BagFile(path, custom), trial=trial)
        except BagExistsError as exc:
            raise RecorderExitError(EXIT_BAD_INPUT, str(exc)) from None
        except BagError as exc:
            raise RecorderExitError(EXIT_WRITE_ERROR, str(exc)) from None
        if self._tf:
            bag.tf = TfSynthesizer(self._geometry)
        for topic in self._topics.values():
            if topic.recorded:
                self._add_connection(bag, topic)
        self.get_logger().info(f"recording to {path}")
        return bag

    def _add_connection(self, bag: _Bag, topic: _Topic) -> None:
        bag.file.add(
            topic.name, topic.msgtype, topic.offered_qos, msgdef=topic.msgdef, rihs01=topic.rihs01
        )

    def _close_bag(self, bag: _Bag) -> None:
        try:
            bag.file.close()
        except BagError as exc:
            self.get_logger().error(str(exc))
            self.exit_status = self.exit_status or EXIT_WRITE_ERROR
            return
        total = bag.file.total
        detail = ", ".join(f"{k}: {v}" for k, v in sorted(bag.counts.items()))
        self.get_logger().info(f"closed {bag.path}: {total} messages ({detail})")
        self._bags_written.append((bag.path, dict(bag.counts)))

    def drain(self, max_s: float = 0.5) -> int:
        """Write every message already received by the middleware; returns how many.

        Called after the stop request and before `close()`: the subscriptions' queues are
        emptied until a pass finds nothing (or `max_s` elapses, for publishers that go on).
        In trial mode they are written by `close()`, which files what is still held.
        """
        total = 0
        deadline = time.monotonic() + max_s
        while time.monotonic() < deadline:
            got = sum(self._take_all(topic) for topic in list(self._topics.values()))
            total += got
            if got == 0:
                break
        return total

    def _take_all(self, topic: _Topic) -> int:
        sub = topic.subscription
        received = time.monotonic()
        n = 0
        try:
            with sub.handle:
                while True:
                    taken = sub.handle.take_message(topic.msg_cls, True)
                    if taken is None:
                        return n
                    self._record(topic, taken[0], taken[1]["source_timestamp"], received)
                    n += 1
        except Exception as exc:
            self.get_logger().warning(f"could not drain {topic.name}: {exc}")
            return n

    def close(self) -> list[tuple[Path, dict[str, int]]]:
        """Write what is still held (each message to its trial, the best guess where that is
        not certain), close every open bag (metadata.yaml written); returns (path, counts)
        of each bag written."""
        self._release(final=True)
        for trial in self._order:
            known = self._trials[trial]
            if known.bag is not None and not known.closed:
                known.closed = True
                self._close_bag(known.bag)
        if self._session is not None:
            self._close_bag(self._session)
            self._session = None
        if self._late:
            self.get_logger().warning(
                f"{sum(self._late.values())} messages of trials {sorted(self._late)} came more "
                f"than trial_grace = {self._grace:g} s after the next trial's announcement and "
                "went into a later trial's bag"
            )
        held = self._held
        if held and self.exit_status == EXIT_OK:  # trial mode without any trial
            self.get_logger().warning(
                f"no {TRIAL_TOPIC} was received: writing {len(held)} messages "
                f"to {self.output / self.bag_name}"
            )
            try:
                bag = self._open_bag(self.output / self.bag_name, None)
            except RecorderExitError as exc:
                self.get_logger().error(f"{exc}; {len(held)} messages not written")
                self.exit_status = exc.status
            else:
                for h in held:
                    self._write(bag, h.topic, h.log_ns, h.data)
                self._close_bag(bag)
        elif held:
            self.get_logger().error(
                f"{len(held)} messages received before the first {TRIAL_TOPIC} were not written"
            )
        held.clear()
        self._closed = True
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
    """Run the recorder until SIGINT/SIGTERM; returns the exit status."""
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
            node.destroy_node()
        try_shutdown()
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
    return status


if __name__ == "__main__":
    sys.exit(main())
