"""sim_node's real-time loop: a deadline-paced thread that runs one tick every period of
wall time, and the SCHED_FIFO priorities of the threads that it depends on."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from ..live.pacing import TickLog, middleware_threads, period_stats, set_priority, sleep_until
from . import msgs as rm

__all__ = ["RESYNC_PERIODS", "RealtimeLoop", "set_thread_priority", "mode_priorities"]

#: Behind by more than this many periods, the loop drops ticks instead of catching up
#: (counted as `resyncs` in /diagnostics).
RESYNC_PERIODS = 5
LATE_FRACTION = 0.001  # more ticks late than this: /diagnostics at WARN
_IDLE_WAIT_S = 0.05  # s: how often an idle loop looks whether it is active again


def set_thread_priority(logger: Any, tid: int, priority: int, thread: str) -> bool:
    """SCHED_FIFO `priority` (0: normal scheduling) for thread `tid` (0: this one); a
    warning (once) when the OS refuses it."""
    try:
        set_priority(tid, priority)
    except OSError as exc:
        logger.warning(
            f"realtime_priority: SCHED_FIFO {priority} refused for the {thread} "
            f"({exc.strerror}); it keeps normal scheduling (give the process "
            "CAP_SYS_NICE or an rtprio limit, or set realtime_priority:=0)",
            once=True,
        )
        return False
    return True


def mode_priorities(logger: Any, priority: int, realtime: bool) -> None:
    """Scheduling for the current mode, called in the executor's thread. In realtime mode
    (with `realtime_priority` p) the executor's thread gets SCHED_FIFO p - 1 and the
    middleware's threads p - 2: otherwise another process could preempt one of them while
    it holds the GIL or a DDS lock that the real-time thread waits for. In lockstep mode
    they run flat out with normal scheduling (FIFO threads at 100 % would starve e.g. the
    recorder)."""
    if priority <= 0:
        return
    set_thread_priority(logger, 0, max(priority - 1, 1) if realtime else 0, "executor thread")
    for tid in middleware_threads():
        set_thread_priority(logger, tid, max(priority - 2, 1) if realtime else 0, "DDS threads")


class RealtimeLoop:
    """One tick every period of wall time, in its own thread, while `period()` (called
    with `lock` held) is > 0; `tick()` runs with `lock` held, `every_second()` without it
    between two ticks (so that its cost never delays a tick)."""

    def __init__(
        self,
        lock: threading.RLock,
        logger: Any,
        priority: int,
        period: Callable[[], int],
        tick: Callable[[], None],
        every_second: Callable[[], None],
    ) -> None:
        self.ticks = TickLog()  # tick start times: the period statistics of /diagnostics
        self.resyncs = 0
        self._lock = lock
        self._logger = logger
        self._priority = priority
        self._period = period
        self._tick = tick
        self._every_second = every_second
        self._stopping = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name="realtime", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def diagnostics(
        self, name: str, values: dict[str, Any], period_ns: int, warn: bool, stamp_ns: int
    ) -> DiagnosticArray:
        """/diagnostics: `values`, the loop's counts and the period statistics of the last
        1000 ticks, WARN (when `warn`) if more than LATE_FRACTION of them were late; stamped
        `stamp_ns` (sim time)."""
        with self._lock:
            recent = self.ticks.recent(1001)
            values["realtime_ticks"] = self.ticks.total
            values["resyncs"] = self.resyncs
        stats = period_stats(recent, period_ns)
        for key in ("p50_ms", "p99_ms", "max_ms", "late_fraction"):
            values[f"period_{key}"] = stats[key]
        late = warn and stats["late_fraction"] > LATE_FRACTION
        level = DiagnosticStatus.WARN if late else DiagnosticStatus.OK
        msg = DiagnosticArray(status=[rm.status(name, "last 1000 ticks", values, level)])
        msg.header.stamp = rm.stamp(stamp_ns)
        return msg

    def wake(self) -> None:
        """Look at `period()` now (after a resume, a step or a mode change)."""
        self._wake.set()

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stopping.set()
        self._wake.set()
        self._thread.join(timeout=timeout_s)

    def _run(self) -> None:
        priority = self._priority
        if priority > 0 and set_thread_priority(self._logger, 0, priority, "real-time thread"):
            self._logger.info(f"real-time thread: SCHED_FIFO priority {priority}")
        deadline = 0
        last_second = time.perf_counter_ns()
        while not self._stopping.is_set():
            with self._lock:
                period = self._period()
                if period <= 0:
                    self.ticks.gap()
            if period <= 0:
                deadline = 0
                self._wake.wait(_IDLE_WAIT_S)
                self._wake.clear()
                continue
            now = time.perf_counter_ns()
            if deadline == 0:
                deadline = now + period
            elif now - deadline > RESYNC_PERIODS * period:
                deadline = now
                self.resyncs += 1
            sleep_until(deadline)
            start = time.perf_counter_ns()
            with self._lock:
                if self._period() > 0:
                    self.ticks.add(start)
                    self._tick()
                    self.ticks.done(time.perf_counter_ns())
            if start - last_second >= 1_000_000_000:
                self._every_second()
                last_second = start
            deadline += period
