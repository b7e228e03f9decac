"""The recorder's writing side (bags/recording_writer.py), ROS-free: which bag each message
goes into, what a loss does to a bag's final /recorder/status and metadata, and a trial
bag that exists already stopping the recording without losing the trials before it."""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gripper_sim.bags.recorder_topics import Intake, RecordedTopic, recorded_topic
from gripper_sim.bags.recording_writer import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    Lost,
    RecordingWriter,
)
from gripper_sim.bags.router import Message
from gripper_sim.bags.tools import bag_topic_counts, read_bag_messages
from gripper_sim.bags.writer import typestore

MS = 1_000_000
TS = typestore()
STATUS = "diagnostic_msgs/msg/DiagnosticStatus"


class Log:
    """The writer's logger: every line, by severity."""

    def __init__(self) -> None:
        self.lines: dict[str, list[str]] = {"info": [], "warning": [], "error": []}

    def info(self, message: str) -> None:
        self.lines["info"].append(message)

    def warning(self, message: str) -> None:
        self.lines["warning"].append(message)

    def error(self, message: str) -> None:
        self.lines["error"].append(message)


def _topic(name: str, msgtype: str) -> RecordedTopic:
    return recorded_topic(name, msgtype, [], recorded=True, single_writer=True)


STATES = _topic("/joint_states", "sensor_msgs/msg/JointState")
TRIAL_ID = _topic("/trial_id", "std_msgs/msg/UInt32")
TRIAL_STATUS = _topic("/trial/status", STATUS)
OUTCOME = _topic("/grasp/outcome", STATUS)


def _status_cdr(**values: Any) -> bytes:
    kv = TS.types["diagnostic_msgs/msg/KeyValue"]
    msg = TS.types[STATUS](
        level=0,
        name="s",
        message="",
        hardware_id="",
        values=[kv(key=k.replace("__", ":/"), value=str(v)) for k, v in values.items()],
    )
    return bytes(TS.serialize_cdr(msg, STATUS))


def _state_cdr(ms: int) -> bytes:
    stamp = TS.types["builtin_interfaces/msg/Time"]
    header = TS.types["std_msgs/msg/Header"](stamp=stamp(sec=0, nanosec=ms * MS), frame_id="palm")
    msg = TS.types["sensor_msgs/msg/JointState"](
        header=header,
        name=["j"],
        position=np.array([0.0]),
        velocity=np.array([0.0]),
        effort=np.array([0.0]),
    )
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def _trial_cdr(trial: int) -> bytes:
    return bytes(
        TS.serialize_cdr(TS.types["std_msgs/msg/UInt32"](data=trial), "std_msgs/msg/UInt32")
    )


class Feed:
    """Messages as the node would take them (log time from the Intake), source ns rising."""

    def __init__(self, writer: RecordingWriter) -> None:
        self.writer = writer
        self.intake = Intake()
        self.source_ns = 0

    def take(self, topic: RecordedTopic, data: bytes) -> Message:
        self.source_ns += 1000
        msg = self.intake.message(topic, data, self.source_ns)
        self.writer.handle(msg)
        return msg


def _writer(tmp_path: Path, split: str, log: Log) -> RecordingWriter:
    writer = RecordingWriter(
        tmp_path, "run", split, tf=False, hardware_id="/recorder", log=log, started_ns=0
    )
    for topic in (STATES, TRIAL_ID, TRIAL_STATUS, OUTCOME):
        writer.add_topic(topic)
    return writer


def _final_status(bag: Path) -> dict[str, str]:
    last: Any = None
    for _, _, _, msg in read_bag_messages(bag, ["/recorder/status"]):
        last = msg
    assert last is not None, f"no /recorder/status in {bag}"
    return {str(kv.key): str(kv.value) for kv in last.values}


def _custom(bag: Path) -> dict[str, str]:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    custom: dict[str, str] = meta["rosbag2_bagfile_information"]["custom_data"]
    return custom


def _state_stamps(bag: Path) -> list[int]:
    return [
        int(msg.header.stamp.nanosec) // MS
        for _, _, _, msg in read_bag_messages(bag, ["/joint_states"])
    ]


