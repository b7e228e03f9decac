"""The standard load: 2 x os.cpu_count() processes that spin the CPU, for benchmarks and tests.

`StandardLoad` starts them (plain `python -c` loops: pure CPU, no I/O, no memory growth)
and kills every one of them on `stop()` or when the `with` block ends, whatever happened
inside it. Used by the `standard_load` fixture (test/conftest.py) and
bench/bench_ros_under_load.py: recording must stay lossless (lockstep) or say what it lost
(real time) with this running beside it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from types import TracebackType

__all__ = ["SPIN_CODE", "StandardLoad", "standard_load_size"]

#: One busy process: an endless arithmetic loop, nothing else.
SPIN_CODE = "x = 0\nwhile True:\n    x = (x * 31 + 7) % 1000003\n"


def standard_load_size() -> int:
    """2 x the number of CPUs (at least 2)."""
    return 2 * (os.cpu_count() or 1)


class StandardLoad:
    """`count` busy processes (default: standard_load_size()) while it is started."""

    def __init__(self, count: int | None = None) -> None:
        self.count = standard_load_size() if count is None else int(count)
        if self.count < 0:
            raise ValueError(f"count = {count!r}: must be >= 0")
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self) -> StandardLoad:
        """Start the busy processes (each in its own process group, killed by stop())."""
        try:
            for _ in range(self.count - len(self.procs)):
                self.procs.append(
                    subprocess.Popen(
                        [sys.executable, "-c", SPIN_CODE],
                        stdin=subprocess.DEVNULL,
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                        start_new_session=True,
                    )
                )
        except BaseException:
            self.stop()
            raise
        return self

    def alive(self) -> int:
        """How many of the busy processes are running."""
        return sum(p.poll() is None for p in self.procs)

    def stop(self) -> None:
        """Kill every busy process started and reap it."""
        for proc in self.procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
        for proc in self.procs:
            proc.wait()
        self.procs.clear()

    def __enter__(self) -> StandardLoad:
        return self.start()

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
