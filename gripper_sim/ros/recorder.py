"""`recorder`: records ROS 2 topics into rosbag2 MCAP bags, one per session or per trial
(docs/ROS.md, "Recorder"). This node is the ROS side: parameters, discovery, taking.

Subscriptions are raw (`raw=True`), QoS matched to the publishers: the exact CDR bytes
each publisher sent are written with rosbags (bags/writer.py), so every reader (rosbags
AnyReader, `mcap` + `mcap_ros2`, Foxglove) gets `ros2msg` schemas and `cdr` messages.
Parameters: bags/recorder_parameters.py; the topic table and each message's log time
(its sim-time stamp, else the newest one taken before it): bags/recorder_topics.py.

Two threads. The executor's callbacks only take messages from the middleware (every
subscription's queue, emptied on each callback) and queue them, with the losses seen in
the publication sequence numbers and the middleware's message-lost events. The writer
thread hands them to a RecordingWriter (bags/recording_writer.py: the bags, the trial
split, loss counting, /tf, /recorder/status), which also has the newest sim-time stamp
handled announced on /_recorder_progress (protocol/recorder_gate.py) for lockstep. So the
DDS queues are emptied as fast as messages come, whatever writing costs. The session's
loss figures go out on /diagnostics (1 Hz).

Exit status: 0 after SIGINT/SIGTERM (every bag closed, metadata.yaml written), 2 for an
invalid parameter or a bag directory that exists already (never overwritten), 1 when a bag
cannot be written.
"""

from __future__ import annotations

import contextlib
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import (
    InvalidHandle,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.utilities import try_shutdown

from ..bags.loss import STATUS_NAME
from ..bags.loss import STATUS_TOPIC as LOSS_TOPIC
from ..bags.recorder_parameters import (
    PARAMETERS,
    change_refusal,
    declarations,
    validate_parameter,
)
from ..bags.recorder_topics import (
    DIAGNOSTICS_TOPIC,
    STATUS_TOPIC,
    TRIAL_TOPIC,
    TRIAL_TOPICS,
    Intake,
    RecordedTopic,
    hash_mismatch,
    known_type,
    recorded_topic,
    recorded_wanted,
)
from ..bags.recording_writer import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    EXIT_WRITE_ERROR,
    Lost,
    RecorderExitError,
    RecordingWriter,
)
from ..bags.router import Message
from ..bags.writer import definition, to_bag_qos
from ..errors import InputError
from ..live.pacing import middleware_threads, set_priority
from ..protocol.recorder_gate import PROGRESS_TOPIC
from ..protocol.scene import TF_TOPIC
from . import msgs as rm
from .realtime import set_thread_priority
from .spin import check_overrides, declare_typed, parameter_error_line, remember_arguments

__all__ = [
    "TRIAL_TOPIC",
    "STATUS_TOPIC",
    "Recorder",
    "RecorderExitError",
    "main",
    "validate_parameter",
]

DISCOVERY_PERIOD_S = 0.5
WRITER_PRIORITY = 1  # SCHED_FIFO of the writer thread when realtime_priority > 0
WRITER_IDLE_S = 0.1  # the writer thread's wait for work before it flushes a due chunk
BEST_EFFORT, TRANSIENT_LOCAL = ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL
#: `drain` stops after this many passes even if each took something (publishers that
#: never pause); a pass count, not a time: how fast the machine is decides nothing.
DRAIN_PASSES = 1000

#: What the taking thread queues for the writer thread (None: the end of work).
_Item = Message | Lost | None


@dataclass
class _Subscription:
    """One topic taken: its table entry and its raw rclpy subscription."""

    topic: RecordedTopic
    msg_cls: Any
    handle: Any = None  # the rclpy Subscription