def test_split_trial_puts_each_trials_messages_into_its_own_bag(tmp_path: Path) -> None:
    log = Log()
    writer = _writer(tmp_path, "trial", log)
    feed = Feed(writer)
    feed.take(TRIAL_ID, _trial_cdr(1))
    feed.take(TRIAL_STATUS, _status_cdr(trial_id=1, trial_start_ns=0, stamp_ns=-1))
    for ms in range(4):
        feed.take(STATES, _state_cdr(ms))
    feed.take(TRIAL_ID, _trial_cdr(2))
    feed.take(TRIAL_STATUS, _status_cdr(trial_id=2, trial_start_ns=4 * MS, stamp_ns=-1))
    for ms in range(4, 7):
        feed.take(STATES, _state_cdr(ms))
    feed.take(OUTCOME, _status_cdr(trial_id=1))
    written = writer.close()

    one, two = tmp_path / "run_trial0001", tmp_path / "run_trial0002"
    assert [path for path, _ in written] == [one, two]  # trial 1 closed first
    assert _state_stamps(one) == [0, 1, 2, 3]
    assert _state_stamps(two) == [4, 5, 6]
    assert bag_topic_counts(one)["/grasp/outcome"] == 1
    assert bag_topic_counts(two)["/grasp/outcome"] == 0
    assert _custom(one)["gripper_sim.trial_id"] == "1"
    assert _custom(two)["gripper_sim.trial_id"] == "2"
    assert not (tmp_path / "run_journal").exists()  # a clean close removes the journal
    assert writer.exit_status == EXIT_OK and not log.lines["error"]
    assert writer.written >= 2 * 13  # every message in its bag and in the journal


def test_a_lost_count_shows_in_the_final_status_and_the_metadata(tmp_path: Path) -> None:
    log = Log()
    writer = _writer(tmp_path, "session", log)
    feed = Feed(writer)
    for ms in range(3):
        feed.take(STATES, _state_cdr(ms))
    writer.handle(Lost("/joint_states", 5, by_sequence=True))
    writer.handle(Lost("/joint_states", 2, by_sequence=False))  # the same loss, seen twice
    feed.take(STATES, _state_cdr(10))
    ((bag, counts),) = writer.close()

    assert bag == tmp_path / "run"
    assert counts["/joint_states"] == 4
    status = _final_status(bag)
    assert status["lost:/joint_states"] == "5"  # the largest witness
    assert status["complete"] == "false"
    assert _custom(bag)["gripper_sim.complete"] == "false"
    assert '"/joint_states": 5' in _custom(bag)["gripper_sim.lost"]
    assert any("messages lost so far" in line for line in log.lines["warning"])
    assert any("LOST" in line for line in log.lines["warning"])  # the close says it too
    assert writer.loss_values["complete"] == "true"  # the session snapshot is not refreshed
    writer.idle()
    assert writer.loss_values["complete"] == "false"


def test_a_bag_without_loss_says_it_is_complete(tmp_path: Path) -> None:
    log = Log()
    writer = _writer(tmp_path, "session", log)
    feed = Feed(writer)
    for ms in range(3):
        feed.take(STATES, _state_cdr(ms))
    ((bag, _),) = writer.close()
    assert _final_status(bag)["complete"] == "true"
    assert _custom(bag)["gripper_sim.complete"] == "true"
    assert not log.lines["warning"]


def test_a_trial_bag_that_exists_stops_the_recording_after_the_trials_before(
    tmp_path: Path,
) -> None:
    (tmp_path / "run_trial0002").mkdir()
    log = Log()
    writer = _writer(tmp_path, "trial", log)
    feed = Feed(writer)
    feed.take(TRIAL_ID, _trial_cdr(1))
    feed.take(TRIAL_STATUS, _status_cdr(trial_id=1, trial_start_ns=0, stamp_ns=-1))
    feed.take(STATES, _state_cdr(0))
    assert not writer.stop_requested
    feed.take(TRIAL_ID, _trial_cdr(2))
    assert writer.stop_requested and writer.exit_status == EXIT_BAD_INPUT
    assert any("refusing to overwrite" in line for line in log.lines["error"])
    written = writer.close()
    assert [path for path, _ in written] == [tmp_path / "run_trial0001"]
    assert _state_stamps(tmp_path / "run_trial0001") == [0]
    assert (tmp_path / "run_journal").exists()  # kept: not every message is in a bag


