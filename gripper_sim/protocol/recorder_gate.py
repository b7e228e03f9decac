"""Lockstep flow control for recorder nodes: the sim steps no further ahead of a recorder
than its DDS queues can hold.

A recorder node takes messages from DDS, whose readers keep the last `qos_depth` samples
of a topic. Lockstep can outrun it, and once its lag passes the depth the oldest messages
are overwritten: lost from the bag. So every recorder announces, on PROGRESS_TOPIC, a
sim-time stamp S meaning "I have taken, and my writer has handled, every message of the
topics I record stamped S or earlier": its writer thread announces the newest sim-time
stamp it has handled (every PROGRESS_EVERY stamped messages, and when it runs out of work),
and its taking, which empties every subscription's queue on each callback, is ahead of
that. sim_node in lockstep steps a tick only while every recorder it knows is at most
`recorder_window` ticks behind, so neither the DDS queues nor the recorder's own queue grow
past the window. A window of at least MIN_WINDOW (twice PROGRESS_EVERY) ticks cannot
stall: the recorder announces again before the sim has to wait for it.

No clock decides anything here: a recorder is waited for from its first announcement until
it leaves the ROS graph (the sim tells `present` which recorders publish PROGRESS_TOPIC;
one that was listed and no longer is, e.g. killed or stopped, is dropped). However long a
recorder is starved of CPU, the sim waits for it. Pure Python, no rclpy: the sim node
feeds it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

__all__ = [
    "PROGRESS_TOPIC",
    "PROGRESS_EVERY",
    "MIN_WINDOW",
    "window_error",
    "Announcer",
    "RecorderGate",
]

#: Hidden topic (not recorded, not listed by default) of diagnostic_msgs/KeyValue:
#: key = the recorder's fully qualified node name, value = sim-time ns (decimal).
PROGRESS_TOPIC = "/_recorder_progress"
PROGRESS_EVERY = 10  # stamped messages taken between two announcements of one recorder
MIN_WINDOW = 2 * PROGRESS_EVERY  # ticks: the smallest recorder_window but 0 (off)


def window_error(window: int) -> str | None:
    """Why `recorder_window` = `window` is not allowed (None: it is)."""
    if window == 0 or MIN_WINDOW <= window <= 100_000:
        return None
    return f"must be 0 (never wait) or {MIN_WINDOW}..100000 ticks"


@dataclass
class Announcer:
    """The recorder's side: when to announce the newest sim-time stamp taken."""

    taken_ns: int = -1  # the newest stamp taken
    announced_ns: int = -1  # the stamp announced last
    unannounced: int = 0  # stamped messages taken since then

    def took(self, stamp_ns: int, n: int = 1) -> bool:
        """`n` stamped messages taken, the newest stamped `stamp_ns`: True if that is to be
        announced now (every PROGRESS_EVERY, and at once when sim time goes back: a new
        sim). Call it after a pass that emptied every subscription's queue."""
        back = stamp_ns < self.taken_ns
        self.taken_ns = stamp_ns if back else max(stamp_ns, self.taken_ns)
        self.unannounced += n
        return back or self.unannounced >= PROGRESS_EVERY

    def due(self) -> bool:
        """True if something taken has not been announced yet (the recorder's 0.1 s timer)."""
        return self.taken_ns != self.announced_ns

    def announced(self) -> int:
        """Mark the newest stamp as announced; it is returned for the message."""
        self.announced_ns, self.unannounced = self.taken_ns, 0
        return self.taken_ns


@dataclass
class _Recorder:
    taken_ns: int  # sim time up to which it has taken everything it records
    in_graph: bool = False  # listed by `present` at least once


@dataclass
class RecorderGate:
    """Which recorders the lockstep sim waits for, and whether it may step now."""

    recorders: dict[str, _Recorder] = field(default_factory=dict)
    waits: int = 0  # times a tick was held back for a recorder

    def heard(self, name: str, taken_ns: int) -> None:
        """Recorder `name` has taken everything it records up to sim time `taken_ns`
        (an older announcement arriving late changes nothing)."""
        known = self.recorders.get(name)
        if known is None:
            self.recorders[name] = _Recorder(taken_ns)
        else:
            known.taken_ns = max(taken_ns, known.taken_ns)

    def present(self, names: Iterable[str]) -> list[str]:
        """`names`: the recorders in the ROS graph now. A known recorder that was in the
        graph and is no longer is dropped; returns the dropped names. One heard but not
        listed yet (its announcement came before discovery) is kept."""
        now = set(names)
        gone: list[str] = []
        for name, r in list(self.recorders.items()):
            if name in now:
                r.in_graph = True
            elif r.in_graph:
                del self.recorders[name]
                gone.append(name)
        return gone

    def may_step(self, next_ns: int, window_ns: int) -> bool:
        """True if the tick stamped `next_ns` leaves no known recorder more than `window_ns`
        behind (window_ns <= 0: never wait)."""
        if window_ns <= 0:
            return True
        ok = all(r.taken_ns >= next_ns - window_ns for r in self.recorders.values())
        if not ok:
            self.waits += 1
        return ok
