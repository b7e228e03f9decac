"""split=trial routing (bags/router.py), ROS-free: each message in its own trial's bag
whatever order the middleware delivers topics in, and a bag closed only once complete
(its outcome in it, every topic done with it), never on a clock."""

from __future__ import annotations

from typing import Any

from gripper_sim.bags.router import Message, TrialRouter
from gripper_sim.bags.writer import typestore

MS = 1_000_000
TS = typestore()


def _status(trial: int, start_ns: int = -1, last_ns: int = -1, **extra: str) -> bytes:
    kv = TS.types["diagnostic_msgs/msg/KeyValue"]
    values = {"trial_id": str(trial), "trial_start_ns": str(start_ns), "stamp_ns": str(last_ns)}
    values.update({k.replace("__", ":/").replace("_", "/"): v for k, v in extra.items()})
    msg = TS.types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0,
        name="s",
        message="",
        hardware_id="",
        values=[kv(key=k, value=v) for k, v in values.items()],
    )
    return bytes(TS.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticStatus"))


def _published(trial: int, start_ns: int, counts: dict[str, int]) -> bytes:
    kv = TS.types["diagnostic_msgs/msg/KeyValue"]
    values = {"trial_id": str(trial), "trial_start_ns": str(start_ns), "stamp_ns": "0"}
    values.update({f"published:{t}": str(n) for t, n in counts.items()})
    msg = TS.types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0,
        name="s",
        message="",
        hardware_id="",
        values=[kv(key=k, value=v) for k, v in values.items()],
    )
    return bytes(TS.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticStatus"))


def _outcome(trial: int) -> bytes:
    kv = TS.types["diagnostic_msgs/msg/KeyValue"]
    msg = TS.types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0, name="o", message="", hardware_id="", values=[kv(key="trial_id", value=str(trial))]
    )
    return bytes(TS.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticStatus"))


def _trial_id(trial: int) -> bytes:
    return bytes(
        TS.serialize_cdr(TS.types["std_msgs/msg/UInt32"](data=trial), "std_msgs/msg/UInt32")
    )


class Sink:
    """Records what the router asks for: bags opened, messages written, bags closed."""

    def __init__(self, refuse: set[int] | None = None) -> None:
        self.bags: dict[int, list[Message]] = {}
        self.closed: list[int] = []
        self.refuse = refuse or set()

    def open(self, trial: int) -> bool:
        if trial in self.refuse:
            return False
        self.bags[trial] = []
        return True

    def write(self, trial: int, msg: Message) -> None:
        assert trial not in self.closed, f"write into closed trial {trial}"
        self.bags[trial].append(msg)

    def close(self, trial: int) -> None:
        self.closed.append(trial)

    def router(self) -> TrialRouter:
        return TrialRouter(self.open, self.write, self.close)


def _state(stamp_ms: int, source: int) -> Message:
    return Message("/joint_states", stamp_ms * MS, b"state", source, stamp_ms * MS)


def _msg(topic: str, data: bytes, source: int, **kw: Any) -> Message:
    return Message(topic, 0, data, source, None, **kw)


def test_states_delivered_before_their_trials_status_wait_for_it() -> None:
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/trial/status", _status(1, 0, -1), 2))
    for k in range(5):
        r.take(_state(k, 10 + k))
    r.take(_msg("/trial_id", _trial_id(2), 20))
    r.take(_state(5, 21))  # trial 2's first state, before trial 2's status
    r.take(_state(6, 22))
    assert 2 in sink.bags and not any(m.topic == "/joint_states" for m in sink.bags[2])
    r.take(_msg("/trial/status", _status(2, 5 * MS, -1), 19))
    states = [m.stamp_ns for m in sink.bags[1] if m.topic == "/joint_states"]
    assert states == [k * MS for k in range(5)]
    assert not any(m.topic == "/joint_states" for m in sink.bags[2])  # a trial 3 may exist
    r.close()
    assert [m.stamp_ns for m in sink.bags[2] if m.topic == "/joint_states"] == [5 * MS, 6 * MS]


def test_a_bag_closes_when_its_outcome_is_in_and_every_topic_moved_on() -> None:
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/trial/status", _status(1, 0, -1), 2))
    r.take(_state(0, 3))
    r.take(_msg("/trial_id", _trial_id(2), 10))
    r.take(_msg("/trial/status", _status(2, 1 * MS, -1), 11))
    assert sink.closed == []  # no outcome of trial 1 yet: however long that takes
    r.take(_msg("/grasp/outcome", _outcome(1), 12))
    assert sink.closed == []  # /joint_states has not shown a state of trial 2 yet
    r.take(_state(1, 13))  # every topic of trial 1 has moved on (or has one message)
    assert sink.closed == [1]
    assert [m.topic for m in sink.bags[1]] == [
        "/trial_id", "/trial/status", "/joint_states", "/grasp/outcome"
    ]  # fmt: skip


def test_the_final_status_counts_close_a_bag_without_waiting_for_the_next_trial() -> None:
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/trial/status", _status(1, 0, -1), 2))
    for k in range(3):
        r.take(_state(k, 3 + k))
    r.take(_msg("/trial_id", _trial_id(2), 10))
    final = _published(
        1, 0, {"/joint_states": 3, "/trial_id": 1, "/trial/status": 2, "/grasp/outcome": 1}
    )
    r.take(_msg("/trial/status", final, 9))
    r.take(_msg("/trial/status", _status(2, 3 * MS, -1), 11))
    r.take(_msg("/grasp/outcome", _outcome(1), 12))
    assert sink.closed == [1]
    assert [m.topic for m in sink.bags[1]].count("/joint_states") == 3


def test_nothing_is_closed_early_when_a_state_comes_late() -> None:
    """The final status says 4 states: the bag waits for the 4th, which comes after
    everything else (a repaired sample)."""
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/trial/status", _status(1, 0, -1), 2))
    for k in range(3):
        r.take(_state(k, 3 + k))
    r.take(_msg("/trial_id", _trial_id(2), 10))
    final = _published(
        1, 0, {"/joint_states": 4, "/trial_id": 1, "/trial/status": 2, "/grasp/outcome": 1}
    )
    r.take(_msg("/trial/status", final, 9))
    r.take(_msg("/trial/status", _status(2, 4 * MS, -1), 11))
    r.take(_msg("/grasp/outcome", _outcome(1), 12))
    assert sink.closed == []
    r.take(_state(3, 6))
    assert sink.closed == [1]
    assert [m.stamp_ns for m in sink.bags[1] if m.topic == "/joint_states"] == [
        k * MS for k in range(4)
    ]


def test_close_files_everything_held_and_closes_every_bag() -> None:
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/trial/status", _status(1, 0, -1), 2))
    r.take(_state(0, 3))
    r.take(_state(1, 4))
    assert r.held  # not certain: a next trial may have begun
    r.close()
    assert not r.held and sink.closed == [1]
    assert [m.stamp_ns for m in sink.bags[1] if m.topic == "/joint_states"] == [0, MS]


def test_a_refused_bag_drops_its_trial_and_the_later_ones() -> None:
    sink = Sink(refuse={2})
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/trial_id", _trial_id(2), 10))
    r.take(_msg("/trial_id", _trial_id(3), 20))
    r.close()
    assert r.refused == 2 and sorted(sink.bags) == [1]


def test_outcome_before_its_trials_announcement_waits_and_lands_right() -> None:
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 1))
    r.take(_msg("/grasp/outcome", _outcome(2), 30))  # trial 2 learnt from its outcome
    r.take(_msg("/trial_id", _trial_id(2), 10))
    r.close()
    assert [m.topic for m in sink.bags[2]] == ["/grasp/outcome", "/trial_id"]


def test_malformed_trial_messages_are_filed_without_a_trial() -> None:
    """A /trial_id or a status that does not decode, or names no (numeric) trial, opens
    no bag and stops nothing: it is filed like an unstamped message of the trial at hand."""
    sink = Sink()
    r = sink.router()
    r.take(_msg("/trial_id", _trial_id(1), 100))
    r.take(_msg("/trial_id", b"\x00\x01\x00", 110))  # shorter than a CDR header
    r.take(_msg("/trial/status", b"\x00\x01\x00\x00garbage", 120))
    r.take(_msg("/trial/status", _outcome(1)[:-3], 130))  # cut short
    kv = TS.types["diagnostic_msgs/msg/KeyValue"]
    for values in ([kv(key="other", value="1")], [kv(key="trial_id", value="one")]):
        status = TS.types["diagnostic_msgs/msg/DiagnosticStatus"](
            level=0, name="s", message="", hardware_id="", values=values
        )
        data = bytes(TS.serialize_cdr(status, "diagnostic_msgs/msg/DiagnosticStatus"))
        r.take(_msg("/trial/status", data, 140))
    r.close()
    assert list(sink.bags) == [1]
    assert len(sink.bags[1]) == 6 and sink.closed == [1]