def test_the_writer_announces_the_newest_stamp_it_handled_when_idle(tmp_path: Path) -> None:
    writer = _writer(tmp_path, "session", Log())
    intake = Intake()
    items: queue.SimpleQueue[Message | Lost | None] = queue.SimpleQueue()
    announced: list[int] = []
    thread = threading.Thread(target=writer.serve, args=(items, announced.append, 0.01))
    thread.start()
    for ms in (0, 1, 2, 1):  # the last one older: another topic's, not progress
        items.put(intake.message(STATES, _state_cdr(ms), ms + 1))
    deadline = time.monotonic() + 30
    while not announced and time.monotonic() < deadline:
        time.sleep(0.01)
    items.put(None)
    thread.join()
    assert announced == [2 * MS]  # fewer than PROGRESS_EVERY: said once the queue is idle
    ((_, counts),) = writer.close()
    assert counts["/joint_states"] == 4


def _latched_qos() -> Any:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    never = QosTime(sec=0, nsec=0)
    return Qos(
        QosHistory.KEEP_LAST,
        1,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL,
        never,
        never,
        QosLiveliness.AUTOMATIC,
        never,
        False,
    )


def test_split_trial_repeats_a_latched_unstamped_topic_at_the_start_of_every_bag(
    tmp_path: Path,
) -> None:
    """/robot_description (transient-local, no header) is published once, in trial 1; the
    bag of trial 2 starts with it too, as a late transient-local subscriber would get it,
    and a new one published in trial 3 replaces it from trial 3 on. The sim's
    /contact/state is transient-local and unstamped too, but each of its messages is of
    one trial: never repeated."""
    string = "std_msgs/msg/String"
    description = recorded_topic(
        "/robot_description", string, [_latched_qos()], recorded=True, single_writer=True
    )
    contact = recorded_topic(
        "/contact/state", "std_msgs/msg/UInt8", [_latched_qos()], recorded=True, single_writer=True
    )
    log = Log()
    writer = _writer(tmp_path, "trial", log)
    writer.add_topic(description)
    writer.add_topic(contact)
    feed = Feed(writer)
    mask = bytes(TS.serialize_cdr(TS.types["std_msgs/msg/UInt8"](data=3), "std_msgs/msg/UInt8"))

    def urdf(text: str) -> bytes:
        return bytes(TS.serialize_cdr(TS.types[string](data=text), string))

    for trial, first_ms in ((1, 0), (2, 3), (3, 6)):
        feed.take(TRIAL_ID, _trial_cdr(trial))
        feed.take(
            TRIAL_STATUS, _status_cdr(trial_id=trial, trial_start_ns=first_ms * MS, stamp_ns=-1)
        )
        if trial in (1, 3):
            feed.take(description, urdf(f"hand {trial}"))
        for ms in range(first_ms, first_ms + 3):
            feed.take(STATES, _state_cdr(ms))
            if trial == 1:
                feed.take(contact, mask)
        feed.take(OUTCOME, _status_cdr(trial_id=trial))
    writer.close()

    def descriptions(trial: int) -> list[str]:
        bag = tmp_path / f"run_trial{trial:04d}"
        return [str(m.data) for _, _, _, m in read_bag_messages(bag, ["/robot_description"])]

    assert descriptions(1) == ["hand 1"]
    assert descriptions(2) == ["hand 1"]  # repeated: it was published in trial 1
    assert descriptions(3)[-1] == "hand 3"  # its own is the newest in it
    for trial, n in ((1, 3), (2, 0), (3, 0)):
        assert bag_topic_counts(tmp_path / f"run_trial{trial:04d}").get("/contact/state", 0) == n
    assert writer.exit_status == EXIT_OK and not log.lines["error"]
