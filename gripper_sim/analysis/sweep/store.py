"""Stored sweep points: one JSON line per finished point in <dir>/points.jsonl."""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .spec import SweepPoint, _jsonable, model_hash

POINTS_FILE = "points.jsonl"
INDEX_FILE = "sweep.json"


__all__ = [
    "POINTS_FILE",
    "INDEX_FILE",
    "PointResult",
    "PointStore",
]


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PointResult:
    """The SGR summary (SGRResult.summary(), JSON-ready) of one point."""

    point: SweepPoint
    summary: Mapping[str, Any]
    reused: bool

    @property
    def sgr(self) -> float:
        return float(self.summary["sgr"])

    @property
    def counts(self) -> dict[str, int]:
        return {k: int(v) for k, v in self.summary["counts"].items()}

    @property
    def mean_grasp_time(self) -> float:
        t = self.summary.get("mean_grasp_time")
        return math.nan if t is None else float(t)


class PointStore:
    """Finished points, one JSON line each, appended and synced as they finish."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def load(self) -> tuple[dict[str, dict[str, Any]], int]:
        """(records by key, number of damaged lines skipped, e.g. one cut by a crash)."""
        found: dict[str, dict[str, Any]] = {}
        damaged = 0
        if not self.path.exists():
            return found, 0
        with self.path.open(encoding="utf-8") as fh:
            for line in fh:
                if not line.strip():
                    continue
                try:
                    rec = json.loads(line)
                    key = rec["key"]
                    rec["summary"]["sgr"]
                except (ValueError, KeyError, TypeError):
                    damaged += 1
                    continue
                found[str(key)] = rec
        return found, damaged

    def reset(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()

    def append(self, point: SweepPoint, summary: Mapping[str, Any]) -> None:
        rec = {
            "key": point.key,
            "values": dict(point.values),
            "grid_step": point.grid_step,
            "model": model_hash(),
            "inputs": _jsonable(point.inputs),
            "summary": dict(summary),
        }
        line = json.dumps(rec, separators=(",", ":")) + "\n"
        # a crash may have cut the last line: start on a fresh line so this one is whole
        with self.path.open("ab+") as fh:
            if fh.tell() > 0:
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    fh.write(b"\n")
            fh.write(line.encode())
            fh.flush()
            os.fsync(fh.fileno())