class Recorder(Node):
    """Raw-subscribes to topics and writes their CDR bytes into rosbag2 MCAP bags."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        for name, default, description in declarations():
            declare_typed(self, name, default, ParameterDescriptor(description=description))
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

        self._followed: dict[str, _Subscription] = {}
        self._skipped: set[str] = set()  # topics that cannot be recorded (warned once)
        if self._param("tf"):
            self._skipped.add(TF_TOPIC)  # written by this recorder, not taken from the graph
        self._skipped.add(LOSS_TOPIC)

        # Taking (executor thread): the sim time seen, what to announce.
        self._intake = Intake()  # log times, sequence gaps
        self._progress_pub = self.create_publisher(KeyValue, PROGRESS_TOPIC, 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._full_name = self.get_fully_qualified_name()
        self._own_diagnostics = f"{STATUS_NAME}\0".encode()  # the name in its CDR
        self._queue: queue.SimpleQueue[_Item] = queue.SimpleQueue()
        self._taken = 0

        # Writing (writer thread only, once started): bags, router, loss counters.
        self._writer = RecordingWriter(
            self.output,
            self.bag_name,
            self.split,
            tf=bool(self._param("tf")),
            hardware_id=self._full_name,
            log=self.get_logger(),
            started_ns=time.time_ns(),
        )
        self._closed = False
        self._writer_error: BaseException | None = None
        self._writer_thread = threading.Thread(
            target=self._write_loop, name="bag-writer", daemon=True
        )

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._discovery_timer = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self._diagnostics_timer = self.create_timer(1.0, self._publish_diagnostics)
        self._writer_thread.start()
        self._discover()

    @property
    def exit_status(self) -> int:
        """0, or the exit status a failed bag (or the spin loop) asks for."""
        return self._writer.exit_status

    @exit_status.setter
    def exit_status(self, status: int) -> None:
        self._writer.exit_status = status

    @property
    def stop_requested(self) -> bool:
        """The recording should stop: a signal, or a trial bag the writer could not open."""
        return self._writer.stop_requested

    @stop_requested.setter
    def stop_requested(self, stop: bool) -> None:
        self._writer.stop_requested = stop

    # ------------------------------------------------------------------ parameters
    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name not in PARAMETERS:
                continue
            value = list(p.value) if p.name == "topics" and p.value is not None else p.value
            reason = change_refusal(p.name, value, self._param(p.name))
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ discovery
    def _wanted(self) -> tuple[set[str] | None, bool]:
        """(explicit topic set or None for all, whether TRIAL_TOPICS are needed to split)."""
        topics = list(self._param("topics") or [])
        return (set(topics) if topics else None), self.split == "trial"

    def _discover(self) -> None:
        wanted, need_trial = self._wanted()
        for name, types in self.get_topic_names_and_types():
            if name in self._followed or name in self._skipped:
                continue
            is_wanted = recorded_wanted(name, wanted, hidden=topic_or_service_is_hidden(name))
            if not is_wanted and not (need_trial and name in TRIAL_TOPICS):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:  # only subscribers so far: QoS and type unknown
                continue
            self._subscribe(name, types, infos, recorded=is_wanted)
        if wanted is not None:  # `topics` changed at run time: drop topics no longer asked
            subs = self._followed
            for name in [n for n, s in subs.items() if s.topic.recorded and n not in wanted]:
                if need_trial and name in TRIAL_TOPICS:  # still needed to split
                    subs[name].topic = replace(subs[name].topic, recorded=False)
                    self._writer.add_topic(subs[name].topic)
                    continue
                sub = subs.pop(name)
                if sub.handle is not None:
                    self.destroy_subscription(sub.handle)
                self._writer.drop_topic(name)
                self._intake.forget(name)
                self.get_logger().info(f"stopped recording {name} (not in 'topics')")

    def _subscribe(self, name: str, types: list[str], infos: list[Any], *, recorded: bool) -> None:
        log = self.get_logger()
        msgtype = types[0]
        if len(types) > 1:
            log.warning(f"{name} has several types {types}; recording {msgtype}")
        if not known_type(msgtype):
            log.warning(f"not recording {name}: {msgtype} is unknown to the rosbags typestore")
            self._skipped.add(name)
            return
        try:
            msg_cls = rm.message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            log.warning(f"not recording {name}: cannot import {msgtype} ({exc})")
            self._skipped.add(name)
            return
        rihs01 = definition(msgtype)[1]
        mismatch = hash_mismatch([str(i.topic_type_hash) for i in infos], rihs01)
        if mismatch is not None:
            log.warning(
                f"{name}: the publisher's type hash {mismatch} differs from the rosbags "
                f"Jazzy definition {rihs01}; readers may fail to decode it"
            )

        # Match the publishers; the trial topics are rare and must not be dropped by this
        # reader: keep them all.
        keep_all = self.split == "trial" and name in TRIAL_TOPICS
        offered = [i.qos_profile for i in infos]
        qos = rm.matching_qos(offered, int(self._param("qos_depth")), keep_all=keep_all)
        topic = recorded_topic(
            name,
            msgtype,
            [to_bag_qos(q) for q in offered],
            recorded=recorded,
            single_writer=len(infos) == 1,
        )
        sub = _Subscription(topic, msg_cls)
        callback: Any = self._make_callback(sub)  # (bytes, MessageInfo): rclpy binds it
        events = SubscriptionEventCallbacks(message_lost=self._lost_callback(name))
        sub.handle = self.create_subscription(
            msg_cls, name, callback, qos, raw=True, event_callbacks=events
        )
        self._writer.add_topic(topic)
        self._followed[name] = sub
        what = "recording" if recorded else "following (for split=trial)"
        log.info(
            f"{what} {name} [{msgtype}] "
            f"({'best-effort' if qos.reliability == BEST_EFFORT else 'reliable'}, "
            f"{'transient-local' if qos.durability == TRANSIENT_LOCAL else 'volatile'}, "
            f"{'keep all' if keep_all else f'depth {qos.depth}'})"
        )

    def take_with_priority(self) -> None:
        """In the executor's thread: SCHED_FIFO `realtime_priority` for it and for the
        middleware's threads (the writer thread runs SCHED_FIFO 1: below them, above every
        normal process); a warning if that is not permitted."""
        priority, log = int(self._param("realtime_priority")), self.get_logger()
        if priority <= 0:
            return
        for tid in (0, *middleware_threads()):
            thread = "DDS threads" if tid else "taking thread"
            if not set_thread_priority(log, tid, priority, thread):
                return
        log.info(f"taking thread and middleware threads: SCHED_FIFO {priority}")

    # ------------------------------------------------------------------ taking (executor)
    def _make_callback(self, sub: _Subscription) -> Callable[[bytes, Any], None]:
        def callback(data: bytes, info: Any) -> None:
            self._take_one(sub, data, info)
            self._take_pass()

        return callback

    def _take_one(self, sub: _Subscription, data: bytes, info: Any) -> None:
        """Queue one message for the writer thread, with its log time (sim ns); the
        recorder's own /diagnostics are not recorded (its bags have /recorder/status)."""
        topic = sub.topic
        if topic.name == DIAGNOSTICS_TOPIC and self._own_diagnostics in data:
            return
        seq = info.get("publication_sequence_number", 0)
        missed = self._intake.sequence_gap(topic, seq)
        if missed:
            self.get_logger().warning(
                f"{topic.name}: {missed} messages lost before this one (publication "
                f"sequence {seq - missed - 1} -> {seq})"
            )
            self._queue.put(Lost(topic.name, missed, by_sequence=True))
        self._queue.put(self._intake.message(topic, data, info["source_timestamp"]))
        self._taken += 1

    def _take_pass(self) -> int:
        """Empty every subscription's queue."""
        n = 0
        for sub in list(self._followed.values()):
            handle = sub.handle
            try:
                with handle.handle:
                    while True:
                        taken = handle.handle.take_message(sub.msg_cls, True)
                        if taken is None:
                            break
                        self._take_one(sub, taken[0], taken[1])
                        n += 1
            except InvalidHandle:  # destroyed meanwhile (topics changed): the next pass skips it
                continue
        return n

    def _publish_progress(self, stamp: int) -> None:
        """/_recorder_progress (writer thread): everything up to sim time `stamp` handled."""
        self._progress_pub.publish(KeyValue(key=self._full_name, value=str(stamp)))

    def _lost_callback(self, topic: str) -> Callable[[Any], None]:
        return lambda info: self._on_message_lost(topic, info)

    def _on_message_lost(self, topic: str, info: Any) -> None:
        """The middleware's message-lost event: counted by the writer thread, said now."""
        count = int(getattr(info, "total_count_change", 0))
        if count > 0:
            self.get_logger().warning(f"the middleware lost {count} messages of {topic}")
            self._queue.put(Lost(topic, count, by_sequence=False))

    def _publish_diagnostics(self) -> None:
        """1 Hz: the session's loss per topic on /diagnostics (stamped in sim time)."""
        values = dict(self._writer.loss_values)  # the writer thread's latest snapshot
        values["taken"] = str(self._taken)
        values["written"] = str(self._writer.written)
        level = DiagnosticStatus.OK if values["complete"] == "true" else DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level,
            name=STATUS_NAME,
            message="no message lost" if level == DiagnosticStatus.OK else "messages lost",
            hardware_id=self._full_name,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = divmod(self._intake.sim_now_ns, 1_000_000_000)
        self._diag_pub.publish(msg)

    # ------------------------------------------------------------------ writing (thread)
    def _write_loop(self) -> None:
        """The writer thread (bags/recording_writer.py `serve`), SCHED_FIFO 1 with
        `realtime_priority`: above every normal process, below the taking."""
        if int(self._param("realtime_priority")) > 0:
            with contextlib.suppress(OSError):  # take_with_priority warns
                set_priority(0, WRITER_PRIORITY)
        try:
            self._writer.serve(self._queue, self._publish_progress, WRITER_IDLE_S)
        except BaseException as exc:  # reported by the main thread (exit status 1)
            self._writer_error = exc
            self.stop_requested = True

    # ------------------------------------------------------------------ stopping
    def drain(self, max_passes: int = DRAIN_PASSES) -> int:
        """Take every message already received by the middleware; returns how many.

        Called after the stop request and before `close()`: pass after pass, every
        subscription's queue is emptied, until a pass takes nothing. The first pass takes
        all the middleware had received at the stop; later ones what came meanwhile. No
        clock bounds it: `max_passes` (a count) ends it only against publishers that never
        pause, which would leave no pass empty."""
        total = 0
        for _ in range(max_passes):
            got = self._take_pass()
            total += got
            if got == 0:
                return total
        self.get_logger().info(
            f"drained {total} messages in {max_passes} passes; publishers are still sending"
        )
        return total

    def close(self) -> list[tuple[Path, dict[str, int]]]:
        """Let the writer thread write everything queued, then close every bag (each
        message still held filed by the best guess); (path, counts) of each bag written."""
        if self._closed:
            return list(self._writer.bags_written)
        self._closed = True
        self._queue.put(None)
        self._writer_thread.join()
        if self._writer_error is not None:
            self.get_logger().error(f"recording stopped: {self._writer_error}")
            self.exit_status = self.exit_status or EXIT_WRITE_ERROR
        return self._writer.close()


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
            node.close()  # (closed already unless the loop above failed)
            node.destroy_node()
        try_shutdown()
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
    return status


if __name__ == "__main__":
    sys.exit(main())
