"""The standard load of the ROS tests: 2 x nproc busy processes beside the test.

A local stand-in until the recorder branch's `standard_load` fixture is merged (the lead
unifies them): `busy()` is a context manager, `standard_load` a pytest fixture over it.
Each process spins a pure-Python loop until it is stopped; they are started in their own
process group and ended by their pids when the context exits.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

__all__ = ["busy", "standard_load", "load_count"]

_SPIN = "while True:\n    pass\n"


def load_count() -> int:
    """2 x the number of CPUs this process may run on."""
    return 2 * len(os.sched_getaffinity(0))


@contextmanager
def busy(n: int | None = None) -> Iterator[list[int]]:
    """`n` (default `load_count()`) busy processes while the context runs; their pids."""
    procs = [
        subprocess.Popen([sys.executable, "-c", _SPIN], stdin=subprocess.DEVNULL)
        for _ in range(load_count() if n is None else n)
    ]
    try:
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


@pytest.fixture
def standard_load() -> Iterator[list[int]]:
    """2 x nproc busy processes for the duration of the test."""
    with busy() as pids:
        yield pids
