"""A typed wrapper around numba's njit, so the core keeps its annotations under mypy.

numba's on-disk cache does not notice when a function that a cached kernel calls
changes in another module, so the cache lives in a directory keyed by a hash of every
source file of the core: editing any of them starts a fresh cache.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
from numba.core import config as _numba_config

__all__ = ["jit", "jit_inline", "jit_alloc", "jit_parallel", "prange", "cache_dir"]

F = TypeVar("F", bound=Callable[..., Any])


def _source_hash() -> str:
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for path in sorted(here.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(numba.__version__.encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where the compiled kernels of this version of the core are cached."""
    base = os.environ.get("GRIPPER_SIM_CACHE_DIR")
    root = Path(base) if base else Path.home() / ".cache" / "gripper_sim" / "numba"
    return root / _source_hash()


if not os.environ.get("NUMBA_CACHE_DIR"):
    _dir = cache_dir()
    try:
        _dir.mkdir(parents=True, exist_ok=True)
        _numba_config.CACHE_DIR = str(_dir)  # type: ignore[attr-defined]
    except OSError:  # read-only home: numba falls back to its default locations
        pass


# `_nrt` is a private numba option (absent from its type stubs), hence the Any-typed dict.
_KERNEL: dict[str, Any] = {"cache": True, "fastmath": False, "nogil": True, "_nrt": False}


def jit(func: F) -> F:
    """Compile a kernel: nopython, cached on disk, no fastmath (bit-reproducible), and
    without numba's reference counting (`_nrt=False`): kernels only work on arrays their
    caller owns and allocate nothing, and the atomic reference counts of array arguments
    were a third of the step's time."""
    return cast(F, numba.njit(**_KERNEL)(func))


def jit_inline(func: F) -> F:
    """Like `jit`, inlined into its callers at numba IR level (tiny helpers)."""
    return cast(F, numba.njit(**_KERNEL, inline="always")(func))


def jit_alloc(func: F) -> F:
    """Like `jit` but with numba's runtime, for the few functions that allocate arrays."""
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(func))


def jit_parallel(func: F) -> F:
    """Like `jit_alloc`, with `prange` loops run on every core."""
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True, parallel=True)(func))


prange = numba.prange
