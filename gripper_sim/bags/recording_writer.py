"""The recorder's writing side, ROS-free: what its writer thread does with each message
taken from the middleware (ros/recorder.py takes them and drives this).

- split=session: every recorded message into one bag `<output>/<bag_name>`;
- split=trial: each message into its trial's bag `<output>/<bag_name>_trial<NNNN>`, as
  bags/router.py's TrialRouter files it, and into the journal `<output>/<bag_name>_journal`
  as taken (removed after a clean close, kept otherwise);
- loss counted per bag and for the session (bags/loss.py), said at WARN when it grows and
  written into the bag concerned as a /recorder/status, a final one when the bag closes,
  with the metadata custom_data `gripper_sim.lost` and `gripper_sim.complete`;
- /tf computed from each bag's own states (bags/tf_synth.py, parameter `tf`);
- lockstep flow control (protocol/recorder_gate.py): `serve` has the newest sim-time
  stamp handled announced, so a lockstep sim never gets more than `recorder_window` ticks
  ahead of the writing.

Everything said goes through a `Logger` (rclpy's node logger satisfies it). Each line
here logs at one severity only: rclpy refuses one call site logging at two.
"""

from __future__ import annotations

import queue
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from rosbags.interfaces import QosDurability
from rosbags.serde import SerdeError

from ..errors import BagError, GripperSimError
from ..protocol import ticks as live
from ..protocol.recorder_gate import Announcer
from ..protocol.scene import TF_TOPIC, TF_TYPE
from .loss import STATUS_NAME, LossCounter
from .loss import STATUS_TOPIC as LOSS_TOPIC
from .recorder_topics import STATUS_TOPIC, STATUS_TYPE, TRIAL_TOPIC, RecordedTopic, own_topic
from .router import TRIAL_KEYS, Message, TrialRouter
from .tf_synth import SOURCE_TOPICS as TF_SOURCES
from .tf_synth import TfSynthesizer
from .writer import BagExistsError, BagFile, typestore

__all__ = [
    "EXIT_OK",
    "EXIT_WRITE_ERROR",
    "EXIT_BAD_INPUT",
    "RecorderExitError",
    "Logger",
    "Lost",
    "RecordingWriter",
]

EXIT_OK = 0
EXIT_WRITE_ERROR = 1
EXIT_BAD_INPUT = 2
#: The session's loss figures (`loss_values`) are refreshed after this many items.
SNAPSHOT_EVERY = 1000
NEW_SIM_BACK_NS = 1_000_000_000  # sim time going back by more: a new simulator


