"""Checks every subcommand runs on the user's input before any work starts.

Output paths are probed by writing: a directory is created (with its parents) and a
probe file written into it and removed again, so that `/proc/foo`, a path under a file or
a read-only mount is refused as `--out` at once, with exit status 2, instead of after a
long computation. Numeric flags are checked with the flag's own name.
"""

from __future__ import annotations

import contextlib
import math
import os
import uuid
from pathlib import Path

from ..errors import GripperSimError, InputError

__all__ = [
    "writable_dir",
    "writable_file",
    "positive_number",
    "positive_int",
    "write_failure",
]


def _reason(exc: OSError) -> str:
    return exc.strerror or exc.__class__.__name__


def writable_dir(path: str | Path, flag: str = "--out") -> Path:
    """`path` as a directory this process can write into, else an InputError naming
    `flag`. Probed by writing; directories the probe had to create are removed again, so
    a later refusal of another input leaves nothing behind."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(flag, str(out), "exists and is not a directory")
    missing = [p for p in (out, *out.parents) if not p.exists()]
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".gripper_sim-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(flag, str(out), f"cannot be written ({_reason(exc)})") from None
    finally:
        for p in missing:  # deepest first
            with contextlib.suppress(OSError):
                p.rmdir()
    return out


def writable_file(path: str | Path, flag: str = "--out") -> Path:
    """`path` as a file this process can create or replace (its directory is created if
    missing), else an InputError naming `flag`."""
    out = Path(path)
    if out.is_dir():
        raise InputError(flag, str(out), "is a directory; give a file name")
    try:
        writable_dir(out.parent if str(out.parent) else Path("."), flag)
    except InputError:
        raise InputError(flag, str(out), f"its directory {out.parent} cannot be written") from None
    return out


def positive_number(flag: str, value: float | None) -> float | None:
    """`value` if it is a finite number > 0 (None passes: the default)."""
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise InputError(flag, value, "must be a finite number > 0")
    return value


def positive_int(flag: str, value: int | None) -> int | None:
    """`value` if it is an integer >= 1 (None passes: the default)."""
    if value is not None and value < 1:
        raise InputError(flag, value, "must be an integer >= 1")
    return value


def write_failure(out: str | Path, exc: OSError, kept: str) -> GripperSimError:
    """The one-line error of a write that failed after the work (e.g. a full disk):
    what failed and what is kept."""
    return GripperSimError(f"cannot write the results to {out}: {_reason(exc)}; {kept}")
