"""A SIGINT while the nodes are being built aborts the start-up cleanly (exit 0), even when
the code it interrupts swallows the KeyboardInterrupt and fails otherwise: numba's
compiler, interrupted in a ctypes callback, prints "Exception ignored" and then raises a
RuntimeError (a CI run of test_colcon_layout saw exactly that). Without a signal, the
same error is a failure. A SIGTERM that lands in code run by exec() (scipy's lazy imports
are; grasp_controller's warm-up imports them) is a clean abort too: CPython marks such a
KeyboardInterrupt as unhandled, and without run_nodes clearing that mark the process
killed itself with SIGINT at exit (status -2) although run_nodes had returned 0."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from ros_helpers.graph import domain, node_env
from signals import default_sigint

pytestmark = pytest.mark.ros

BUILD = """
import os, signal, sys
from gripper_sim.ros.spin import run_nodes

def make():
    if sys.argv[1] == "exec":  # the handler raises KeyboardInterrupt inside exec'd code
        exec("import time; os.kill(os.getpid(), signal.SIGTERM); time.sleep(60)")
    if sys.argv[1] == "signal":
        try:
            os.kill(os.getpid(), signal.SIGINT)  # the handler raises KeyboardInterrupt here
        except KeyboardInterrupt:
            pass  # swallowed, as in a ctypes callback
    raise RuntimeError("no compiled object yet")

sys.exit(run_nodes([make], "abort_probe", ["abort_probe"]))
"""


def _run(tmp_path: Path, mode: str) -> subprocess.CompletedProcess[str]:
    """BUILD as the nodes run: `python -m` of a module (CPython's exit after `-m` is the
    one that honours the unhandled-interrupt mark; `-c` and scripts exit before it)."""
    (tmp_path / "abort_probe.py").write_text(BUILD)
    env = node_env(domain(88))
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env["PYTHONPATH"]])
    return subprocess.run(
        [sys.executable, "-m", "abort_probe", mode],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        preexec_fn=default_sigint,  # the child's own SIGINT must reach its handler
    )


@pytest.mark.parametrize("mode", ["signal", "exec"])
def test_a_signal_during_the_build_is_a_clean_abort(tmp_path: Path, mode: str) -> None:
    done = _run(tmp_path, mode)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "start-up aborted by a signal" in done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr


def test_the_same_error_without_a_signal_fails(tmp_path: Path) -> None:
    done = _run(tmp_path, "plain")
    assert done.returncode != 0
    assert "no compiled object yet" in done.stderr
