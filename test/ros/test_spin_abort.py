"""A SIGINT while the nodes are being built aborts the start-up cleanly (exit 0), even when
the code it interrupts swallows the KeyboardInterrupt and fails otherwise: numba's
compiler, interrupted in a ctypes callback, prints "Exception ignored" and then raises a
RuntimeError (a CI run of test_colcon_layout saw exactly that). Without a signal, the
same error is a failure."""

from __future__ import annotations

import subprocess
import sys

import pytest
from ros_helpers.graph import domain, node_env
from signals import default_sigint

pytestmark = pytest.mark.ros

BUILD = """
import os, signal, sys
from gripper_sim.ros.spin import run_nodes

def make():
    if sys.argv[1] == "signal":
        try:
            os.kill(os.getpid(), signal.SIGINT)  # the handler raises KeyboardInterrupt here
        except KeyboardInterrupt:
            pass  # swallowed, as in a ctypes callback
    raise RuntimeError("no compiled object yet")

sys.exit(run_nodes([make], "abort_probe", ["abort_probe"]))
"""


def _run(mode: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", BUILD, mode],
        env=node_env(domain(88)),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        preexec_fn=default_sigint,  # the child's own SIGINT must reach its handler
    )


def test_a_signal_during_the_build_is_a_clean_abort() -> None:
    done = _run("signal")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "start-up aborted by a signal" in done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr


def test_the_same_error_without_a_signal_fails() -> None:
    done = _run("plain")
    assert done.returncode != 0
    assert "no compiled object yet" in done.stderr
