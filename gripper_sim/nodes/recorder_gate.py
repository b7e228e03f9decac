"""Lockstep flow control for recorder nodes: the sim steps no further ahead of a recorder
than its DDS queues can hold.

A recorder node takes messages from DDS, whose writers and readers keep the last
`qos_depth` (1,000) samples of a topic. Lockstep outruns it (two processes: ~2,800 ticks/s
against a recorder that handles ~1,600 ticks/s of every topic), and once its lag passes
the depth the oldest messages are overwritten: lost from the bag. So every recorder
announces, on PROGRESS_TOPIC, the sim-time stamp of the newest /joint_states it has taken
(every PROGRESS_EVERY_NS of sim time), and sim_node in lockstep steps a tick only while
every recorder it has heard from is at most `recorder_window` ticks behind.

A recorder that has said nothing new for STALE_S while the sim waits for it (killed,
or stopped recording) no longer holds the sim back; it counts again once it speaks.
Pure Python, no rclpy: the sim node feeds it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["PROGRESS_TOPIC", "PROGRESS_EVERY_NS", "STALE_S", "RecorderGate"]

#: Hidden topic (not recorded, not listed by default) of diagnostic_msgs/KeyValue:
#: key = the recorder's fully qualified node name, value = sim-time ns (decimal).
PROGRESS_TOPIC = "/_recorder_progress"
PROGRESS_EVERY_NS = 20_000_000  # sim time between two announcements of one recorder
STALE_S = 2.0  # s without news while the sim waits: the recorder is ignored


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
