"""split=trial for the recorder: which trial's bag each recorded message goes into, and when
a trial's bag is complete. ROS-free; the recorder node (ros/recorder.py) feeds it.

The middleware delivers topics independently (a repaired message can come seconds late),
so each message is filed by what it says, not by when it arrives: /trial_id, /trial/status
and /grasp/outcome by their trial id, /grasp/phase by its sim_trial_id, the topics stamped
in sim time by their stamp against each trial's first stamp (`trial_start_ns` of
/trial/status), the others by publish time against the publish time of each trial's
/trial_id (or first /trial/status). The trials are learnt from /trial_id and
/trial/status, so a lost /trial_id (a depth-1 writer) loses no trial.

A message waits (in memory, in arrival order) until its trial is certain: a later trial's
start is known, or the simulator has reported (in /trial/status) being in that trial after
the message was published. No clock decides anything.

A trial's bag is closed when it is complete: its /grasp/outcome is in it, a later trial
is known, nothing held may still be of it, and every topic written into it is done with
it: the topic has since delivered a message of a later trial (each topic is delivered in
order), or it has one message per trial (/grasp/outcome, /trial_id), or the simulator's
final /trial/status of the trial says it published exactly as many on that topic as the
bag holds (`published:<topic>`). Bags still open when the recording stops are closed
then, each message still held filed by the best guess.
"""

from __future__ import annotations

import bisect
import struct
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from rosbags.serde import SerdeError

from ..protocol import messages as m
from .loss import published_counts
from .writer import typestore

__all__ = ["TRIAL_KEYS", "Message", "TrialRouter", "stamp_ns"]

STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
TRIAL_TYPE = "std_msgs/msg/UInt32"
#: DiagnosticStatus topics filed by the trial id in one of their key-values.
TRIAL_KEYS = {
    m.TRIAL_STATUS: "trial_id",
    m.GRASP_OUTCOME: "trial_id",
    m.GRASP_PHASE: "sim_trial_id",
}


#: Topics with one message per trial (filed by trial id): done with a trial once written.
SINGLE_TOPICS = frozenset({m.GRASP_OUTCOME, m.TRIAL_ID})


def stamp_ns(data: bytes, offset: int) -> int | None:
    """The builtin_interfaces/Time at `offset` of a CDR message (offset 8: the first element
    of a sequence of stamped messages, None if it is empty)."""
    if len(data) < offset + 8:
        return None
    endian = "<" if data[1] == 1 else ">"  # encapsulation CDR_LE / CDR_BE
    if offset == 8 and struct.unpack_from(endian + "I", data, 4)[0] == 0:
        return None
    sec, nanosec = struct.unpack_from(endian + "iI", data, offset)
    return int(sec) * 1_000_000_000 + int(nanosec)


@dataclass(frozen=True, slots=True)
class Message:
    """One message taken from the middleware: its topic, log time (sim ns), CDR bytes,
    publish time (ns, 0 if unknown), sim-time stamp (None: none or not sim time) and
    whether it is recorded (False: followed only to split, e.g. /trial_id not asked for)."""

    topic: str
    log_ns: int
    data: bytes
    source_ns: int
    stamp_ns: int | None
    recorded: bool = True


@dataclass
class _Trial:
    """What is known of one trial; times are publish times in ns, stamps sim time in ns."""

    trial: int
    start_source_ns: int | None = None  # its /trial_id: the sim's later messages are of it
    start_stamp_ns: int | None = None  # trial_start_ns: stamp of its first state
    first_seen_ns: int | None = None  # earliest publish time of a status of it (start <=)
    last_seen_ns: int = 0  # latest publish time at which the sim said it was in it
    opened: bool = False  # its bag is open (False: refused, or not opened yet)
    closed: bool = False
    outcome: bool = False  # its /grasp/outcome is written
    counts: dict[str, int] = field(default_factory=dict)  # written per topic
    published: dict[str, int] = field(default_factory=dict)  # its latest status says
    done_topics: set[str] = field(default_factory=set)  # delivered a later trial's message


@dataclass(slots=True)
class _Held:
    msg: Message
    trial: int | None  # from its content


#: Sink callbacks: open(trial) -> bool (False: refused), write(trial, Message),
#: close(trial), late(trial, Message) for a message whose bag is closed already.
OpenFn = Callable[[int], bool]
WriteFn = Callable[[int, Message], None]
CloseFn = Callable[[int], None]


