"""Lockstep flow control for recorder nodes: the sim steps no further ahead of a recorder
than its DDS queues can hold.

A recorder node takes messages from DDS, whose writers and readers keep the last
`qos_depth` (1,000) samples of a topic. Lockstep outruns it (two processes: ~2,800 ticks/s
against a recorder that handles ~1,600 ticks/s of every topic), and once its lag passes
the depth the oldest messages are overwritten: lost from the bag. So every recorder
announces, on PROGRESS_TOPIC, the sim-time stamp of the newest /joint_states it has taken
(every PROGRESS_EVERY of them, and at the latest 0.1 s after taking one), and sim_node in
lockstep steps a tick only while every recorder it has heard from is at most
`recorder_window` ticks behind. A window of at least MIN_WINDOW (twice PROGRESS_EVERY)
ticks cannot stall: the recorder announces again before the sim has to wait for it.

A recorder that has said nothing new for STALE_S while the sim waits for it (killed,
or stopped recording) no longer holds the sim back; it counts again once it speaks.
Pure Python, no rclpy: the sim node feeds it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "PROGRESS_TOPIC",
    "PROGRESS_EVERY",
    "MIN_WINDOW",
    "STALE_S",
    "window_error",
    "Announcer",
    "RecorderGate",
]

#: Hidden topic (not recorded, not listed by default) of diagnostic_msgs/KeyValue:
#: key = the recorder's fully qualified node name, value = sim-time ns (decimal).
PROGRESS_TOPIC = "/_recorder_progress"
PROGRESS_EVERY = 10  # /joint_states taken between two announcements of one recorder
MIN_WINDOW = 2 * PROGRESS_EVERY  # ticks: the smallest recorder_window but 0 (off)
STALE_S = 5.0  # s without news while the sim waits: the recorder is ignored


def window_error(window: int) -> str | None:
    """Why `recorder_window` = `window` is not allowed (None: it is)."""
    if window == 0 or MIN_WINDOW <= window <= 100_000:
        return None
    return f"must be 0 (never wait) or {MIN_WINDOW}..100000 ticks"


@dataclass
class Announcer:
    """The recorder's side: when to announce the newest /joint_states stamp taken."""

    taken_ns: int = -1  # the newest stamp taken
    announced_ns: int = -1  # the stamp announced last
    unannounced: int = 0  # states taken since then

    def took(self, stamp_ns: int, n: int = 1) -> bool:
        """`n` states taken, the newest stamped `stamp_ns`: True if that is to be announced
        now (every PROGRESS_EVERY states, and at once when sim time goes back: a new sim)."""
        back = stamp_ns < self.taken_ns
        self.taken_ns = stamp_ns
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
    taken_ns: int  # sim time of the newest /joint_states it has taken
    waiting_since_s: float | None = None  # monotonic s the sim has waited for it since
    stale: bool = False


@dataclass
class RecorderGate:
    """Which recorders the lockstep sim waits for, and whether it may step now."""

    recorders: dict[str, _Recorder] = field(default_factory=dict)
    waits: int = 0  # times a tick was held back for a recorder
    newly_stale: list[str] = field(default_factory=list)  # for the node to log, then clear

    def heard(self, name: str, taken_ns: int) -> None:
        """Recorder `name` has taken every /joint_states up to sim time `taken_ns`."""
        known = self.recorders.get(name)
        if known is None:
            self.recorders[name] = _Recorder(taken_ns)
        elif taken_ns > known.taken_ns or known.stale:
            known.taken_ns = max(taken_ns, known.taken_ns)
            known.waiting_since_s = None
            known.stale = False

    def may_step(self, next_ns: int, window_ns: int, now_s: float) -> bool:
        """True if the tick stamped `next_ns` leaves no live recorder more than `window_ns`
        behind (window_ns <= 0: never wait)."""
        if window_ns <= 0:
            return True
        ok = True
        for name, r in self.recorders.items():
            if r.stale or r.taken_ns >= next_ns - window_ns:
                r.waiting_since_s = None
                continue
            if r.waiting_since_s is None:
                r.waiting_since_s = now_s
            elif now_s - r.waiting_since_s > STALE_S:
                r.stale = True
                self.newly_stale.append(name)
                continue
            ok = False
        if not ok:
            self.waits += 1
        return ok