class RecorderExitError(GripperSimError):
    """Stop the recorder with an exit status and one log line (no traceback)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


class Logger(Protocol):
    """Where the writer says what happens (rclpy's node logger is one)."""

    def info(self, message: str) -> object: ...

    def warning(self, message: str) -> object: ...

    def error(self, message: str) -> object: ...


@dataclass(frozen=True, slots=True)
class Lost:
    """`count` messages of `topic` lost, by a gap in its one publisher's sequence numbers
    (`by_sequence`) or by the middleware's message-lost event."""

    topic: str
    count: int
    by_sequence: bool


@dataclass
class _Bag:
    """One open bag and what is counted of it."""

    file: BagFile
    trial: int | None
    loss: LossCounter
    tf: TfSynthesizer | None = None  # parameter `tf`: /tf from this bag's states
    last_ns: int = 0  # the newest log time written
    primed: bool = False  # split=trial: the latched copies are in (at its first message)

    @property
    def path(self) -> Path:
        return self.file.path


def _status_values(data: bytes) -> dict[str, str]:
    try:
        msg: Any = typestore().deserialize_cdr(data, STATUS_TYPE)
    except SerdeError:  # malformed: no counts from it (the router skips it alike)
        return {}
    return {str(kv.key): str(kv.value) for kv in msg.values}


class RecordingWriter:
    """Writes the recorder's messages into its bags (see the module docstring).

    Opens the session bag (or the journal) at once: RecorderExitError (status 2 for a
    bag that exists, 1 for one that cannot be created). After that nothing raises for a
    bag: a trial bag that cannot be opened sets `exit_status` and `stop_requested` (the
    trials before it are still written and closed), one that cannot be closed sets
    `exit_status`. Not thread-safe: one thread calls `handle`, `idle` and `close`;
    `topics` may be changed by another (the node's discovery) between those calls.
    """

    def __init__(
        self,
        output: Path,
        bag_name: str,
        split: str,
        *,
        tf: bool,
        hardware_id: str,
        log: Logger,
        started_ns: int,
    ) -> None:
        """`started_ns`: wall time (ns) the recording started (split=trial: statuses
        published before it are history and open no bag)."""
        self.output, self.bag_name, self.split = Path(output), bag_name, split
        self.exit_status = EXIT_OK
        self.stop_requested = False  # a trial bag was refused: the recorder should stop
        self.written = 0  # messages written into any bag (the journal's too)
        self.handled = 0  # items handled
        self.bags_written: list[tuple[Path, dict[str, int]]] = []
        self.progress = Announcer()  # the newest sim-time stamp handled, to announce
        self._log = log
        self._hardware_id = hardware_id
        self._tf = tf
        self._geometry: tuple[float, float] | None = None  # (P, L_L) of the latest status
        self._topics: dict[str, RecordedTopic] = {}  # taken now
        self._known: dict[str, RecordedTopic] = {  # every topic ever taken, and our own
            TF_TOPIC: own_topic(TF_TOPIC, TF_TYPE),
            LOSS_TOPIC: own_topic(LOSS_TOPIC, STATUS_TYPE),
        }
        self._session: _Bag | None = None
        self._trial_bags: dict[int, _Bag] = {}
        self._loss = LossCounter()  # the whole session, for /diagnostics
        self._router: TrialRouter | None = None
        self._journal: _Bag | None = None  # split=trial: every message as taken
        #: split=trial: the newest message of each latched topic that is not filed per
        #: trial (e.g. /robot_description), repeated at the start of every trial's bag
        self._latched: dict[str, Message] = {}
        #: The session's loss figures (bags/loss.py `values()`), refreshed now and then:
        #: for /diagnostics, read from another thread.
        self.loss_values: dict[str, str] = self._loss.values()
        if split == "session":
            self._session = self._open_bag(self.output / bag_name, None)
        else:
            self._router = TrialRouter(
                self._open_trial, self._write_routed, self._close_trial, started_ns=started_ns
            )
            # Messages wait in memory until their trial is certain: the journal has them
            # on disk from the start, for bag-recover after a kill (removed on a clean exit).
            self._journal = self._open_bag(self.output / f"{bag_name}_journal", None)
            self._log.info(f"split=trial: one bag per trial, {self.output / bag_name}_trial<NNNN>")

    # ------------------------------------------------------------------ topics
    def add_topic(self, topic: RecordedTopic) -> None:
        """`topic` is taken now (or its `recorded` changed): bags opened from now on get
        its connection up front if it is recorded."""
        self._topics[topic.name] = topic
        self._known[topic.name] = topic

    def drop_topic(self, name: str) -> None:
        """`name` is no longer taken (its queued messages are still written)."""
        self._topics.pop(name, None)

    # ------------------------------------------------------------------ items
    def serve(
        self,
        items: queue.SimpleQueue[Message | Lost | None],
        announce: Callable[[int], None],
        idle_s: float,
    ) -> None:
        """The writer thread: handle every item of `items` until None; when none came for
        `idle_s`, flush what is due. `announce(stamp)` tells the lockstep sim the newest
        sim-time stamp handled (every PROGRESS_EVERY stamped messages, and when idle)."""
        progress = self.progress
        while True:
            try:
                item = items.get(timeout=idle_s)
            except queue.Empty:
                if progress.due():
                    announce(progress.announced())
                self.idle()
                continue
            if item is None:
                return
            self.handle(item)
            stamp = item.stamp_ns if isinstance(item, Message) else None
            if stamp is None:
                continue
            newest = progress.taken_ns
            fresh = stamp >= newest or stamp < newest - NEW_SIM_BACK_NS  # older: another topic
            if fresh and progress.took(stamp):
                announce(progress.announced())

    def handle(self, item: Message | Lost) -> None:
        """One item taken: a message to write (file) or a loss to count."""
        if isinstance(item, Lost):
            self._count_lost(item)
        elif self._session is not None:
            if item.recorded:
                self._write(self._session, item)
        elif self._router is not None:
            if self._journal is not None and item.recorded:
                self._write_raw(self._journal, item.topic, item.log_ns, item.data)
            self._router.take(item)
        self.handled += 1
        if self.handled % SNAPSHOT_EVERY == 0:
            self.loss_values = self._loss.values()

    def idle(self) -> None:
        """Nothing to handle for a while: flush the chunks that are due, refresh
        `loss_values`."""
        for bag in self._open_bags():
            bag.file.flush_due()
        if self._journal is not None:
            self._journal.file.flush_due()
        self.loss_values = self._loss.values()

    def _count_lost(self, lost: Lost) -> None:
        for loss in (self._loss, *(bag.loss for bag in self._open_bags())):
            if lost.by_sequence:
                loss.lost_by_sequence(lost.topic, lost.count)
            else:
                loss.lost_by_middleware(lost.topic, lost.count)
        self._say_losses(self._open_bags())

    def _open_bags(self) -> list[_Bag]:
        if self._session is not None:
            return [self._session]
        return list(self._trial_bags.values())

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
            self._add_connection(bag, self._known[name])
        bag.file.write(name, log_ns, data)
        bag.last_ns = max(bag.last_ns, log_ns)
        self.written += 1

    def _say_losses(self, bags: list[_Bag]) -> None:
        """A loss grew: WARN, and a /recorder/status into the bag concerned."""
        for bag in bags:
            if not bag.loss.new_losses():
                continue
            lost = bag.loss.lost()
            detail = ", ".join(f"{t}: {n}" for t, n in sorted(lost.items()))
            self._log.warning(f"{bag.path.name}: messages lost so far ({detail})")
            self._write_status(bag)

    def _write_status(self, bag: _Bag, *, final: bool = False) -> None:
        values = bag.loss.values(final=final)
        level = 0 if values["complete"] == "true" else 1  # OK, WARN
        store = typestore()
        status = store.types[STATUS_TYPE](
            level=level,
            name=STATUS_NAME,
            message="no message lost" if level == 0 else "messages lost",
            hardware_id=self._hardware_id,
            values=[
                store.types["diagnostic_msgs/msg/KeyValue"](key=k, value=v)
                for k, v in values.items()
            ],
        )
        data = bytes(store.serialize_cdr(status, STATUS_TYPE))
        self._write_raw(bag, LOSS_TOPIC, bag.last_ns, data)

    # ------------------------------------------------------------------ trials
    def _open_trial(self, trial: int) -> bool:
        """Router: open the bag of `trial`; False (and the recorder stops) if refused."""
        if self.stop_requested and self.exit_status != EXIT_OK:
            return False
        try:
            self._trial_bags[trial] = self._open_bag(
                self.output / f"{self.bag_name}_trial{trial:04d}", trial
            )
        except RecorderExitError as exc:
            self._log.error(f"{exc} (trial {trial}); closing the open bags and stopping")
            self.exit_status = exc.status
            self.stop_requested = True
            return False
        return True

    def _write_routed(self, trial: int, msg: Message) -> None:
        bag = self._trial_bags[trial]
        if not bag.primed:  # as a late transient-local subscriber would get them
            bag.primed = True
            for copy in list(self._latched.values()):
                if copy.topic != msg.topic:
                    self._write_raw(bag, copy.topic, msg.log_ns, copy.data)
        self._write(bag, msg)
        if self._repeated(msg.topic):
            self._latched[msg.topic] = msg

    def _repeated(self, name: str) -> bool:
        """Whether `name` is latched (every publisher transient-local), unstamped (a copy
        is logged at the trial's start: a stamped one would break log time = stamp; sim_node
        stamps /tf_static anew per trial) and not of one trial (filed by trial id, or one
        of the sim's per-trial topics): its newest message starts every trial bag."""
        topic = self._known.get(name)
        if topic is None or not topic.recorded or topic.stamp_at is not None:
            return False
        if not topic.offered_qos:
            return False
        if name in TRIAL_KEYS or name in live.ONE_TRIAL_TOPICS:
            return False  # of one trial (e.g. the sim's transient-local /contact/state)
        return all(q.durability == QosDurability.TRANSIENT_LOCAL for q in topic.offered_qos)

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
        self._log.info(f"recording to {path}")
        return bag

    @staticmethod
    def _add_connection(bag: _Bag, topic: RecordedTopic) -> None:
        bag.file.add(
            topic.name,
            topic.msgtype,
            list(topic.offered_qos),
            msgdef=topic.msgdef,
            rihs01=topic.rihs01,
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
            self._log.error(str(exc))
            self.exit_status = self.exit_status or EXIT_WRITE_ERROR
            return
        counts = {t: n for t, n in bag.file.counts.items() if t != LOSS_TOPIC}
        detail = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
        lost = bag.loss.lost(final=True)
        said = f"closed {bag.path}: {sum(counts.values())} messages ({detail})"
        # two call sites: rclpy refuses one call site logging at two severities
        if lost:
            self._log.warning(f"{said}; LOST {lost}")
        else:
            self._log.info(said)
        self.bags_written.append((bag.path, counts))

    def close(self) -> list[tuple[Path, dict[str, int]]]:
        """Close every bag (each message still held filed by the best guess), then the
        journal (removed if every bag was written); (path, counts) of each bag written.
        Call it once every item is handled."""
        if self._router is not None:
            router, self._router = self._router, None
            router.close()
            if router.late:
                self._log.warning(
                    f"{sum(router.late.values())} messages of trials {sorted(router.late)} "
                    "came after their trial's bag was complete and went into a later bag"
                )
            if router.unrouted and self.exit_status == EXIT_OK:
                self._log.error(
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
                self._log.error(str(exc))
            if self.exit_status == EXIT_OK:  # every trial bag is closed: not needed
                shutil.rmtree(journal.path, ignore_errors=True)
            else:
                self._log.warning(f"kept {journal.path}: every message as taken")
        return list(self.bags_written)
