"""Running `gripper-sim` as a process and checking the bad-input rule on its output.

The rule (README, "Errors and exit status"): exit status 2 and one line on stderr naming
the input for anything the user gave wrong, 1 for a failure of the run, 130 on Ctrl-C,
never a traceback for a user's mistake.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["CLI", "run_cli", "one_line", "last_line", "cli_env"]

#: `gripper-sim` in this interpreter (sys.argv[1:] are the arguments, as for the script).
CLI = [sys.executable, "-c", "import sys; from gripper_sim.cli import main; sys.exit(main())"]
REPO = Path(__file__).resolve().parents[1]


def cli_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def run_cli(
    args: Sequence[str], cwd: Path, timeout: float = 600.0
) -> subprocess.CompletedProcess[str]:
    """`gripper-sim ARGS` in `cwd`, to its end."""
    return subprocess.run(
        [*CLI, *args],
        cwd=cwd,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def one_line(done: subprocess.CompletedProcess[str], status: int, *needles: str) -> str:
    """Assert exit `status`, exactly one line on stderr holding every needle, no traceback
    anywhere; that line."""
    where = f"{done.args!r}\nstdout: {done.stdout}\nstderr: {done.stderr}"
    assert done.returncode == status, where
    assert "Traceback" not in done.stderr + done.stdout, where
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, where
    for needle in needles:
        assert needle in lines[0], (needle, where)
    return lines[0]


def last_line(done: subprocess.CompletedProcess[str], status: int, *needles: str) -> str:
    """As `one_line` for a run that reported its progress first (lines starting with the
    subcommand's name and a colon): exactly one error line, the last."""
    where = f"{done.args!r}\nstdout: {done.stdout}\nstderr: {done.stderr}"
    assert done.returncode == status, where
    assert "Traceback" not in done.stderr + done.stdout, where
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert lines, where
    assert all(not ln.startswith("gripper-sim") for ln in lines[:-1]), where
    for needle in needles:
        assert needle in lines[-1], (needle, where)
    return lines[-1]
