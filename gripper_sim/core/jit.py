"""A typed wrapper around numba's njit, so the core keeps its annotations under mypy."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["jit", "jit_parallel", "prange"]

F = TypeVar("F", bound=Callable[..., Any])


def jit(func: F) -> F:
    """Compile `func` in nopython mode, cached on disk, no fastmath (bit-reproducible)."""
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(func))


def jit_parallel(func: F) -> F:
    """Like `jit`, with `prange` loops run on every core."""
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True, parallel=True)(func))


prange = numba.prange
