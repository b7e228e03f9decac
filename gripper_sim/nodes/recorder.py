"""`recorder`: records ROS 2 topics into rosbag2 MCAP bags, one per session or per trial.

Subscriptions are raw (`raw=True`): the exact CDR bytes each publisher sent are written
with rosbags (`Writer(..., version=9, storage_plugin=StoragePlugin.MCAP)`), with the
message definitions of the rosbags Jazzy typestore, so every reader (rosbags AnyReader,
`mcap` + `mcap_ros2`, Foxglove) gets `ros2msg` schemas and `cdr` messages.

Parameters (see docs/ROS.md, "Recorder"):

- `output` (string, `bags`): directory that receives the bags.
- `bag_name` (string, `grasp_YYYYmmdd_HHMMSS` at start-up): name of the bag directory.
- `split` (`session` | `trial`): one bag for the whole run, or a new bag
  `<output>/<bag_name>_trial<NNNN>` each time /trial_id changes.
- `topics` (string array, empty): topics to record; empty records every topic in the graph
  except /rosout and /parameter_events (and hidden topics), re-discovered every 0.5 s.
- `qos_depth` (integer, 1000): KEEP_LAST depth of every subscription.

Log time of each message = the time the recorder takes it from the middleware, on the node
clock (system time, or /clock when `use_sim_time` is true).

Exit status: 0 after SIGINT/SIGTERM (every bag closed, metadata.yaml written), 2 for an
invalid parameter or a bag directory that exists already (never overwritten), 1 when a bag
cannot be written.
"""

from __future__ import annotations

import importlib
import signal
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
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
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ..errors import InputError

__all__ = ["TRIAL_TOPIC", "Recorder", "main", "validate_parameter"]

#: Topic on which the simulator announces the current trial (std_msgs/msg/UInt32,
#: reliable, transient-local, depth 1), incremented on every reset.
TRIAL_TOPIC = "/trial_id"
TRIAL_TYPE = "std_msgs/msg/UInt32"
#: Never recorded when `topics` is empty (ros2 bag record --all leaves them out too).
EXCLUDED_TOPICS = frozenset({"/rosout", "/parameter_events"})
SPLIT_MODES = ("session", "trial")
DISCOVERY_PERIOD_S = 0.5
#: After a trial switch the previous bag stays open this long (receive time) for messages
#: published before the switch but taken after it; then it is closed.
TRIAL_GRACE_S = 1.0
#: Messages taken from one subscription per executor callback (amortises executor cost).
TAKE_BATCH = 256
MAX_QOS_DEPTH = 1_000_000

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
    elif name == "bag_name":
        if not isinstance(value, str) or not value.strip():
            return "must be a non-empty directory name"
        if "/" in value or value in (".", ".."):
            return "must be a plain directory name (no '/'); put the directory in 'output'"
    elif name == "split":
        if value not in SPLIT_MODES:
            return "must be 'session' or 'trial'"
    elif name == "qos_depth":
        if isinstance(value, bool) or not isinstance(value, int):
            return "must be an integer"
        if not 1 <= value <= MAX_QOS_DEPTH:
            return f"must be an integer in [1, {MAX_QOS_DEPTH}]"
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
    recorded: bool  # False: /trial_id subscribed only to split, not asked for
    subscription: Any = None


@dataclass
class _Bag:
    """One open bag."""

    path: Path
    writer: Writer
    trial: int | None
    start_source_ns: int  # source time of the /trial_id message that opened it
    conns: dict[str, Connection] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    close_after: float | None = None  # monotonic time to close (previous trial bag)