class TrialRouter:
    """Files messages into trial bags (see the module docstring)."""

    def __init__(
        self, open_bag: OpenFn, write: WriteFn, close: CloseFn, *, started_ns: int = 0
    ) -> None:
        self._open, self._write, self._close = open_bag, write, close
        self._started_ns = started_ns  # statuses published before: history, no new trial
        self.trials: dict[int, _Trial] = {}
        self.order: list[int] = []  # trial ids, ascending
        self.held: deque[_Held] = deque()
        self.late: dict[int, int] = {}  # trial -> messages that came after its bag closed
        self.refused: int | None = None  # the first trial whose bag could not be opened
        self._starts_told = False  # a /trial/status has told a trial's first stamp
        self.unrouted = 0  # held messages dropped at close (no trial at all)
        self._dirty = False  # a trial may have become complete
        self._awaiting: set[int] = set()  # open trials with their outcome, not complete yet
        self._wanted: set[str] = set()  # topics whose next message may complete one of them
        self._needed: set[str] = set()  # what the last complete() still needed

    # ------------------------------------------------------------------ input
    def take(self, msg: Message) -> None:
        """One message, in the order taken; writes whatever has become certain."""
        trial: int | None = None
        if msg.topic == m.TRIAL_ID:
            trial = self._on_trial(msg)
        elif msg.topic in TRIAL_KEYS:
            trial = self._on_status(msg)
        if msg.recorded:
            self.held.append(_Held(msg, trial))
        self.release()

    def _on_trial(self, msg: Message) -> int | None:
        try:
            trial = int(typestore().deserialize_cdr(msg.data, TRIAL_TYPE).data)
        except SerdeError:  # a malformed message must not stop the recording
            return None
        self._seen(self._learn(trial), msg.source_ns, start=True)
        return trial

    def _on_status(self, msg: Message) -> int | None:
        try:
            status: Any = typestore().deserialize_cdr(msg.data, STATUS_TYPE)
            values = {str(kv.key): str(kv.value) for kv in status.values}
            trial = int(values[TRIAL_KEYS[msg.topic]])
        except (SerdeError, KeyError, ValueError):  # malformed, no trial id, or not a number:
            return None  # filed like an unstamped message
        if trial <= 0:
            return None
        live = msg.source_ns >= self._started_ns  # latched history names old trials
        if msg.topic != m.TRIAL_STATUS:
            if live:
                self._learn(trial)  # e.g. an outcome that came before its trial's /trial_id
            return trial
        known = self._learn(trial) if live else self.trials.get(trial)
        if known is not None:
            try:
                first, last = int(values["trial_start_ns"]), int(values["stamp_ns"])
            except (KeyError, ValueError):
                first = last = -1
            if first >= 0:
                known.start_stamp_ns = first
                self._starts_told = True
            known.published.update(published_counts(values))
            self._dirty = True
            # published before the trial's first state: nothing of it was published before
            self._seen(known, msg.source_ns, start=0 <= last < first)
        return trial

    def _learn(self, trial: int) -> _Trial:
        """The trial `trial`, registered and its bag opened if it is new (none for the
        refused trial and later ones)."""
        known = self.trials.get(trial)
        if known is not None:
            return known
        known = self.trials[trial] = _Trial(trial=trial)
        bisect.insort(self.order, trial)
        if self.refused is None or trial < self.refused:
            known.opened = self._open(trial)
            if not known.opened:
                self.refused = trial if self.refused is None else min(self.refused, trial)
        return known

    @staticmethod
    def _seen(known: _Trial | None, source_ns: int, *, start: bool) -> None:
        if known is None or not source_ns:
            return
        if start and (known.start_source_ns is None or source_ns < known.start_source_ns):
            known.start_source_ns = source_ns
        if known.first_seen_ns is None or source_ns < known.first_seen_ns:
            known.first_seen_ns = source_ns
        known.last_seen_ns = max(known.last_seen_ns, source_ns)

    # ------------------------------------------------------------------ routing
    def _before(self, msg: Message, known: _Trial) -> bool | None:
        """Whether `msg` was published before trial `known` started (None: not known yet).
        Once the sim has told trial starts, a stamped message is judged by its stamp only."""
        if msg.stamp_ns is not None and known.start_stamp_ns is not None:
            return msg.stamp_ns < known.start_stamp_ns
        if msg.stamp_ns is not None and self._starts_told:
            return None
        source = msg.source_ns
        if not source:
            return None
        if known.start_source_ns is not None:
            return source < known.start_source_ns
        if known.first_seen_ns is not None and source >= known.first_seen_ns:
            return False
        previous = self.trials.get(known.trial - 1)
        if previous is not None and source <= previous.last_seen_ns:
            return True
        return None

    def route(self, msg: Message, trial: int | None, final: bool = False) -> int | None:
        """The trial `msg` belongs to, or None while that is not certain (`final`: the best
        guess instead). Before every known trial: the first one."""
        order = self.order
        if not order:
            return None
        if trial is not None:
            if trial in self.trials:
                return trial
            if trial > order[-1] and not final:
                return None  # its trial's announcement is still on its way
            below = bisect.bisect_right(order, trial)
            return order[below - 1] if below else order[0]
        unknown_later = False
        for idx in range(len(order) - 1, -1, -1):
            known = self.trials[order[idx]]
            before = self._before(msg, known)
            if before is None:
                unknown_later = True
            elif not before:  # published in `known` or in a trial after it
                nxt = order[idx + 1] if idx + 1 < len(order) else None
                if unknown_later or (nxt is not None and nxt != known.trial + 1):
                    return known.trial if final else None  # a trial between may be unknown
                if nxt is None and not 0 < msg.source_ns <= known.last_seen_ns:
                    return known.trial if final else None  # a next trial may have begun
                return known.trial
        return order[0] if final or not unknown_later else None

    def release(self, *, final: bool = False) -> int:
        """Write the held messages, in arrival order, as long as their trial is certain
        (every one if `final`), then close the bags that are complete; how many written."""
        held = self.held
        done = 0
        while held:
            first = held[0]
            trial = self.route(first.msg, first.trial, final)
            if trial is None:
                break
            held.popleft()
            done += 1
            self._file(first.msg, trial)
        if self._dirty or done or (self.held and self.held[-1].msg.topic in self._wanted):
            self._dirty = False
            self._close_complete()
        return done

    def _file(self, msg: Message, trial: int) -> None:
        if self.refused is not None and trial >= self.refused:
            return
        for earlier in self.order[: bisect.bisect_left(self.order, trial)]:
            done = self.trials[earlier].done_topics
            if msg.topic not in done and not self.trials[earlier].closed:
                done.add(msg.topic)  # each topic comes in order: done with the trial
                self._dirty = True
        known = self.trials[trial]
        target = known
        if not known.opened or known.closed:
            self.late[trial] = self.late.get(trial, 0) + 1
            fallback = self._fallback()
            if fallback is None:
                return
            target = fallback
        target.counts[msg.topic] = target.counts.get(msg.topic, 0) + 1
        if msg.topic in SINGLE_TOPICS and target is known:
            known.done_topics.add(msg.topic)  # one per trial: nothing more of it comes
            known.outcome = known.outcome or msg.topic == m.GRASP_OUTCOME
            if known.outcome:
                self._awaiting.add(known.trial)
            self._dirty = True
        self._write(target.trial, msg)

    def _fallback(self) -> _Trial | None:
        """The latest open trial (for a message whose own bag is closed already)."""
        for trial in reversed(self.order):
            known = self.trials[trial]
            if known.opened and not known.closed:
                return known
        return None

    def complete(self, known: _Trial) -> bool:
        """Whether trial `known`'s bag holds everything of it (see the module docstring)."""
        if not known.outcome or known.trial == self.order[-1]:
            return False
        nxt = self.trials[self.order[self.order.index(known.trial) + 1]]
        needed = {t for t, n in known.counts.items() if known.published.get(t) != n}
        needed -= known.done_topics  # topics that delivered a later trial's message
        # Held messages, in arrival order: one of the trial keeps it open; one of a later
        # trial shows its topic moved on (each topic comes in order, so nothing of the
        # trial comes after it on that topic).
        for h in self.held:
            if not needed:
                break
            if h.trial is not None:
                if h.trial == known.trial:
                    return False
                if h.trial > known.trial:
                    needed.discard(h.msg.topic)
            elif self._before(h.msg, nxt) is not False:
                return False
            else:
                needed.discard(h.msg.topic)
        self._needed = needed
        return not needed

    def _close_complete(self) -> None:
        """Close the awaiting trials that are complete; remember which topics' messages
        could complete the others (checked again only when one comes: no rescans of the
        held messages for every message taken)."""
        self._wanted = set()
        for trial in sorted(self._awaiting):
            known = self.trials[trial]
            if known.closed or not known.opened:
                self._awaiting.discard(trial)
            else:
                self._needed = set()
                if self.complete(known):
                    known.closed = True
                    self._awaiting.discard(trial)
                    self._close(trial)
                else:
                    self._wanted |= self._needed

    def close(self) -> None:
        """The recording stops: file what is held by the best guess, close every open bag."""
        if self.order:
            self.release(final=True)
        else:
            self.unrouted += len(self.held)
        self.held.clear()
        for trial in self.order:
            known = self.trials[trial]
            if known.opened and not known.closed:
                known.closed = True
                self._close(trial)
