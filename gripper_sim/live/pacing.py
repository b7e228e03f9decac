"""Deadline pacing of the real-time loop and the record of its tick times.

`sleep_until` sleeps until `SPIN_NS` before the deadline, then busy-waits: a plain sleep
wakes 50-100 us late and a ROS timer drifts and misses ticks (docs/ROS.md, "sim_node").
`TickLog` keeps the wall time (time.perf_counter_ns) at which every tick started and the
time its work took, for the /diagnostics summary and the optional `timing_log` file: a
late tick either follows a tick whose work overran the period, or woke up late.
"""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = [
    "SPIN_NS",
    "LATE_FACTOR",
    "sleep_until",
    "middleware_threads",
    "set_priority",
    "TickLog",
    "period_stats",
]

SPIN_NS = 200_000  # busy-wait the last 0.2 ms before a deadline
#: A tick is late when it starts more than this many nominal periods after the previous one.
LATE_FACTOR = 1.5
_CHUNK = 65_536


def sleep_until(deadline_ns: int) -> None:
    """Return at `deadline_ns` (time.perf_counter_ns) or as soon after it as possible."""
    left = deadline_ns - time.perf_counter_ns()
    if left > SPIN_NS:
        time.sleep((left - SPIN_NS) * 1e-9)
    while time.perf_counter_ns() < deadline_ns:
        pass


def middleware_threads(prefix: str = "dds.") -> list[int]:
    """Thread ids of this process whose name starts with `prefix` (Fast DDS's threads)."""
    tids = []
    try:
        tasks = list(Path("/proc/self/task").iterdir())
    except OSError:
        return []
    for task in tasks:
        try:
            if (task / "comm").read_text().startswith(prefix):
                tids.append(int(task.name))
        except (OSError, ValueError):
            continue
    return tids


def set_priority(tid: int, priority: int) -> None:
    """SCHED_FIFO at `priority` for thread `tid` (0: the calling thread), or normal
    scheduling for priority 0 (OSError when not permitted)."""
    policy = os.SCHED_FIFO if priority > 0 else os.SCHED_OTHER
    if os.sched_getscheduler(tid) == policy and os.sched_getparam(tid).sched_priority == priority:
        return
    os.sched_setscheduler(tid, policy, os.sched_param(priority))


def period_stats(starts: npt.NDArray[np.int64], period_ns: int) -> dict[str, float]:
    """p50/p99/max tick period (ms) and the late fraction of consecutive tick starts."""
    if starts.size < 2:
        return {
            "ticks": float(starts.size),
            "p50_ms": 0.0,
            "p99_ms": 0.0,
            "max_ms": 0.0,
            "late": 0.0,
            "late_fraction": 0.0,
        }
    periods = np.diff(starts).astype(np.float64)
    late = int(np.count_nonzero(periods > LATE_FACTOR * period_ns))
    p50, p99 = np.percentile(periods, [50.0, 99.0])
    return {
        "ticks": float(periods.size),
        "p50_ms": float(p50) * 1e-6,
        "p99_ms": float(p99) * 1e-6,
        "max_ms": float(periods.max()) * 1e-6,
        "late": float(late),
        "late_fraction": late / periods.size,
    }


class TickLog:
    """Start times of the real-time ticks; a gap (pause, mode change) splits the record."""

    def __init__(self) -> None:
        self._chunks: list[npt.NDArray[np.int64]] = []
        self._work_chunks: list[npt.NDArray[np.int64]] = []
        self._buf = np.zeros(_CHUNK, dtype=np.int64)
        self._work = np.zeros(_CHUNK, dtype=np.int64)  # ns of work of each tick
        self._n = 0
        self._gap_after: list[int] = []  # total tick count before each gap
        self._total = 0

    def add(self, t_ns: int) -> None:
        """A tick started at `t_ns`."""
        if self._n == _CHUNK:
            self._chunks.append(self._buf)
            self._work_chunks.append(self._work)
            self._buf = np.zeros(_CHUNK, dtype=np.int64)
            self._work = np.zeros(_CHUNK, dtype=np.int64)
            self._n = 0
        self._buf[self._n] = t_ns
        self._n += 1
        self._total += 1

    def done(self, t_ns: int) -> None:
        """The latest tick's work ended at `t_ns`."""
        if self._n:
            self._work[self._n - 1] = t_ns - self._buf[self._n - 1]

    def gap(self) -> None:
        """The next tick does not follow the previous one (paused, or not in real time)."""
        if self._total and (not self._gap_after or self._gap_after[-1] != self._total):
            self._gap_after.append(self._total)

    @property
    def total(self) -> int:
        return self._total

    def starts(self) -> npt.NDArray[np.int64]:
        return np.concatenate([*self._chunks, self._buf[: self._n]])

    def work(self) -> npt.NDArray[np.int64]:
        """ns from each tick's start to the end of its work (0: not recorded)."""
        return np.concatenate([*self._work_chunks, self._work[: self._n]])

    def recent(self, n: int) -> npt.NDArray[np.int64]:
        """The last `n` tick starts after the latest gap."""
        since_gap = self._total - (self._gap_after[-1] if self._gap_after else 0)
        k = min(n, since_gap)
        if k <= self._n:
            return self._buf[self._n - k : self._n].copy()
        return self.starts()[-k:]

    def segments(self) -> list[npt.NDArray[np.int64]]:
        """The tick starts split at the gaps."""
        starts = self.starts()
        edges = [0, *self._gap_after, starts.size]
        return [starts[a:b] for a, b in itertools.pairwise(edges) if b > a]

    def save(self, path: str | Path) -> None:
        """Write the tick starts and work durations (int64 ns) and the gap positions to a
        .npz file."""
        np.savez(
            Path(path),
            starts=self.starts(),
            work=self.work(),
            gaps=np.asarray(self._gap_after, np.int64),
        )