def _to_bag_qos(profile: Any) -> Qos:
    """An rclpy QoSProfile as rosbags' Qos (the enum values are the same in both)."""

    def enum(cls: Any, value: Any, unknown: Any) -> Any:
        try:
            return cls(int(value))
        except (TypeError, ValueError):
            return unknown

    def dur(d: Any) -> QosTime:
        ns = int(d.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        int(profile.depth),
        enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        dur(profile.deadline),
        dur(profile.lifespan),
        enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        dur(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def _import_msg(msgtype: str) -> Any:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class Recorder(Node):
    """Raw-subscribes to topics and writes their CDR bytes into rosbag2 MCAP bags."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
        self._declare("output", "bags", "directory that receives the bags")
        self._declare("bag_name", f"grasp_{stamp}", "bag directory name (under output)")
        self._declare("split", "session", "'session': one bag; 'trial': one per /trial_id")
        self._declare("qos_depth", 1000, "KEEP_LAST depth of every (reliable) subscription")
        self.declare_parameter(
            "topics",
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description="topics to record; empty: all, re-discovered"),
        )
        try:
            self._param("topics")
        except ParameterUninitializedException:  # not overridden: initialise to []
            self.set_parameters([Parameter("topics", Parameter.Type.STRING_ARRAY, [])])
        for name in ("output", "bag_name", "split", "qos_depth", "topics"):
            value = self._param(name)
            reason = validate_parameter(name, list(value) if name == "topics" else value)
            if reason is not None:
                raise InputError(name, value, reason)

        self.output = Path(self._param("output"))
        self.bag_name: str = self._param("bag_name")
        self.split: str = self._param("split")
        self.exit_status = EXIT_OK
        self.stop_requested = False

        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._topics: dict[str, _Topic] = {}
        self._skipped: set[str] = set()  # topics that cannot be recorded (warned once)
        self._bags_written: list[tuple[Path, dict[str, int]]] = []
        self._session: _Bag | None = None
        self._current: _Bag | None = None  # trial mode
        self._previous: _Bag | None = None  # trial mode, open for TRIAL_GRACE_S
        self._pending: list[tuple[str, int, bytes]] = []  # trial mode, before the 1st id
        self._late = 0
        self._refused_ns: int | None = None  # source time of a trial that was refused
        self._closed = False
        self._log_clock: Any = self.get_clock()  # a ROSClock: follows use_sim_time
        self._now: Callable[[], int] = time.time_ns

        if self.split == "session":
            self._session = self._open_bag(self.output / self.bag_name, None, 0)
        else:
            self.get_logger().info(
                f"split=trial: one bag per {TRIAL_TOPIC} value, "
                f"{self.output / self.bag_name}_trial<NNNN>"
            )

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._discovery_timer = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self._grace_timer = self.create_timer(0.1, self._close_expired)
        self._discover()

    # ------------------------------------------------------------------ parameters
    def _declare(self, name: str, default: Any, description: str) -> None:
        self.declare_parameter(name, default, ParameterDescriptor(description=description))

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name not in ("output", "bag_name", "split", "qos_depth", "topics"):
                continue
            value = list(p.value) if p.name == "topics" and p.value is not None else p.value
            reason = validate_parameter(p.name, value)
            if reason is not None:
                return SetParametersResult(
                    successful=False, reason=f"{p.name} = {p.value!r}: {reason}"
                )
            if p.name in ("output", "bag_name", "split") and value != self._param(p.name):
                return SetParametersResult(
                    successful=False,
                    reason=f"{p.name} is fixed while recording; restart the recorder to change it",
                )
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ discovery
    def _wanted(self) -> tuple[set[str] | None, bool]:
        """(explicit topic set or None for all, whether /trial_id is needed for splitting)."""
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
            if not is_wanted and not (need_trial and name == TRIAL_TOPIC):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:  # only subscribers so far: QoS and type unknown
                continue
            self._subscribe(name, types, infos, recorded=is_wanted)
        if wanted is not None:  # `topics` changed at run time: drop topics no longer asked
            for name in [n for n, t in self._topics.items() if t.recorded and n not in wanted]:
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
        msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
        rihs01 = self._typestore.hash_rihs01(msgtype)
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
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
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
            offered_qos=[_to_bag_qos(i.qos_profile) for i in infos],
            recorded=recorded,
        )
        callback: Any = self._make_callback(topic)  # (bytes, MessageInfo): rclpy binds it
        topic.subscription = self.create_subscription(msg_cls, name, callback, qos, raw=True)
        self._topics[name] = topic
        what = "recording" if recorded else "following (for split=trial)"
        log.info(
            f"{what} {name} [{msgtype}] "
            f"({'best-effort' if best_effort else 'reliable'}, "
            f"{'transient-local' if latched else 'volatile'}, depth {qos.depth})"
        )

    # ------------------------------------------------------------------ messages
    def _make_callback(self, topic: _Topic) -> Callable[[bytes, Any], None]:
        record = self._record

        def callback(data: bytes, info: Any) -> None:
            record(topic, data, info["source_timestamp"])
            # Take what else is queued on this subscription now: one executor round trip
            # per batch instead of per message keeps up with far more than 1 kHz.
            sub = topic.subscription
            try:
                with sub.handle:
                    for _ in range(TAKE_BATCH):
                        taken = sub.handle.take_message(topic.msg_cls, True)
                        if taken is None:
                            break
                        record(topic, taken[0], taken[1]["source_timestamp"])
            except Exception:  # destroyed meanwhile (topics changed): the next spin skips it
                return

        return callback

    def _record(self, topic: _Topic, data: bytes, source_ns: int) -> None:
        if self._closed or self._is_refused(source_ns):
            return
        now = self._now()
        if topic.name == TRIAL_TOPIC and self.split == "trial":
            self._on_trial(data, source_ns)
            if self._is_refused(source_ns):
                return
        if not topic.recorded:
            return
        bag = self._session if self._session is not None else self._route(source_ns)
        if bag is None:  # trial mode before the first /trial_id: hold
            self._pending.append((topic.name, now, data))
            return
        self._write(bag, topic.name, now, data)

    def _is_refused(self, source_ns: int) -> bool:
        """True for a message of a trial whose bag could not be created (published after)."""
        refused = self._refused_ns
        return refused is not None and (not source_ns or source_ns >= refused)

    def _write(self, bag: _Bag, name: str, log_ns: int, data: bytes) -> None:
        conn = bag.conns.get(name)
        if conn is None:
            conn = self._add_connection(bag, self._topics[name])
        bag.writer.write(conn, log_ns, data)
        bag.counts[name] += 1

    def _route(self, source_ns: int) -> _Bag | None:
        """The trial bag a message belongs to, by its source (publish) time."""
        cur = self._current
        if cur is None:
            return None
        if source_ns and source_ns < cur.start_source_ns:
            if self._previous is not None:
                return self._previous
            self._late += 1
            if self._late == 1:
                self.get_logger().warning(
                    "a message published before the current trial arrived after the previous "
                    "trial's bag was closed; writing it to the current bag"
                )
        return cur

    def _on_trial(self, data: bytes, source_ns: int) -> None:
        try:
            msg: Any = self._typestore.deserialize_cdr(data, TRIAL_TYPE)
            trial = int(msg.data)
        except Exception as exc:  # a malformed message must not stop the recording
            self.get_logger().error(f"cannot decode {TRIAL_TOPIC}: {exc}")
            return
        if self._refused_ns is not None or (
            self._current is not None and self._current.trial == trial
        ):
            return
        path = self.output / f"{self.bag_name}_trial{trial:04d}"
        try:
            new = self._open_bag(path, trial, source_ns)
        except RecorderExitError as exc:
            self.get_logger().error(f"{exc} (trial {trial}); closing the open bags and stopping")
            self.exit_status = exc.status
            self._refused_ns = source_ns  # messages published from now on are not recorded
            self.stop_requested = True
            return
        if self._previous is not None:
            self._close_bag(self._previous)
        self._previous = self._current
        if self._previous is not None:
            self._previous.close_after = time.monotonic() + TRIAL_GRACE_S
        self._current = new
        if self._pending:
            pending, self._pending = self._pending, []
            for name, log_ns, raw in pending:
                self._write(new, name, log_ns, raw)

    def _close_expired(self) -> None:
        prev = self._previous
        due = prev.close_after if prev is not None else None
        if prev is not None and due is not None and time.monotonic() >= due:
            self._previous = None
            self._close_bag(prev)

    # ------------------------------------------------------------------ bags
    def _open_bag(self, path: Path, trial: int | None, start_source_ns: int) -> _Bag:
        if path.exists():
            raise RecorderExitError(EXIT_BAD_INPUT, f"refusing to overwrite existing bag: {path}")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
        except FileExistsError:
            raise RecorderExitError(
                EXIT_BAD_INPUT, f"refusing to overwrite existing bag: {path}"
            ) from None
        except Exception as exc:
            if path.exists() and "exists already" in str(exc):
                raise RecorderExitError(
                    EXIT_BAD_INPUT, f"refusing to overwrite existing bag: {path}"
                ) from None
            raise RecorderExitError(EXIT_WRITE_ERROR, f"cannot create bag {path}: {exc}") from None
        writer.set_custom_data("gripper_sim.split", self.split)
        if trial is not None:
            writer.set_custom_data("gripper_sim.trial_id", str(trial))
        bag = _Bag(path=path, writer=writer, trial=trial, start_source_ns=start_source_ns)
        for topic in self._topics.values():
            if topic.recorded:
                self._add_connection(bag, topic)
        self.get_logger().info(f"recording to {path}")
        return bag

    def _add_connection(self, bag: _Bag, topic: _Topic) -> Connection:
        conn = bag.writer.add_connection(
            topic.name,
            topic.msgtype,
            msgdef=topic.msgdef,
            rihs01=topic.rihs01,
            offered_qos_profiles=topic.offered_qos,
        )
        bag.conns[topic.name] = conn
        bag.counts[topic.name] = 0
        return conn

    def _close_bag(self, bag: _Bag) -> None:
        try:
            bag.writer.close()
        except Exception as exc:
            self.get_logger().error(f"could not close bag {bag.path}: {exc}")
            self.exit_status = self.exit_status or EXIT_WRITE_ERROR
            return
        total = sum(bag.counts.values())
        detail = ", ".join(f"{k}: {v}" for k, v in sorted(bag.counts.items()))
        self.get_logger().info(f"closed {bag.path}: {total} messages ({detail})")
        self._bags_written.append((bag.path, dict(bag.counts)))

    def drain(self, max_s: float = 0.5) -> int:
        """Write every message already received by the middleware; returns how many.

        Called after the stop request and before `close()`: the subscriptions' queues are
        emptied until a pass finds nothing (or `max_s` elapses, for publishers that go on).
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
        n = 0
        try:
            with sub.handle:
                while True:
                    taken = sub.handle.take_message(topic.msg_cls, True)
                    if taken is None:
                        return n
                    self._record(topic, taken[0], taken[1]["source_timestamp"])
                    n += 1
        except Exception as exc:
            self.get_logger().warning(f"could not drain {topic.name}: {exc}")
            return n

    def close(self) -> list[tuple[Path, dict[str, int]]]:
        """Close every open bag (metadata.yaml written); returns (path, counts) of each."""
        for bag in (self._previous, self._current, self._session):
            if bag is not None:
                self._close_bag(bag)
        self._previous = self._current = self._session = None
        if self._pending and self.exit_status == EXIT_OK:
            self.get_logger().warning(
                f"no {TRIAL_TOPIC} was received: writing {len(self._pending)} messages "
                f"to {self.output / self.bag_name}"
            )
            try:
                bag = self._open_bag(self.output / self.bag_name, None, 0)
            except RecorderExitError as exc:
                self.get_logger().error(f"{exc}; {len(self._pending)} messages not written")
                self.exit_status = exc.status
            else:
                for name, log_ns, raw in self._pending:
                    self._write(bag, name, log_ns, raw)
                self._close_bag(bag)
        elif self._pending:
            self.get_logger().error(
                f"{len(self._pending)} messages received before the first {TRIAL_TOPIC} "
                "were not written"
            )
        self._pending = []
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
    rclpy.init(
        args=list(args) if args is not None else None,
        signal_handler_options=SignalHandlerOptions.NO,
    )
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
        except (InvalidParameterTypeException, InvalidParameterValueException, ValueError) as exc:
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
