"""The recorder's topic table, ROS-free: which topics it treats specially and what every
bag needs to know of a recorded topic (`RecordedTopic`: type, definition, offered QoS,
where its stamp is), and what the taking side works out of each message taken (`Intake`:
its log time, gaps in its publisher's sequence numbers). ros/recorder.py subscribes and
takes; bags/recording_writer.py writes.

One clock: a message's log time is its header stamp (sim time) where it has one, else the
newest sim-time stamp taken before it (the sim time at which it was taken).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from functools import lru_cache

from rosbags.interfaces import Nodetype, Qos

from ..protocol import messages as m
from .router import Message, stamp_ns
from .writer import definition, typestore

__all__ = [
    "TRIAL_TOPIC",
    "STATUS_TOPIC",
    "STATUS_TYPE",
    "TRIAL_TOPICS",
    "SIM_TIME_TOPICS",
    "EXCLUDED_TOPICS",
    "DIAGNOSTICS_TOPIC",
    "RecordedTopic",
    "known_type",
    "stamp_offset",
    "recorded_topic",
    "recorded_wanted",
    "own_topic",
    "hash_mismatch",
    "Intake",
]

#: Topic on which the simulator announces the current trial (std_msgs/msg/UInt32,
#: reliable, transient-local), incremented on every reset.
TRIAL_TOPIC = m.TRIAL_ID
#: The simulator's trial state (diagnostic_msgs/msg/DiagnosticStatus; key-values trial_id,
#: trial_start_ns = stamp of the trial's first state, stamp_ns = last state published,
#: published:<topic> = messages published on <topic> in the trial so far).
STATUS_TOPIC = m.TRIAL_STATUS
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
DIAGNOSTICS_TOPIC = m.DIAGNOSTICS


@dataclass(frozen=True, slots=True)
class RecordedTopic:
    """One topic the recorder takes: what every bag needs to know about it."""

    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    offered_qos: tuple[Qos, ...]
    recorded: bool  # False: /trial_id, /trial/status followed only to split, not asked for
    stamp_at: int | None = None  # CDR offset of its header stamp (None: no header)
    sim_time: bool = False  # its stamp is sim time (SIM_TIME_TOPICS)
    single_writer: bool = False  # one publisher: its sequence numbers show gaps


def known_type(msgtype: str) -> bool:
    """Whether the rosbags Jazzy typestore knows `msgtype` (else it cannot be recorded)."""
    return msgtype in typestore().fielddefs


@lru_cache(maxsize=256)
def stamp_offset(msgtype: str) -> int | None:
    """Where the stamp is in the CDR of `msgtype`: 4 (a header or Clock first), 8 (a
    sequence of messages with a header first, e.g. MarkerArray), else None."""
    fielddefs = typestore().fielddefs
    first = fielddefs[msgtype][1][:1]
    if not first:
        return None
    kind = first[0][1]
    if kind[1] in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time"):
        return 4
    if kind[0] == Nodetype.SEQUENCE and kind[1][0][0] == Nodetype.NAME:
        inner = fielddefs[kind[1][0][1]][1][:1]
        if inner and inner[0][1][1] == "std_msgs/msg/Header":
            return 8
    return None


def recorded_topic(
    name: str, msgtype: str, offered_qos: list[Qos], *, recorded: bool, single_writer: bool
) -> RecordedTopic:
    """The table entry of topic `name` of `msgtype` (known to the typestore) as its
    publishers offer it."""
    msgdef, rihs01 = definition(msgtype)
    return RecordedTopic(
        name=name,
        msgtype=msgtype,
        msgdef=msgdef,
        rihs01=rihs01,
        offered_qos=tuple(offered_qos),
        recorded=recorded,
        stamp_at=stamp_offset(msgtype),
        sim_time=SIM_TIME_TOPICS.fullmatch(name) is not None,
        single_writer=single_writer,
    )


def recorded_wanted(name: str, topics: set[str] | None, *, hidden: bool) -> bool:
    """Whether topic `name` is to be recorded: listed in `topics`, or, `topics` None (the
    parameter empty: every topic), neither EXCLUDED_TOPICS nor `hidden`."""
    if topics is not None:
        return name in topics
    return name not in EXCLUDED_TOPICS and not hidden


def own_topic(name: str, msgtype: str) -> RecordedTopic:
    """A topic the recorder writes itself (/tf, /recorder/status): no publisher's QoS."""
    msgdef, rihs01 = definition(msgtype)
    return RecordedTopic(name, msgtype, msgdef, rihs01, offered_qos=(), recorded=True)


def hash_mismatch(offered: Iterable[str], rihs01: str) -> str | None:
    """The first publisher's type hash in `offered` that differs from the typestore's
    definition `rihs01` (None: every one matches, or is unknown: all zeros)."""
    for hash_ in offered:
        if hash_.startswith("RIHS01_") and hash_ != rihs01 and set(hash_[7:]) != {"0"}:
            return hash_
    return None


class Intake:
    """The taking side's arithmetic (one thread): each message's log time, see the module
    docstring, and the gaps in the sequence numbers of a topic with one publisher."""

    def __init__(self) -> None:
        self.sim_now_ns = 0  # the newest sim-time stamp taken
        self._last_seq: dict[str, int] = {}  # per topic: sequence number of the last one

    def sequence_gap(self, topic: RecordedTopic, seq: int) -> int:
        """How many messages of `topic` were skipped before the one numbered `seq` (its
        one publisher numbers its samples 1, 2, ...; 0 for no number or several)."""
        if not seq or not topic.single_writer:
            return 0
        last = self._last_seq.get(topic.name, 0)
        self._last_seq[topic.name] = seq
        return seq - last - 1 if last and seq > last + 1 else 0

    def forget(self, name: str) -> None:
        """`name` is no longer taken (a later subscription numbers afresh)."""
        self._last_seq.pop(name, None)

    def message(self, topic: RecordedTopic, data: bytes, source_ns: int) -> Message:
        """The message taken on `topic` (CDR `data`, published at `source_ns`) with its log
        time; a sim-time stamp advances the sim time."""
        stamp = stamp_ns(data, topic.stamp_at) if topic.stamp_at is not None else None
        if stamp is not None and topic.sim_time and stamp > self.sim_now_ns:
            self.sim_now_ns = stamp
        log_ns = stamp if stamp is not None else self.sim_now_ns
        sim_stamp = stamp if topic.sim_time else None
        return Message(topic.name, log_ns, data, source_ns, sim_stamp, topic.recorded)
